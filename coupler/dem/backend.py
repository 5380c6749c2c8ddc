"""The DEM backend interface: what the coupler (and the runner) drive.

Spheres are known by id, 1..N in scene order (the LIGGGHTS atom ids). A backend owns the
sphere state and the contact history; the driver only:

1. sets an external force and torque per sphere (``set_external``), held constant until
   set again (the fluid load of one SPH step, in the coupled runs);
2. advances by a time span in N equal substeps (``advance``);
3. reads the sphere state ordered by id (``state``) and contact statistics.

The first substep of every ``advance`` sees the external load set last (no stale
half-kick). Units are SI: N, N m, m, m/s, rad/s, kg.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SphereState:
    """Sphere state at ``time`` (s), every array ordered by ``ids``.

    position, velocity, omega, force (N,3): m, m/s, rad/s, N (force: the total of contacts,
    external load and gravity at the last force evaluation); radius (m), mass (kg), moment
    of inertia (kg m^2): (N,). orientation (N, 4): unit quaternions (s, x, y, z) from the
    start, where the backend keeps one (native; None on LIGGGHTS). Fixed spheres have zero
    velocity."""

    time: float
    ids: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    force: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    orientation: np.ndarray | None = None

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy (J; J/m in 2D)."""
        return float(0.5 * np.sum(self.mass * np.sum(self.velocity ** 2, axis=1))
                     + 0.5 * np.sum(self.inertia * np.sum(self.omega ** 2, axis=1)))


@dataclass(frozen=True)
class ContactStats:
    """Contacts at the last force evaluation, and extremes since ``reset_extremes``.

    n_pairs, n_walls: sphere-sphere and sphere-wall contacts; max_overlap_ratio:
    max delta / R*; max_closing_speed (m/s): the fastest approach seen in a contact;
    elastic_energy (J): stored in the contacts at the last evaluation."""

    n_pairs: int
    n_walls: int
    max_overlap_ratio: float
    max_closing_speed: float
    elastic_energy: float


def check_advance(span: float, substeps: int) -> float:
    """The substep dt (s) of ``advance(span, substeps)``; ValueError for a non-positive
    span or count."""
    if substeps <= 0 or not span > 0.0:
        raise ValueError(f"advance needs span > 0 and substeps > 0 (got {span}, {substeps})")
    return span / substeps


class DEMBackend(ABC):
    """One DEM engine behind the interface the coupler drives (see module doc)."""

    name: str = "abstract"

    @property
    @abstractmethod
    def count(self) -> int:
        """Number of spheres."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Simulated time (s)."""

    def set_external(self, force: np.ndarray, torque: np.ndarray | None = None) -> None:
        """External force (N) and torque (N m) on each sphere, (N, 3) in id order; held
        until set again. Backends keep them in ``f_ext`` and ``t_ext``."""
        self.f_ext[:, :] = force
        self.t_ext[:, :] = 0.0 if torque is None else torque

    @abstractmethod
    def advance(self, span: float, substeps: int) -> None:
        """Advance by ``span`` seconds in ``substeps`` equal steps (see :func:`check_advance`)."""

    @abstractmethod
    def state(self) -> SphereState:
        """Sphere state ordered by id (copies)."""

    @abstractmethod
    def contact_stats(self) -> ContactStats:
        """Contact statistics (see :class:`ContactStats`)."""

    def reset_extremes(self) -> None:
        """Restart the max overlap and max closing speed records."""

    def counters(self) -> dict[str, int]:
        """How often each effect's code ran (for tests and reports); empty if unknown."""
        return {}

    def close(self) -> None:
        """Release the engine."""

    def __enter__(self) -> "DEMBackend":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
