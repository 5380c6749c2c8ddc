"""Numba settings in one place: every kernel of the project is compiled through ``jit``.

``cache=True`` keeps compiled kernels on disk between runs (CI and users pay compile time
once); kernels take flat float64/int64 arrays and scalars only, so each has one
specialisation. Set NUMBA_DISABLE_JIT=1 to debug kernels as plain Python.
"""
from __future__ import annotations

import os

import numba

# Threading layer: OpenMP first. Measured here (2 cores, Numba 0.68, TBB 2022): under TBB
# the SPH step slowed progressively within one run (800 steps of a 236-particle tank took
# 0.44, 1.2, 3.0, 5.1 s in turn), while OpenMP stayed flat at 0.17-0.20 s and workqueue at
# 1.0-1.1 s. NUMBA_THREADING_LAYER in the environment still wins.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

# error_model="numpy": a division by zero gives inf/nan (caught by the run's stability
# guards) instead of raising. Python's model puts a zero test and an exception exit on every
# division, which measured 2-6x slower for loops such as the SPH gather and the wall ghosts.
jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
jit_par = numba.njit(cache=True, nogil=True, parallel=True, fastmath=False, error_model="numpy")
jit_inline = numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
