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

import numpy as np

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


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) or SIGTERM stopped a run after its last frame; ``checkpoint`` is the
    file it left (None without checkpoints, ``why_not`` saying why)."""

    def __init__(self, t: float, checkpoint: Path | None, why_not: str = ""):
        super().__init__(f"interrupted at t = {t:g} s")
        self.time, self.checkpoint, self.why_not = t, checkpoint, why_not


#: set when HDF5 was left holding a file it could not flush (a full disk): its exit-time
#: clean-up would then crash the process, so the command ends with os._exit (coupler.cli)
HDF5_UNCLEAN = False


class _GuardedWriter:
    """The run's :class:`RunWriter` behind a full-disk guard (issue 15).

    Before each frame the free space of the output's file system is compared with what the
    frame can take (a new chunk of every time series, the XDMF rewritten beside the file);
    short of it, nothing is written and :class:`NoSpaceError` stops the run with the file
    closed cleanly. A write that still fails with ENOSPC (another process filled the disk)
    is undone: the frame is cut from every series, so HDF5 has nothing pending, and the file
    closed; only if HDF5 cannot close it is :data:`HDF5_UNCLEAN` set. Frames after the last
    checkpoint are dropped by ``--resume`` anyway, so no frame of the output is lost that the
    checkpoint does not hold."""

    MARGIN = 1 << 20  # bytes kept free beyond the estimate (HDF5 metadata, the log)

    def __init__(self, writer: RunWriter):
        self.w = writer
        self.path = writer.path
        self.file = writer.file
        self.sphere_series = writer.sphere_series
        self._series = None  # (dataset, rows a chunk, bytes a chunk) of every time series

    def _need(self) -> float:
        """Bytes the next frame can take: a new chunk of each series whose last chunk is
        full (HDF5 allocates whole chunks), the XDMF file rewritten beside the old one."""
        if self._series is None:
            import h5py
            found = []

            def visit(_name, obj):
                if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None:
                    chunk = obj.chunks if obj.chunks else (1,) + obj.shape[1:]
                    found.append((obj, chunk[0], int(np.prod(chunk)) * obj.dtype.itemsize))
            self.w.file.visititems(visit)
            self._series = found
        need = sum(size for ds, rows, size in self._series if ds.shape[0] % rows == 0)
        xdmf = self.w.xdmf_path.stat().st_size if self.w.xdmf_path.exists() else 0
        return need + 1.2 * xdmf + 4096 + self.MARGIN

    def write(self, t: float, **frame) -> None:
        from .checkpoint import NoSpaceError, free_bytes, is_no_space
        spheres = frame.get("spheres")
        if spheres is not None and spheres.orientation is None and self.w.sphere_series is not None \
                and "orientation" in self.w.sphere_series.extra:
            # a native run resumed on liggghts, which keeps no orientation: the rest is NaN
            import dataclasses
            frame["spheres"] = dataclasses.replace(spheres, orientation=np.full((spheres.position.shape[0], 4), np.nan))
        frames = len(self.w.times)
        need, free = self._need(), free_bytes(self.path.parent)
        if free < need:
            raise NoSpaceError(f"no space left on device for frame {frames} of {self.path}: it needs about "
                               f"{need / 1e6:.3g} MB, {free / 1e6:.3g} MB are free on {self.path.parent}")
        try:
            self.w.write(t, **frame)
        except (OSError, RuntimeError) as exc:
            if not is_no_space(exc):
                raise
            self._undo(frames)
            raise NoSpaceError(f"no space left on device while writing frame {frames} of {self.path} (the frame "
                               "was dropped, the file closed)") from None

    def _undo(self, frames: int) -> None:
        """Cut the failed frame from every series and close the file (see class doc)."""
        global HDF5_UNCLEAN
        w = self.w
        try:
            for series in (w.sphere_series, w.contact_series, w.fluid_series, w.coupling_series):
                if series is not None:
                    series.truncate(frames)
            w.times = w.times[:frames]
            w.file.flush()
        except Exception:  # noqa: BLE001 - the close below is what matters
            pass
        try:
            w.close()
        except Exception:  # noqa: BLE001
            HDF5_UNCLEAN = True
            w.file = None  # never touch it again
        tmp = w.xdmf_path.with_suffix(".xdmf.tmp")
        try:
            tmp.unlink()
        except OSError:
            pass

    def close(self) -> None:
        global HDF5_UNCLEAN
        if self.w.file is None:
            return
        try:
            self.w.close()
        except Exception as exc:  # noqa: BLE001
            from .checkpoint import is_no_space
            if not is_no_space(exc):
                raise
            HDF5_UNCLEAN = True
            self.w.file = None


def _mpi_lor():
    from mpi4py import MPI
    return MPI.LOR


def checkpoint_backend(groups: dict, attrs: dict) -> str:
    """The DEM backend that wrote a checkpoint: its ``backend`` attribute, or (files written
    before it existed) what its arrays show ("w": native, "omega": liggghts)."""
    if "backend" in attrs:
        return str(attrs["backend"])
    dem = groups.get("dem")
    if dem is None:
        return "sph"
    return "native" if "w" in dem else "liggghts"


class _Checkpoints:
    """Periodic checkpoints of a run's state (see :mod:`coupler.checkpoint`) and the
    SIGINT/SIGTERM guard: a signal sets a flag, the frame loop then saves and stops."""

    def __init__(self, scene: Scene, out_dir, parts: dict, rank: int = 0, comm=None):
        from .checkpoint import checkpoint_path
        directory = Path(out_dir) if out_dir is not None else Path(scene.output.directory)
        self.path = checkpoint_path(directory, scene.output.name or scene.name)
        self.parts = parts  # group name -> object with checkpoint_state()/restore_state()
        self.every = scene.output.checkpoint_every
        # under MPI (comm: the distributed fluid's) every rank takes part (the fluid is
        # gathered), rank 0 writes
        self.comm = comm
        self.rank = rank
        self.scene = scene
        dem = parts.get("dem")
        self.backend = getattr(dem, "name", "native") if dem is not None else "sph"
        self.why_not = ""  # why this run keeps no checkpoints
        if self.every <= 0:
            self.why_not = "output.checkpoint_every = 0"
        elif self.backend == "liggghts" and scene.plan.has("tangential_friction"):
            # LIGGGHTS' tangential contact history is out of reach: such a checkpoint could
            # be resumed on neither backend
            self.why_not = "the liggghts backend cannot save its tangential contact history (tangential_friction)"
        elif not all(hasattr(p, "checkpoint_state") for p in parts.values()):
            self.why_not = "this backend keeps no checkpoints"
        self.enabled = not self.why_not
        self.saved = -1  # frames of the last checkpoint this run wrote (-1: none yet)
        self.cross_backend = ""  # set by resume() when the checkpoint is another backend's
        self.toml = _toml_text(scene.raw)
        self.stop = False
        self._old = {}

    def __enter__(self) -> "_Checkpoints":
        import signal

        def handler(signum, frame):
            if self.stop:  # a second Ctrl-C: stop now
                raise KeyboardInterrupt
            self.stop = True
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, handler)
            except ValueError:  # not the main thread: no guard
                pass
        return self

    def __exit__(self, *exc) -> None:
        import signal
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def save(self, frames: int, choice: StepChoice, force: bool = False) -> Path | None:
        """Save after ``frames`` frames (every ``checkpoint_every``-th, or when forced)."""
        if not self.enabled or (not force and frames % self.every):
            return None
        from .checkpoint import save
        attrs = {"frames": frames, "scene_toml": self.toml, "dt": choice.dt, "t_contact": choice.t_contact,
                 "v_close": choice.v_close, "steps_per_contact": choice.steps_per_contact, "source": choice.source,
                 "backend": self.backend}
        states = {k: p.checkpoint_state() for k, p in self.parts.items()}  # collective under MPI
        if self.rank == 0:
            save(self.path, states, attrs)
        if self.comm is not None:
            self.comm.Barrier()  # the file is complete before any rank goes on (or stops)
        self.saved = frames
        return self.path

    def last_good(self) -> str:
        """Where the last complete checkpoint is (for a message)."""
        if not self.enabled:
            return f"no checkpoint is kept ({self.why_not})"
        if self.saved >= 0:
            return f"the last good checkpoint is {self.path} (frame {self.saved}): continue with --resume {self.path.parent}"
        if self.path.is_file():
            return f"the checkpoint {self.path} is intact: continue with --resume {self.path.parent}"
        return "no checkpoint was written yet"

    def should_stop(self) -> bool:
        """A signal was received (on any rank, under MPI: all stop together)."""
        if self.comm is not None:
            return bool(self.comm.allreduce(self.stop, op=_mpi_lor()))
        return self.stop

    def resume(self, directory) -> tuple[int, StepChoice]:
        """Restore every part from ``directory``'s checkpoint; returns (frames done, step choice)."""
        from .checkpoint import CheckpointError, checkpoint_path, load
        if self.every <= 0:
            raise CheckpointError(f"this run keeps no checkpoints ({self.why_not})")
        groups, attrs = load(checkpoint_path(directory, self.path.name[:-len(".checkpoint.h5")]))
        if attrs.get("scene_toml") != self.toml:
            raise CheckpointError("the scene differs from the one the checkpoint was written by (file or --set "
                                  "overrides changed): resume with the same scene and overrides")
        written_by = checkpoint_backend(groups, attrs)
        tangential = self.scene.plan.has("tangential_friction")
        if "dem" in self.parts and written_by == "liggghts" and tangential:
            raise CheckpointError("this checkpoint was written by the liggghts backend, which cannot save its "
                                  "tangential contact history (tangential_friction): it cannot be resumed on "
                                  "either backend; run the scene again (on --dem native its checkpoints keep "
                                  "the whole history)")
        if self.backend == "liggghts" and tangential:
            raise CheckpointError("the liggghts backend cannot restore a tangential contact history "
                                  "(tangential_friction): resume this scene with --dem native")
        if not self.enabled:
            raise CheckpointError(f"this run keeps no checkpoints ({self.why_not})")
        if "dem" in self.parts and written_by != self.backend:
            self.cross_backend = (f"resuming a {written_by} checkpoint on the {self.backend} backend: the sphere "
                                  f"state (positions, velocities, spins, external load) carries over and the "
                                  f"contact forces are rebuilt from it, so the run agrees with an uninterrupted one "
                                  f"to round-off growth, not bitwise")
        from sph.solver import StateMismatchError
        for k, p in self.parts.items():
            try:
                p.restore_state(groups[k])
            except StateMismatchError as exc:
                raise CheckpointError(str(exc)) from None
        choice = StepChoice(float(attrs["dt"]), float(attrs["t_contact"]), float(attrs["v_close"]),
                            float(attrs["steps_per_contact"]), str(attrs["source"]))
        return int(attrs["frames"]), choice


