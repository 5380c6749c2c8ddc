"""Tait equation of state (SPEC P5): ``p = B ((rho/rho_0)^gamma - 1)``, gamma = 7,
``B = c_s^2 rho_0 / gamma``. Negative pressures are not clamped. Hydrostatic density at
depth d under gravity g: ``rho = rho_0 (1 + rho_0 g d / B)^(1/gamma)`` (REFERENCES.md).

The one place of the law, forward and inverse: the compiled :func:`tait_pressure` and
:func:`tait_density` are what every kernel calls (the fluid's pressures, the wall ghosts'
and the sphere ghosts' densities); the NumPy functions serve set-up and tests."""
from __future__ import annotations

import numpy as np

from ._numba import jit, jit_inline

GAMMA = 7.0


def tait_B(c_s: float, rho0: float) -> float:
    """Stiffness B (Pa) for sound speed c_s (m/s) and reference density rho0 (kg/m^3)."""
    return c_s * c_s * rho0 / GAMMA


@jit_inline
def tait_pressure(rho, rho0, B):
    """Pressure (Pa) at density rho (kg/m^3); (rho/rho0)^7 by multiplications."""
    x = rho / rho0
    x2 = x * x
    return B * (x2 * x2 * x2 * x - 1.0)


def hydrostatic_density(depth: np.ndarray, rho0: float, B: float, g: float) -> np.ndarray:
    """Density (kg/m^3) that gives p = rho0 g depth with the Tait law."""
    return rho0 * (1.0 + rho0 * g * np.asarray(depth) / B) ** (1.0 / GAMMA)


@jit_inline
def tait_density(p, rho0, inv_B, fallback):
    """Inverse law in a kernel: the density (kg/m^3) at pressure p (Pa), ``inv_B`` = 1/B
    (1/Pa; a multiplication: a division with its zero check measured 6x slower in the
    wall-ghost loop); ``fallback`` where p <= -B has no density (the ghost keeps its
    parent's)."""
    ratio = 1.0 + p * inv_B
    return rho0 * ratio ** (1.0 / 7.0) if ratio > 0.0 else fallback


def density_from_pressure(p: np.ndarray, rho0: float, B: float) -> np.ndarray:
    """Inverse Tait law (NumPy)."""
    return rho0 * (1.0 + np.asarray(p) / B) ** (1.0 / GAMMA)
