"""Numba kernels of the in-house DEM: neighbour list, contact forces, two integrators.

Everything is flat float64/int64 arrays plus small parameter arrays, so each kernel has
one specialisation and is cached on disk. Vectors have three components; 2D scenes keep
z = 0 and spin about z only (``flags[F_DIM] == 2`` zeroes the out-of-plane parts).

Contact of spheres i and j (SPEC section 2): ``e = (x_i - x_j)/|x_i - x_j|``,
``delta = r_i + r_j - |x_i - x_j|``, closing speed ``ddelta = -(v_i - v_j).e``;
force on i ``F = (F_n(delta) + d_v ddelta) e + F_t``, on j ``-F``.

Slots, chosen by ``flags`` (the effects of the scene; an unset slot's code never runs,
which ``stats_i`` counters prove in the tests):

- normal law: Hertz ``F_n = 4/3 E* sqrt(R*) delta^1.5`` or linear ``F_n = c delta``;
- damping: ``d_v = coef sqrt(S_n m*)``, ``S_n`` = 2 E* sqrt(R* delta) (Hertz) or c
  (linear); ``coef`` from :mod:`coupler.dem.restitution`;
- clamp **[choice]**: total normal force >= 0 (no pull while separating);
- tangential friction (Cundall-Strack): a spring on the accumulated tangential
  displacement xi (``k_t = 8 G* sqrt(R* delta)`` Hertz, Mindlin; ``k_t = 2/7 c`` linear),
  projected onto the current tangent plane each step, and a damper ``g_t v_t`` (same
  coefficient as the normal one), limited by Coulomb ``mu |F_n|``: by default the whole
  force (``dem.tangential_model = "coulomb"``); ``"liggghts"`` limits the spring only and
  adds the damper while sticking, as LIGGGHTS 3.8 does (see :func:`_coulomb`). Velocity
  Verlet increments xi by ``dt u_t(v_{n+1/2})`` (midpoint rule, second order) while the
  dampers see the predicted v_{n+1} (see :func:`advance`).
- walls: the same law with the wall as a sphere of infinite radius and mass
  (``R* = r_i``, ``m* = m_i``, SPEC [choice]).

Contact history: per neighbour-list entry. The tangential displacement of the pair at
entry p of the half list (i, nbr_idx[p]) is row p of a (>= P, 3) table, 0 when the pair is
not in contact, so the storage follows the neighbour pairs (O(P)), not N x the contacts the
largest sphere could have (issue 14: one r = 40 mm sphere among r = 1.5 mm ones would need
3 445 slots a sphere). When the list is rebuilt the live tables are carried to the new
entries by partner id (:func:`carry_history`); a pair keeps its row (min(i, j)) and so the
sign of its displacement. Sphere-wall history is in (N, W, 3) arrays. Each evaluation reads
the history of the step's start ("base") and, for the force, a "read" table, and writes a
fresh "out" table that holds exactly the current contacts.

Periodic axes (``domain.periodic``): ``pbox`` (2, 3) holds the box's lower corner and, per
axis, the period (m; 0 on an axis that is not periodic; :mod:`coupler.periodic`). Positions
are wrapped into ``[lo, lo + L)`` after every drift (``wrap_positions``); a pair's
separation is its minimum image (``min_image``), so a contact across the seam is the same
contact as one in the middle of the box; the neighbour list finds such pairs through images of the spheres
near the faces (:func:`neighbours`) and stores them by partner id like any other pair, so
the contact history survives both the wrap and a rebuild. The scene checks keep every
period above ``2 (2 r_max + skin)`` (coupler.scene.checks.periodic_consistent): a pair then
has one image within the list's reach.
"""
from __future__ import annotations

import math

import numpy as np

from ..._numba import jit
from ...periodic import count_images, fill_images, is_periodic, min_image, wrap_positions
from sph.cells import cell_grid, cell_index

def max_contacts(radius_ratio: float, dim: int, n: int) -> int:
    """Contacts a sphere radius_ratio times the smallest can have when surrounded by the
    smallest (3D ~4.5 (1 + R/r)^2, 2D ~pi (1 + R/r) + 2), at least the monodisperse
    kissing numbers (12, 6) with a margin (the memory estimate of
    :mod:`coupler.scene.budget`; the history itself is per neighbour pair)."""
    rho = max(1.0, radius_ratio)
    if dim == 3:
        m = max(16, int(math.ceil(4.5 * (1.0 + rho) ** 2)))
    else:
        m = max(8, int(math.ceil(math.pi * (1.0 + rho))) + 2)
    return max(1, min(m, n))

# flags
F_LAW, F_DAMP, F_TANG, F_WALLS, F_ROT, F_CLAMP, F_DIM, F_GRAV, F_VPRED, F_TTOTAL = range(10)
N_FLAGS = 10
LAW_NONE, LAW_HERTZ, LAW_LINEAR = 0, 1, 2
# pair property columns
P_ESTAR, P_GSTAR, P_DAMP, P_MU, P_C = range(5)
N_PROPS = 5
# integer statistics (counters since the backend was made)
# (S_OVERFLOW: unused since the history is per neighbour pair, which cannot overflow; the
# slot stays so that the counters keep their places in checkpoints)
(S_EVALS, S_PAIR, S_HERTZ, S_LINEAR, S_DAMP, S_TANG, S_WALL, S_GRAV, S_ROT, S_REBUILD,
 S_OVERFLOW, S_STEPS, S_NONFINITE) = range(13)
N_STATS_I = 13
# float statistics: max overlap / R* and max closing speed since reset; energy and counts
# of the last evaluation
T_MAXOV, T_MAXVC, T_ENERGY, T_NPAIR, T_NWALL = range(5)
N_STATS_F = 5