def run_scene(scene: Scene, out_dir: str | Path | None = None, backend_name: str | None = None,
              progress: bool | None = None, log=print, comm=None, resume: str | Path | None = None) -> RunResult:
    """Run ``scene`` to its end time; returns a :class:`RunResult`.

    out_dir overrides ``output.directory``; backend_name overrides ``dem.backend``;
    progress: True/False forces the progress bar on/off, None shows it on a terminal only;
    comm: mpi4py communicator for LIGGGHTS. Under MPI only rank 0 writes and prints.
    resume: the output directory of an interrupted run, to continue from its checkpoint
    (output is appended to its file). Ctrl-C or SIGTERM saves a checkpoint after the
    current frame and raises :class:`Interrupted`."""
    if resume is not None and out_dir is None:
        out_dir = resume
    if writes_output(scene, backend_name) and mpi_rank() == 0:  # rank 0 holds the output directory for the job
        from .outdir import output_lock
        directory = Path(out_dir) if out_dir is not None else Path(scene.output.directory)
        with output_lock(directory, "--out" if out_dir is not None else "output.directory"):
            return _run_scene(scene, out_dir, backend_name, progress, log, comm, resume)
    return _run_scene(scene, out_dir, backend_name, progress, log, comm, resume)


def _run_scene(scene: Scene, out_dir, backend_name, progress, log, comm, resume) -> RunResult:
    if scene.fluid is not None and scene.spheres.count:
        return run_coupled(scene, out_dir, backend_name, progress, log, comm, resume)
    if scene.fluid is not None:
        return run_fluid(scene, out_dir, progress, log, resume)
    return run_dem(scene, out_dir, backend_name, progress, log, comm, resume)


