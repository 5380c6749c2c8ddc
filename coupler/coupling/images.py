"""Periodic images of the spheres for the fluid-solid passes (``domain.periodic``).

The fluid's own periodic images (:func:`sph.kernels.periodic_images`) serve the fluid's
pairs only; the fluid-solid kernels (:mod:`coupler.coupling.kernels`) read real particles.
So a sphere within ``r_s + reach`` of a periodic face (reach = max(2h, the largest reach of
its laws), :func:`image_margin`) is binned a second time, as an image shifted by the period
across that face (and across every combination of faces it is near: edges, corners), and
the passes treat images as further objects: a fluid particle on the far side of the seam
meets the image where it would meet the sphere through the seam. **[choice]** Images carry
a map back to their sphere (``src``): everything an image takes from the fluid (force, and
torque about its own centre, which is the true centre's lever arm through the seam; the
count of particles inside) is added to its sphere after the chunks are summed, once per
evaluation, images in order after the spheres' own sums (so the result does not depend on
the thread count). Its boundary particles (``solid_boundary``) are the sphere's, moved with
it; a boundary particle's Shepard sums are summed over itself and its images before its
state is formed (:func:`coupler.coupling.kernels.boundary_state`), since the fluid within 2h
of it lies partly on either side of the seam.

No double counting: the scene checks (coupler.scene.checks.periodic_spheres) keep every
period above ``2 (r_s + reach)``, so a fluid particle is within reach of at most one of a
sphere and its images, and within 2h of at most one of a boundary particle and its images.
"""
from __future__ import annotations

import numpy as np

from .._numba import jit
from ..periodic import count_images, fill_images, wrap_into_box


def image_margin(radius: np.ndarray, reach: np.ndarray, h: float) -> np.ndarray:
    """How far from a periodic face a sphere's centre must be for it to need no image (m,
    (S,)): its radius plus the larger of 2h (its boundary particles' kernel support, their
    Shepard sums) and the reach of its laws (:func:`coupler.coupling.kernels.sphere_reach`)."""
    return np.asarray(radius, dtype=float) + np.maximum(2.0 * h, np.asarray(reach, dtype=float))


@jit
def fold_images(values, src, ns):
    """Add the rows S.. of ``values`` (S + M, ...) flattened as (S + M, c) to the rows of
    their spheres ``src``, in order (deterministic)."""
    for q in range(ns, src.shape[0]):
        j = src[q]
        for c in range(values.shape[1]):
            values[j, c] += values[q, c]


class SphereImages:
    """The spheres and their images of one evaluation (module doc): ``centre`` (S + M, 3)
    and ``src`` (S + M,), rows 0..S-1 the spheres (centres wrapped into the box), and the
    per-sphere arrays taken to every row (:meth:`take`)."""

    def __init__(self, pbox: np.ndarray, margin: np.ndarray):
        self.pbox = np.ascontiguousarray(pbox, dtype=float)
        self.margin = np.ascontiguousarray(margin, dtype=float)
        self.ns = int(self.margin.shape[0])
        self.centre = np.zeros((self.ns, 3))
        self.src = np.arange(self.ns, dtype=np.int64)
        self._key: tuple = ()
        self._taken: dict = {}

    @property
    def count(self) -> int:
        """Spheres plus images."""
        return int(self.src.shape[0])

    def update(self, centre: np.ndarray) -> bool:
        """Images of the spheres at ``centre`` (S, 3) (m; wrapped into the box first: the
        coupled step's midpoint may lie beyond a face). Returns whether the set of imaged
        spheres changed (the per-row copies of :meth:`take` are then rebuilt)."""
        c = np.ascontiguousarray(wrap_into_box(centre, self.pbox))
        m = int(count_images(c, self.margin, self.pbox))
        if self.centre.shape[0] != self.ns + m:
            self.centre = np.zeros((self.ns + m, 3))
            self.src = np.zeros(self.ns + m, dtype=np.int64)
        fill_images(c, self.margin, self.pbox, self.centre, self.src)
        key = tuple(self.src[self.ns:].tolist())
        changed = key != self._key
        if changed:
            self._key = key
            self._taken = {}
        return changed

    def take(self, name: str, values: np.ndarray) -> np.ndarray:
        """``values`` (S, ...) of the spheres, one row per sphere and image (constants, e.g.
        the radius, cached by ``name`` until the imaged set changes; pass ``name=""`` for
        values that change every call)."""
        if name and name in self._taken:
            return self._taken[name]
        out = np.ascontiguousarray(values[self.src])
        if name:
            self._taken[name] = out
        return out

    def fold(self, values: np.ndarray) -> np.ndarray:
        """``values`` (S + M, ...) per row summed onto the spheres: (S, ...), a new array."""
        flat = np.ascontiguousarray(values).reshape(values.shape[0], -1).copy()
        fold_images(flat, self.src, self.ns)
        return flat[:self.ns].reshape((self.ns,) + values.shape[1:])
