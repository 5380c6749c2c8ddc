"""The project's Numba settings, for the coupler's kernels: defined once in :mod:`sph._numba`
(the fluid solver stands on its own, so the settings live with it and the coupler imports
them from there; the arrow runs coupler -> sph only).

The coupler has modules of its own whose compiled functions other modules' kernels compile
in (:data:`SHARED_KERNEL_SOURCES`, the periodic box's helpers). Numba's cache checks only the
file a kernel is defined in, so importing this module keys the cache directory by a digest
of sph's shared sources (its directory name) and of these, as :mod:`sph._numba` does for
sph: an edit of one of them compiles afresh. sph's kernels decorated before this import keep
sph's own directory (keyed by sph's sources alone, which they depend on).
"""
import hashlib
import os

import numba

from sph._numba import _kernel_cache_dir, jit, jit_inline, jit_par

__all__ = ["jit", "jit_inline", "jit_par", "SHARED_KERNEL_SOURCES"]

#: coupler modules compiled into other modules' kernels (tests/sph/test_cache_keys.py checks)
SHARED_KERNEL_SOURCES = ("periodic.py",)


def _coupler_cache_dir() -> str:
    """The sph cache directory's sibling keyed by its name and :data:`SHARED_KERNEL_SOURCES`."""
    here = os.path.dirname(os.path.abspath(__file__))
    base = _kernel_cache_dir()
    digest = hashlib.sha256(os.path.basename(base).encode())
    for name in SHARED_KERNEL_SOURCES:
        with open(os.path.join(here, name), "rb") as f:
            digest.update(f.read())
    return os.path.join(os.path.dirname(base), "kernels-" + digest.hexdigest()[:16])


numba.config.CACHE_DIR = _coupler_cache_dir()
