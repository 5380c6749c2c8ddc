"""Generated sphere packs: a lattice, or random non-overlapping spheres in a box (seeded).

Positions in metres; every function returns (positions (N, 3), radii (N,)) with z = 0 in 2D.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


class PackError(ValueError):
    """A pack that cannot be generated as asked (the message says why)."""


def lattice_pack(lo: np.ndarray, hi: np.ndarray, radius: float, spacing: float | None,
                 count: int | None, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Simple cubic (2D: square) lattice of spheres fully inside [lo, hi].

    spacing: centre distance (m), default 2 radius; at most ``count`` spheres, filled
    lowest layer first (z, or y in 2D, slowest), so a capped lattice forms a pile."""
    spacing = 2.0 * radius if spacing is None else spacing
    if spacing < 2.0 * radius * (1.0 - 1e-12):
        raise PackError(f"spacing {spacing:g} m is below the diameter {2 * radius:g} m: the spheres would overlap")
    axes = []
    for k in range(dim):
        first, last = lo[k] + radius, hi[k] - radius
        if last < first:
            raise PackError(f"the box is narrower than one sphere along axis {k}")
        n = int(np.floor((last - first) / spacing + 1e-9)) + 1
        axes.append(first + spacing * np.arange(n))
    grids = np.meshgrid(*axes[::-1], indexing="ij")  # slowest axis = last (vertical)
    pts = np.stack([g.ravel() for g in grids[::-1]], axis=1)
    if count is not None:
        if count > len(pts):
            raise PackError(f"count {count} exceeds the {len(pts)} lattice sites that fit in the box")
        pts = pts[:count]
    out = np.zeros((len(pts), 3))
    out[:, :dim] = pts
    return out, np.full(len(pts), float(radius))


def random_pack(lo: np.ndarray, hi: np.ndarray, radius: float, radius_max: float | None,
                count: int, seed: int, dim: int, max_attempts: int = 5000) -> tuple[np.ndarray, np.ndarray]:
    """``count`` non-overlapping spheres placed by random sequential addition in [lo, hi].

    Radii uniform in [radius, radius_max] (default: all equal). Deterministic for a seed.
    Raises PackError when the box cannot take them (about 0.35 solid fraction in 3D and
    0.5 in 2D is the practical limit of this method)."""
    rng = np.random.default_rng(seed)
    rmax = radius if radius_max is None else radius_max
    if rmax < radius:
        raise PackError(f"radius_max {rmax:g} is below radius {radius:g}")
    radii = rng.uniform(radius, rmax, size=count) if rmax > radius else np.full(count, float(radius))
    radii = np.sort(radii)[::-1]  # big ones first: they are the hardest to place
    placed = np.zeros((count, dim))
    n = 0
    cell = 2.0 * rmax
    grid: dict[tuple[int, ...], list[int]] = {}
    for k in range(count):
        r = radii[k]
        span_lo, span_hi = lo[:dim] + r, hi[:dim] - r
        if np.any(span_hi < span_lo):
            raise PackError(f"the box is narrower than a sphere of radius {r:g}")
        for _ in range(max_attempts):
            p = rng.uniform(span_lo, span_hi)
            key = tuple(np.floor(p / cell).astype(int))
            ok = True
            for off in np.ndindex(*([3] * dim)):
                nb = tuple(key[a] + off[a] - 1 for a in range(dim))
                for m in grid.get(nb, ()):
                    if np.sum((placed[m] - p) ** 2) < (radii[m] + r) ** 2:
                        ok = False
                        break
                if not ok:
                    break
            if ok:
                placed[n] = p
                grid.setdefault(key, []).append(n)
                n += 1
                break
        else:
            raise PackError(f"could place only {n} of {count} spheres without overlap: enlarge the box or lower count")
    out = np.zeros((count, 3))
    out[:, :dim] = placed
    return out, radii.copy()


def close_pairs(position: np.ndarray, reach: float, pbox: np.ndarray | None = None) -> np.ndarray:
    """Pairs (P, 2) of centres (N, 3) within ``reach`` (m) of each other, through the
    periodic axes of ``pbox`` (coupler.dem.backend.periodic_box) where given: a k-d tree
    with a period on those axes (cKDTree's boxsize) and, on the others, one longer than the
    spread plus 2 reach (so no pair is found through it)."""
    if pbox is None or not np.any(pbox[1] > 0.0):
        return cKDTree(position).query_pairs(reach, output_type="ndarray")
    lo = position.min(axis=0)
    size = position.max(axis=0) - lo + 2.0 * reach + 1.0
    periodic = pbox[1] > 0.0
    lo = np.where(periodic, pbox[0], lo)
    size = np.where(periodic, pbox[1], size)
    y = np.mod(position - lo, size)
    y = np.where(y >= size, 0.0, y)
    return cKDTree(y, boxsize=size).query_pairs(reach, output_type="ndarray")


def find_overlaps(position: np.ndarray, radius: np.ndarray, tolerance: float,
                  pbox: np.ndarray | None = None) -> list[tuple[int, int, float]]:
    """Pairs (i, j, overlap in m) whose overlap r_i + r_j - |x_i - x_j| exceeds
    ``tolerance`` times the smaller radius; with ``pbox`` (coupler.dem.backend.periodic_box)
    the separation is the minimum image along its periodic axes."""
    if len(radius) < 2:
        return []
    pairs = close_pairs(position, 2.0 * float(radius.max()), pbox)
    if len(pairs) == 0:
        return []
    i, j = pairs[:, 0], pairs[:, 1]
    d = position[i] - position[j]
    if pbox is not None:
        from ..periodic import minimum_image
        d = minimum_image(d, pbox)
    dist = np.linalg.norm(d, axis=1)
    overlap = radius[i] + radius[j] - dist
    bad = overlap > tolerance * np.minimum(radius[i], radius[j])
    return [(int(a), int(b), float(o)) for a, b, o in zip(i[bad], j[bad], overlap[bad])]
