"""Particle shifting (SPEC section 6; Lind et al. 2012, Skillen et al. 2013, with Sun et al.
2017's free-surface treatment): particles are moved down the gradient of their
concentration, which keeps the distribution uniform where the flow stretches it (the
stagnation points of a Taylor-Green vortex, the tensile regions of a dam break).

After each step's corrector, for every own particle a:

- ``grad C_a = sum_b V_b (1 + R (W_ab / W(s))^4) grad_a W_ab`` (V_b = m_b / rho_b; R = 0.2, the
  tensile correction that pushes close pairs apart, W(s) the kernel at the initial spacing);
- ``dr_a = -D grad C_a``, **[choice]** ``D = A h u_max dt`` with A = 2 (Skillen et al.'s form:
  no shift in water at rest; u_max the step's largest speed), at most 0.1 h per step;
- near a free surface (``div r_a = -sum_b V_b r_ab . grad_a W_ab`` below 0.75 d, where the
  kernel is truncated; d = 2 or 3 inside the fluid) the component along grad C, the
  surface normal, is removed, so the surface is not smeared outwards;
- the fields follow to first order: ``u_a += (grad u)_a dr_a``, ``rho_a += (grad rho)_a . dr_a``
  with ``(grad phi)_a = sum_b V_b (phi_b - phi_a) grad_a W_ab``.

The sums run over the second evaluation's neighbours (the midpoint state; its wall ghosts,
periodic images and halo complete them), in one pass per own particle over its cell
neighbourhood, without scattering to the partner.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from ._numba import jit_par
from .pair_terms import grad_factor

#: Sun et al. (2017)'s tensile correction: R and the exponent
TENSILE_R = 0.2
#: Skillen et al. (2013)'s A of D = A h u_max dt
SHIFT_A = 2.0
#: the largest shift of one step, in units of h
SHIFT_CAP = 0.1
#: div r below this fraction of d marks a free-surface particle
SURFACE_DIV = 0.75


@jit_par
def shift_sums(xs, vs, rhos, ms, order, n_real, total, start, nc, dim, h, cg, cw, gtable, wtable, scale, w_ref,
               gc, divr, gu, grho):
    """The sums of the module doc for the own particles (order[q] < n_real) of a cell-sorted
    evaluation, written at their original index: gc (n, 3) grad C (1/m), divr (n,), gu (n, 3, 3)
    velocity gradient (1/s, gu[a, i, j] = d u_i / d x_j), grho (n, 3) (kg/m^4). ``wtable``: the
    kernel value's shape W / cw on the table's q^2 grid; w_ref = W(s) / cw."""
    three_d = dim == 3
    cut2 = 4.0 * h * h * (1.0 + 1e-9)
    ncell = start.shape[0] - 1
    for c in numba.prange(ncell):
        cx = c % nc[0]
        cy = (c // nc[0]) % nc[1]
        cz = c // (nc[0] * nc[1])
        for a in range(start[c], start[c + 1]):
            ia = order[a]
            if ia >= n_real:
                continue
            xa, ya, za = xs[a, 0], xs[a, 1], xs[a, 2]
            g0 = g1 = g2 = 0.0
            dv = 0.0
            u00 = u01 = u02 = u10 = u11 = u12 = u20 = u21 = u22 = 0.0
            r0 = r1 = r2_ = 0.0
            for zz in range(max(cz - 1, 0), min(cz + 1, nc[2] - 1) + 1):  # 2D: nc[2] = 1, one plane
                for yy in range(max(cy - 1, 0), min(cy + 1, nc[1] - 1) + 1):
                    row = (zz * nc[1] + yy) * nc[0]
                    for b in range(start[row + max(cx - 1, 0)], start[row + min(cx + 1, nc[0] - 1) + 1]):
                        if b == a:
                            continue
                        dx = xa - xs[b, 0]
                        dy = ya - xs[b, 1]
                        dz = za - xs[b, 2] if three_d else 0.0
                        rr = dx * dx + dy * dy + dz * dz
                        if rr >= cut2:
                            continue
                        F = grad_factor(rr, scale, cg, gtable)
                        vb = ms[b] / rhos[b]
                        t = rr * scale
                        k = int(t)
                        f = t - k
                        wq = (wtable[k] + f * (wtable[k + 1] - wtable[k])) / w_ref
                        tens = 1.0 + TENSILE_R * wq * wq * wq * wq
                        g0 += vb * tens * F * dx
                        g1 += vb * tens * F * dy
                        g2 += vb * tens * F * dz
                        dv -= vb * F * rr
                        du0 = vs[b, 0] - vs[a, 0]
                        du1 = vs[b, 1] - vs[a, 1]
                        du2 = vs[b, 2] - vs[a, 2]
                        wx, wy, wz = vb * F * dx, vb * F * dy, vb * F * dz
                        u00 += du0 * wx
                        u01 += du0 * wy
                        u02 += du0 * wz
                        u10 += du1 * wx
                        u11 += du1 * wy
                        u12 += du1 * wz
                        u20 += du2 * wx
                        u21 += du2 * wy
                        u22 += du2 * wz
                        drb = rhos[b] - rhos[a]
                        r0 += drb * wx
                        r1 += drb * wy
                        r2_ += drb * wz
            gc[ia, 0], gc[ia, 1], gc[ia, 2] = g0, g1, g2
            divr[ia] = dv
            gu[ia, 0, 0], gu[ia, 0, 1], gu[ia, 0, 2] = u00, u01, u02
            gu[ia, 1, 0], gu[ia, 1, 1], gu[ia, 1, 2] = u10, u11, u12
            gu[ia, 2, 0], gu[ia, 2, 1], gu[ia, 2, 2] = u20, u21, u22
            grho[ia, 0], grho[ia, 1], grho[ia, 2] = r0, r1, r2_


@jit_par
def apply_shift(x, v, rho, n, gc, divr, gu, grho, D, cap, div_surface, planar, shifted):
    """Move the first n particles by dr = -D grad C (the normal part removed at a free surface,
    |dr| <= cap) and correct u and rho to first order (module doc); shifted[i] = |dr| (m)."""
    for i in numba.prange(n):
        sx, sy, sz = -D * gc[i, 0], -D * gc[i, 1], -D * gc[i, 2]
        if divr[i] < div_surface:  # free surface: keep the tangential part only
            g2 = gc[i, 0] * gc[i, 0] + gc[i, 1] * gc[i, 1] + gc[i, 2] * gc[i, 2]
            if g2 > 0.0:
                s_n = (sx * gc[i, 0] + sy * gc[i, 1] + sz * gc[i, 2]) / g2
                sx -= s_n * gc[i, 0]
                sy -= s_n * gc[i, 1]
                sz -= s_n * gc[i, 2]
        if planar:
            sz = 0.0
        size = math.sqrt(sx * sx + sy * sy + sz * sz)
        if size > cap:
            sx, sy, sz = sx * cap / size, sy * cap / size, sz * cap / size
            size = cap
        x[i, 0] += sx
        x[i, 1] += sy
        x[i, 2] += sz
        for k in range(3):
            v[i, k] += gu[i, k, 0] * sx + gu[i, k, 1] * sy + gu[i, k, 2] * sz
        rho[i] += grho[i, 0] * sx + grho[i, 1] * sy + grho[i, 2] * sz
        shifted[i] = size


def reference_value(kernel: str, q_ref: float) -> float:
    """W(q_ref) / cw: the kernel value's shape at the initial spacing q_ref = s / h."""
    from .kernel import E4
    if kernel == "wendland_c2":
        return (1.0 - 0.5 * q_ref) ** 4 * (2.0 * q_ref + 1.0)
    return math.exp(-q_ref * q_ref) - E4


def shift_coefficient(h: float, u_max: float, dt: float) -> float:
    """D = A h u_max dt (m^2) of the module doc."""
    return SHIFT_A * h * u_max * dt


def empty_gradients(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Arrays for :func:`shift_sums` of n particles."""
    return np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3, 3)), np.zeros((n, 3))
