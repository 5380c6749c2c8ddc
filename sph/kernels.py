"""Numba kernels of the SPH solver: cell list, wall ghosts, pair sums, wall repulsion.

Arrays are flat float64: positions and velocities (N, 3) with z = 0 in 2D, density (N,),
mass (N,). Ghost particles are appended after the real ones for each force evaluation.

Pair sums for a real particle a over neighbours b (real or ghost) within 2h (SPEC P2, P3):

- ``drho_a/dt = rho_a sum_b (m_b/rho_b) u_ab . grad_a W_ab``;
- ``du_a/dt = - sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2 + Pi_ab) grad_a W_ab``;
- Monaghan viscosity, for ``u_ab . r_ab < 0``:
  ``Pi_ab = (-alpha c_s mu_ab + beta mu_ab^2) / rho_ab``, ``mu_ab = h u_ab.r_ab/(r^2 + 0.01 h^2)``,
  ``rho_ab`` the mean density. **[choice]** c is the constant c_s (not the local
  c_s (rho/rho_0)^3: the density varies by ~1 %, so the difference is ~3 %, and the constant
  keeps the effective viscosity alpha h c_s / (2(d+2)) a scene constant); AV acts on
  fluid-ghost pairs too (it is the walls' only friction, and a mirrored ghost moving with
  the reversed normal velocity makes it resist wall-normal motion).

Particles are copied into cell order before the sums, so that neighbours are contiguous in
memory and the three cells of a row are one range. Each pair is computed once; threads
own ranges of cells and add into private buffers, summed at the end (no atomics).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from coupler._numba import jit
from coupler.cells import cell_grid
from .kernel import TABLE_SCALE

jit_par = numba.njit(cache=True, nogil=True, parallel=True, fastmath=False)
# the pair loop: contractions and reassociation allowed (no NaN/inf tricks are relied on)
jit_fast = numba.njit(cache=True, nogil=True, parallel=True, fastmath={"contract", "reassoc", "nsz", "arcp"})


@jit
def cell_sort(x, n, cell, dim):
    """Counting sort of the first n positions into cubic cells of size ``cell``.

    Returns (order, cell_start, nc, lo, size): particle indices sorted by cell, start
    offsets per cell (ncells + 1), cells per axis (3,), the grid origin (3,), and the cell
    size actually used (grown for sparse sets, so memory stays O(N))."""
    ndim = 3 if dim == 3 else 2
    lo, nc, size, total = cell_grid(x, n, cell, dim, 8.0 * n + 64.0)
    cid = np.empty(n, dtype=np.int64)
    start = np.zeros(total + 1, dtype=np.int64)
    for i in range(n):
        cx = min(int((x[i, 0] - lo[0]) / size), nc[0] - 1)
        cy = min(int((x[i, 1] - lo[1]) / size), nc[1] - 1)
        cz = min(int((x[i, 2] - lo[2]) / size), nc[2] - 1) if ndim == 3 else 0
        c = (cz * nc[1] + cy) * nc[0] + cx
        cid[i] = c
        start[c + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[fill[cid[i]]] = i
        fill[cid[i]] += 1
    return order, start, nc, lo, size


@jit
def _dot_wall(px, py, pz, wall_p, wall_n, k):
    return (px - wall_p[k, 0]) * wall_n[k, 0] + (py - wall_p[k, 1]) * wall_n[k, 1] + (pz - wall_p[k, 2]) * wall_n[k, 2]


@jit
def wall_ghosts(x, v, rho, p, m, n, wall_p, wall_n, reach, grav, hydro, rho0, B, no_slip, write, out_x, out_v,
                out_rho, out_p, out_m):
    """Mirror ghosts of the n real particles across the plane walls; with ``write`` False
    only count them. Returns the total (real + ghosts); ghosts go after the real particles.

    A particle within ``reach`` of k walls (on their fluid side) gets one ghost per
    non-empty subset of those walls that are mutually perpendicular (2^k - 1 for a 3D box
    corner: the faces, edges and the corner itself), each reflected across every wall of its
    subset in turn. Non-perpendicular pairs get no combined ghost, and a ghost that would lie
    on the fluid side of every wall is dropped (SPEC section 3). Ghost properties: position
    and velocity mirrored (normal component reversed; with ``no_slip`` the whole velocity
    reversed), same mass, pressure ``p + rho g.(x' - x)`` when ``hydro`` (hydrostatic
    correction) else p, density from the inverse Tait law."""
    nw = wall_p.shape[0]
    g = n
    near = np.empty(max(nw, 1), dtype=np.int64)
    for i in range(n):
        cnt = 0
        for k in range(nw):
            d = _dot_wall(x[i, 0], x[i, 1], x[i, 2], wall_p, wall_n, k)
            if 0.0 < d < reach and cnt < 16:
                near[cnt] = k
                cnt += 1
        for mask in range(1, 1 << cnt):
            ok = True
            for a in range(cnt):
                if not (mask >> a) & 1:
                    continue
                for b in range(a + 1, cnt):
                    if (mask >> b) & 1:
                        ka, kb = near[a], near[b]
                        c = (wall_n[ka, 0] * wall_n[kb, 0] + wall_n[ka, 1] * wall_n[kb, 1]
                             + wall_n[ka, 2] * wall_n[kb, 2])
                        if abs(c) > 1e-9:
                            ok = False
            if not ok:
                continue
            gx, gy, gz = x[i, 0], x[i, 1], x[i, 2]
            vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
            for a in range(cnt):
                if not (mask >> a) & 1:
                    continue
                k = near[a]
                nx, ny, nz = wall_n[k, 0], wall_n[k, 1], wall_n[k, 2]
                dk = _dot_wall(gx, gy, gz, wall_p, wall_n, k)
                gx -= 2.0 * dk * nx
                gy -= 2.0 * dk * ny
                gz -= 2.0 * dk * nz
                vn = vx * nx + vy * ny + vz * nz
                vx -= 2.0 * vn * nx
                vy -= 2.0 * vn * ny
                vz -= 2.0 * vn * nz
            inside = True
            for k in range(nw):
                if _dot_wall(gx, gy, gz, wall_p, wall_n, k) <= 0.0:
                    inside = False
                    break
            if inside:
                continue
            if write:
                if no_slip:  # tangential reversed too: the ghost moves against its parent
                    vx, vy, vz = -v[i, 0], -v[i, 1], -v[i, 2]
                out_x[g, 0], out_x[g, 1], out_x[g, 2] = gx, gy, gz
                out_v[g, 0], out_v[g, 1], out_v[g, 2] = vx, vy, vz
                pg = p[i]
                if hydro:
                    pg += rho[i] * (grav[0] * (gx - x[i, 0]) + grav[1] * (gy - x[i, 1]) + grav[2] * (gz - x[i, 2]))
                out_p[g] = pg
                ratio = 1.0 + pg / B
                out_rho[g] = rho0 * ratio ** (1.0 / 7.0) if ratio > 0.0 else rho[i]
                out_m[g] = m[i]
            g += 1
    return g


@jit_par
def gather_sorted(order, n_all, x, v, rho, p, m, xs, vs, rhos, prs, mrs, ms):
    """Copy particles into cell order (so each cell's particles are contiguous in memory)
    with the per-particle factors p/rho^2 and m/rho."""
    for q in numba.prange(n_all):
        b = order[q]
        for k in range(3):
            xs[q, k] = x[b, k]
            vs[q, k] = v[b, k]
        rhos[q] = rho[b]
        prs[q] = p[b] / (rho[b] * rho[b])
        mrs[q] = m[b] / rho[b]
        ms[q] = m[b]


@jit
def wall_repulsion(x, m, n, wall_p, wall_n, d0, k_force, acc):
    """Plane MLJ (SPEC section 3, r_s -> infinity): a particle at distance d < d0 from a
    wall gets ``k ((d0 - d)/d0)^4`` along the wall's normal, capped at d = -d0 (16 k) beyond
    the wall. Adds the acceleration to acc; returns the largest such acceleration."""
    nw = wall_p.shape[0]
    amax = 0.0
    for i in range(n):
        for k in range(nw):
            d = ((x[i, 0] - wall_p[k, 0]) * wall_n[k, 0] + (x[i, 1] - wall_p[k, 1]) * wall_n[k, 1]
                 + (x[i, 2] - wall_p[k, 2]) * wall_n[k, 2])
            if d >= d0:
                continue
            s = (d0 - max(d, -d0)) / d0
            a = k_force * s * s * s * s / m[i]
            acc[i, 0] += a * wall_n[k, 0]
            acc[i, 1] += a * wall_n[k, 1]
            acc[i, 2] += a * wall_n[k, 2]
            if a > amax:
                amax = a
    return amax


@jit
def pressures(rho, n, rho0, B, out):
    """Tait pressure of the first n particles into out."""
    for i in range(n):
        x = rho[i] / rho0
        x2 = x * x
        out[i] = B * (x2 * x2 * x2 * x - 1.0)


@jit
def chunk_bounds(start, n_all, chunks):
    """Cell indices splitting the cell-ordered particles into ``chunks`` ranges of about
    equal particle count (boundaries fall on cell boundaries)."""
    ncell = start.shape[0] - 1
    out = np.empty(chunks + 1, dtype=np.int64)
    out[0] = 0
    c = 0
    for t in range(1, chunks):
        target = t * n_all // chunks
        while c < ncell and start[c] < target:
            c += 1
        out[t] = c
    out[chunks] = ncell
    return out


@jit_fast
def pair_sums_half(xs, vs, rhos, prs, mrs, ms, order, n_real, n_all, start, nc, lo, size, dim, h, cg, alpha, beta,
                   c_s, use_av, table, bounds, buf, acc, drho):
    """The pair sums of the module doc over particles in cell order (``gather_sorted``), each
    pair computed once and added to both particles (half the pair work); results go to the
    real particles (order[q] < n_real) at their original index. Thread t walks the cells ``bounds[t]:bounds[t+1]`` and
    writes only to ``buf[t]`` (N x 4: acceleration, density rate), so threads never write
    the same memory; the buffers are summed at the end. For a cell, the pairs are those
    with the particles after it in its own cell and the next cell of its row, then the three
    cells of the next row (2D), or of the next row and of the three rows of the next plane
    (3D): every neighbouring cell pair exactly once."""
    chunks = bounds.shape[0] - 1
    ndim = 3 if dim == 3 else 2
    h2 = h * h
    # the cut-off includes pairs at 2h up to round-off: on a lattice with h = 1.5 s the
    # neighbours at exactly 3 s (where the gradient is 8 % of its peak) come in symmetric
    # pairs whose computed distances differ in the last bit; taking both keeps the sum
    # symmetric (the table has a guard entry past q^2 = 4)
    cut2 = 4.0 * h2 * (1.0 + 1e-9)
    scale = TABLE_SCALE / h2
    eps = 0.01 * h2
    for t in numba.prange(chunks):
        for q in range(n_all):
            buf[t, q, 0] = 0.0
            buf[t, q, 1] = 0.0
            buf[t, q, 2] = 0.0
            buf[t, q, 3] = 0.0
        for c in range(bounds[t], bounds[t + 1]):
            cx = c % nc[0]
            cy = (c // nc[0]) % nc[1]
            cz = c // (nc[0] * nc[1])
            for a in range(start[c], start[c + 1]):
                ra = order[a] < n_real
                xa, ya, za = xs[a, 0], xs[a, 1], xs[a, 2]
                vxa, vya, vza = vs[a, 0], vs[a, 1], vs[a, 2]
                pra = prs[a]
                rhoa = rhos[a]
                ax = 0.0
                ay = 0.0
                az = 0.0
                dr = 0.0
                # ranges: (same row, forward), next row (3 cells), and in 3D the next plane
                nranges = 2 if ndim == 2 else 5
                for rr in range(nranges):
                    if rr == 0:
                        b0 = a + 1
                        b1 = start[c + 1 + (1 if cx + 1 < nc[0] else 0)]
                    else:
                        if rr == 1:
                            yy, zz = cy + 1, cz
                        else:
                            yy, zz = cy + rr - 3, cz + 1  # rows y-1, y, y+1 of plane z+1
                        if yy < 0 or yy >= nc[1] or zz >= nc[2]:
                            continue
                        row = (zz * nc[1] + yy) * nc[0]
                        b0 = start[row + max(cx - 1, 0)]
                        b1 = start[row + min(cx + 1, nc[0] - 1) + 1]
                    for b in range(b0, b1):
                        rb = order[b] < n_real
                        if not (ra or rb):
                            continue
                        dx = xa - xs[b, 0]
                        dy = ya - xs[b, 1]
                        dz = za - xs[b, 2]
                        r2 = dx * dx + dy * dy + dz * dz
                        if r2 >= cut2:
                            continue
                        tt = r2 * scale
                        k = int(tt)
                        f = tt - k
                        gw = cg * (table[k] + f * (table[k + 1] - table[k]))
                        dvx = vxa - vs[b, 0]
                        dvy = vya - vs[b, 1]
                        dvz = vza - vs[b, 2]
                        vr = (dvx * dx + dvy * dy + dvz * dz) * gw
                        coef = pra + prs[b]
                        if use_av and vr > 0.0:  # u_ab . r_ab < 0 (gw < 0)
                            mu = h * vr / (gw * (r2 + eps))
                            coef += (-alpha * c_s * mu + beta * mu * mu) / (0.5 * (rhoa + rhos[b]))
                        coef *= gw
                        if ra:
                            cb = coef * ms[b]
                            ax -= cb * dx
                            ay -= cb * dy
                            az -= cb * dz
                            dr += mrs[b] * vr
                        if rb:
                            ca = coef * ms[a]
                            buf[t, b, 0] += ca * dx
                            buf[t, b, 1] += ca * dy
                            buf[t, b, 2] += ca * dz
                            buf[t, b, 3] += mrs[a] * vr
                buf[t, a, 0] += ax
                buf[t, a, 1] += ay
                buf[t, a, 2] += az
                buf[t, a, 3] += dr
    for q in numba.prange(n_all):
        ia = order[q]
        if ia >= n_real:
            continue
        sx = 0.0
        sy = 0.0
        sz = 0.0
        sd = 0.0
        for t in range(chunks):
            sx += buf[t, q, 0]
            sy += buf[t, q, 1]
            sz += buf[t, q, 2]
            sd += buf[t, q, 3]
        acc[ia, 0] = sx
        acc[ia, 1] = sy
        acc[ia, 2] = sz
        drho[ia] = rhos[q] * sd


@jit
def add_body_force_and_max(acc, n, g):
    """acc += g for the n real particles; returns the largest |acc| (m/s^2)."""
    best = 0.0
    for i in range(n):
        acc[i, 0] += g[0]
        acc[i, 1] += g[1]
        acc[i, 2] += g[2]
        a = acc[i, 0] ** 2 + acc[i, 1] ** 2 + acc[i, 2] ** 2
        if a > best:
            best = a
    return math.sqrt(best)


@jit
def max_speed(v, n):
    """Largest |v| (m/s) of the first n particles."""
    best = 0.0
    for i in range(n):
        s = v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2
        if s > best:
            best = s
    return math.sqrt(best)


@jit
def leapfrog_update(x0, v0, r0, vel, acc, drho, dt, x, v, r, planar):
    """x = x0 + dt vel, v = v0 + dt acc, rho = rho0 + dt drho (the predictor with dt/2 and
    vel = v0, the corrector's phi_{n+1} = phi_n + dt F(phi_h) with vel = v_h)."""
    for i in range(x0.shape[0]):
        for k in range(3):
            x[i, k] = x0[i, k] + dt * vel[i, k]
            v[i, k] = v0[i, k] + dt * acc[i, k]
        if planar:
            x[i, 2] = 0.0
            v[i, 2] = 0.0
        r[i] = r0[i] + dt * drho[i]


@jit
def first_runaway(x, v, rho, n, vmax):
    """Index of the first of n particles with a non-finite state or |v| > vmax; -1 if none."""
    v2 = vmax * vmax
    for i in range(n):
        s = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        if not (s <= v2) or not math.isfinite(rho[i]) or not (math.isfinite(x[i, 0]) and math.isfinite(x[i, 1])
                                                            and math.isfinite(x[i, 2])):
            return i
    return -1


@jit
def count_outside(x, n, lo, hi, dim):
    """How many of the first n positions lie outside the box [lo, hi] (first dim axes)."""
    out = 0
    for i in range(n):
        for k in range(dim):
            if not (lo[k] <= x[i, k] <= hi[k]):
                out += 1
                break
    return out
