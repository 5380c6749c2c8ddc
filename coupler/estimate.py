"""A run's size before it starts: its steps and wall time, from the plan.

``coupler run`` prints this estimate and refuses a run above ``numerics.max_steps`` (exit 2,
naming the key that makes the step short), so that a scene whose steps would take days
never starts without a word.

- DEM steps: ``t_end / dt``, dt as :func:`coupler.dem.timestep.choose_step` picks it (the
  run may reduce it further when it meets faster contacts).
- SPH steps: ``t_end / dt``, dt the (P6) step at the start, ``beta_s min(h / max(u, c_s),
  sqrt(h / a))``, a the larger of gravity and the repulsion law's full force per particle
  mass (``sph.wall_repulsion_force`` / m, when wall or pair repulsion is on), capped in a
  coupled run by the MLJ stiffness bound and, synchronous, by the DEM step.
- Wall time at this project's measured rates (README, 2 cores): 0.2 us a sphere-step on
  the DEM (plus 0.2 us a step), 0.25 us a particle-step in the SPH (plus 100 us of Python a
  step), 2 ms a frame written; start-up (imports, Numba's cache) is not counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scene import Scene

SECONDS_PER_SPHERE_STEP = 0.2e-6
SECONDS_PER_PARTICLE_STEP = 0.25e-6
SECONDS_PER_FLUID_STEP = 100e-6
SECONDS_PER_DEM_STEP = 0.2e-6
SECONDS_PER_FRAME = 2e-3  # a frame written (HDF5, XDMF) and checkpointed


@dataclass(frozen=True)
class RunEstimate:
    """Steps (float: a count may exceed any integer) and step sizes (s) of the DEM and the
    fluid (0 steps where the scene has none), the key that limits the shorter step, and the
    estimated wall time (s)."""

    dem_steps: float
    dem_dt: float
    sph_steps: float
    sph_dt: float
    limited_by: str
    why: str
    wall_seconds: float

    @property
    def steps(self) -> float:
        return max(self.dem_steps, self.sph_steps)

    def describe(self) -> str:
        parts = []
        if self.dem_steps:
            parts.append(f"{self.dem_steps:.3g} DEM steps of {self.dem_dt:.3g} s")
        if self.sph_steps:
            parts.append(f"{self.sph_steps:.3g} SPH steps of {self.sph_dt:.3g} s (at the start)")
        return f"plan: about {' and '.join(parts)}; about {duration_text(self.wall_seconds)} of wall time (estimate)"


def duration_text(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "forever"
    for unit, scale in (("years", 3.156e7), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds:.2g} s"


def _sph_step(scene: Scene) -> tuple[float, str, str]:
    """The fluid's (P6) step at the start (s), the key that limits it, and why."""
    from sph.timestep import p6_step
    fl, plan = scene.fluid, scene.plan
    raw_sph = scene.raw.get("sph", {}) if isinstance(scene.raw.get("sph"), dict) else {}
    u = float(np.sqrt((fl.velocity ** 2).sum(axis=1)).max()) if fl.count else 0.0
    g = float(np.linalg.norm(scene.gravity)) if plan.has("gravity") else 0.0
    m = float(fl.mass.min()) if fl.count else 1.0
    repulsion = plan.has("wall_repulsion") or fl.pair_d0 > 0
    a_rep = fl.wall_k / m if repulsion else 0.0
    dt = p6_step(fl.h, fl.c_s, fl.beta_s, u, max(g, a_rep))
    sound = fl.beta_s * fl.h / max(u, fl.c_s)
    if dt >= sound * (1 - 1e-12):
        if u > fl.c_s:
            return dt, "fluid", f"the initial fluid speed {u:.3g} m/s exceeds c_s = {fl.c_s:.3g} m/s"
        key = "sph.c_s" if "c_s" in raw_sph else "sph.u_ref"
        return dt, key, f"the sound speed c_s = {fl.c_s:.3g} m/s: (P6) h / c_s"
    if a_rep >= g:
        given = "wall_repulsion_force" in raw_sph
        return dt, "sph.wall_repulsion_force", (
            f"the repulsion law's force k = {fl.wall_k:.3g} N{' (default 10 rho0 u_ref^2 s^(d-1))' if not given else ''}"
            f" on a particle of {m:.3g} kg: (P6) sqrt(h m / k)")
    return dt, "gravity.vector", f"gravity {g:.3g} m/s^2: (P6) sqrt(h / g)"


def estimate(scene: Scene, backend: str | None = None) -> RunEstimate:
    """The plan's steps and wall time (see module doc); raises what
    :func:`~coupler.dem.timestep.choose_step` raises for a step it refuses."""
    t_end = scene.numerics.t_end
    n_spheres = scene.spheres.count
    n_fluid = scene.fluid.count if scene.fluid is not None else 0
    dem_dt = sph_dt = math.inf
    limited_by, why = "numerics.max_steps", ""
    if n_spheres:
        from .dem.timestep import choose_step
        choice = choose_step(scene)
        dem_dt = choice.dt
        limited_by = "numerics.dt" if choice.source == "fixed" else "numerics.max_steps"
        if choice.source == "fixed":
            why = f"the fixed step numerics.dt = {dem_dt:.3g} s"
        elif math.isfinite(choice.t_contact):
            why = (f"the DEM step ({choice.source}: a contact of {choice.t_contact:.3g} s at {choice.v_close:.3g} m/s "
                   f"in {choice.steps_per_contact:.0f} steps)")
        else:
            why = "the DEM step ((P10), at most t_end / 10)"
    if n_fluid:
        sph_dt, key, reason = _sph_step(scene)
        if n_spheres:
            from .coupling.stepper import CoupledStepper
            mlj = CoupledStepper.mlj_step(scene)
            if mlj < sph_dt:
                sph_dt, key, reason = mlj, "coupling.k", f"the MLJ stiffness bound beta_s sqrt(m / kappa) = {mlj:.3g} s"
            if scene.coupling.mode == "synchronous":
                sph_dt = min(sph_dt, dem_dt)
        if sph_dt < dem_dt:
            limited_by, why = key, reason
    sph_steps = t_end / sph_dt if n_fluid else 0.0
    dem_steps = max(t_end / dem_dt, sph_steps) if n_spheres else 0.0
    frames = t_end / scene.output_interval
    wall = (dem_steps * (n_spheres * SECONDS_PER_SPHERE_STEP + SECONDS_PER_DEM_STEP)
            + sph_steps * (n_fluid * SECONDS_PER_PARTICLE_STEP + SECONDS_PER_FLUID_STEP) + frames * SECONDS_PER_FRAME)
    return RunEstimate(dem_steps, dem_dt, sph_steps, sph_dt, limited_by, why, wall)


def step_problems(scene: Scene, est: RunEstimate) -> list[tuple[str, str]]:
    """The run's steps above ``numerics.max_steps``, as a problem naming what limits the step."""
    limit = scene.numerics.max_steps
    if est.steps <= limit:
        return []
    dt = min(est.dem_dt, est.sph_dt)
    return [(est.limited_by, f"the run needs about {est.steps:.3g} steps (t_end = {scene.numerics.t_end:g} s at "
                             f"{dt:.3g} s a step, set by {est.why}), more than numerics.max_steps = {limit:g} "
                             f"(about {duration_text(est.wall_seconds)} of wall time): shorten numerics.t_end, "
                             f"or raise numerics.max_steps if this is meant")]