def writes_output(scene: Scene, backend_name: str | None = None) -> bool:
    """True when a run of ``scene`` writes into its output directory (output, checkpoints,
    or the LIGGGHTS log and deck)."""
    backend = backend_name or scene.dem.backend
    return bool(scene.output.enabled or scene.output.checkpoint_every > 0
                or (backend == "liggghts" and scene.spheres.count))


def mpi_rank() -> int:
    """This process's rank in its MPI job (0 outside mpirun), from the launcher's
    environment, without initialising MPI."""
    import os
    for key in ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"):
        if os.environ.get(key, "").isdigit():
            return int(os.environ[key])
    return 0


class RunStopped(FloatingPointError):
    """A stability guard stopped the run (a non-finite or runaway particle); the message
    says which, where and why, and where the last good state is."""


def outside_counts(scene: Scene, fluid_x=None, sphere_x=None) -> dict[str, int]:
    """Fluid particles and spheres whose centre lies outside the domain box."""
    d = scene.dimension
    lo, hi = scene.lo[:d], scene.hi[:d]
    out = {}
    if fluid_x is not None:
        from sph.kernels import count_outside
        out["fluid particles"] = int(count_outside(fluid_x, fluid_x.shape[0], scene.lo, scene.hi, d))
    if sphere_x is not None:
        x = sphere_x[:, :d]
        out["spheres"] = int(np.count_nonzero(np.any((x < lo) | (x > hi), axis=1)))
    return out


