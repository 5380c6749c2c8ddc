"""The Gaussian kernel cut at q = r/h = 2, shifted and renormalised (SPEC section 1).

**[choice]** ``W(q) = C_d / h^d (exp(-q^2) - exp(-4))`` for q < 2, else 0: continuous at the
cut-off (no 1.8 % jump) and renormalised to unit integral over the support:

- 2D: ``C_2 = 1 / (pi (1 - 5 e^-4))``;
- 3D: ``C_3 = 1 / (pi^1.5 erf(2) - 44/3 pi e^-4)``.

The gradient is ``grad_a W_ab = r_ab (dW/dr)/r`` with ``(dW/dr)/r = -2 C_d / h^(d+2) exp(-q^2)``,
a smooth function of q^2: the pair loops need neither sqrt nor exp. ``exp(-q^2)`` is read
from a table over q^2 in [0, 4] with linear interpolation (4096 intervals, 32 KiB; largest
error 1.2e-7, i.e. 7e-6 of the value at the cut-off), because Numba's scalar exp would cap the
pair rate (REFERENCES.md). Tested: unit integral, continuity, gradient against finite
differences, table against exp.
"""
from __future__ import annotations

import math

import numpy as np

from ._numba import jit

E4 = math.exp(-4.0)
TABLE_INTERVALS = 4096
#: exp(-q^2) at q^2 = 4 k / TABLE_INTERVALS, k = 0 .. TABLE_INTERVALS (+1 guard entry)
EXP_TABLE = np.exp(-np.linspace(0.0, 4.0, TABLE_INTERVALS + 1)).astype(np.float64)
EXP_TABLE = np.append(EXP_TABLE, EXP_TABLE[-1])
TABLE_SCALE = TABLE_INTERVALS / 4.0  # entries per unit of q^2


def norm_constant(dim: int) -> float:
    """C_d of the shifted, renormalised Gaussian."""
    if dim == 2:
        return 1.0 / (math.pi * (1.0 - 5.0 * E4))
    if dim == 3:
        return 1.0 / (math.pi ** 1.5 * math.erf(2.0) - 44.0 / 3.0 * math.pi * E4)
    raise ValueError(f"dimension must be 2 or 3, got {dim}")


def kernel_constants(h: float, dim: int) -> tuple[float, float]:
    """(C_d / h^d, -2 C_d / h^(d+2)): the factors of W and of (dW/dr)/r."""
    c = norm_constant(dim)
    return c / h ** dim, -2.0 * c / h ** (dim + 2)


@jit
def exp_neg(q2, table):
    """exp(-q2) for 0 <= q2 <= 4 from the table (linear interpolation)."""
    t = q2 * TABLE_SCALE
    k = int(t)
    f = t - k
    return table[k] + f * (table[k + 1] - table[k])


def W(r: np.ndarray, h: float, dim: int) -> np.ndarray:
    """Kernel value (1/m^d) at distance r (m), exact exp (for tests and set-up)."""
    q2 = (np.asarray(r) / h) ** 2
    cw, _ = kernel_constants(h, dim)
    return np.where(q2 < 4.0, cw * (np.exp(-q2) - E4), 0.0)


def dW_over_r(r: np.ndarray, h: float, dim: int) -> np.ndarray:
    """(dW/dr)/r (1/m^(d+2)) at distance r, exact exp."""
    q2 = (np.asarray(r) / h) ** 2
    _, cg = kernel_constants(h, dim)
    return np.where(q2 < 4.0, cg * np.exp(-q2), 0.0)
