"""Cell-grid helpers of the SPH cell sort, also used by the DEM neighbour list (Numba).

They live in :mod:`sph` because the fluid solver must stand on its own; the coupler's DEM
imports them from here."""
from __future__ import annotations

import math

import numpy as np

from ._numba import jit


@jit
def cell_grid(x, n, cell, dim, max_cells):
    """Grid over the bounding box of the first n positions with cubic cells of at least
    ``cell``, grown (x1.26 at a time) until there are at most ``max_cells`` cells, so memory
    stays O(N) for sparse sets. Counted in floating point, so a huge extent cannot overflow.

    Returns (lo (3,), nc (3,) cells per axis, size, total cells); in 2D nc[2] = 1."""
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = x[0, k]
        hi[k] = x[0, k]
    extend_box(x, n, lo, hi)
    return grid_of_box(lo, hi, cell, dim, max_cells)


@jit
def extend_box(x, n, lo, hi):
    """Grow the box [lo, hi] (3,) in place to hold the first n positions."""
    lx, ly, lz, hx, hy, hz = lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
    for i in range(n):  # branch-free min/max on scalars: vectorises
        lx, hx = min(lx, x[i, 0]), max(hx, x[i, 0])
        ly, hy = min(ly, x[i, 1]), max(hy, x[i, 1])
        lz, hz = min(lz, x[i, 2]), max(hz, x[i, 2])
    lo[0], lo[1], lo[2], hi[0], hi[1], hi[2] = lx, ly, lz, hx, hy, hz


@jit
def grid_of_box(lo, hi, cell, dim, max_cells):
    """The grid of :func:`cell_grid` over the box [lo, hi]: (lo, nc, size, total).
    FloatingPointError for a box or cell that is not finite (a NaN position would otherwise
    grow the cell size for ever)."""
    ndim = 3 if dim == 3 else 2
    for k in range(ndim):
        if not (math.isfinite(lo[k]) and math.isfinite(hi[k])):
            raise FloatingPointError("a position is not finite: the cell grid has no extent")
    if not (math.isfinite(cell) and cell > 0.0):
        raise FloatingPointError("the cell size is not a positive finite number")
    size = cell
    while True:
        total_f = 1.0
        for k in range(ndim):
            total_f *= math.floor((hi[k] - lo[k]) / size) + 1.0
        if total_f <= max_cells:
            break
        size *= 1.26
    nc = np.ones(3, dtype=np.int64)
    total = 1
    for k in range(ndim):
        nc[k] = int((hi[k] - lo[k]) / size) + 1
        total *= nc[k]
    return lo, nc, size, total
