"""Run a scene: choose the step, drive the DEM backend, write output frames.

The loop advances one output interval at a time (the backend runs the substeps inside its
own compiled loop), writes a frame, and re-checks the step against the closing speeds met
in contacts (:func:`coupler.dem.timestep.check_observed`).
"""
from __future__ import annotations

import math
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from .dem import make_backend
from .dem.backend import DEMBackend, SphereState
from .dem.timestep import StepChoice, check_observed, choose_step
from .output import RunWriter
from .scene import Scene


@dataclass(frozen=True)
class RunResult:
    """What a run did: output file (None if output was off), steps taken, the final step
    choice, wall-clock seconds, the final sphere state, and this process's MPI rank."""

    output: Path | None
    steps: int
    step: StepChoice
    wall_seconds: float
    final: SphereState
    messages: tuple[str, ...]
    rank: int = 0
    coupled: object = None  # the CoupledStepper of a coupled run (fluid state, timers)


def _toml_text(raw: dict) -> str:
    """The scene as run, for the output file (a faithful dump of plain TOML values)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f'"{k}" = {value(x)}' for k, x in v.items()) + "}"
        raise TypeError(type(v))
    text = "\n".join(f'"{k}" = {value(v)}' for k, v in raw.items()) + "\n"
    tomllib.loads(text)  # it must read back
    return text


def liggghts_paths(scene: Scene, out_dir: str | Path | None) -> tuple[Path, Path]:
    """Where a liggghts run keeps its log and rendered deck (beside the output)."""
    directory = Path(out_dir) if out_dir is not None else Path(scene.output.directory)
    stem = scene.output.name or scene.name
    return directory / f"{stem}.liggghts.log", directory / f"{stem}.liggghts.in"


def _output_path(scene: Scene, out_dir) -> Path:
    directory = Path(out_dir) if out_dir is not None else Path(scene.output.directory)
    return directory / f"{scene.output.name or scene.name}.h5"


def run_scene(scene: Scene, out_dir: str | Path | None = None, backend_name: str | None = None,
              progress: bool | None = None, log=print, comm=None) -> RunResult:
    """Run ``scene`` to its end time; returns a :class:`RunResult`.

    out_dir overrides ``output.directory``; backend_name overrides ``dem.backend``;
    progress: True/False forces the progress bar on/off, None shows it on a terminal only;
    comm: mpi4py communicator for LIGGGHTS. Under MPI only rank 0 writes and prints."""
    if scene.fluid is not None and scene.spheres.count:
        return run_coupled(scene, out_dir, backend_name, progress, log, comm)
    if scene.fluid is not None:
        return run_fluid(scene, out_dir, progress, log)
    return run_dem(scene, out_dir, backend_name, progress, log, comm)


def run_fluid(scene: Scene, out_dir, progress, log) -> "FluidRunResult":
    """Run an SPH-only scene (see :class:`sph.solver.FluidSolver`)."""
    from sph.solver import FluidSolver
    solver = FluidSolver(scene)
    writer = None
    path = None

    def fields():
        return {"position": solver.x, "velocity": solver.v, "density": solver.rho, "pressure": solver.pressure(),
                "kinetic_energy": solver.kinetic_energy(), "dt": solver.last_dt}
    if scene.output.enabled:
        path = _output_path(scene, out_dir)
        attrs = {"scene": scene.name, "dimension": scene.dimension, "backend": "sph", "source": scene.source,
                 "effects": ",".join(scene.plan.effects), "h": scene.fluid.h, "c_s": scene.fluid.c_s}
        writer = RunWriter(path, attrs, _toml_text(scene.raw), fluid_mass=solver.m)
        writer.write(0.0, fluid=fields())
    t_end = scene.numerics.t_end
    interval = scene.output_interval
    frames = max(1, math.ceil(t_end / interval - 1e-9))
    start = time.perf_counter()
    bar = tqdm(total=frames, unit="frame", disable=(None if progress is None else not progress), desc=scene.name,
               leave=False)
    try:
        for k in range(frames):
            solver.advance_to(min(t_end, (k + 1) * interval))
            if writer is not None:
                writer.write(solver.time, fluid=fields())
            bar.update(1)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    return FluidRunResult(output=path, steps=solver.steps, wall_seconds=time.perf_counter() - start,
                          particles=solver.n, last_dt=solver.last_dt, solver=solver)


@dataclass(frozen=True)
class FluidRunResult:
    """What an SPH run did: output file, steps, wall-clock seconds, particles, the last
    step size (s), and the solver in its final state."""

    output: Path | None
    steps: int
    wall_seconds: float
    particles: int
    last_dt: float
    solver: object
    rank: int = 0


def run_dem(scene: Scene, out_dir, backend_name, progress, log, comm) -> RunResult:
    """Run a DEM-only scene on a backend."""
    name = backend_name or scene.dem.backend
    choice = choose_step(scene)
    log_path, deck_path = liggghts_paths(scene, out_dir)
    if name == "liggghts":
        log_path.parent.mkdir(parents=True, exist_ok=True)
    backend: DEMBackend = make_backend(name, scene, dt=choice.dt, log_path=log_path, deck_path=deck_path, comm=comm)
    rank = getattr(backend, "rank", 0)
    if rank != 0:
        def log(*_a, **_k):
            return None
    messages = [choice.message] if choice.message else []
    for m in messages:
        log(m)
    writer = None
    path = None
    # state() and contact_stats() gather over all ranks (collective): every rank calls them
    st = backend.state()
    stats = backend.contact_stats()
    if scene.output.enabled and rank == 0:
        path = _output_path(scene, out_dir)
        attrs = {"scene": scene.name, "dimension": scene.dimension, "backend": name, "dt": choice.dt,
                 "source": scene.source, "effects": ",".join(scene.plan.effects)}
        writer = RunWriter(path, attrs, _toml_text(scene.raw), spheres=st)
        writer.write(st.time, spheres=st, stats=stats)
    t_end = scene.numerics.t_end
    interval = scene.output_interval
    frames = max(1, math.ceil(t_end / interval - 1e-9))
    steps = 0
    start = time.perf_counter()
    bar = tqdm(total=frames, unit="frame", disable=(rank != 0 or (None if progress is None else not progress)),
               desc=scene.name, leave=False)
    try:
        for k in range(frames):
            span = min(interval, t_end - backend.time)
            if span <= 0:
                break
            nsub = max(1, math.ceil(span / choice.dt - 1e-9))
            backend.advance(span, nsub)
            steps += nsub
            stats = backend.contact_stats()
            st = backend.state()
            if writer is not None:
                writer.write(st.time, spheres=st, stats=stats)
            new = check_observed(choice, stats.max_closing_speed, scene)
            if new is not choice:
                if new.message:
                    messages.append(new.message)
                    log(new.message)
                choice = new
            backend.reset_extremes()
            bar.update(1)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - start
    final = backend.state()
    backend.close()
    return RunResult(output=path, steps=steps, step=choice, wall_seconds=wall, final=final,
                     messages=tuple(messages), rank=rank)


def run_coupled(scene: Scene, out_dir, backend_name, progress, log, comm) -> RunResult:
    """Run a scene with fluid and spheres (see :mod:`coupler.coupling.stepper`). Under MPI
    the DEM is decomposed by LIGGGHTS; every rank steps the whole fluid (issue 6 will split
    it) and rank 0 writes."""
    from .coupling.stepper import CoupledStepper
    name = backend_name or scene.dem.backend
    choice = choose_step(scene)
    log_path, deck_path = liggghts_paths(scene, out_dir)
    if name == "liggghts":
        log_path.parent.mkdir(parents=True, exist_ok=True)
    backend: DEMBackend = make_backend(name, scene, dt=choice.dt, log_path=log_path, deck_path=deck_path, comm=comm)
    rank = getattr(backend, "rank", 0)
    if rank != 0:
        def log(*_a, **_k):
            return None
    messages = [choice.message] if choice.message else []
    for m in messages:
        log(m)
    stepper = CoupledStepper(scene, backend, choice.dt)
    fl = stepper.fluid

    def fluid_fields():
        return {"position": fl.x, "velocity": fl.v, "density": fl.rho, "pressure": fl.pressure(),
                "kinetic_energy": fl.kinetic_energy(), "dt": fl.last_dt}
    writer = None
    path = None
    st = backend.state()
    stats = backend.contact_stats()
    if scene.output.enabled and rank == 0:
        path = _output_path(scene, out_dir)
        attrs = {"scene": scene.name, "dimension": scene.dimension, "backend": name, "dt": choice.dt,
                 "source": scene.source, "effects": ",".join(scene.plan.effects), "h": scene.fluid.h,
                 "c_s": scene.fluid.c_s, "coupling_mode": scene.coupling.mode}
        writer = RunWriter(path, attrs, _toml_text(scene.raw), spheres=st, fluid_mass=fl.m)
        writer.write(0.0, spheres=st, stats=stats, fluid=fluid_fields())
    t_end = scene.numerics.t_end
    interval = scene.output_interval
    frames = max(1, math.ceil(t_end / interval - 1e-9))
    start = time.perf_counter()
    bar = tqdm(total=frames, unit="frame", disable=(rank != 0 or (None if progress is None else not progress)),
               desc=scene.name, leave=False)
    try:
        for k in range(frames):
            stepper.advance_to(min(t_end, (k + 1) * interval))
            stats = backend.contact_stats()
            st = backend.state()
            if writer is not None:
                writer.write(st.time, spheres=st, stats=stats, fluid=fluid_fields())
            new = check_observed(choice, stats.max_closing_speed, scene)
            if new is not choice:
                if new.message:
                    messages.append(new.message)
                    log(new.message)
                choice = new
                stepper.dem_dt = choice.dt
            backend.reset_extremes()
            bar.update(1)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - start
    final = backend.state()
    backend.close()
    return RunResult(output=path, steps=stepper.steps, step=choice, wall_seconds=wall, final=final,
                     messages=tuple(messages), rank=rank, coupled=stepper)