def _frames(scene: Scene, ck: _Checkpoints, done: int, choice: StepChoice, advance, write, recheck, progress,
            rank: int = 0, watch=None, log=print, steps=None) -> StepChoice:
    """The frame loop shared by every run: advance to each output time, write the frame,
    re-check the step, checkpoint; on Ctrl-C/SIGTERM save and raise :class:`Interrupted`.
    ``advance(k)`` reaches frame k + 1's time; ``recheck(choice)`` returns the new choice;
    ``watch()`` counts what has left the domain (reported when it grows, never dropped);
    ``steps()`` the steps taken so far (for the progress lines, :mod:`coupler.progress`).
    A stability guard's error (the state before the failed step kept) is saved as the last
    good state and re-raised as :class:`RunStopped`."""
    from .checkpoint import NoSpaceError
    t_end = scene.numerics.t_end
    interval = scene.output_interval
    frames = max(1, math.ceil(t_end / interval - 1e-9))
    from .progress import Progress, mode_for
    from .runlog import begin
    begin()  # everything that can refuse the run has been checked: its log file opens
    bar = Progress(scene.name, frames, done, mode_for(progress, rank), steps=steps)
    seen: dict[str, int] = {}
    k = done
    try:
        with ck:
            for k in range(done, frames):
                t = advance(k)
                write()
                choice = recheck(choice)
                ck.save(k + 1, choice)
                bar.update(k + 1, t)
                for what, count in (watch() if watch is not None else {}).items():
                    if count > seen.get(what, 0):
                        log(f"t = {t:g} s: {count} {what} outside the domain (kept in the run and counted in "
                            f"the output's 'outside' series)")
                    seen[what] = count
                if ck.should_stop():
                    raise Interrupted(t, ck.save(k + 1, choice, force=True), ck.why_not)
    except NoSpaceError as exc:
        raise NoSpaceError(f"{exc}. Nothing more was written; {ck.last_good()} once there is space") from None
    except FloatingPointError as exc:
        from sph.solver import RunawayError
        if isinstance(exc, RunawayError) and ck.enabled:
            where = f"last good state saved in {ck.save(k, choice, force=True)}"
        elif ck.enabled and ck.path.is_file():
            where = f"last good state: {ck.path} (frame {k})"
        else:
            where = "no checkpoint kept"
        raise RunStopped(f"{exc} [{where}]") from None
    finally:
        bar.close()
    return choice


