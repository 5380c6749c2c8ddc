"""The smoothing kernels: the paper's Gaussian (default) and Wendland C2 (SPEC sections 1, 6).

Both enter the pair loops the same way: ``F = (dW/dr)/r = cg * T(q^2)`` with T read from a
table over q^2 in [0, 4] (:func:`gradient_table`, :func:`kernel_constants`), so the loops
need neither sqrt nor exp and the kernel is a choice of table and constants.

**Gaussian**, cut at q = r/h = 2, shifted and renormalised.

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

**Wendland C2** (``sph.kernel = "wendland_c2"``): ``W = a_d / h^d (1 - q/2)^4 (2q + 1)`` for
q < 2, ``a_2 = 7/(4 pi)``, ``a_3 = 21/(16 pi)``; ``F = -5 a_d / h^(d+2) (1 - q/2)^3``, tabulated
over q^2 like the Gaussian (the table's error is largest near q = 0, where (1 - q/2)^3 is a
square root's function of q^2: 4e-4 of F at q = 0.05, below 1e-5 for q > 0.2; pairs that
close are pushed apart by the pair repulsion at s/4 = 0.19 h anyway).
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
_Q2 = np.linspace(0.0, 4.0, TABLE_INTERVALS + 1)
#: (1 - q/2)^3 at the same q^2 (+1 guard entry): the Wendland C2 gradient's shape
WENDLAND_TABLE = np.append((1.0 - 0.5 * np.sqrt(_Q2)) ** 3, 0.0)
KERNELS = ("gaussian", "wendland_c2")
#: W / C_d on the same grid (+1 guard entry): the kernel values' shapes (particle shifting's
#: tensile correction reads them)
VALUE_TABLES = {"gaussian": EXP_TABLE - E4,
                "wendland_c2": np.append((1.0 - 0.5 * np.sqrt(_Q2)) ** 4 * (2.0 * np.sqrt(_Q2) + 1.0), 0.0)}


def norm_constant(dim: int, kernel: str = "gaussian") -> float:
    """C_d of the shifted, renormalised Gaussian, or a_d of Wendland C2."""
    if dim not in (2, 3):
        raise ValueError(f"dimension must be 2 or 3, got {dim}")
    if kernel == "wendland_c2":
        return 7.0 / (4.0 * math.pi) if dim == 2 else 21.0 / (16.0 * math.pi)
    if kernel != "gaussian":
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    if dim == 2:
        return 1.0 / (math.pi * (1.0 - 5.0 * E4))
    return 1.0 / (math.pi ** 1.5 * math.erf(2.0) - 44.0 / 3.0 * math.pi * E4)


def kernel_constants(h: float, dim: int, kernel: str = "gaussian") -> tuple[float, float]:
    """(C_d / h^d, cg): the factor of W, and cg of ``(dW/dr)/r = cg T(q^2)`` (T:
    :func:`gradient_table`): ``-2 C_d / h^(d+2)`` (Gaussian), ``-5 a_d / h^(d+2)`` (Wendland)."""
    c = norm_constant(dim, kernel)
    return c / h ** dim, (-5.0 if kernel == "wendland_c2" else -2.0) * c / h ** (dim + 2)


def gradient_table(kernel: str = "gaussian") -> np.ndarray:
    """T(q^2) of the kernel's gradient factor on the table's grid (read by
    :func:`sph.pair_terms.grad_factor`)."""
    if kernel == "wendland_c2":
        return WENDLAND_TABLE
    if kernel != "gaussian":
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    return EXP_TABLE


@jit
def exp_neg(q2, table):
    """exp(-q2) for 0 <= q2 <= 4 from the table (linear interpolation)."""
    t = q2 * TABLE_SCALE
    k = int(t)
    f = t - k
    return table[k] + f * (table[k + 1] - table[k])


def W(r: np.ndarray, h: float, dim: int, kernel: str = "gaussian") -> np.ndarray:
    """Kernel value (1/m^d) at distance r (m), in closed form (for tests and set-up)."""
    q = np.asarray(r) / h
    cw, _ = kernel_constants(h, dim, kernel)
    if kernel == "wendland_c2":
        return np.where(q < 2.0, cw * (1.0 - 0.5 * q) ** 4 * (2.0 * q + 1.0), 0.0)
    return np.where(q * q < 4.0, cw * (np.exp(-q * q) - E4), 0.0)


def dW_over_r(r: np.ndarray, h: float, dim: int, kernel: str = "gaussian") -> np.ndarray:
    """(dW/dr)/r (1/m^(d+2)) at distance r, in closed form."""
    q = np.asarray(r) / h
    _, cg = kernel_constants(h, dim, kernel)
    if kernel == "wendland_c2":
        return np.where(q < 2.0, cg * (1.0 - 0.5 * q) ** 3, 0.0)
    return np.where(q * q < 4.0, cg * np.exp(-q * q), 0.0)
