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

The kernel that applies them on the SPH cell grid is :mod:`coupler.coupling.kernels`.
Units: N (N/m in 2D), m, m/s, s/m for i.
"""
from __future__ import annotations

import numpy as np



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