def mpi_world_size() -> int:
    """Ranks of the MPI job this process belongs to (1 outside mpirun), from the launcher's
    environment, so that a plain run never initialises MPI."""
    import os
    for key in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS"):
        if os.environ.get(key, "").isdigit():
            return int(os.environ[key])
    return 1


def _fluid_solver(scene: Scene):
    """The SPH solver: distributed over the MPI ranks under mpirun (:mod:`sph.parallel`)."""
    if mpi_world_size() > 1:
        from mpi4py import MPI
        from sph.parallel import DistributedFluid
        return DistributedFluid(*scene.fluid_setup(), MPI.COMM_WORLD)
    from sph.solver import FluidSolver
    return FluidSolver(*scene.fluid_setup())


def _fluid_frame(scene: Scene, solver) -> dict | None:
    """The fluid's output fields (collective under MPI: every rank calls it); None on ranks
    other than 0."""
    fields = solver.gathered()
    ke = solver.kinetic_energy()
    if fields is None:
        return None
    fields.update(kinetic_energy=ke, dt=solver.last_dt,
                  outside=outside_counts(scene, fluid_x=fields["position"])["fluid particles"])
    return fields


class _DensityGuard:
    """Warns when the fluid is compressed beyond the weakly compressible range, rho / rho0 - 1
    > ``LIMIT`` (3 %: Tait with c_s = 10 u_max keeps a liquid within ~1 %): a guard on the
    output, not on the run, which goes on. Only compression counts: free-surface particles
    that separate (a splash) lose density in the continuity form without being compressed
    (the shipped dam break reaches 850 kg/m^3 in its splash while its densest particle stays
    at 1020). The extremes are kept in the output file's attributes ``max_density_ratio`` and
    ``min_density_ratio`` (rho / rho0)."""

    LIMIT = 0.03

    def __init__(self, scene: Scene, log, messages: list | None = None):
        self.rho0, self.c_s = scene.fluid.rho0, scene.fluid.c_s
        self.log, self.messages = log, messages if messages is not None else []
        self.hi, self.lo = -math.inf, math.inf
        self.warned = 0.0

    def __call__(self, t: float, fields: dict | None, writer=None) -> None:
        if fields is None or len(fields["density"]) == 0:
            return
        rho = fields["density"]
        lo, hi = float(rho.min()) / self.rho0, float(rho.max()) / self.rho0
        if (hi > self.hi or lo < self.lo) and writer is not None and writer.w.file is not None:
            writer.w.file.attrs["max_density_ratio"] = max(hi, self.hi)
            writer.w.file.attrs["min_density_ratio"] = min(lo, self.lo)
        self.hi, self.lo = max(hi, self.hi), min(lo, self.lo)
        excess = hi - 1.0
        if excess > self.LIMIT and excess > 1.5 * self.warned:
            self.warned = excess
            msg = (f"warning: t = {t:g} s: the fluid is compressed by {100 * excess:.0f} % (density "
                   f"{lo * self.rho0:.4g}-{hi * self.rho0:.4g} kg/m^3, rho0 = {self.rho0:g}): beyond the weakly "
                   f"compressible range (about {100 * self.LIMIT:.0f} %): the flow is too fast for c_s = "
                   f"{self.c_s:g} m/s and the results are not those of a nearly incompressible liquid. Raise the "
                   f"sound speed (sph.c_s, or sph.u_ref with c_s = 10 u_ref) to 10x the fastest flow speed")
            self.messages.append(msg)
            self.log(msg)