@jit
def neighbours(x, radius, skin, dim, domain, pbox):
    """:func:`build_neighbours` with the periodic axes of ``pbox`` (module doc): the same
    half list (CSR, row min(i, j)), where a pair may be a pair of minimum images.

    Without a periodic axis it is :func:`build_neighbours` itself (the same list, bitwise).
    Otherwise every sphere within m = 2 r_max + skin of a periodic face gets an image
    shifted by the period across it (and across every combination of such faces: edges,
    corners), the list is built over spheres and images together (the grid's domain widened
    by m on the periodic axes), and its pairs are mapped back to the spheres: a pair of two
    images is dropped (its spheres meet directly), a pair (i, image of j) is kept as (i, j)
    when i < j, else dropped (the same pair is (j, image of i): both images exist, since a
    pair within m of each other across a face lies within m of it on both sides). Positions
    must lie in the box (:func:`coupler.periodic.wrap_positions`) and the periods exceed 2 m
    (so no pair is found twice). Returns (start (N+1,), idx (P,))."""
    if not is_periodic(pbox):
        return build_neighbours(x, radius, skin, dim, domain)
    n = x.shape[0]
    if n == 0:
        return build_neighbours(x, radius, skin, dim, domain)
    margin = 2.0 * radius.max() + skin
    margins = np.full(n, margin)
    m = count_images(x, margins, pbox)
    xa = np.empty((n + m, 3))
    orig = np.empty(n + m, dtype=np.int64)
    fill_images(x, margins, pbox, xa, orig)
    ra = np.empty(n + m)
    for q in range(n + m):
        ra[q] = radius[orig[q]]
    dom = domain.copy()
    for k in range(3):
        if pbox[1, k] > 0.0:
            dom[0, k] = pbox[0, k] - margin
            dom[1, k] = pbox[0, k] + pbox[1, k] + margin
    sa, ia = build_neighbours(xa, ra, skin, dim, dom)
    start = np.zeros(n + 1, dtype=np.int64)
    for a in range(n):  # rows of images hold image pairs only (an image's index exceeds every sphere's)
        for p in range(sa[a], sa[a + 1]):
            b = ia[p]
            if b < n or a < orig[b]:
                start[a + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    idx = np.empty(start[n], dtype=np.int64)
    for a in range(n):
        f = start[a]
        for p in range(sa[a], sa[a + 1]):
            b = ia[p]
            if b < n or a < orig[b]:
                idx[f] = orig[b]
                f += 1
    return start, idx


@jit
def cell_radius(radius):
    """The radius the neighbour grid is sized for (m): the largest one when it is at most
    twice the mean (the grid of a monodisperse or narrow bed, as before polydisperse beds
    were handled), else the mean radius.

    [choice] A sphere larger than this ("big") searches the box of cells within
    r_i + r_max + skin of it instead of the 3^d stencil, so one boulder in sand costs its own
    neighbourhood, not cells of the boulder's size for every grain (issue 14). The mean,
    not the median: O(N) with no sort, and in a bed of many small grains and few large ones
    it sits at the small grains' size; the factor 2 keeps narrow distributions (the built-in
    piles, r = 4-6 mm) on the plain grid, where a wider box for half the spheres would cost
    more than the finer cells save."""
    n = radius.shape[0]
    rmax = 0.0
    rsum = 0.0
    for i in range(n):
        rmax = max(rmax, radius[i])
        rsum += radius[i]
    if n == 0:
        return 0.0
    mean = rsum / n
    return rmax if rmax <= 2.0 * mean else mean


@jit
def build_neighbours(x, radius, skin, dim, domain):
    """Half neighbour list (CSR): each pair (i, j) with |x_i - x_j| < r_i + r_j + skin once,
    in row min(i, j) (so every entry j of row i has j > i).

    Cell list with cells of 2 r_c + skin, r_c = :func:`cell_radius` (the largest radius in a
    narrow distribution, the mean one in a wide one), over the spheres' bounding box clipped
    to ``domain`` (2, 3) plus two cells (:func:`sph.cells.cell_grid`; ``sph.cells.NO_DOMAIN``:
    the bounding box), a sphere outside it in the nearest border cell (clamping is monotone,
    so a pair within a distance stays within the cells of that distance; cells are grown when
    the box is sparse, so memory stays O(N)). A sphere with r <= r_c finds its partners with
    r <= r_c in the 3^d stencil around its cell (their cutoff is at most a cell); a sphere
    with r > r_c ("big") finds its small partners in the box of cells within r_i + r_c + skin
    and tests the other big ones directly (or, with many big spheres, finds all its partners
    in the box within r_i + r_max + skin); a pair with a big sphere is found by a big one
    only. Rows are filled in the order
    of the spheres' own searches, then the big spheres' finds in index order, so a bed
    without big spheres gives the list (and its order) of the plain 3^d-stencil search.
    Returns (start (N+1,), idx (P,))."""
    n = x.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    if n == 0:
        return start, np.zeros(0, dtype=np.int64)
    ndim = 3 if dim == 3 else 2
    rc_grid = cell_radius(radius)
    rmax = radius.max()
    lo, nc, cs, total = cell_grid(x, n, 2.0 * rc_grid + skin, dim, 4.0 * n + 64.0, domain)
    cell = np.empty(n, dtype=np.int64)
    cc = np.empty((n, 3), dtype=np.int64)
    ccount = np.zeros(total + 1, dtype=np.int64)
    nbig = 0
    for i in range(n):
        for k in range(3):
            cc[i, k] = cell_index(x[i, k], lo[k], cs, nc[k]) if k < ndim else 0
        c = (cc[i, 2] * nc[1] + cc[i, 1]) * nc[0] + cc[i, 0]
        cell[i] = c
        ccount[c + 1] += 1
        if radius[i] > rc_grid:
            nbig += 1
    for c in range(total):
        ccount[c + 1] += ccount[c]
    # [choice] big-big pairs: few big spheres (nbig^2 <= 16 N) test each other directly and
    # search the box of reach r_i + r_c + skin for the small ones ((R + r)^d cells, not
    # (R + R_max)^d: 1/8 of the cells for a boulder in 3D); many test everything in the box
    # of reach r_i + r_max + skin (cost per big sphere ~ its neighbourhood either way)
    pairwise = nbig * nbig <= 16 * n
    bigs = np.empty(nbig if pairwise else 0, dtype=np.int64)
    if pairwise:
        m = 0
        for i in range(n):
            if radius[i] > rc_grid:
                bigs[m] = i
                m += 1
    order = np.empty(n, dtype=np.int64)
    fill = ccount[:-1].copy()
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    zr = 1 if ndim == 3 else 0
    idx = np.empty(0, dtype=np.int64)
    rowfill = np.zeros(n if nbig else 0, dtype=np.int64)  # next free entry of each row (big spheres' finds)
    box_lo = np.zeros(3, dtype=np.int64)
    box_hi = np.zeros(3, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            for i in range(n):
                start[i + 1] += start[i]
            idx = np.empty(start[n], dtype=np.int64)
            for i in range(rowfill.shape[0]):
                rowfill[i] = start[i]
        for i in range(n):
            if radius[i] > rc_grid:  # big: the box of cells within reach (and the other big ones)
                reach = radius[i] + (rc_grid if pairwise else rmax) + skin
                for k in range(3):
                    if k < ndim:
                        box_lo[k] = cell_index(x[i, k] - reach, lo[k], cs, nc[k])
                        box_hi[k] = cell_index(x[i, k] + reach, lo[k], cs, nc[k])
                    else:
                        box_lo[k] = 0
                        box_hi[k] = 0
                for cz in range(box_lo[2], box_hi[2] + 1):
                    for cy in range(box_lo[1], box_hi[1] + 1):
                        for cx in range(box_lo[0], box_hi[0] + 1):
                            c = (cz * nc[1] + cy) * nc[0] + cx
                            for q in range(ccount[c], ccount[c + 1]):
                                j = order[q]
                                if j == i or (radius[j] > rc_grid and (pairwise or j < i)):
                                    continue  # itself, or a big pair: tested below, or the lower index's
                                rc = radius[i] + radius[j] + skin
                                d2 = ((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
                                      + (x[i, 2] - x[j, 2]) ** 2)
                                if d2 < rc * rc:
                                    row = i if i < j else j
                                    if sweep == 0:
                                        start[row + 1] += 1
                                    else:
                                        idx[rowfill[row]] = j if i < j else i
                                        rowfill[row] += 1
                for q in range(bigs.shape[0]):  # pairwise: the big partners after i, row i
                    j = bigs[q]
                    if j <= i:
                        continue
                    rc = radius[i] + radius[j] + skin
                    d2 = (x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2
                    if d2 < rc * rc:
                        if sweep == 0:
                            start[i + 1] += 1
                        else:
                            idx[rowfill[i]] = j
                            rowfill[i] += 1
                continue
            m = 0
            for dz in range(-zr, zr + 1):
                cz = cc[i, 2] + dz
                if cz < 0 or cz >= nc[2]:
                    continue
                for dy in range(-1, 2):
                    cy = cc[i, 1] + dy
                    if cy < 0 or cy >= nc[1]:
                        continue
                    for dx in range(-1, 2):
                        cx = cc[i, 0] + dx
                        if cx < 0 or cx >= nc[0]:
                            continue
                        c = (cz * nc[1] + cy) * nc[0] + cx
                        for q in range(ccount[c], ccount[c + 1]):
                            j = order[q]
                            if j <= i or radius[j] > rc_grid:
                                continue  # a pair with a big sphere is the big one's find
                            rc = radius[i] + radius[j] + skin
                            d2 = ((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2
                                  + (x[i, 2] - x[j, 2]) ** 2)
                            if d2 < rc * rc:
                                if sweep == 1:
                                    if nbig:
                                        idx[rowfill[i]] = j
                                        rowfill[i] += 1
                                    else:
                                        idx[start[i] + m] = j
                                m += 1
            if sweep == 0:
                start[i + 1] += m
    return start, idx


@jit
def _normal_law(law, E_star, c, delta, R_star):
    """(F_n (N), S_n (N/m), elastic energy (J)) of the normal law at overlap delta."""
    if law == LAW_HERTZ:
        a = math.sqrt(R_star * delta)
        return 4.0 / 3.0 * E_star * a * delta, 2.0 * E_star * a, 8.0 / 15.0 * E_star * a * delta * delta
    return c * delta, c, 0.5 * c * delta * delta


@jit
def _project(px, py, pz, ex, ey, ez):
    pn = px * ex + py * ey + pz * ez
    return px - pn * ex, py - pn * ey, pz - pn * ez


@jit
def _coulomb(xx, xy, xz, vtx, vty, vtz, kt, gt, cap, total):
    """Force of the tangential spring xi and damper at slip velocity v_t, limited by
    Coulomb, and the spring displacement consistent with it.

    total (default model): the whole force -k_t xi - g_t v_t is limited to ``cap``; when
    sliding, xi is set so that the spring alone carries the limited force (so a sliding
    contact transmits exactly mu |F_n|, and the stored spring never points forward as it
    can when xi absorbs the damper, LAMMPS-style, while k_t changes). Otherwise (LIGGGHTS
    3.8's ``tangential history``): only the spring -k_t xi is compared with the limit;
    sliding drops the damper and sets xi = -F_t / k_t; sticking adds the damper unlimited."""
    fx, fy, fz = -kt * xx, -kt * xy, -kt * xz
    if total:
        fx -= gt * vtx
        fy -= gt * vty
        fz -= gt * vtz
    fm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fm > cap:  # sliding: the limited force, carried by the spring alone
        s = cap / fm
        fx *= s
        fy *= s
        fz *= s
        if kt > 0.0:
            xx, xy, xz = -fx / kt, -fy / kt, -fz / kt
        else:
            xx = xy = xz = 0.0
    elif not total:  # sticking, LIGGGHTS: the damper on top, unlimited
        fx -= gt * vtx
        fy -= gt * vty
        fz -= gt * vtz
    return fx, fy, fz, xx, xy, xz


@jit
def _tangential(ex, ey, ez, utx, uty, utz, vtx, vty, vtz, rx, ry, rz, bx, by, bz, kt, gt, cap, a_force, a_out, dt,
                total):
    """Tangential force (from the "read" history advanced by a_force dt u_t) and the
    displacement to store (the "base" history advanced by a_out dt u_t), both projected
    onto the current tangent plane and limited by :func:`_coulomb` with the damper at v_t.

    u_t is the slip velocity that increments the spring, v_t the one of the damper: velocity
    Verlet's predicted mode hands v_{n+1/2} (midpoint rule, second order, as the drift of
    the positions) and the predicted v_{n+1} (the force's own time) respectively; otherwise
    they are the same."""
    fx, fy, fz = _project(rx + a_force * dt * utx, ry + a_force * dt * uty, rz + a_force * dt * utz, ex, ey, ez)
    ox, oy, oz = _project(bx + a_out * dt * utx, by + a_out * dt * uty, bz + a_out * dt * utz, ex, ey, ez)
    fx, fy, fz, _x, _y, _z = _coulomb(fx, fy, fz, vtx, vty, vtz, kt, gt, cap, total)
    _a, _b, _c, ox, oy, oz = _coulomb(ox, oy, oz, vtx, vty, vtz, kt, gt, cap, total)
    return fx, fy, fz, ox, oy, oz


@jit
def contact_forces(x, v, w, vs, ws, split, radius, inv_mass, mat, nbr_start, nbr_idx, wall_p, wall_n, wall_m, props,
                   flags, h_read, h_base, h_out, wh_read, wh_base, wh_out, a_force, a_out, dt, f, tq, stats_i,
                   stats_f, pbox):
    """Contact forces and torques of all sphere-sphere and sphere-wall contacts into f, tq.

    v, w: the velocities of the dampers (normal and tangential); vs, ws: those whose slip
    u_t increments the tangential spring, read only when ``split`` (else u_t = v_t).
    a_force, a_out: the tangential displacement used for the force is
    ``read + a_force dt u_t`` and the one stored is ``base + a_out dt u_t`` (velocity
    Verlet: 1, 1; predictor-corrector: 0, 1/2 at the step's start and 0, 1 at the midpoint).
    h_read, h_base, h_out (>= P, 3): the tangential displacement (m) of the pair at each
    neighbour-list entry p (see the module doc); h_out is written for every entry (0 where
    there is no contact), read only when tangential friction is on. ``pbox``: the periodic
    box (module doc); a pair's separation is its minimum image there."""
    n = x.shape[0]
    periodic = is_periodic(pbox)
    law = flags[F_LAW]
    damp = flags[F_DAMP] != 0
    tang = flags[F_TANG] != 0
    clamp = flags[F_CLAMP] != 0
    total = flags[F_TTOTAL] != 0
    f[:, :] = 0.0
    tq[:, :] = 0.0
    if tang:
        h_out[:nbr_idx.shape[0], :] = 0.0
    energy = 0.0
    npair = 0
    nwall = 0
    stats_i[S_EVALS] += 1
    if law == LAW_NONE:
        stats_f[T_ENERGY] = 0.0
        stats_f[T_NPAIR] = 0.0
        stats_f[T_NWALL] = 0.0
        return
    maxov = stats_f[T_MAXOV]
    maxvc = stats_f[T_MAXVC]
    for i in range(n):
        for p in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr_idx[p]
            if inv_mass[i] == 0.0 and inv_mass[j] == 0.0:
                continue
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            if periodic:
                dx, dy, dz = min_image(dx, dy, dz, pbox)
            rsum = radius[i] + radius[j]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 >= rsum * rsum:
                continue
            d = math.sqrt(d2)
            if d > 0.0:
                ex, ey, ez = dx / d, dy / d, dz / d
            else:
                ex, ey, ez = 1.0, 0.0, 0.0
            delta = rsum - d
            R_star = radius[i] * radius[j] / rsum
            m_star = 1.0 / (inv_mass[i] + inv_mass[j])
            vrx = v[i, 0] - v[j, 0]
            vry = v[i, 1] - v[j, 1]
            vrz = v[i, 2] - v[j, 2]
            ddelta = -(vrx * ex + vry * ey + vrz * ez)
            a = mat[i]
            b = mat[j]
            fn, sn, en = _normal_law(law, props[a, b, P_ESTAR], props[a, b, P_C], delta, R_star)
            energy += en
            if law == LAW_HERTZ:
                stats_i[S_HERTZ] += 1
            else:
                stats_i[S_LINEAR] += 1
            if damp:
                fn += props[a, b, P_DAMP] * math.sqrt(sn * m_star) * ddelta
                stats_i[S_DAMP] += 1
            if clamp and fn < 0.0:
                fn = 0.0
            fx, fy, fz = fn * ex, fn * ey, fn * ez
            if delta / R_star > maxov:
                maxov = delta / R_star
            if ddelta > maxvc:
                maxvc = ddelta
            npair += 1
            if tang:
                stats_i[S_TANG] += 1
                # contact point in the middle of the overlap: lever arms l_i = r_i - delta/2,
                # l_j = r_j - delta/2 (they add up to |x_i - x_j|, so the force pair has no
                # net moment: angular momentum is conserved to round-off).
                # Relative velocity there: v_i - v_j - (l_i w_i + l_j w_j) x e
                li = radius[i] - 0.5 * delta
                lj = radius[j] - 0.5 * delta
                sx = li * w[i, 0] + lj * w[j, 0]
                sy = li * w[i, 1] + lj * w[j, 1]
                sz = li * w[i, 2] + lj * w[j, 2]
                cx = vrx - (sy * ez - sz * ey)
                cy = vry - (sz * ex - sx * ez)
                cz = vrz - (sx * ey - sy * ex)
                cn = cx * ex + cy * ey + cz * ez
                vtx, vty, vtz = cx - cn * ex, cy - cn * ey, cz - cn * ez
                if split:  # the spring's slip u_t, from (vs, ws)
                    sx = li * ws[i, 0] + lj * ws[j, 0]
                    sy = li * ws[i, 1] + lj * ws[j, 1]
                    sz = li * ws[i, 2] + lj * ws[j, 2]
                    cx = vs[i, 0] - vs[j, 0] - (sy * ez - sz * ey)
                    cy = vs[i, 1] - vs[j, 1] - (sz * ex - sx * ez)
                    cz = vs[i, 2] - vs[j, 2] - (sx * ey - sy * ex)
                    cn = cx * ex + cy * ey + cz * ez
                    utx, uty, utz = cx - cn * ex, cy - cn * ey, cz - cn * ez
                else:
                    utx, uty, utz = vtx, vty, vtz
                if law == LAW_HERTZ:
                    kt = 8.0 * props[a, b, P_GSTAR] * math.sqrt(R_star * delta)
                else:
                    kt = 2.0 / 7.0 * props[a, b, P_C]
                gt = props[a, b, P_DAMP] * math.sqrt(kt * m_star) if damp else 0.0
                t = _tangential(ex, ey, ez, utx, uty, utz, vtx, vty, vtz, h_read[p, 0], h_read[p, 1], h_read[p, 2],
                                h_base[p, 0], h_base[p, 1], h_base[p, 2], kt, gt, props[a, b, P_MU] * abs(fn),
                                a_force, a_out, dt, total)
                h_out[p, 0], h_out[p, 1], h_out[p, 2] = t[3], t[4], t[5]
                fx += t[0]
                fy += t[1]
                fz += t[2]
                # torque on i: (-l_i e) x F_t; on j: (l_j e) x (-F_t)
                tx = -(ey * t[2] - ez * t[1])
                ty = -(ez * t[0] - ex * t[2])
                tz = -(ex * t[1] - ey * t[0])
                tq[i, 0] += li * tx
                tq[i, 1] += li * ty
                tq[i, 2] += li * tz
                tq[j, 0] += lj * tx
                tq[j, 1] += lj * ty
                tq[j, 2] += lj * tz
            f[i, 0] += fx
            f[i, 1] += fy
            f[i, 2] += fz
            f[j, 0] -= fx
            f[j, 1] -= fy
            f[j, 2] -= fz
    if flags[F_WALLS] != 0:
        nw = wall_p.shape[0]
        for i in range(n):
            if inv_mass[i] == 0.0:
                continue
            for k in range(nw):
                ex, ey, ez = wall_n[k, 0], wall_n[k, 1], wall_n[k, 2]
                dist = ((x[i, 0] - wall_p[k, 0]) * ex + (x[i, 1] - wall_p[k, 1]) * ey
                        + (x[i, 2] - wall_p[k, 2]) * ez)
                delta = radius[i] - dist
                if tang:
                    wh_out[i, k, 0] = 0.0
                    wh_out[i, k, 1] = 0.0
                    wh_out[i, k, 2] = 0.0
                if delta <= 0.0:
                    continue
                stats_i[S_WALL] += 1
                nwall += 1
                R_star = radius[i]
                m_star = 1.0 / inv_mass[i]
                ddelta = -(v[i, 0] * ex + v[i, 1] * ey + v[i, 2] * ez)
                a = mat[i]
                b = wall_m[k]
                fn, sn, en = _normal_law(law, props[a, b, P_ESTAR], props[a, b, P_C], delta, R_star)
                energy += en
                if damp:
                    fn += props[a, b, P_DAMP] * math.sqrt(sn * m_star) * ddelta
                    stats_i[S_DAMP] += 1
                if clamp and fn < 0.0:
                    fn = 0.0
                if delta / R_star > maxov:
                    maxov = delta / R_star
                if ddelta > maxvc:
                    maxvc = ddelta
                fx, fy, fz = fn * ex, fn * ey, fn * ez
                if tang:
                    stats_i[S_TANG] += 1
                    li = radius[i] - 0.5 * delta  # lever arm as LIGGGHTS' (r - delta/2)
                    sx, sy, sz = li * w[i, 0], li * w[i, 1], li * w[i, 2]
                    cx = v[i, 0] - (sy * ez - sz * ey)
                    cy = v[i, 1] - (sz * ex - sx * ez)
                    cz = v[i, 2] - (sx * ey - sy * ex)
                    cn = cx * ex + cy * ey + cz * ez
                    vtx, vty, vtz = cx - cn * ex, cy - cn * ey, cz - cn * ez
                    if split:  # the spring's slip, from v(n+1/2); spelled out like the damper's above
                        # (one helper for both measured ~5 % slower on the 10 000-sphere pile)
                        sx, sy, sz = li * ws[i, 0], li * ws[i, 1], li * ws[i, 2]
                        cx = vs[i, 0] - (sy * ez - sz * ey)
                        cy = vs[i, 1] - (sz * ex - sx * ez)
                        cz = vs[i, 2] - (sx * ey - sy * ex)
                        cn = cx * ex + cy * ey + cz * ez
                        utx, uty, utz = cx - cn * ex, cy - cn * ey, cz - cn * ez
                    else:
                        utx, uty, utz = vtx, vty, vtz
                    if law == LAW_HERTZ:
                        kt = 8.0 * props[a, b, P_GSTAR] * math.sqrt(R_star * delta)
                    else:
                        kt = 2.0 / 7.0 * props[a, b, P_C]
                    gt = props[a, b, P_DAMP] * math.sqrt(kt * m_star) if damp else 0.0
                    t = _tangential(ex, ey, ez, utx, uty, utz, vtx, vty, vtz,
                                    wh_read[i, k, 0], wh_read[i, k, 1], wh_read[i, k, 2],
                                    wh_base[i, k, 0], wh_base[i, k, 1], wh_base[i, k, 2], kt, gt,
                                    props[a, b, P_MU] * abs(fn), a_force, a_out, dt, total)
                    wh_out[i, k, 0], wh_out[i, k, 1], wh_out[i, k, 2] = t[3], t[4], t[5]
                    fx += t[0]
                    fy += t[1]
                    fz += t[2]
                    tq[i, 0] += -li * (ey * t[2] - ez * t[1])
                    tq[i, 1] += -li * (ez * t[0] - ex * t[2])
                    tq[i, 2] += -li * (ex * t[1] - ey * t[0])
                f[i, 0] += fx
                f[i, 1] += fy
                f[i, 2] += fz
    stats_i[S_PAIR] += npair
    stats_f[T_MAXOV] = maxov
    stats_f[T_MAXVC] = maxvc
    stats_f[T_ENERGY] = energy
    stats_f[T_NPAIR] = npair
    stats_f[T_NWALL] = nwall


@jit
def _total_force(f, tq, fc, tc, f_ext, t_ext, mass, inv_mass, grav, flags, stats_i):
    """f = contact + external + m g (gravity effect only); 2D drops out-of-plane parts."""
    n = f.shape[0]
    use_grav = flags[F_GRAV] != 0
    planar = flags[F_DIM] == 2
    for i in range(n):
        for k in range(3):
            f[i, k] = fc[i, k] + f_ext[i, k]
            tq[i, k] = tc[i, k] + t_ext[i, k]
        if use_grav and inv_mass[i] > 0.0:
            for k in range(3):
                f[i, k] += mass[i] * grav[k]
        if planar:
            f[i, 2] = 0.0
            tq[i, 0] = 0.0
            tq[i, 1] = 0.0
    if use_grav:
        stats_i[S_GRAV] += 1


@jit
def _rebuild_state(x, x_ref, limit2, pbox):
    """0: the neighbour list is valid; 1: a sphere moved more than skin/2, rebuild;
    2: a position is not finite (the run blew up: stop before binning garbage). On a
    periodic axis the displacement is the minimum image (a wrap is no move)."""
    out = 0
    periodic = is_periodic(pbox)
    for i in range(x.shape[0]):
        dx, dy, dz = x[i, 0] - x_ref[i, 0], x[i, 1] - x_ref[i, 1], x[i, 2] - x_ref[i, 2]
        if periodic:
            dx, dy, dz = min_image(dx, dy, dz, pbox)
        d = dx * dx + dy * dy + dz * dz
        if not d < math.inf:  # inf or nan
            return 2
        if d > limit2:
            out = 1
    return out


@jit
def _carry_rows(old_start, old_idx, src, new_start, new_idx, dst, mark):
    """dst[q] = src[p] where entry q of the new list is the pair of entry p of the old one,
    0 for a pair new to the list. mark (N,) all -1, left so: O(P_old + P_new)."""
    n = new_start.shape[0] - 1
    for i in range(n):
        for p in range(old_start[i], old_start[i + 1]):
            mark[old_idx[p]] = p
        for q in range(new_start[i], new_start[i + 1]):
            p = mark[new_idx[q]]
            if p >= 0:
                dst[q, 0], dst[q, 1], dst[q, 2] = src[p, 0], src[p, 1], src[p, 2]
            else:
                dst[q, 0] = dst[q, 1] = dst[q, 2] = 0.0
        for p in range(old_start[i], old_start[i + 1]):
            mark[old_idx[p]] = -1


@jit
def carry_history(old_start, old_idx, new_start, new_idx, cur, mid, tmp, carry_mid):
    """The per-pair history tables (>= P, 3) of the old neighbour list moved to the entries
    of the new one (a pair keeps its row, so its entry is found by partner id): cur, and mid
    too when ``carry_mid`` (the predictor-corrector's midpoint table between its two
    evaluations); tmp is scratch. Returns (cur, mid, tmp), the same three arrays swapped, or
    three new ones of 1.25 P_new + 16 rows when the new list outgrows them (so a growing
    packing reallocates O(log P) times; the tables never shrink)."""
    n = new_start.shape[0] - 1
    p_new = new_idx.shape[0]
    mark = np.full(n, -1, dtype=np.int64)
    if p_new > tmp.shape[0]:
        cap = p_new + p_new // 4 + 16
        ncur = np.zeros((cap, 3))
        nmid = np.zeros((cap, 3))
        _carry_rows(old_start, old_idx, cur, new_start, new_idx, ncur, mark)
        if carry_mid:
            _carry_rows(old_start, old_idx, mid, new_start, new_idx, nmid, mark)
        return ncur, nmid, np.zeros((cap, 3))
    _carry_rows(old_start, old_idx, cur, new_start, new_idx, tmp, mark)
    cur, tmp = tmp, cur
    if carry_mid:
        _carry_rows(old_start, old_idx, mid, new_start, new_idx, tmp, mark)
        mid, tmp = tmp, mid
    return cur, mid, tmp


@jit
def _refresh_neighbours(x, x_ref, limit2, radius, skin, domain, flags, nbr_start, nbr_idx, stats_i, cur, mid, tmp,
                        carry_mid, pbox):
    """Rebuild the neighbour list when a sphere moved more than skin/2, the contact history
    carried to it (:func:`carry_history`, tangential friction only). Returns (ok, start, idx,
    cur, mid, tmp); ok is False (and stats_i[S_NONFINITE] set) when a position is not finite."""
    state = _rebuild_state(x, x_ref, limit2, pbox)
    if state == 2:
        stats_i[S_NONFINITE] = 1
        return False, nbr_start, nbr_idx, cur, mid, tmp
    if state == 1:
        new_start, new_idx = neighbours(x, radius, skin, flags[F_DIM], domain, pbox)
        if flags[F_TANG] != 0:
            cur, mid, tmp = carry_history(nbr_start, nbr_idx, new_start, new_idx, cur, mid, tmp, carry_mid)
        nbr_start, nbr_idx = new_start, new_idx
        x_ref[:, :] = x
        stats_i[S_REBUILD] += 1
    return True, nbr_start, nbr_idx, cur, mid, tmp


@jit
def _rotate_orientation(q, w, dt):
    """q <- exp(w dt / 2) q for each sphere: unit quaternions (s, x, y, z), w the
    space-frame angular velocity (rad/s) over the step."""
    for i in range(q.shape[0]):
        wn = math.sqrt(w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2)
        if wn == 0.0:
            continue
        half = 0.5 * wn * dt
        c = math.cos(half)
        sn = math.sin(half) / wn
        ax, ay, az = sn * w[i, 0], sn * w[i, 1], sn * w[i, 2]
        q0, q1, q2, q3 = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        r0 = c * q0 - ax * q1 - ay * q2 - az * q3
        r1 = c * q1 + ax * q0 + ay * q3 - az * q2
        r2 = c * q2 - ax * q3 + ay * q0 + az * q1
        r3 = c * q3 + ax * q2 - ay * q1 + az * q0
        norm = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
        q[i, 0], q[i, 1], q[i, 2], q[i, 3] = r0 / norm, r1 / norm, r2 / norm, r3 / norm


@jit
def advance(scheme, nsteps, dt, x, v, w, q, fc, tc, f_ext, t_ext, grav, mass, inv_mass, inv_inertia, radius, mat,
            props, flags, wall_p, wall_n, wall_m, nbr_start, nbr_idx, x_ref, skin, domain,
            hA, hB, hC, whA, whB, whC, stats_i, stats_f, scratch, pbox):
    """Advance ``nsteps`` steps of ``dt``; scheme 0 = velocity Verlet, 1 = predictor-corrector.

    Velocity Verlet: half kick with the forces of the previous step (contact forces kept in
    fc, tc; external and gravity as now), drift, forces, half kick. The dampers see
    ``v_{n+1/2} + dt/2 a_n``, the end-of-step velocity to second order; the tangential
    spring is incremented with the slip of v_{n+1/2} (the step's midpoint, as the drift).
    Predictor-corrector (SPEC section 1, Monaghan 1989): ``y_h = y_n + dt/2 F(y_n)``,
    ``y_{n+1} = y_n + dt F(y_h)`` for y in {x, v, omega} and the tangential displacement.
    The orientation q (unit quaternions, output only) turns with the step's midpoint
    angular velocity when rotation is on.
    ``domain`` (2, 3): the box the neighbour grid is clipped to (:func:`build_neighbours`);
    ``pbox`` (2, 3): the periodic box (module doc): positions are wrapped after every drift.
    scratch: (5, N, 3) work space. hA (current), hB, hC: the per-pair history tables
    (>= P, 3; :func:`contact_forces`), whA, whB, whC the sphere-wall ones (N, W, 3). Returns
    (start, idx, hA, hB, hC, whA, whB, whC): the (possibly rebuilt) neighbour list and the
    tables in the same roles, the current history first (each step swaps them, a rebuild
    may reallocate them; no copy otherwise). A non-finite position stops the loop early with
    ``stats_i[S_NONFINITE]`` set."""
    n = x.shape[0]
    rot = flags[F_ROT] != 0
    periodic = is_periodic(pbox)
    f = scratch[0]
    tq = scratch[1]
    x0 = scratch[2]
    v0 = scratch[3]
    w0 = scratch[4]
    half = 0.5 * dt
    limit2 = (0.5 * skin) ** 2
    cur, cur_w = hA, whA
    tmp, tmp_w = hB, whB
    mid, mid_w = hC, whC
    if scheme == 0:
        _total_force(f, tq, fc, tc, f_ext, t_ext, mass, inv_mass, grav, flags, stats_i)
        for s in range(nsteps):
            for i in range(n):
                for k in range(3):
                    v[i, k] += half * f[i, k] * inv_mass[i]
                    x[i, k] += dt * v[i, k]
                if rot:
                    for k in range(3):
                        w[i, k] += half * tq[i, k] * inv_inertia[i]
            if periodic:
                wrap_positions(x, pbox)
            if rot:
                _rotate_orientation(q, w, dt)
            ok, nbr_start, nbr_idx, cur, mid, tmp = _refresh_neighbours(
                x, x_ref, limit2, radius, skin, domain, flags, nbr_start, nbr_idx, stats_i, cur, mid, tmp, False, pbox)
            if not ok:
                return nbr_start, nbr_idx, cur, tmp, mid, cur_w, tmp_w, mid_w
            # velocities at t_{n+1} predicted with the old forces, for the dampers (normal and
            # tangential): v_{n+1/2} alone would lag them by dt/2 (first order). The
            # tangential spring is still incremented with v_{n+1/2}: dt u_t(v_{n+1/2}) is the
            # midpoint rule of the slip over the step, second order like the drift of x
            # (dt u_t(v_{n+1}) was first order: the spin after an oblique impact that slides
            # and sticks came out 3.9 % low at the automatic step; now 6e-4, order 2,
            # tests/coupler/dem/test_tangential_convergence.py). Without dampers this is
            # LIGGGHTS' arithmetic exactly. (flags[F_VPRED] == 0: v_{n+1/2} for all, as
            # LIGGGHTS does)
            vf, wf = v, w
            split = flags[F_VPRED] != 0
            if split:
                for i in range(n):
                    for k in range(3):
                        v0[i, k] = v[i, k] + half * f[i, k] * inv_mass[i]
                        w0[i, k] = w[i, k] + half * tq[i, k] * inv_inertia[i] if rot else w[i, k]
                vf, wf = v0, w0
            contact_forces(x, vf, wf, v, w, split, radius, inv_mass, mat, nbr_start, nbr_idx, wall_p, wall_n, wall_m,
                           props, flags, cur, cur, tmp, cur_w, cur_w, tmp_w, 1.0, 1.0, dt, fc, tc, stats_i, stats_f,
                           pbox)
            cur, tmp = tmp, cur
            cur_w, tmp_w = tmp_w, cur_w
            _total_force(f, tq, fc, tc, f_ext, t_ext, mass, inv_mass, grav, flags, stats_i)
            for i in range(n):
                for k in range(3):
                    v[i, k] += half * f[i, k] * inv_mass[i]
                if rot:
                    for k in range(3):
                        w[i, k] += half * tq[i, k] * inv_inertia[i]
            if rot:
                stats_i[S_ROT] += 1
            stats_i[S_STEPS] += 1
    else:
        for s in range(nsteps):
            contact_forces(x, v, w, v, w, False, radius, inv_mass, mat, nbr_start, nbr_idx, wall_p, wall_n, wall_m,
                           props, flags, cur, cur, mid, cur_w, cur_w, mid_w, 0.0, 0.5, dt, fc, tc, stats_i, stats_f,
                           pbox)
            _total_force(f, tq, fc, tc, f_ext, t_ext, mass, inv_mass, grav, flags, stats_i)
            for i in range(n):
                for k in range(3):
                    x0[i, k] = x[i, k]
                    v0[i, k] = v[i, k]
                    w0[i, k] = w[i, k]
                    x[i, k] += half * v0[i, k]
                    v[i, k] += half * f[i, k] * inv_mass[i]
                if rot:
                    for k in range(3):
                        w[i, k] += half * tq[i, k] * inv_inertia[i]
            if periodic:
                wrap_positions(x, pbox)
            ok, nbr_start, nbr_idx, cur, mid, tmp = _refresh_neighbours(
                x, x_ref, limit2, radius, skin, domain, flags, nbr_start, nbr_idx, stats_i, cur, mid, tmp, True, pbox)
            if not ok:
                return nbr_start, nbr_idx, cur, tmp, mid, cur_w, tmp_w, mid_w
            contact_forces(x, v, w, v, w, False, radius, inv_mass, mat, nbr_start, nbr_idx, wall_p, wall_n, wall_m,
                           props, flags, mid, cur, tmp, mid_w, cur_w, tmp_w, 0.0, 1.0, dt, fc, tc, stats_i, stats_f,
                           pbox)
            cur, tmp = tmp, cur
            cur_w, tmp_w = tmp_w, cur_w
            _total_force(f, tq, fc, tc, f_ext, t_ext, mass, inv_mass, grav, flags, stats_i)
            if rot:
                _rotate_orientation(q, w, dt)  # w is the midpoint's here
            for i in range(n):
                for k in range(3):
                    x[i, k] = x0[i, k] + dt * v[i, k]
                    v[i, k] = v0[i, k] + dt * f[i, k] * inv_mass[i]
                if rot:
                    for k in range(3):
                        w[i, k] = w0[i, k] + dt * tq[i, k] * inv_inertia[i]
            if periodic:
                wrap_positions(x, pbox)
            ok, nbr_start, nbr_idx, cur, mid, tmp = _refresh_neighbours(
                x, x_ref, limit2, radius, skin, domain, flags, nbr_start, nbr_idx, stats_i, cur, mid, tmp, False, pbox)
            if not ok:
                return nbr_start, nbr_idx, cur, tmp, mid, cur_w, tmp_w, mid_w
            if rot:
                stats_i[S_ROT] += 1
            stats_i[S_STEPS] += 1
    return nbr_start, nbr_idx, cur, tmp, mid, cur_w, tmp_w, mid_w
