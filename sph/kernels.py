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

**[choice]** Near-coincident pairs: fluid pairs (not fluid-ghost pairs: the wall's push is
``wall_repulsion``'s) closer than d0 (``sph.pair_repulsion_distance``, default s/4, below 2h;
0 switches it off) also repel with the plane wall's law, ``F = k ((d0 - r)/d0)^4`` along
r_ab with the wall law's k (SPEC section 3 with r_s -> infinity), equal and opposite; an
exactly coincident pair is parted along x.
The Gaussian gradient vanishes at r = 0 and continuity density does not see an overlap, so
without it two coincident particles feel no mutual force and the lattice holds both at one
site (measured: 1 nm apart, still within 1e-3 s after 0.1 s; with it they part within
0.01 s and settle one spacing apart). d0 = s/4 lies far below the pairs of a lattice or a
tank at rest (nearest pair 0.70 s over 1 s: never triggered), but the dam break presses
pairs against its walls down to 0.001 s (12 777 particle-samples below 0.2 s in 100
snapshots to t = 0.25 s; 2 222 with the repulsion). Measured thresholds: d0 = s/10 parted
the pair but it fell back together (0.08 s apart after 0.4 s); s/5 and 3s/10 held it at
~1.4 s. A gradient floor (Thomas & Couchman) was tried instead and changed the validated
flows (kept out).

Particles are copied into cell order before the sums, so that neighbours are contiguous in
memory and the three cells of a row are one range. Each pair is computed once; threads
own ranges of cells and add into private buffers, summed at the end (no atomics).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from ._numba import jit, jit_inline, jit_par
from .cells import DOMAIN_MARGIN, NO_DOMAIN, cell_index, clip_to_domain, extend_box, grid_of_box
from .eos import tait_density, tait_pressure
from .kernel import TABLE_SCALE
from .pair_terms import diffusion_term, grad_factor, mlj_law, pair_coefficients, viscous_coefficient

# the pair loop: contractions and reassociation allowed (no NaN/inf tricks are relied on)
jit_fast = numba.njit(cache=True, nogil=True, parallel=True, error_model="numpy",
                      fastmath={"contract", "reassoc", "nsz", "arcp"})


@jit
def cell_sort(x, n, cell, dim):
    """Counting sort of the first n positions into cubic cells of size ``cell``, over their
    bounding box (no domain: :func:`cell_sort_two` with :data:`sph.cells.NO_DOMAIN`).

    Returns (order, cell_start, nc, lo, size): particle indices sorted by cell, start
    offsets per cell (ncells + 1), cells per axis (3,), the grid origin (3,), and the cell
    size actually used (grown for sparse sets, so memory stays O(N))."""
    return cell_sort_two(x, n, x, 0, cell, dim, 1, NO_DOMAIN)