def _writer(scene: Scene, out_dir, attrs: dict, resume, done: int, spheres=None, fluid_mass=None,
            coupling: bool = False):
    """A new output file, or the interrupted run's reopened after its ``done`` frames."""
    from .checkpoint import NoSpaceError, free_bytes, is_no_space
    from .runlog import begin
    begin()  # the run writes from here on: its log file opens beside the output
    path = _output_path(scene, out_dir)
    if resume is not None:
        if not path.is_file():
            from .checkpoint import CheckpointError
            raise CheckpointError(f"no output file {path} to continue")
        return _GuardedWriter(RunWriter.reopen(path, done + 1)), path
    path.parent.mkdir(parents=True, exist_ok=True)
    if free_bytes(path.parent) < _GuardedWriter.MARGIN:
        raise NoSpaceError(f"no space left on device for the output {path}: "
                           f"{free_bytes(path.parent) / 1e6:.3g} MB are free on {path.parent}")
    from .provenance import versions
    attrs = {**attrs, **versions()}  # what produced the file
    try:
        writer = RunWriter(path, attrs, _toml_text(scene.raw), spheres=spheres, fluid_mass=fluid_mass,
                           coupling=coupling)
    except (OSError, RuntimeError) as exc:
        if not is_no_space(exc):
            raise
        global HDF5_UNCLEAN
        HDF5_UNCLEAN = True
        raise NoSpaceError(f"no space left on device while creating the output {path}") from None
    return _GuardedWriter(writer), path


def run_fluid(scene: Scene, out_dir, progress, log, resume=None) -> "FluidRunResult":
    """Run an SPH-only scene (see :class:`sph.solver.FluidSolver`; under mpirun the fluid
    is decomposed over the ranks, :mod:`sph.parallel`, and rank 0 writes)."""
    solver = _fluid_solver(scene)
    rank = getattr(solver, "rank", 0)
    if rank != 0:
        def log(*_a, **_k):
            return None
    ck = _Checkpoints(scene, out_dir, {"fluid": solver}, rank, comm=getattr(solver, "comm", None))
    choice = StepChoice(0.0, math.inf, 0.0, math.inf, "sph")
    done = ck.resume(resume)[0] if resume is not None else 0
    from .runlog import note
    note(f"step: the fluid's (P6) step, chosen anew every step (h = {scene.fluid.h:.4g} m, c_s = {scene.fluid.c_s:.4g} "
         f"m/s, beta_s = {scene.fluid.beta_s:g})")
    writer = path = None
    first = _fluid_frame(scene, solver)
    if scene.output.enabled and rank == 0:
        attrs = {"scene": scene.name, "dimension": scene.dimension, "backend": "sph", "source": scene.source,
                 "effects": ",".join(scene.plan.effects), "h": scene.fluid.h, "c_s": scene.fluid.c_s,
                 "ranks": mpi_world_size()}
        writer, path = _writer(scene, out_dir, attrs, resume, done, fluid_mass=scene.fluid.mass)
        if resume is None:
            writer.write(0.0, fluid=first)
    interval, t_end = scene.output_interval, scene.numerics.t_end
    start = time.perf_counter()
    last = [first]
    density = _DensityGuard(scene, log)

    def advance(k):
        solver.advance_to(min(t_end, (k + 1) * interval))
        return solver.time

    def write():
        last[0] = _fluid_frame(scene, solver)
        if writer is not None:
            writer.write(solver.time, fluid=last[0])
        density(solver.time, last[0], writer)

    def watch():
        return {} if last[0] is None else {"fluid particles": last[0]["outside"]}
    try:
        _frames(scene, ck, done, choice, advance, write, lambda c: c, progress, rank, watch=watch, log=log,
                steps=lambda: solver.steps)
    finally:
        if writer is not None:
            writer.close()
    return FluidRunResult(output=path, steps=solver.steps, wall_seconds=time.perf_counter() - start,
                          particles=getattr(solver, "n_global", solver.n), last_dt=solver.last_dt, solver=solver,
                          rank=rank)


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


