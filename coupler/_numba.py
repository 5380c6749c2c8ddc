"""The project's Numba settings, for the coupler's kernels: defined once in :mod:`sph._numba`
(the fluid solver stands on its own, so the settings live with it and the coupler imports
them from there; the arrow runs coupler -> sph only)."""
from sph._numba import jit, jit_inline, jit_par

__all__ = ["jit", "jit_inline", "jit_par"]
