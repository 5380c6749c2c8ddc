"""What the fluid solver takes: its own parameters and arrays, nothing of a scene.

:class:`SPHParams` holds the SPH settings and the effect switches (SI units);
:class:`FluidState` the particles. The coupler builds both from a validated scene
(``coupler.scene.fluid_setup``); a script can build them by hand
(``tests/sph/test_standalone.py`` does, with the coupler absent).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SPHParams:
    """SPH settings (SI units) and which effects run.

    dim: 2 or 3 (2D: z = 0, unit depth). h: smoothing length (m); rho0 (kg/m^3); c_s: sound
    speed (m/s); B: Tait stiffness (Pa); alpha, beta: artificial viscosity (SPEC P3); beta_s:
    step factor of (P6). Walls: ``wall_points``, ``wall_normals`` (W, 3), unit normals into
    the fluid; ``wall_k`` (N; N/m in 2D) and ``wall_d0`` (m): the plane repulsion law.
    ``ghost_hydrostatic``: wall ghosts' pressure with the hydrostatic correction;
    ``no_slip``: wall ghosts reverse the whole velocity. ``pair_d0``: the near-coincident
    fluid-pair repulsion range (m; 0 off). ``gravity`` (m/s^2, (3,)): zero when the body
    force is off. Switches: ``artificial_viscosity``, ``wall_ghosts``, ``wall_repulsion``."""

    dim: int
    h: float
    rho0: float
    c_s: float
    B: float
    alpha: float = 0.0
    beta: float = 0.0
    beta_s: float = 0.25
    artificial_viscosity: bool = False
    wall_ghosts: bool = False
    wall_repulsion: bool = False
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    wall_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    wall_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    wall_k: float = 0.0
    wall_d0: float = 0.0
    ghost_hydrostatic: bool = True
    no_slip: bool = False
    pair_d0: float = 0.0

    def __post_init__(self) -> None:
        if self.dim not in (2, 3):
            raise ValueError(f"SPHParams.dim must be 2 or 3, got {self.dim}")
        for name in ("h", "rho0", "c_s", "B", "beta_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"SPHParams.{name} must be positive and finite, got {value}")
        if not 0.0 <= self.pair_d0 < 2.0 * self.h:
            raise ValueError(f"SPHParams.pair_d0 must lie in [0, 2h) = [0, {2.0 * self.h:g}) m, got {self.pair_d0}")
        walls_p = np.asarray(self.wall_points, dtype=float).reshape(-1, 3)
        walls_n = np.asarray(self.wall_normals, dtype=float).reshape(-1, 3)
        if walls_p.shape != walls_n.shape:
            raise ValueError(f"SPHParams: {walls_p.shape[0]} wall points but {walls_n.shape[0]} wall normals")
        object.__setattr__(self, "wall_points", np.ascontiguousarray(walls_p))
        object.__setattr__(self, "wall_normals", np.ascontiguousarray(walls_n))
        object.__setattr__(self, "gravity", np.asarray(self.gravity, dtype=float).reshape(3).copy())


@dataclass(frozen=True)
class FluidState:
    """The particles at the start: position, velocity (N, 3) (m, m/s; z = 0 in 2D), density
    (N,) kg/m^3, mass (N,) kg (kg/m in 2D)."""

    position: np.ndarray
    velocity: np.ndarray
    density: np.ndarray
    mass: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.density)[0]
        for name, shape in (("position", (n, 3)), ("velocity", (n, 3)), ("mass", (n,))):
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"FluidState.{name} has shape {np.shape(getattr(self, name))}, expected {shape}")

    @property
    def count(self) -> int:
        return int(np.shape(self.density)[0])