def _start_backend(scene: Scene, out_dir, backend_name, log, comm):
    """The DEM backend and step choice of a run; log is silenced on ranks other than 0."""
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
    return name, choice, backend, rank, log


def _resume(ck: _Checkpoints, resume, choice: StepChoice, log) -> tuple[int, StepChoice, list[str]]:
    """Frames done and the step choice (from the checkpoint when resuming), and the step
    message, logged."""
    done = 0
    if resume is not None:
        done, choice = ck.resume(resume)
    from .runlog import note
    note(f"step: {step_text(choice)}" + ("" if resume is None else " (from the checkpoint)"))
    messages = [choice.message] if choice.message else []
    if ck.cross_backend:
        messages.insert(0, ck.cross_backend)
    for m in messages:
        log(m)
    return done, choice, messages


def step_text(choice: StepChoice) -> str:
    """The DEM step choice in words (the log's and the final report's)."""
    if not math.isfinite(choice.t_contact):
        return f"dt = {choice.dt:.4g} s ({choice.source}; no contact to resolve)"
    return (f"dt = {choice.dt:.4g} s ({choice.source}; shortest contact {choice.t_contact:.4g} s = "
            f"{choice.steps_per_contact:.0f} steps at {choice.v_close:.3g} m/s)")


def _finish(backend: DEMBackend, start: float, **fields) -> RunResult:
    """The result of a run with a DEM backend (its final state read, then the backend closed)."""
    wall = time.perf_counter() - start
    final = backend.state()
    backend.close()
    return RunResult(wall_seconds=wall, final=final, **fields)


def _rechecker(scene: Scene, backend: DEMBackend, messages: list, log, on_new=None):
    """Re-check the step against the closing speeds met since the last frame."""
    def recheck(choice: StepChoice) -> StepChoice:
        new = check_observed(choice, backend.contact_stats().max_closing_speed, scene)
        if new is not choice:
            if new.message:
                messages.append(new.message)
                log(new.message)
            if on_new is not None:
                on_new(new)
        backend.reset_extremes()
        return new
    return recheck


def run_dem(scene: Scene, out_dir, backend_name, progress, log, comm, resume=None) -> RunResult:
    """Run a DEM-only scene on a backend."""
    name, choice, backend, rank, log = _start_backend(scene, out_dir, backend_name, log, comm)
    ck = _Checkpoints(scene, out_dir, {"dem": backend}, rank, comm=getattr(backend, "comm", None))
    done, choice, messages = _resume(ck, resume, choice, log)
    steps = [0]
    writer = path = None
    # state() and contact_stats() gather over all ranks (collective): every rank calls them
    st = backend.state()
    stats = backend.contact_stats()
    if scene.output.enabled and rank == 0:
        attrs = {"scene": scene.name, "dimension": scene.dimension, "backend": name, "dt": choice.dt,
                 "source": scene.source, "effects": ",".join(scene.plan.effects)}
        writer, path = _writer(scene, out_dir, attrs, resume, done, spheres=st)
        if resume is None:
            writer.write(st.time, spheres=st, stats=stats)
    interval, t_end = scene.output_interval, scene.numerics.t_end
    current = [choice]
    start = time.perf_counter()

    def advance(k):
        span = min(interval, t_end - backend.time)
        if span > 0:
            nsub = max(1, math.ceil(span / current[0].dt - 1e-9))
            backend.advance(span, nsub)
            steps[0] += nsub
        return backend.time

    def write():
        stats = backend.contact_stats()
        st = backend.state()
        if writer is not None:
            writer.write(st.time, spheres=st, stats=stats,
                         spheres_outside=outside_counts(scene, sphere_x=st.position)["spheres"])
    recheck = _rechecker(scene, backend, messages, log, on_new=lambda c: current.__setitem__(0, c))
    try:
        choice = _frames(scene, ck, done, choice, advance, write, recheck, progress, rank,
                         watch=lambda: outside_counts(scene, sphere_x=backend.state().position), log=log,
                         steps=lambda: steps[0])
    finally:
        if writer is not None:
            writer.close()
    return _finish(backend, start, output=path, steps=steps[0], step=choice, messages=tuple(messages), rank=rank)


