"""The LIGGGHTS backend: the DEM interface on LIGGGHTS 3.8, in-process, on an mpi4py communicator.

Setup: the spheres come from one LIGGGHTS data file (``read_data``, O(N); see
:func:`deck.write_data`), written by rank 0 beside the LIGGGHTS log before any rank sends
the deck.

Per exchange (``set_external`` then ``advance``), each rank touches only its own (local)
atoms: the external force and torque are written into the per-atom arrays of ``fix
couple/lb/onetoone`` (``dragforce``, ``hdtorque``), mapped by atom id; because ``run N pre
no`` starts with a half kick using the forces of the previous step, the change of external
load (new value minus the one still in the fix's array, which travels with the atom) is also
added into ``atom->f`` and ``atom->torque`` first, so the first half kick sees the new load.
A change of step size needs LIGGGHTS' setup (``run 0``), whose force recompute leaves out the
couple fix: the whole external load is then added. No communication.

The state (positions, velocities, spins, forces ordered by id, on every rank: the coupler's
fluid-solid kernel needs every sphere on every rank) is ONE ``MPI_Allreduce`` of a packed
buffer per fresh read (:meth:`Liggghts.gather_by_id`), cached until the next ``advance``.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ...scene import Scene, SceneError
from ...scene.packs import close_pairs
from ...periodic import minimum_image, periodic_box, wrap_into_box
from ..backend import ContactStats, DEMBackend, SphereState, check_advance
from ..native.kernels import P_ESTAR, P_C
from ..properties import inertia_factor, law_code, pair_table
from ..restitution import LAW_HERTZ
from . import deck
from .exchange import hand_over
from .library import Liggghts
from .supervise import write_deck


class LiggghtsDEM(DEMBackend):
    """LIGGGHTS running a scene's spheres and walls (see module doc)."""

    name = "liggghts"

    def __init__(self, scene: Scene, comm=None, log_path: str | Path | None = None, dt: float | None = None,
                 deck_path: str | Path | None = None):
        found = deck.problems(scene)
        if found:
            raise SceneError(found, source=f"{scene.source} (liggghts backend)")
        from ..timestep import choose_step
        self.scene = scene
        self.dt = float(dt) if dt is not None else choose_step(scene).dt
        if log_path is None:
            log_path = Path(tempfile.mkdtemp(prefix="liggghts-")) / "log.liggghts"
        self.log_path = Path(log_path)
        self.data_path = deck.data_path_for(self.log_path)
        self.deck = deck.commands(scene, self.dt, self.data_path)
        if comm is None:
            from mpi4py import MPI
            comm = MPI.COMM_WORLD
        self.comm = comm
        self.rank = comm.Get_rank()
        if any(scene.periodic) and comm.Get_size() > 1:
            # **[choice]** one process: under MPI the periodic spheres are not checked yet (the
            # fluid is refused there too, sph/parallel.py)
            raise SceneError([("domain.periodic", "periodic axes with the liggghts backend run in one process "
                                                  "(not yet under mpirun): run without mpirun, or --dem native")],
                             source=f"{scene.source} (liggghts backend)")
        #: the periodic box (coupler.dem.backend.periodic_box): positions are read back wrapped into it
        self.pbox = periodic_box(scene)
        failed = None
        if self.rank == 0:  # LIGGGHTS' read_data opens the file on rank 0 only
            try:
                deck.write_data(scene, self.data_path)
                if deck_path is not None:
                    write_deck(Path(deck_path), self.deck)
            except OSError as exc:
                failed = f"cannot write the LIGGGHTS data file or deck beside {self.log_path}: {exc}"
        if comm.Get_size() > 1:
            failed = comm.bcast(failed)  # every rank stops alike, before LIGGGHTS reads anything
        if failed:
            raise OSError(failed)
        self.engine = Liggghts(self.log_path, comm=comm)
        for cmd, key in self.deck:
            self.engine.command(cmd, key)
        n = scene.spheres.count
        if self.engine.natoms() != n:
            raise RuntimeError(f"LIGGGHTS holds {self.engine.natoms()} atoms, the scene {n} (see {self.log_path})")
        got = self.engine.gather_by_id([("radius", 1), ("rmass", 1)], n)
        self.radius = got["radius"].copy()
        self.mass = got["rmass"].copy()
        self.inertia = inertia_factor(scene.dimension, scene.dem.inertia_2d) * self.mass * self.radius ** 2
        self.f_ext = np.zeros((n, 3))
        self.t_ext = np.zeros((n, 3))
        # whether atom->f / atom->torque hold the couple fix's load (they do after a run, not
        # after LIGGGHTS' setup: see the module doc)
        self._load_in_f = False
        self._time = 0.0
        self._props = pair_table(scene)
        self._state: SphereState | None = None

    @property
    def count(self) -> int:
        return self.scene.spheres.count

    @property
    def time(self) -> float:
        return self._time

    def _write_external(self, correct_half_kick: bool) -> None:
        """Hand ``f_ext`` (N) and ``t_ext`` (N m) to this rank's atoms, by id; with
        ``correct_half_kick`` also add the change of load into atom->f and atom->torque (the
        whole load after a setup). Local: O(atoms on this rank), no communication."""
        e = self.engine
        n = e.nlocal()
        if n == 0:
            return
        mode = (2 if self._load_in_f else 1) if correct_half_kick else 0
        hand_over(e.local_ids(n), self.f_ext, self.t_ext, e.fix_vectors("dragforce", n), e.fix_vectors("hdtorque", n),
                  e.local_vectors("f", n), e.local_vectors("torque", n), mode)

    def advance(self, span: float, substeps: int) -> None:
        dt = check_advance(span, substeps)
        if abs(dt - self.dt) > 1e-12 * self.dt:
            # a new step needs LIGGGHTS' setup (run 0); its force recompute leaves out the
            # couple fix (it acts in post_force only), so afterwards the whole external load
            # is missing from atom->f: add all of it before the first half kick
            self.dt = dt
            self.engine.command(f"timestep {dt!r}", "numerics.dt")
            self.engine.command("run 0", "numerics")
            self._load_in_f = False
        self._write_external(correct_half_kick=True)
        self.engine.command(f"run {int(substeps)} pre no post no", "numerics")
        self._load_in_f = True
        self._time += span
        self._state = None

    def checkpoint_state(self) -> dict:
        """Positions, velocities, spins (by id, from :meth:`state`: collective), time and
        external load. LIGGGHTS' own contact history (tangential springs) is not reachable
        from here, so a scene with ``tangential_friction`` cannot be resumed on this backend."""
        st = self.state()
        return {"x": st.position.copy(), "v": st.velocity.copy(), "omega": st.omega.copy(), "time": self._time,
                "f_ext": self.f_ext, "t_ext": self.t_ext, "dt": self.dt}

    def restore_state(self, d: dict) -> None:
        """Put the saved atoms back (each rank writes its own, by id) and run LIGGGHTS' setup
        (``run 0``: atoms re-exchanged, neighbour lists and forces rebuilt). The forces are
        recomputed from the full-step velocity where the interrupted run had the half-step
        one, so a resumed run agrees within round-off growth, not bitwise. A native
        checkpoint (spins in ``w``, no ``dt``) gives the same sphere state; its step comes
        with the runner's step choice at the next advance."""
        from ...checkpoint import CheckpointError
        if self.scene.plan.has("tangential_friction"):
            raise CheckpointError("the liggghts backend cannot restore a tangential contact history "
                                  "(tangential_friction): resume this scene with --dem native")
        ids = self.engine.local_ids()
        spin = "omega" if "omega" in d else "w"
        n = self.count
        for key in ("x", "v", spin, "f_ext", "t_ext"):
            if np.shape(d[key]) != (n, 3):
                raise CheckpointError(f"checkpoint array {key} has shape {np.shape(d[key])}, the run {(n, 3)}")
        for name, key in (("x", "x"), ("v", "v"), ("omega", spin)):
            if len(ids):
                self.engine.local_vectors(name)[:, :] = np.asarray(d[key])[ids]
        self._time = float(d["time"])
        self.f_ext[:, :] = d["f_ext"]
        self.t_ext[:, :] = d["t_ext"]
        if "dt" in d and abs(float(d["dt"]) - self.dt) > 1e-12 * self.dt:
            self.dt = float(d["dt"])
            self.engine.command(f"timestep {self.dt!r}", "numerics.dt")
        self.engine.command("run 0", "numerics")
        self._load_in_f = False  # run 0 left the couple fix's load out of atom->f
        self._state = None

    def state(self) -> SphereState:
        """The sphere state by id on every rank: collective (one MPI_Allreduce) when fresh,
        then cached until the next ``advance`` or ``restore_state``. Positions are wrapped
        into the box along the periodic axes (LIGGGHTS' own may lie up to skin/2 beyond a
        face; its image flags, :meth:`Liggghts.local_images`, count the wraps)."""
        if self._state is None:
            got = self.engine.gather_by_id([("x", 3), ("v", 3), ("omega", 3), ("f", 3)], self.count)
            x = got["x"]
            if any(self.scene.periodic):  # LIGGGHTS wraps at its re-neighbouring only (deck's module doc)
                x = wrap_into_box(x, self.pbox)
            self._state = SphereState(time=self._time, ids=np.arange(1, self.count + 1), position=x,
                                      velocity=got["v"], omega=got["omega"], force=got["f"],
                                      radius=self.radius.copy(), mass=self.mass.copy(), inertia=self.inertia.copy())
        return self._state

    def contact_stats(self) -> ContactStats:
        """From the sampled state (LIGGGHTS keeps no such record): contacts, overlap and
        closing speed (sphere pairs and walls) at this instant only, elastic energy of the
        pair contacts from the law."""
        st = self.state()
        s = self.scene
        x, r = st.position, st.radius
        pairs = (close_pairs(x, 2 * float(r.max()), self.pbox) if self.count > 1 else np.zeros((0, 2), int))
        i, j = (pairs[:, 0], pairs[:, 1]) if len(pairs) else (np.zeros(0, int), np.zeros(0, int))
        sep = minimum_image(x[i] - x[j], self.pbox)
        d = np.linalg.norm(sep, axis=1)
        delta = r[i] + r[j] - d
        inside = delta > 0
        i, j, delta, d = i[inside], j[inside], delta[inside], d[inside]
        R_star = r[i] * r[j] / (r[i] + r[j])
        e = sep[inside] / d[:, None] if len(d) else np.zeros((0, 3))
        closing = -np.sum((st.velocity[i] - st.velocity[j]) * e, axis=1)
        mat = s.spheres.material
        if law_code(s) == LAW_HERTZ:
            energy = 8.0 / 15.0 * self._props[mat[i], mat[j], P_ESTAR] * np.sqrt(R_star * delta) * delta ** 2
        else:
            energy = 0.5 * self._props[mat[i], mat[j], P_C] * delta ** 2
        nw = 0
        max_ov = float((delta / R_star).max()) if len(delta) else 0.0
        max_vc = float(max(closing.max(), 0.0)) if len(closing) else 0.0
        for k in range(s.walls.count):
            n_k = s.walls.normal[k]
            gap = r - (x - s.walls.point[k]) @ n_k
            on = gap > 0
            nw += int(on.sum())
            if on.any():
                max_ov = max(max_ov, float((gap[on] / r[on]).max()))
                max_vc = max(max_vc, float(max((-(st.velocity[on] @ n_k)).max(), 0.0)))
        return ContactStats(n_pairs=int(len(delta)), n_walls=nw, max_overlap_ratio=max_ov, max_closing_speed=max_vc,
                            elastic_energy=float(energy.sum()))

    def close(self) -> None:
        if getattr(self, "engine", None) is not None:
            self.engine.close()
            self.engine = None