@jit_par
def _count_cells(x, n, gx, ng, lo, nc, size, ndim, cid, chunks, slots):
    """Cell ids of the n particles and ng ghosts into cid and each chunk's count per cell
    into slots (one parallel region: each chunk computes the ids it counts)."""
    total_n = n + ng
    for t in numba.prange(chunks):
        for i in range(t * total_n // chunks, (t + 1) * total_n // chunks):
            if i < n:
                px, py, pz = x[i, 0], x[i, 1], x[i, 2]
            else:
                px, py, pz = gx[i - n, 0], gx[i - n, 1], gx[i - n, 2]
            cx = cell_index(px, lo[0], size, nc[0])
            cy = cell_index(py, lo[1], size, nc[1])
            cz = cell_index(pz, lo[2], size, nc[2]) if ndim == 3 else 0
            c = (cz * nc[1] + cy) * nc[0] + cx
            cid[i] = c
            slots[t, c] += 1


@jit_par
def _fill_cells(cid, chunks, slots, order):
    n = cid.shape[0]
    for t in numba.prange(chunks):
        for i in range(t * n // chunks, (t + 1) * n // chunks):
            c = cid[i]
            order[slots[t, c]] = i
            slots[t, c] += 1


@jit
def cell_sort_two(x, n, gx, ng, cell, dim, threads, domain):
    """:func:`cell_sort` of the first n positions of x followed by the first ng of gx (the
    wall ghosts): index i >= n in ``order`` is ghost i - n; counted on ``threads`` threads.

    The grid is their bounding box clipped to ``domain`` (2, 3) widened by
    :data:`sph.cells.DOMAIN_MARGIN` cells, a point outside it sorted into the nearest border
    cell (:mod:`sph.cells`: the neighbours of every point within ``cell`` still lie in the
    same or adjacent cells, so the pair loops are unchanged); :data:`sph.cells.NO_DOMAIN`:
    the bounding box. FloatingPointError for a position that is not finite."""
    ndim = 3 if dim == 3 else 2
    total_n = n + ng
    if total_n == 0:  # e.g. a rank left without particles: one empty cell
        return np.empty(0, dtype=np.int64), np.zeros(2, dtype=np.int64), np.ones(3, dtype=np.int64), np.zeros(3), cell
    lo = np.empty(3)
    hi = np.empty(3)
    first = x if n > 0 else gx
    for k in range(3):
        lo[k] = first[0, k]
        hi[k] = first[0, k]
    finite = extend_box(x, n, lo, hi)
    finite = extend_box(gx, ng, lo, hi) and finite
    if not finite:
        raise FloatingPointError("a position is not finite: the cell grid has no extent")
    clip_to_domain(lo, hi, domain, DOMAIN_MARGIN * cell)
    lo, nc, size, total = grid_of_box(lo, hi, cell, dim, 8.0 * total_n + 64.0)
    cid = np.empty(total_n, dtype=np.int64)
    # a counting sort in parallel: each chunk of particles counts its cells, the offsets of
    # chunk t in cell c follow those of chunks < t, and each chunk fills its slots; the
    # order within a cell is the particles' order, as in a serial sort
    # (chunks x cells slots: on a sparse grid, up to 8 cells per particle, fewer chunks)
    chunks = max(1, min(threads, total_n // 4096, 8 * total_n // (total + 1)))
    slots = np.zeros((chunks, total), dtype=np.int64)
    _count_cells(x, n, gx, ng, lo, nc, size, ndim, cid, chunks, slots)
    start = np.zeros(total + 1, dtype=np.int64)
    for c in range(total):
        run = start[c]
        for t in range(chunks):
            k = slots[t, c]
            slots[t, c] = run
            run += k
        start[c + 1] = run
    order = np.empty(total_n, dtype=np.int64)
    _fill_cells(cid, chunks, slots, order)
    return order, start, nc, lo, size


@jit_inline
def _dot_wall(px, py, pz, wall_p, wall_n, k):
    return (px - wall_p[k, 0]) * wall_n[k, 0] + (py - wall_p[k, 1]) * wall_n[k, 1] + (pz - wall_p[k, 2]) * wall_n[k, 2]


@jit_inline
def _near_a_wall(x, i, wall_p, wall_n, reach, band):
    """Whether particle i lies within reach of a wall, on its fluid side, widened by ``band``
    on both sides (``-band < d < reach + band``; a quick test before the call to
    :func:`_ghosts_of`, which most particles do not need)."""
    for k in range(wall_p.shape[0]):
        d = _dot_wall(x[i, 0], x[i, 1], x[i, 2], wall_p, wall_n, k)
        if -band < d < reach + band:
            return True
    return False


@jit_inline
def _ghosts_of(i, x, v, rho, m, wall_p, wall_n, wall_u, reach, grav, hydro, rho0, B, inv_b, no_slip, near, write, g,
               out_x, out_v, out_rho, out_p, out_m):
    """The mirror ghosts of particle i (see :func:`wall_ghosts`), written from slot g
    on when ``write``; returns how many it has. ``near``: scratch of at least 16 ints;
    ``inv_b``: 1/B (a division here, with its zero check, measured 6x slower for the loop).
    The parent's pressure is its Tait pressure, computed here (the evaluation's pressures
    are written by the gather, :func:`gather_cells`, after the ghosts)."""
    nw = wall_p.shape[0]
    cnt = 0
    for k in range(nw):
        d = _dot_wall(x[i, 0], x[i, 1], x[i, 2], wall_p, wall_n, k)
        if 0.0 < d < reach and cnt < 16:
            near[cnt] = k
            cnt += 1
    if cnt == 0:
        return 0
    made = 0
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
        ux = uy = uz = 0.0  # the mean velocity of the subset's walls
        nsub = 0
        for a in range(cnt):
            if not (mask >> a) & 1:
                continue
            k = near[a]
            nx, ny, nz = wall_n[k, 0], wall_n[k, 1], wall_n[k, 2]
            dk = _dot_wall(gx, gy, gz, wall_p, wall_n, k)
            gx -= 2.0 * dk * nx
            gy -= 2.0 * dk * ny
            gz -= 2.0 * dk * nz
            # normal velocity relative to the wall reversed
            vn = (vx - wall_u[k, 0]) * nx + (vy - wall_u[k, 1]) * ny + (vz - wall_u[k, 2]) * nz
            vx -= 2.0 * vn * nx
            vy -= 2.0 * vn * ny
            vz -= 2.0 * vn * nz
            ux += wall_u[k, 0]
            uy += wall_u[k, 1]
            uz += wall_u[k, 2]
            nsub += 1
        inside = True
        for k in range(nw):
            if _dot_wall(gx, gy, gz, wall_p, wall_n, k) <= 0.0:
                inside = False
                break
        if inside:
            continue
        if write:
            q = g + made
            if no_slip:  # Adami et al. 2012: 2 u_w - u_f, the wall moving at the subset's mean
                vx = 2.0 * ux / nsub - v[i, 0]
                vy = 2.0 * uy / nsub - v[i, 1]
                vz = 2.0 * uz / nsub - v[i, 2]
            out_x[q, 0], out_x[q, 1], out_x[q, 2] = gx, gy, gz
            out_v[q, 0], out_v[q, 1], out_v[q, 2] = vx, vy, vz
            pg = tait_pressure(rho[i], rho0, B)  # the parent's (what sph.kernels.pressures gives)
            if hydro:
                pg += rho[i] * (grav[0] * (gx - x[i, 0]) + grav[1] * (gy - x[i, 1]) + grav[2] * (gz - x[i, 2]))
            out_p[q] = pg
            out_rho[q] = tait_density(pg, rho0, inv_b, rho[i])
            out_m[q] = m[i]
        made += 1
    return made


@jit_par
def near_walls(x, n, wall_p, wall_n, reach, flag, band=0.0):
    """flag[i] = 1 for the particles (of the first n) within reach of a wall on its fluid
    side, the only ones that get ghosts; else 0. ``band`` > 0 widens the test by that much
    on both sides (``-band < d < reach + band``): the parents of a step's two evaluations
    when the second reuses the first's list (:meth:`sph.solver.FluidSolver.step`; a
    particle that is no parent gets no ghost from :func:`wall_ghosts`, so a wider list
    gives the same ghosts)."""
    for i in numba.prange(n):
        flag[i] = 1 if _near_a_wall(x, i, wall_p, wall_n, reach, band) else 0


@jit
def count_wall_ghosts(parents, x, wall_p, wall_n, reach):
    """How many ghosts :func:`wall_ghosts` makes for ``parents``. (Counting and writing are
    two functions so that ``write`` is a constant in each: one function with a run-time
    flag measured 7x slower at counting.)"""
    near = np.empty(16, dtype=np.int64)
    unused = np.zeros(1)
    g = 0
    for i in parents:
        g += _ghosts_of(i, x, x, unused, unused, wall_p, wall_n, wall_n, reach, unused, False, 1.0, 1.0, 1.0, False,
                        near, False, g, x, x, unused, unused, unused)
    return g


@jit
def wall_ghosts(parents, x, v, rho, m, wall_p, wall_n, wall_u, reach, grav, hydro, rho0, B, no_slip, out_x, out_v,
                out_rho, out_p, out_m):
    """Write the mirror ghosts of the particles ``parents`` (from :func:`near_walls`) across
    the plane walls into out_*, in the order of their parents (:func:`count_wall_ghosts`
    counts them first); returns their number.

    A particle within ``reach`` of k walls (on their fluid side) gets one ghost per
    non-empty subset of those walls that are mutually perpendicular (2^k - 1 for a 3D box
    corner: the faces, edges and the corner itself), each reflected across every wall of its
    subset in turn. Non-perpendicular pairs get no combined ghost, and a ghost that would lie
    on the fluid side of every wall is dropped (SPEC section 3). Ghost properties: position
    and velocity mirrored (the normal component relative to the wall's velocity ``wall_u``
    reversed: free slip; with ``no_slip`` Adami et al.'s ``2 u_w - u_f``, u_w the mean velocity
    of the ghost's walls: the wall shears the fluid through the viscous terms), same mass, pressure ``p + rho g.(x' - x)`` when ``hydro`` (hydrostatic
    correction) else p (p the parent's Tait pressure), density from the inverse Tait law."""
    near = np.empty(16, dtype=np.int64)
    inv_b = 1.0 / B
    g = 0
    for i in parents:
        g += _ghosts_of(i, x, v, rho, m, wall_p, wall_n, wall_u, reach, grav, hydro, rho0, B, inv_b, no_slip, near,
                        True, g, out_x, out_v, out_rho, out_p, out_m)
    return g


@jit_inline
def _image_shifts(px, py, pz, lo, hi, periodic, reach, sh):
    """Per axis, the shift (m) that carries a point within ``reach`` of a periodic face to the
    far side (+L near lo, -L near hi, else 0) into sh (3,); returns how many are non-zero."""
    c = 0
    for k in range(3):
        sh[k] = 0.0
        if periodic[k]:
            q = px if k == 0 else (py if k == 1 else pz)
            period = hi[k] - lo[k]
            if q < lo[k] + reach:
                sh[k] = period
                c += 1
            elif q > hi[k] - reach:
                sh[k] = -period
                c += 1
    return c


@jit
def count_periodic_images(x, n, gx, ng, lo, hi, periodic, reach):
    """How many images :func:`periodic_images` makes of the first n of x and ng of gx."""
    sh = np.zeros(3)
    total = 0
    for i in range(n + ng):
        if i < n:
            c = _image_shifts(x[i, 0], x[i, 1], x[i, 2], lo, hi, periodic, reach, sh)
        else:
            c = _image_shifts(gx[i - n, 0], gx[i - n, 1], gx[i - n, 2], lo, hi, periodic, reach, sh)
        total += (1 << c) - 1
    return total


@jit
def periodic_images(x, v, rho, p, m, n, gx, gv, grho, gp, gm, ng, lo, hi, periodic, reach):
    """Periodic boundaries (SPEC section 6) by images: every point within ``reach`` (2h) of a
    periodic face of the box [lo, hi] (the first n particles, own and halo, and the ng wall
    ghosts) is copied, with its velocity, density, pressure and mass, across that face, and
    across every combination of such faces (edges and corners of a doubly or triply periodic
    box); the images are written into gx.. after the wall ghosts (from index ng on) and take
    part in the pair sums as neighbours only, like the wall ghosts, so each particle sees its
    minimum-image neighbours across the boundary. Returns how many were written."""
    sh = np.zeros(3)
    at = ng
    for i in range(n + ng):
        if i < n:
            px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        else:
            px, py, pz = gx[i - n, 0], gx[i - n, 1], gx[i - n, 2]
        c = _image_shifts(px, py, pz, lo, hi, periodic, reach, sh)
        if c == 0:
            continue
        for mask in range(1, 8):
            ok = True
            ox, oy, oz = 0.0, 0.0, 0.0
            for k in range(3):
                if (mask >> k) & 1:
                    if sh[k] == 0.0:
                        ok = False
                        break
                    if k == 0:
                        ox = sh[0]
                    elif k == 1:
                        oy = sh[1]
                    else:
                        oz = sh[2]
            if not ok:
                continue
            gx[at, 0], gx[at, 1], gx[at, 2] = px + ox, py + oy, pz + oz
            if i < n:
                gv[at, 0], gv[at, 1], gv[at, 2] = v[i, 0], v[i, 1], v[i, 2]
                grho[at], gp[at], gm[at] = rho[i], p[i], m[i]
            else:
                j = i - n
                gv[at, 0], gv[at, 1], gv[at, 2] = gv[j, 0], gv[j, 1], gv[j, 2]
                grho[at], gp[at], gm[at] = grho[j], gp[j], gm[j]
            at += 1
    return at - ng


@jit_par
def wrap_periodic(x, n, lo, hi, periodic):
    """Put the first n positions back into [lo, hi) along the periodic axes (a particle
    moves far less than a period in a step)."""
    for i in numba.prange(n):
        for k in range(3):
            if periodic[k]:
                period = hi[k] - lo[k]
                if x[i, k] < lo[k]:
                    x[i, k] += period
                elif x[i, k] >= hi[k]:
                    x[i, k] -= period


@jit_inline
def dynamic_density(px, py, pz, r, grav, surface, rho0, inv_b):
    """The density r less its hydrostatic part (Fourtakas et al. 2019) at (px, py, pz):
    ``r - rho_H(x)``, ``rho_H`` the Tait density at the hydrostatic pressure ``rho0 g.(x -
    surface)`` (``surface``: a point of the free surface at rest; g without its periodic
    components; ``inv_b`` = 1/B). Density diffusion acts on this part only, so water at rest
    under gravity does not diffuse (:mod:`sph.pair_terms`); :func:`gather_cells` computes it
    for every cell-ordered particle."""
    ph = rho0 * (grav[0] * (px - surface[0]) + grav[1] * (py - surface[1]) + grav[2] * (pz - surface[2]))
    return r - tait_density(ph, rho0, inv_b, rho0)


@jit_par
def gather_cells(order, n_all, x, v, rho, m, gx, gv, grho, gp, gm, rho0, B, p, xs, vs, rhos, prs, mrs, ms, diffuse,
                 grav, surface, rts, check, slots):
    """Copy the n_all particles (x, ...) and the wall ghosts (gx, ...: index order[q] - n_all)
    into cell order, so each cell's particles are contiguous in memory, with the
    per-particle factors p/rho^2 and m/rho; one parallel region for what were four:

    - the particles' Tait pressures, written into ``p`` (n_all: the wall ghosts were made
      from the same law, the hook and the hydrostatic split read it);
    - with ``diffuse``, the dynamic densities ``rts`` (:func:`dynamic_density`);
    - with ``check``, the largest squared distance (m^2) between a slot's new position and
      the one it held before (the order kept from a step's first evaluation: how far any
      particle or ghost moved since that sort), returned; else 0. ``slots``: one per chunk."""
    total = order.shape[0]
    chunks = slots.shape[0]
    inv_b = 1.0 / B
    for t in numba.prange(chunks):
        worst = 0.0
        for q in range(t * total // chunks, (t + 1) * total // chunks):
            b = order[q]
            # two spelled-out branches: choosing the source arrays in one branch and copying
            # once measured 3x slower (0.3 -> 1.0 ms per step at 50k; array references per
            # iteration)
            if b < n_all:
                px, py, pz = x[b, 0], x[b, 1], x[b, 2]
                ux, uy, uz = v[b, 0], v[b, 1], v[b, 2]
                r = rho[b]
                pb = tait_pressure(r, rho0, B)
                p[b] = pb
                mb = m[b]
            else:
                b -= n_all
                px, py, pz = gx[b, 0], gx[b, 1], gx[b, 2]
                ux, uy, uz = gv[b, 0], gv[b, 1], gv[b, 2]
                r = grho[b]
                pb = gp[b]
                mb = gm[b]
            if check:
                dx, dy, dz = px - xs[q, 0], py - xs[q, 1], pz - xs[q, 2]
                worst = max(worst, dx * dx + dy * dy + dz * dz)
            xs[q, 0], xs[q, 1], xs[q, 2] = px, py, pz
            vs[q, 0], vs[q, 1], vs[q, 2] = ux, uy, uz
            rhos[q] = r
            prs[q] = pb / (r * r)
            mrs[q] = mb / r
            ms[q] = mb
            if diffuse:
                rts[q] = dynamic_density(px, py, pz, r, grav, surface, rho0, inv_b)
        slots[t] = worst
    return slots.max()


@jit_inline
def _plane_walls(ax, ay, az, px, py, pz, mass, wall_p, wall_n, nw, d0, k_force):
    """(ax, ay, az) plus the plane MLJ of the first nw walls on a particle of ``mass`` at
    (px, py, pz) (see :func:`external_forces`)."""
    for k in range(nw):
        d = (px - wall_p[k, 0]) * wall_n[k, 0] + (py - wall_p[k, 1]) * wall_n[k, 1] + (pz - wall_p[k, 2]) * wall_n[k, 2]
        if d >= d0:
            continue
        a = mlj_law(k_force, d0 - max(d, -d0), d0) / mass
        ax += a * wall_n[k, 0]
        ay += a * wall_n[k, 1]
        az += a * wall_n[k, 2]
    return ax, ay, az


@jit_par
def external_forces(x, m, n, wall_p, wall_n, d0, k_force, repulsion, g, acc, chunk_max):
    """Add the body force g and, with ``repulsion``, the plane MLJ (SPEC section 3,
    r_s -> infinity) to acc of the first n particles: a particle at distance d < d0 from a
    wall gets ``k ((d0 - d)/d0)^4`` along the wall's normal, capped at d = -d0 (16 k) beyond
    the wall. Returns the largest |acc| (m/s^2) afterwards; ``chunk_max``: one slot per chunk."""
    nw = wall_p.shape[0] if repulsion else 0
    chunks = chunk_max.shape[0]
    for t in numba.prange(chunks):
        best = 0.0
        for i in range(t * n // chunks, (t + 1) * n // chunks):
            ax, ay, az = _plane_walls(acc[i, 0] + g[0], acc[i, 1] + g[1], acc[i, 2] + g[2], x[i, 0], x[i, 1],
                                      x[i, 2], m[i], wall_p, wall_n, nw, d0, k_force)
            acc[i, 0], acc[i, 1], acc[i, 2] = ax, ay, az
            best = max(best, ax * ax + ay * ay + az * az)
        chunk_max[t] = best
    return math.sqrt(chunk_max.max())


@jit_par
def pressures(rho, n, rho0, B, out):
    """Tait pressure of the first n particles into out (the one place an evaluation
    computes it: the wall ghosts, the gather and the coupling read it)."""
    for i in numba.prange(n):
        out[i] = tait_pressure(rho[i], rho0, B)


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


@jit_inline
def _repel(r2, dx, dy, dz, d0, k, ma, mb, ra, rb, t, a, b, buf, three_d):
    """The quartic law of :func:`sph.pair_terms.mlj_law`, k ((d0 - r)/d0)^4, along r_ab:
    +F/m_a on a, -F/m_b on b, added to thread t's buffer; an exactly coincident pair (r = 0)
    is parted along x."""
    if r2 > 0.0:
        r = math.sqrt(r2)
        ux, uy, uz = dx / r, dy / r, dz / r
    else:
        r, ux, uy, uz = 0.0, 1.0, 0.0, 0.0
    f = mlj_law(k, d0 - r, d0)
    if ra:
        buf[t, a, 0] += f / ma * ux
        buf[t, a, 1] += f / ma * uy
        if three_d:
            buf[t, a, 2] += f / ma * uz
    if rb:
        buf[t, b, 0] -= f / mb * ux
        buf[t, b, 1] -= f / mb * uy
        if three_d:
            buf[t, b, 2] -= f / mb * uz


def _pair_sums_kernel(three_d: bool):
    """The pair-sum kernel compiled for 2D (z terms left out: 12 % faster measured) or 3D;
    ``three_d`` is a compile-time constant of the closure, so each is one specialisation."""

    @jit_fast
    def pair_sums(xs, vs, rhos, prs, mrs, ms, order, n_real, n_all, start, nc, lo, size, dim, h, cg, av_a, av_b,
                  eps, table, bounds, buf, win, rep_d0, rep_k, n_fluid, nu4, dd, rts):
        """The kernel of :func:`pair_sums_half` for one dimension: the sums into ``buf``,
        each thread's window of it into ``win`` (:func:`reduce_rates` adds them up)."""
        chunks = bounds.shape[0] - 1
        h2 = h * h
        # the cut-off includes pairs at 2h up to round-off: on a lattice with h = 1.5 s the
        # neighbours at exactly 3 s (where the gradient is 8 % of its peak) come in symmetric
        # pairs whose computed distances differ in the last bit; taking both keeps the sum
        # symmetric (the table has a guard entry past q^2 = 4)
        cut2 = 4.0 * h2 * (1.0 + 1e-9)
        scale = TABLE_SCALE / h2
        rep2 = rep_d0 * rep_d0
        visc = nu4 != 0.0  # laminar viscosity (sph.pair_terms)
        diffuse = dd != 0.0  # density diffusion: its sum in buf[..., 4] (buf is 5 wide then)
        # thread t writes only to the particles of its cells and of the cells its forward
        # stencil reaches (up to one row, or one plane and row, past its last cell): that
        # window of buf[t] is zeroed and summed, not all N (which would cost threads x N)
        ncell = start.shape[0] - 1
        ahead = nc[0] * nc[1] + nc[0] + 1 if three_d else nc[0] + 1
        for t in range(chunks):
            win[t, 0] = start[bounds[t]]
            win[t, 1] = start[min(bounds[t + 1] + ahead, ncell)]
        for t in numba.prange(chunks):
            cap = 1024
            # candidates' indices unsigned: an int64 index makes Numba wrap a negative one
            # around at every access (a sign test and the axis length, spilled to the stack, in
            # the innermost loops: 13 such instructions in the 100 around pass 2's table lookup, 2 unsigned;
            # 20 % less CPU time for the pair sums measured, results bitwise the same)
            lst = np.empty(cap, dtype=np.uint64)
            for q in range(win[t, 0], win[t, 1]):
                buf[t, q, 0] = 0.0
                buf[t, q, 1] = 0.0
                buf[t, q, 2] = 0.0
                buf[t, q, 3] = 0.0
                if diffuse:
                    buf[t, q, 4] = 0.0
            for c in range(bounds[t], bounds[t + 1]):
                cx = c % nc[0]
                cy = (c // nc[0]) % nc[1]
                cz = c // (nc[0] * nc[1])
                for a in range(start[c], start[c + 1]):
                    ra = order[a] < n_real
                    fa = order[a] < n_fluid  # a fluid particle (own or halo), not a wall ghost
                    xa, ya, za = xs[a, 0], xs[a, 1], xs[a, 2]
                    dz = 0.0
                    # pass 1: candidates within 2h, compacted without a branch
                    k = 0
                    # ranges: (same row, forward), next row (3 cells), and in 3D the next plane
                    nranges = 5 if three_d else 2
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
                        if k + (b1 - b0) > cap:  # a dense cluster: grow the list
                            cap = 2 * (k + b1 - b0)
                            grown = np.empty(cap, dtype=np.uint64)
                            grown[:k] = lst[:k]
                            lst = grown
                        for b in range(b0, b1):
                            ub = np.uint64(b)  # unsigned, as lst (see above)
                            dx = xa - xs[ub, 0]
                            dy = ya - xs[ub, 1]
                            r2 = dx * dx + dy * dy
                            if three_d:
                                dz = za - xs[ub, 2]
                                r2 += dz * dz
                            lst[k] = ub
                            k += 1 if r2 < cut2 else 0
                    # pass 2: the pair terms
                    vxa, vya, vza = vs[a, 0], vs[a, 1], vs[a, 2]
                    pra = prs[a]
                    rhoa = rhos[a]
                    ma = ms[a]
                    mra = mrs[a]
                    rta = rts[a]
                    ax = 0.0
                    ay = 0.0
                    az = 0.0
                    dr = 0.0
                    da = 0.0
                    dz = 0.0
                    duz = 0.0
                    kv = 0.0
                    dd_t = 0.0
                    for j in range(k):
                        b = lst[j]
                        ob = order[b]
                        rb = ob < n_real
                        if not (ra or rb):
                            continue
                        dx = xa - xs[b, 0]
                        dy = ya - xs[b, 1]
                        dux = vxa - vs[b, 0]
                        duy = vya - vs[b, 1]
                        r2 = dx * dx + dy * dy
                        w = dux * dx + duy * dy
                        if three_d:
                            dz = za - xs[b, 2]
                            duz = vza - vs[b, 2]
                            r2 += dz * dz
                            w += duz * dz
                        gw = grad_factor(r2, scale, cg, table)
                        coef, vr = pair_coefficients(r2, w, gw, pra, prs[b], rhoa, rhos[b], av_a, av_b, eps)
                        if visc:
                            kv = viscous_coefficient(r2, gw, rhoa, rhos[b], nu4, eps)
                        if diffuse:
                            dd_t = diffusion_term(r2, gw, rta, rts[b], dd, eps)
                        if r2 < rep2 and fa and ob < n_fluid:  # near-coincident fluid pair
                            _repel(r2, dx, dy, dz, rep_d0, rep_k, ma, ms[b], ra, rb, t, a, b, buf, three_d)
                        if ra:
                            cb = coef * ms[b]
                            ax -= cb * dx
                            ay -= cb * dy
                            if three_d:
                                az -= cb * dz
                            dr += mrs[b] * vr
                            if visc:
                                kb = kv * ms[b]
                                ax += kb * dux
                                ay += kb * duy
                                if three_d:
                                    az += kb * duz
                            if diffuse:
                                da += mrs[b] * dd_t
                        if rb:
                            ca = coef * ma
                            buf[t, b, 0] += ca * dx
                            buf[t, b, 1] += ca * dy
                            if three_d:
                                buf[t, b, 2] += ca * dz
                            buf[t, b, 3] += mra * vr
                            if visc:
                                ka = kv * ma
                                buf[t, b, 0] -= ka * dux
                                buf[t, b, 1] -= ka * duy
                                if three_d:
                                    buf[t, b, 2] -= ka * duz
                            if diffuse:
                                buf[t, b, 4] -= mra * dd_t
                    buf[t, a, 0] += ax
                    buf[t, a, 1] += ay
                    buf[t, a, 2] += az
                    buf[t, a, 3] += dr
                    if diffuse:
                        buf[t, a, 4] += da

    return pair_sums


_pair_sums_2d = _pair_sums_kernel(False)
_pair_sums_3d = _pair_sums_kernel(True)


@jit_fast
def reduce_rates(buf, win, order, n_real, n_all, rhos, diffuse, acc, drho, external, xs, ms, wall_p, wall_n, d0,
                 k_force, repulsion, g, chunk_max):
    """Sum the threads' buffers of :func:`pair_sums_half` into acc and drho of the real
    particles (order[q] < n_real, at their original index), in the threads' order.

    With ``external`` the body force and the walls' repulsion (:func:`external_forces`,
    the same arithmetic, with the cell-ordered copies ``xs``, ``ms`` of the positions and
    masses) are added in the same pass, and the largest |acc| (m/s^2) is returned
    (``chunk_max``: one slot per chunk); else 0. Fused only where nothing else adds to acc
    between the pair sums and the external forces (no hook, no hydrostatic split), so the
    sum is the one :func:`external_forces` makes (to round-off: compiled with the pair loop's
    floating-point flags, as the sum of the buffers was, so without ``external`` the rates
    are bitwise those of the fused loop before)."""
    chunks = win.shape[0]
    nch = chunk_max.shape[0]
    nw = wall_p.shape[0] if repulsion else 0
    for u in numba.prange(nch):
        best = 0.0
        for q in range(u * n_all // nch, (u + 1) * n_all // nch):
            ia = order[q]
            if ia >= n_real:
                continue
            sx = 0.0
            sy = 0.0
            sz = 0.0
            sd = 0.0
            sdd = 0.0
            for t in range(chunks):
                if win[t, 0] <= q < win[t, 1]:
                    sx += buf[t, q, 0]
                    sy += buf[t, q, 1]
                    sz += buf[t, q, 2]
                    sd += buf[t, q, 3]
                    if diffuse:
                        sdd += buf[t, q, 4]
            if external:
                ax, ay, az = _plane_walls(sx + g[0], sy + g[1], sz + g[2], xs[q, 0], xs[q, 1], xs[q, 2], ms[q],
                                          wall_p, wall_n, nw, d0, k_force)
                acc[ia, 0], acc[ia, 1], acc[ia, 2] = ax, ay, az
                best = max(best, ax * ax + ay * ay + az * az)
            else:
                acc[ia, 0] = sx
                acc[ia, 1] = sy
                acc[ia, 2] = sz
            drho[ia] = rhos[q] * sd + sdd if diffuse else rhos[q] * sd
        chunk_max[u] = best
    return math.sqrt(chunk_max.max())


def pair_sums_half(xs, vs, rhos, prs, mrs, ms, order, n_real, n_all, start, nc, lo, size, dim, h, cg, av, table, bounds,
                   buf, acc, drho, rep_d0=0.0, rep_k=0.0, n_fluid=-1, nu4=0.0, dd=0.0, rts=None, external=None):
    """The pair sums of the module doc over particles in cell order (:func:`gather_cells`), each
    pair computed once and added to both particles (half the pair work); results go to the
    real particles (order[q] < n_real) at their original index. Thread t walks the cells
    ``bounds[t]:bounds[t+1]`` and writes only to ``buf[t]`` (N x 4: acceleration, density
    rate), so threads never write the same memory; the buffers are summed at the end. For a
    cell, the pairs are those with the particles after it in its own cell and the next cell
    of its row, then the three cells of the next row (2D), or of the next row and of the
    three rows of the next plane (3D): every neighbouring cell pair exactly once.

    Per particle the loop runs in two passes, which measured 1.4-1.9x faster than one
    (``coupler bench sph``): the candidates' indices are first compacted into a list without
    a branch (about a third of the candidates lie within 2h, so a branch there mispredicts
    often), then the pair terms run over the list with no data-dependent branch (the
    viscosity's switch is ``min(u_ab.r_ab, 0)``, and its two divisions are one). The pair
    terms are :mod:`sph.pair_terms`' (``av``: its :func:`~sph.pair_terms.av_factors`; ``nu4``
    and ``dd``: the laminar viscosity's and the density diffusion's factors, 0 when off;
    ``rts``: the dynamic densities in cell order (:func:`dynamic_density`), read only with
    ``dd``, whose sum takes the buffer's fifth slot).

    ``external``: None, or ``(wall_p, wall_n, d0, k, repulsion, g, chunk_max)`` of
    :func:`external_forces`, added while the buffers are summed (:func:`reduce_rates`);
    returns the largest |acc| then, else 0."""
    kernel = _pair_sums_3d if dim == 3 else _pair_sums_2d
    if dd != 0.0 and (rts is None or buf.shape[2] < 5):
        raise ValueError("density diffusion needs the dynamic densities rts and a buffer 5 wide")
    win = np.empty((bounds.shape[0] - 1, 2), dtype=np.int64)
    kernel(xs, vs, rhos, prs, mrs, ms, order, n_real, n_all, start, nc, lo, size, dim, h, cg, av[0], av[1], av[2],
           table, bounds, buf, win, float(rep_d0), float(rep_k), n_real if n_fluid < 0 else n_fluid, float(nu4),
           float(dd), rhos if rts is None else rts)
    if external is None:
        return reduce_rates(buf, win, order, n_real, n_all, rhos, dd != 0.0, acc, drho, False, xs, ms, _NO_WALLS,
                            _NO_WALLS, 0.0, 0.0, False, _NO_G, _ONE_SLOT)
    wall_p, wall_n, d0, k, repulsion, g, chunk_max = external
    return reduce_rates(buf, win, order, n_real, n_all, rhos, dd != 0.0, acc, drho, True, xs, ms, wall_p, wall_n,
                        float(d0), float(k), bool(repulsion), g, chunk_max)


_NO_WALLS = np.zeros((0, 3))
_NO_G = np.zeros(3)
_ONE_SLOT = np.zeros(max(1, numba.config.NUMBA_NUM_THREADS))


#: particle chunks of the small parallel reductions (enough to keep 16+ threads busy)
REDUCE_CHUNKS = 64


@jit_par
def max_speed(v, n):
    """Largest |v| (m/s) of the first n particles."""
    best = np.zeros(REDUCE_CHUNKS)
    for t in numba.prange(REDUCE_CHUNKS):
        b = 0.0
        for i in range(t * n // REDUCE_CHUNKS, (t + 1) * n // REDUCE_CHUNKS):
            b = max(b, v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
        best[t] = b
    return math.sqrt(best.max())


@jit_inline
def _leapfrog_row(i, x0, v0, r0, vel, acc, drho, dt, x, v, r, planar):
    """Row i of :func:`leapfrog_update`."""
    for k in range(3):
        x[i, k] = x0[i, k] + dt * vel[i, k]
        v[i, k] = v0[i, k] + dt * acc[i, k]
    if planar:
        x[i, 2] = 0.0
        v[i, 2] = 0.0
    r[i] = r0[i] + dt * drho[i]


@jit_par
def leapfrog_update(x0, v0, r0, vel, acc, drho, dt, x, v, r, planar):
    """x = x0 + dt vel, v = v0 + dt acc, rho = rho0 + dt drho (the predictor with dt/2 and
    vel = v0, the corrector's phi_{n+1} = phi_n + dt F(phi_h) with vel = v_h)."""
    for i in numba.prange(x0.shape[0]):
        _leapfrog_row(i, x0, v0, r0, vel, acc, drho, dt, x, v, r, planar)


@jit_inline
def _ran_away(x, v, rho, i, v2):
    """Whether particle i is non-finite, has a density <= 0 or |v|^2 > v2."""
    s = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
    # a density that is not positive (or NaN) has run away too: the Tait law has no state there
    return not (s <= v2) or not (0.0 < rho[i] < math.inf) or not (math.isfinite(x[i, 0]) and math.isfinite(x[i, 1])
                                                                and math.isfinite(x[i, 2]))


@jit_par
def corrector_update(x0, v0, r0, vel, acc, drho, dt, x, v, r, planar, n, vmax):
    """:func:`leapfrog_update` and :func:`first_runaway` of its result in one parallel region
    (each chunk checks the particles it has just written); returns the index of the first
    of the n particles that ran away, -1 if none."""
    v2 = vmax * vmax
    total = x0.shape[0]
    first = np.full(REDUCE_CHUNKS, -1, dtype=np.int64)
    for t in numba.prange(REDUCE_CHUNKS):
        for i in range(t * total // REDUCE_CHUNKS, (t + 1) * total // REDUCE_CHUNKS):
            _leapfrog_row(i, x0, v0, r0, vel, acc, drho, dt, x, v, r, planar)
            if i < n and first[t] < 0 and _ran_away(x, v, r, i, v2):
                first[t] = i
    for t in range(REDUCE_CHUNKS):
        if first[t] >= 0:
            return first[t]
    return -1


@jit_par
def first_runaway(x, v, rho, n, vmax):
    """Index of the first of n particles with a non-finite state, a density <= 0 or
    |v| > vmax; -1 if none."""
    v2 = vmax * vmax
    first = np.full(REDUCE_CHUNKS, -1, dtype=np.int64)
    for t in numba.prange(REDUCE_CHUNKS):
        for i in range(t * n // REDUCE_CHUNKS, (t + 1) * n // REDUCE_CHUNKS):
            if _ran_away(x, v, rho, i, v2):
                first[t] = i
                break
    for t in range(REDUCE_CHUNKS):
        if first[t] >= 0:
            return first[t]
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
