"""Numba settings in one place: every kernel of the project is compiled through ``jit``.

``cache=True`` keeps compiled kernels on disk between runs (CI and users pay compile time
once); kernels take flat float64/int64 arrays and scalars only, so each has one
specialisation. Set NUMBA_DISABLE_JIT=1 to debug kernels as plain Python.
"""
from __future__ import annotations

import numba

jit = numba.njit(cache=True, nogil=True, fastmath=False)
jit_inline = numba.njit(cache=True, nogil=True, inline="always")