def run_coupled(scene: Scene, out_dir, backend_name, progress, log, comm, resume=None) -> RunResult:
    """Run a scene with fluid and spheres (see :mod:`coupler.coupling.stepper`). Under MPI
    the fluid is decomposed over the ranks (:mod:`sph.parallel`), LIGGGHTS decomposes the
    spheres (the native DEM steps them on every rank alike), and rank 0 writes."""
    from .coupling.stepper import CoupledStepper
    if mpi_world_size() > 1 and any(scene.fluid.periodic):
        # **[choice]** periodic fluid under MPI is decomposed for fluid-only scenes; with
        # spheres (even fixed ones, allowed in one process: coupler.scene.checks) the
        # coupling's halo reach and the spheres' own periodic images are not decomposed yet
        from .scene import SceneError
        raise SceneError([("domain.periodic", f"periodic fluid with spheres runs in one process only (this is "
                                              f"mpirun with {mpi_world_size()} ranks): run it without mpirun "
                                              "(threads: NUMBA_NUM_THREADS), or remove domain.periodic")],
                         source=scene.source)
    name, choice, backend, rank, log = _start_backend(scene, out_dir, backend_name, log, comm)
    fluid = _fluid_solver(scene)
    if getattr(fluid, "rank", 0) != 0:  # the native DEM runs on every rank alike; rank 0 writes
        rank = fluid.rank

        def log(*_a, **_k):
            return None
    stepper = CoupledStepper(scene, backend, choice.dt, fluid=fluid)
    ck = _Checkpoints(scene, out_dir, {"dem": backend, "fluid": stepper.fluid, "stepper": stepper}, rank,
                      comm=getattr(fluid, "comm", None))
    done, choice, messages = _resume(ck, resume, choice, log)
    fl = stepper.fluid
    writer = path = None
    st = backend.state()
    stats = backend.contact_stats()
    first = _fluid_frame(scene, fl)
    first_coupling = stepper.coupling_frame()
    if scene.output.enabled and rank == 0:
        attrs = {"scene": scene.name, "dimension": scene.dimension, "backend": name, "dt": choice.dt,
                 "source": scene.source, "effects": ",".join(scene.plan.effects), "h": scene.fluid.h,
                 "c_s": scene.fluid.c_s, "coupling_mode": scene.coupling.mode, "ranks": mpi_world_size()}
        writer, path = _writer(scene, out_dir, attrs, resume, done, spheres=st, fluid_mass=scene.fluid.mass,
                               coupling=True)
        if resume is None:
            writer.write(0.0, spheres=st, stats=stats, fluid=first, coupling=first_coupling)
    last = [first]
    interval, t_end = scene.output_interval, scene.numerics.t_end
    start = time.perf_counter()

    def advance(k):
        stepper.advance_to(min(t_end, (k + 1) * interval))
        return stepper.time

    density = _DensityGuard(scene, log, messages)

    def write():
        stats = backend.contact_stats()
        st = backend.state()
        last[0] = _fluid_frame(scene, fl)
        coupling = stepper.coupling_frame()
        if writer is not None:
            writer.write(st.time, spheres=st, stats=stats, fluid=last[0], coupling=coupling,
                         spheres_outside=outside_counts(scene, sphere_x=st.position)["spheres"])
        density(st.time, last[0], writer)

    def watch():
        out = outside_counts(scene, sphere_x=backend.state().position)
        if last[0] is not None:
            out["fluid particles"] = last[0]["outside"]
        return out

    def on_new(c):
        stepper.dem_dt = c.dt
    try:
        choice = _frames(scene, ck, done, choice, advance, write, _rechecker(scene, backend, messages, log, on_new),
                         progress, rank, watch=watch, log=log, steps=lambda: stepper.steps)
    finally:
        if writer is not None:
            writer.close()
    return _finish(backend, start, output=path, steps=stepper.steps, step=choice, messages=tuple(messages),
                   rank=rank, coupled=stepper)
