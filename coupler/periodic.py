"""Periodic boxes (``domain.periodic``), shared by the DEM backends, the scene checks and the
fluid-solid coupling: the box as an array, wrapping, minimum images, and the images of
spheres near the periodic faces (Numba).

``pbox`` (2, 3): row 0 the box's lower corner (m), row 1 the period per axis (m; 0 where the
axis is not periodic). An object within a margin of a periodic face gets an image shifted by
the period across it, and across every combination of faces it is near (edges, corners of
a doubly or triply periodic box): the DEM's neighbour list (coupler.dem.native.kernels.neighbours)
and the coupling's sphere images (coupler.coupling.images) are built from them.
"""
from __future__ import annotations

import math

import numpy as np

from ._numba import jit


def periodic_box(scene=None, lo=None, hi=None, periodic=None) -> np.ndarray:
    """The periodic box (2, 3) of a scene's ``domain.periodic`` (or of the box [lo, hi] (m)
    with the periodic axes ``periodic``): row 0 the box's lower corner (m), row 1 the period
    per axis (m; 0 where the axis is not periodic). Both backends keep sphere centres in
    [lo, lo + period) along the periodic axes."""
    if scene is not None:
        lo, hi, periodic = scene.lo, scene.hi, scene.periodic
    out = np.zeros((2, 3))
    out[0] = np.asarray(lo, dtype=float)
    out[1] = np.where(np.asarray(periodic, dtype=bool), np.asarray(hi, dtype=float) - out[0], 0.0)
    return out


def wrap_into_box(x: np.ndarray, pbox: np.ndarray) -> np.ndarray:
    """Positions (N, 3) (m) put into [lo, lo + period) along the periodic axes of ``pbox``
    (:func:`periodic_box`), a new array; the other axes untouched."""
    x = np.array(x, dtype=float)
    for k in np.flatnonzero(pbox[1] > 0.0):
        lo, period = pbox[0, k], pbox[1, k]
        y = lo + np.mod(x[:, k] - lo, period)
        x[:, k] = np.where(y >= lo + period, lo, y)  # np.mod can round up to the period itself
    return x


def minimum_image(d: np.ndarray, pbox: np.ndarray) -> np.ndarray:
    """Separations (..., 3) (m) replaced by their minimum images along the periodic axes of
    ``pbox`` (:func:`periodic_box`), a new array."""
    d = np.array(d, dtype=float)
    for k in np.flatnonzero(pbox[1] > 0.0):
        d[..., k] -= pbox[1, k] * np.floor(d[..., k] / pbox[1, k] + 0.5)
    return d


@jit
def image_sides(c, margin, pbox, side):
    """Per axis, side[k] = +1 when the centre c (3,) is within ``margin`` of the lower face of
    a periodic axis (its image lies at c + L), -1 near the upper face (c - L), else 0;
    returns how many images that makes (2^(faces) - 1)."""
    count = 1
    for k in range(3):
        side[k] = 0
        if pbox[1, k] > 0.0:
            if c[k] < pbox[0, k] + margin:
                side[k] = 1
            elif c[k] >= pbox[0, k] + pbox[1, k] - margin:
                side[k] = -1
        if side[k] != 0:
            count *= 2
    return count - 1


@jit
def count_images(centre, margin, pbox):
    """The number of images (:func:`fill_images`) of the spheres at ``centre`` (S, 3),
    margins (S,) (m)."""
    side = np.zeros(3, dtype=np.int64)
    m = 0
    for j in range(centre.shape[0]):
        m += image_sides(centre[j], margin[j], pbox, side)
    return m


@jit
def fill_images(centre, margin, pbox, out, src):
    """Rows S.. of ``out`` (S + M, 3) get the image centres (m), ``src`` (S + M,) the sphere
    of every row (rows 0..S-1: the spheres themselves, copied), images in sphere order."""
    ns = centre.shape[0]
    side = np.zeros(3, dtype=np.int64)
    for j in range(ns):
        for k in range(3):
            out[j, k] = centre[j, k]
        src[j] = j
    q = ns
    for j in range(ns):
        if image_sides(centre[j], margin[j], pbox, side) == 0:
            continue
        for combo in range(1, 8):  # bit k: shifted along axis k
            ok = True
            for k in range(3):
                if (combo >> k) & 1 and side[k] == 0:
                    ok = False
            if not ok:
                continue
            for k in range(3):
                out[q, k] = centre[j, k] + (side[k] * pbox[1, k] if (combo >> k) & 1 else 0.0)
            src[q] = j
            q += 1


@jit
def is_periodic(pbox):
    """Whether any axis of ``pbox`` (module doc) is periodic."""
    return pbox[1, 0] > 0.0 or pbox[1, 1] > 0.0 or pbox[1, 2] > 0.0


@jit
def min_image(dx, dy, dz, pbox):
    """The minimum image of the separation (dx, dy, dz) (m) along the periodic axes."""
    if pbox[1, 0] > 0.0:
        dx -= pbox[1, 0] * math.floor(dx / pbox[1, 0] + 0.5)
    if pbox[1, 1] > 0.0:
        dy -= pbox[1, 1] * math.floor(dy / pbox[1, 1] + 0.5)
    if pbox[1, 2] > 0.0:
        dz -= pbox[1, 2] * math.floor(dz / pbox[1, 2] + 0.5)
    return dx, dy, dz


@jit
def wrap_positions(x, pbox):
    """Put every position back into [lo, lo + L) along the periodic axes of ``pbox`` (in
    place; a coordinate that round-off leaves at lo + L becomes lo)."""
    for k in range(3):
        period = pbox[1, k]
        if period <= 0.0:
            continue
        lo = pbox[0, k]
        for i in range(x.shape[0]):
            f = x[i, k] - lo
            if f < 0.0 or f >= period:
                y = x[i, k] - period * math.floor(f / period)
                x[i, k] = lo if y >= lo + period or y < lo else y
