"""Head-on impacts, measured: the experiment behind the validation tests and the collision study.

Two equal spheres (or a sphere and a rigid plane) meet at closing speed v with no gravity.
The overlap is sampled every step from the positions; contact start and end are found by
linear interpolation of the overlap between steps (so the contact time is not quantised by
dt), the peak overlap and force are the largest sampled values, the rebound speed is the
separation speed after the contact. The force history is the backend's contact force at
each step (velocity Verlet: evaluated at the step's end positions); for the undamped
predictor-corrector, whose last evaluation is at the midpoint, it is the law applied to the
sampled overlap.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..scene import build_scene
from .contact_theory import effective_modulus, hertz_contact_time, hertz_delta_max, hertz_force_max
from .contact_theory import linear_contact_time
from .native.backend import NativeDEM
from .properties import sphere_mass


@dataclass(frozen=True)
class Impact:
    """An impact set-up (SI): material, radius, closing speed, law, integrator, dimension."""

    E: float
    nu: float
    density: float
    radius: float
    speed: float
    law: str = "hertz"
    stiffness: float | None = None
    restitution: float | None = None
    integrator: str = "verlet"
    dim: int = 3
    wall: bool = False
    damping_model: str = "calibrated"
    clamp: bool = True
    force_velocity: str = "predicted"

    @property
    def mass(self) -> float:
        return float(sphere_mass(np.array([self.radius]), np.array([self.density]), self.dim)[0])

    @property
    def m_star(self) -> float:
        return self.mass if self.wall else self.mass / 2.0

    @property
    def R_star(self) -> float:
        return self.radius if self.wall else self.radius / 2.0

    @property
    def E_star(self) -> float:
        return effective_modulus(self.E, self.nu) if self.wall else effective_modulus(self.E, self.nu, self.E, self.nu)

    def theory(self) -> dict[str, float]:
        """Closed-form delta_max (m), t_contact (s), F_max (N) of the undamped impact."""
        if self.law == "hertz":
            a = (self.m_star, self.R_star, self.E_star, self.speed)
            return {"delta_max": hertz_delta_max(*a), "t_contact": hertz_contact_time(*a), "F_max": hertz_force_max(*a)}
        c = self.stiffness
        d = self.speed * math.sqrt(self.m_star / c)
        return {"delta_max": d, "t_contact": linear_contact_time(self.m_star, c), "F_max": c * d}

    def scene(self, dt: float, unresolved: str = "warn"):
        """A validated two-body scene of this impact with a fixed step dt."""
        r, v, dim = self.radius, self.speed, self.dim
        gap = self.gap
        mat = {"density": self.density, "E": self.E, "nu": self.nu}
        if self.stiffness is not None:
            mat["stiffness"] = self.stiffness
        if self.restitution is not None:
            mat["restitution"] = self.restitution
        effects = [self.law]
        if self.restitution is not None:
            effects.append("damping")
        zero = [0.0] * dim

        def vec(x):
            out = list(zero)
            out[0] = x
            return out
        if self.wall:
            spheres = [{"material": "m", "radius": r, "position": vec(r + gap), "velocity": vec(-v)}]
            walls = [{"point": list(zero), "normal": vec(1.0)}]
            effects.append("walls")
        else:
            spheres = [{"material": "m", "radius": r, "position": vec(-r - gap / 2), "velocity": vec(v / 2)},
                       {"material": "m", "radius": r, "position": vec(r + gap / 2), "velocity": vec(-v / 2)}]
            walls = []
        span = 20.0 * r
        raw = {"name": "impact", "dimension": dim, "effects": effects,
               "domain": {"lo": [-span] * dim, "hi": [span] * dim},
               "materials": {"m": mat}, "spheres": spheres, "walls": walls,
               "dem": {"integrator": self.integrator, "damping_model": self.damping_model,
                       "clamp_normal_force": self.clamp, "force_velocity": self.force_velocity},
               "numerics": {"t_end": 1.0, "dt": dt, "unresolved": unresolved}}
        return build_scene(raw, source="impact")

    @property
    def gap(self) -> float:
        """Initial surface gap (m): a quarter of a contact duration of approach."""
        return 0.25 * self.speed * self.theory()["t_contact"]

    def approach_time(self) -> float:
        """Time (s) before the surfaces touch."""
        return self.gap / self.speed


@dataclass(frozen=True)
class ImpactResult:
    """Measured impact: peak overlap (m), contact time (s), peak force (N), rebound speed
    (m/s) and restitution; the sampled times (s), overlaps (m) and contact forces (N) of every
    step; and the wall-clock seconds of the whole run advanced in one call."""

    delta_max: float
    t_contact: float
    F_max: float
    rebound_speed: float
    restitution: float
    times: np.ndarray
    overlap: np.ndarray
    force: np.ndarray
    wall_seconds: float


def _overlap_and_force(b, imp: Impact) -> tuple[float, float]:
    st = b.state()
    if imp.wall:
        return imp.radius - st.position[0, 0], -(st.force[0, 0])  # force on the sphere along +x is the push
    gap = st.position[1, 0] - st.position[0, 0]
    return 2.0 * imp.radius - gap, st.force[1, 0]


def _law_force(imp: Impact, overlap: np.ndarray) -> np.ndarray:
    d = np.maximum(overlap, 0.0)
    if imp.law == "hertz":
        return 4.0 / 3.0 * imp.E_star * np.sqrt(imp.R_star) * d ** 1.5
    return imp.stiffness * d


def _crossing(t0, d0, t1, d1) -> float:
    return t0 + (t1 - t0) * (0.0 - d0) / (d1 - d0)


def _backend(name: str, scene, dt: float):
    if name == "native":
        return NativeDEM(scene)
    from . import make_backend
    return make_backend(name, scene, dt=dt)


def run_impact(imp: Impact, dt: float, time_it: bool = False, backend: str = "native") -> ImpactResult:
    """Simulate the impact at step dt on a backend ("native", "liggghts") and measure it."""
    t_c = imp.theory()["t_contact"]
    t_total = imp.approach_time() + 1.6 * t_c
    nsteps = int(math.ceil(t_total / dt))
    b = _backend(backend, imp.scene(dt), dt)
    times = np.empty(nsteps + 1)
    ov = np.empty(nsteps + 1)
    fo = np.empty(nsteps + 1)
    times[0] = 0.0
    ov[0], fo[0] = _overlap_and_force(b, imp)
    for k in range(1, nsteps + 1):
        b.advance(dt, 1)
        times[k] = b.time
        ov[k], fo[k] = _overlap_and_force(b, imp)
    if imp.wall:
        fo = np.where(ov > 0, np.abs(fo), 0.0)
    if imp.restitution is None and imp.integrator != "verlet":
        # the predictor-corrector's last force evaluation is at the step's midpoint: take the
        # contact force of the configuration at t_n from the (undamped) law instead
        fo = _law_force(imp, ov)
    inside = np.where(ov > 0)[0]
    if len(inside) == 0:
        raise RuntimeError("the bodies never touched")
    a, z = inside[0], inside[-1]
    t_start = _crossing(times[a - 1], ov[a - 1], times[a], ov[a])
    t_end = _crossing(times[z], ov[z], times[z + 1], ov[z + 1]) if z + 1 <= nsteps else times[z]
    st = b.state()
    rebound = abs(st.velocity[0, 0]) if imp.wall else st.velocity[1, 0] - st.velocity[0, 0]
    b.close()
    wall = 0.0
    if time_it:
        bt = _backend(backend, imp.scene(dt), dt)
        t0 = time.perf_counter()
        bt.advance(nsteps * dt, nsteps)
        wall = time.perf_counter() - t0
        bt.close()
    return ImpactResult(delta_max=float(ov.max()), t_contact=float(t_end - t_start), F_max=float(fo.max()),
                        rebound_speed=float(rebound), restitution=float(rebound / imp.speed), times=times,
                        overlap=ov, force=fo, wall_seconds=wall)
