"""Fluid-sphere contact laws of the paper (SPEC section 3), closed forms and the kernel.

Notation: a fluid particle at distance r from the centre c of a sphere of radius r_s;
``delta_w = r - r_s`` its distance to the surface, ``delta_w0`` where the repulsion ends.

- MLJ, repulsive (P17): ``F_n = k ((delta_w0 - delta_w)/(delta_w0 + r_s))^4`` for
  delta_w < delta_w0, along (x - c)/r; finite everywhere (k at the centre).
- Equilibrium distance for a force F (P18): ``delta_weq = delta_w0 - (delta_w0 + r_s)(F/k)^(1/4)``.
- Stiffness for a wanted equilibrium (P19): ``k = F ((delta_w0 + r_s)/(delta_w0 - delta_weq))^4``;
  with delta_w0 = h and delta_weq = y_eq h (P21): ``k = F ((h + r_s)/(h (1 - y_eq)))^4``.
- General law with attraction (P16, reconstructed): ``F_n = k (r0 - r)(R - r)^2 (2R - r0 - r)
  / (r0 R^2 (2R - r0))`` for r < R, with r0 = delta_w0 + r_s, R = D_w + r_s.
- Friction (P20): for delta_w < D_visc, ``F_t = -mu_v s^(d-1) |v_t| tanh(i |v_t|) e_t``,
  v_t the particle's velocity relative to the sphere surface there, tangential part.

Every force on a fluid particle is applied with opposite sign to the sphere, with torque
about c from the lever arm x - c (momentum and angular momentum balance to round-off).
Units: N (N/m in 2D), m, m/s, s/m for i.
"""
from __future__ import annotations

import math

import numpy as np

from .._numba import jit


def mlj_force(delta_w, k: float, delta_w0: float, r_s: float):
    """(P17) repulsive MLJ force (N) at surface distance delta_w (m); arrays accepted."""
    d = np.asarray(delta_w, dtype=float)
    return np.where(d < delta_w0, k * ((delta_w0 - d) / (delta_w0 + r_s)) ** 4, 0.0)


def equilibrium_distance(F: float, k: float, delta_w0: float, r_s: float) -> float:
    """(P18) surface distance (m) where the MLJ force equals F (N)."""
    return delta_w0 - (delta_w0 + r_s) * (F / k) ** 0.25


def stiffness_for_equilibrium(F: float, delta_w0: float, r_s: float, delta_weq: float) -> float:
    """(P19) k (N) that puts the equilibrium for force F at delta_weq."""
    if not delta_weq < delta_w0:
        raise ValueError(f"delta_weq ({delta_weq}) must be below delta_w0 ({delta_w0})")
    return F * ((delta_w0 + r_s) / (delta_w0 - delta_weq)) ** 4


def stiffness_p21(F: float, h: float, r_s: float, y_eq: float) -> float:
    """(P21) k with delta_w0 = h and delta_weq = y_eq h."""
    return stiffness_for_equilibrium(F, h, r_s, y_eq * h)


def general_force(r, k: float, r0: float, R: float):
    """(P16) MLJ with attraction between r0 and R (reconstructed form; see SPEC)."""
    r = np.asarray(r, dtype=float)
    val = k * (r0 - r) * (R - r) ** 2 * (2 * R - r0 - r) / (r0 * R * R * (2 * R - r0))
    return np.where(r < R, val, 0.0)


def friction_magnitude(v_t, mu_v: float, s: float, dim: int, i_slope: float):
    """(P20) |F_t| (N) at tangential slip speed |v_t| (m/s)."""
    v = np.abs(np.asarray(v_t, dtype=float))
    return mu_v * s ** (dim - 1) * v * np.tanh(i_slope * v)


@jit
def fluid_sphere_forces(x, v, m, n, centre, v_s, w_s, r_s, k, d0, d_visc, mu_s, i_slope, use_mlj, use_friction,
                        acc, f_s, t_s):
    """MLJ (P17) and friction (P20) between the first n fluid particles and every sphere.

    Adds F/m to the particles' acc (N, 3) and writes -sum F into f_s (S, 3) and the torque
    -sum (x - c) x F into t_s (S, 3). Per sphere j: k[j], d0[j] (delta_w0), d_visc[j];
    mu_s = mu_v s^(d-1) (N s/m). Returns the largest fluid acceleration from these forces."""
    ns = centre.shape[0]
    f_s[:, :] = 0.0
    t_s[:, :] = 0.0
    amax = 0.0
    if not (use_mlj or use_friction):
        return amax
    for a in range(n):
        for j in range(ns):
            rx = x[a, 0] - centre[j, 0]
            ry = x[a, 1] - centre[j, 1]
            rz = x[a, 2] - centre[j, 2]
            r = math.sqrt(rx * rx + ry * ry + rz * rz)
            dw = r - r_s[j]
            reach = max(d0[j] if use_mlj else 0.0, d_visc[j] if use_friction else 0.0)
            if dw >= reach:
                continue
            if r > 0.0:
                ex, ey, ez = rx / r, ry / r, rz / r
            else:
                ex, ey, ez = 1.0, 0.0, 0.0
            fx = fy = fz = 0.0
            if use_mlj and dw < d0[j]:
                q = (d0[j] - dw) / (d0[j] + r_s[j])
                fn = k[j] * q * q * q * q
                fx, fy, fz = fn * ex, fn * ey, fn * ez
            if use_friction and dw < d_visc[j]:
                # surface velocity at the point nearest the particle: v_s + w x (r_s e)
                sx = v_s[j, 0] + r_s[j] * (w_s[j, 1] * ez - w_s[j, 2] * ey)
                sy = v_s[j, 1] + r_s[j] * (w_s[j, 2] * ex - w_s[j, 0] * ez)
                sz = v_s[j, 2] + r_s[j] * (w_s[j, 0] * ey - w_s[j, 1] * ex)
                ux, uy, uz = v[a, 0] - sx, v[a, 1] - sy, v[a, 2] - sz
                un = ux * ex + uy * ey + uz * ez
                tx, ty, tz = ux - un * ex, uy - un * ey, uz - un * ez
                vt = math.sqrt(tx * tx + ty * ty + tz * tz)
                if vt > 0.0:
                    ft = mu_s * vt * math.tanh(i_slope * vt)  # along -e_t
                    fx -= ft * tx / vt
                    fy -= ft * ty / vt
                    fz -= ft * tz / vt
            acc[a, 0] += fx / m[a]
            acc[a, 1] += fy / m[a]
            acc[a, 2] += fz / m[a]
            am = math.sqrt(fx * fx + fy * fy + fz * fz) / m[a]
            if am > amax:
                amax = am
            f_s[j, 0] -= fx
            f_s[j, 1] -= fy
            f_s[j, 2] -= fz
            # torque on the sphere of -F applied at the particle, lever arm x - c
            t_s[j, 0] -= ry * fz - rz * fy
            t_s[j, 1] -= rz * fx - rx * fz
            t_s[j, 2] -= rx * fy - ry * fx
    return amax
