"""The in-house DEM backend (Numba): the cross-check of LIGGGHTS and the fallback without it."""
from __future__ import annotations

import numpy as np

from sph.cells import domain_box

from ...scene import Scene
from ...periodic import periodic_box, wrap_into_box
from ..backend import ContactStats, DEMBackend, SphereState, check_advance
from ..properties import inertia_factor, law_code, pair_table, sphere_mass, wall_material_index
from . import kernels as K

SCHEMES = {"verlet": 0, "predictor_corrector": 1}


class NativeDEM(DEMBackend):
    """Numba DEM of a scene's spheres and walls, running only the scene's DEM effects."""

    name = "native"

    def __init__(self, scene: Scene):
        s = scene.spheres
        n = s.count
        dim = scene.dimension
        plan = scene.plan
        density = np.array([scene.materials[m].density for m in s.material], dtype=float).reshape(n)
        self.scene = scene
        self.dim = dim
        #: the periodic box (coupler.dem.backend.periodic_box): centres wrapped into it
        self.pbox = periodic_box(scene)
        self.x = np.ascontiguousarray(wrap_into_box(s.position, self.pbox))
        self.v = np.ascontiguousarray(s.velocity, dtype=float).copy()
        self.w = np.ascontiguousarray(s.omega, dtype=float).copy()
        self.radius = s.radius.astype(float).copy()
        self.mass = sphere_mass(self.radius, density, dim)
        self.inertia = inertia_factor(dim, scene.dem.inertia_2d) * self.mass * self.radius ** 2
        self.inv_mass = np.where(s.fixed, 0.0, 1.0 / self.mass)
        self.inv_inertia = np.where(s.fixed, 0.0, 1.0 / self.inertia)
        self.v[s.fixed] = 0.0
        self.w[s.fixed] = 0.0
        if dim == 2:
            self.w[:, :2] = 0.0
        self.q = np.zeros((n, 4))
        self.q[:, 0] = 1.0  # orientation (s, x, y, z), output only
        self.mat = s.material.astype(np.int64).copy()
        self.props = pair_table(scene)
        self.flags = np.zeros(K.N_FLAGS, dtype=np.int64)
        self.flags[K.F_LAW] = law_code(scene)
        self.flags[K.F_DAMP] = plan.has("damping")
        self.flags[K.F_TANG] = plan.has("tangential_friction")
        self.flags[K.F_WALLS] = plan.has("walls")
        self.flags[K.F_ROT] = plan.has("rotation")
        self.flags[K.F_CLAMP] = scene.dem.clamp_normal_force
        self.flags[K.F_DIM] = dim
        self.flags[K.F_GRAV] = plan.has("gravity")
        self.flags[K.F_VPRED] = scene.dem.force_velocity == "predicted"
        self.flags[K.F_TTOTAL] = scene.dem.tangential_model == "coulomb"
        self.scheme = SCHEMES[scene.dem.integrator]
        self.gravity = scene.gravity.astype(float).copy()
        self.wall_p = np.ascontiguousarray(scene.walls.point, dtype=float).reshape(-1, 3)
        self.wall_n = np.ascontiguousarray(scene.walls.normal, dtype=float).reshape(-1, 3)
        self.wall_m = wall_material_index(scene)
        nw = self.wall_p.shape[0]
        #: the box the neighbour grid is clipped to (a sphere far outside cannot inflate every cell)
        self.domain = domain_box(dim, scene.lo, scene.hi)
        self.skin = scene.dem.skin if scene.dem.skin is not None else 0.3 * float(self.radius.mean() if n else 1.0)
        self.f_ext = np.zeros((n, 3))
        self.t_ext = np.zeros((n, 3))
        self.fc = np.zeros((n, 3))
        self.tc = np.zeros((n, 3))
        self.whist = [np.zeros((n, nw, 3)) for _ in range(3)]
        self.scratch = np.empty((5, n, 3))
        self.stats_i = np.zeros(K.N_STATS_I, dtype=np.int64)
        self.stats_f = np.zeros(K.N_STATS_F)
        self._time = 0.0
        self.nbr_start, self.nbr_idx = K.neighbours(self.x, self.radius, self.skin, dim, self.domain, self.pbox)
        #: the tangential displacement (m) of each neighbour pair, (>= P, 3): current, scratch,
        #: the predictor-corrector's midpoint (K.contact_forces; they grow with the list)
        self.hist = self._history_tables(self.nbr_idx.shape[0])
        self.x_ref = self.x.copy()
        self._initial_forces()

    def _history_tables(self, pairs: int) -> list[np.ndarray]:
        """Three zero per-pair history tables for a list of ``pairs`` entries (1.25 pairs + 16
        rows, the growth rule of :func:`K.carry_history`; no rows without tangential friction)."""
        rows = pairs + pairs // 4 + 16 if self.flags[K.F_TANG] else 0
        return [np.zeros((rows, 3)) for _ in range(3)]

    def _initial_forces(self) -> None:
        """Contact forces of the current state into fc, tc (history untouched: written to a
        scratch table)."""
        h, wh = self.hist, self.whist
        K.contact_forces(self.x, self.v, self.w, self.v, self.w, False, self.radius, self.inv_mass, self.mat,
                         self.nbr_start, self.nbr_idx, self.wall_p, self.wall_n, self.wall_m, self.props, self.flags,
                         h[0], h[0], h[1], wh[0], wh[0], wh[1], 0.0, 0.0, 0.0, self.fc, self.tc, self.stats_i,
                         self.stats_f, self.pbox)

    @property
    def count(self) -> int:
        return int(self.radius.shape[0])

    @property
    def time(self) -> float:
        return self._time

    def advance(self, span: float, substeps: int) -> None:
        dt = check_advance(span, substeps)
        ha, hb, hc = self.hist
        wa, wb, wc = self.whist
        out = K.advance(
            self.scheme, int(substeps), float(dt), self.x, self.v, self.w, self.q, self.fc, self.tc, self.f_ext, self.t_ext,
            self.gravity, self.mass, self.inv_mass, self.inv_inertia, self.radius, self.mat, self.props, self.flags,
            self.wall_p, self.wall_n, self.wall_m, self.nbr_start, self.nbr_idx, self.x_ref, self.skin, self.domain,
            ha, hb, hc, wa, wb, wc, self.stats_i, self.stats_f, self.scratch, self.pbox)
        self.nbr_start, self.nbr_idx = out[0], out[1]
        self.hist = list(out[2:5])  # the current history first
        self.whist = list(out[5:8])
        self._time += span
        if self.stats_i[K.S_NONFINITE] or not np.isfinite(self.x).all() or not np.isfinite(self.v).all():
            bad = int(np.where(~np.isfinite(self.x).all(axis=1) | ~np.isfinite(self.v).all(axis=1))[0][0])
            raise FloatingPointError(f"sphere id {bad + 1} has a non-finite position or velocity by t = "
                                     f"{self._time:g} s (the step is too large for the contacts, or a force blew up)")

    _STATE = ("x", "v", "w", "q", "fc", "tc", "f_ext", "t_ext", "x_ref", "stats_i", "stats_f")

    def checkpoint_state(self) -> dict:
        """Every array the next step reads (for :mod:`coupler.checkpoint`)."""
        out = {k: getattr(self, k) for k in self._STATE}
        # the current per-pair history, one row per neighbour-list entry (the other two
        # tables are written before they are read)
        out["hist_xi"] = self.hist[0][:self.nbr_idx.shape[0]]
        for t, wh in enumerate(self.whist):
            out[f"whist{t}"] = wh
        out["nbr_start"], out["nbr_idx"] = self.nbr_start, self.nbr_idx
        out["time"] = self._time
        return out

    def restore_state(self, d: dict) -> None:
        """Continue from :meth:`checkpoint_state`'s arrays (bitwise), or from the sphere state
        of a liggghts checkpoint (:meth:`_restore_spheres`)."""
        from ...checkpoint import restore_arrays
        if "w" not in d and "omega" in d:
            self._restore_spheres(d)
            return
        from ...checkpoint import CheckpointError
        restore_arrays(self, d, self._STATE)
        for t, wh in enumerate(self.whist):
            wh[...] = d[f"whist{t}"]
        self.nbr_start = np.ascontiguousarray(d["nbr_start"], dtype=np.int64)
        self.nbr_idx = np.ascontiguousarray(d["nbr_idx"], dtype=np.int64)
        pairs = self.nbr_idx.shape[0]
        if self.nbr_start.shape != (self.count + 1,) or int(self.nbr_start[-1]) != pairs:
            raise CheckpointError(f"checkpoint neighbour list has {self.nbr_start.shape[0]} row starts and "
                                  f"{pairs} entries, the run {self.count} spheres")
        self.hist = self._history_tables(pairs)
        if self.flags[K.F_TANG] and "hist_xi" not in d and "hist0_j" in d:
            self._restore_slot_history(np.asarray(d["hist0_j"]), np.asarray(d["hist0_xi"], dtype=float))
        elif self.flags[K.F_TANG]:
            xi = np.asarray(d["hist_xi"], dtype=float)
            if xi.shape != (pairs, 3):
                raise CheckpointError(f"checkpoint array hist_xi has shape {xi.shape}, the list {(pairs, 3)}")
            self.hist[0][:pairs] = xi
        self._time = float(d["time"])

    def _restore_slot_history(self, hj: np.ndarray, hxi: np.ndarray) -> None:
        """The current history of a checkpoint from before the per-pair tables (issue 14):
        row i of (hj (N, slots) partner ids, -1 past the last; hxi (N, slots, 3)) holds the
        contacts (i, j > i), which sit in row i of the saved neighbour list too; each is put
        at its entry there (a resumed run continues as the old version would, bitwise)."""
        from ...checkpoint import CheckpointError
        if hj.ndim != 2 or hj.shape[0] != self.count or hxi.shape != hj.shape + (3,):
            raise CheckpointError(f"checkpoint arrays hist0_j, hist0_xi have shapes {hj.shape}, {hxi.shape}, "
                                  f"the run {self.count} spheres")
        start, idx, cur = self.nbr_start, self.nbr_idx, self.hist[0]
        for i in np.flatnonzero(hj[:, 0] >= 0):
            row = idx[start[i]:start[i + 1]]
            for q in np.flatnonzero(hj[i] >= 0):
                at = np.flatnonzero(row == hj[i, q])
                if at.size != 1:
                    raise CheckpointError(f"checkpoint contact ({i + 1}, {int(hj[i, q]) + 1}) is not in its "
                                          "neighbour list")
                cur[start[i] + at[0]] = hxi[i, q]

    def _restore_spheres(self, d: dict) -> None:
        """Continue from another backend's sphere state (x, v, omega, external load, time):
        the neighbour list and the contact forces are rebuilt from it as at the start (the
        contact history starts empty, the orientation from the identity: that backend keeps
        neither; the runner refuses a liggghts checkpoint of a scene with
        tangential_friction)."""
        from ...checkpoint import CheckpointError
        for name, key in (("x", "x"), ("v", "v"), ("w", "omega"), ("f_ext", "f_ext"), ("t_ext", "t_ext")):
            value = np.asarray(d[key], dtype=float)
            if value.shape != getattr(self, name).shape:
                raise CheckpointError(f"checkpoint array {key} has shape {value.shape}, the run {getattr(self, name).shape}")
            getattr(self, name)[...] = value
        self.x[...] = wrap_into_box(self.x, self.pbox)  # LIGGGHTS' positions may lie up to skin/2 beyond a face
        self._time = float(d["time"])
        self.q[...] = 0.0
        self.q[:, 0] = 1.0
        for wh in self.whist:
            wh[...] = 0.0
        self.stats_f[...] = 0.0
        self.nbr_start, self.nbr_idx = K.neighbours(self.x, self.radius, self.skin, self.dim, self.domain, self.pbox)
        self.hist = self._history_tables(self.nbr_idx.shape[0])
        self.x_ref[...] = self.x
        self._initial_forces()

    def total_force(self) -> np.ndarray:
        """Contact + external + gravity force (N) at the last evaluation, (N, 3)."""
        if not hasattr(self, "_weight"):
            on = bool(self.flags[K.F_GRAV])
            self._weight = self.mass[:, None] * self.gravity[None, :] * ((self.inv_mass > 0) & on)[:, None]
        f = self.fc + self.f_ext
        f += self._weight
        return f

    def state(self) -> SphereState:
        if not hasattr(self, "_const"):
            const = {k: getattr(self, k).copy() for k in ("radius", "mass", "inertia")}
            const["ids"] = np.arange(1, self.count + 1)
            for a in const.values():
                a.setflags(write=False)  # constant: shared by every state, read-only
            self._const = const
        c = self._const
        return SphereState(time=self._time, ids=c["ids"], position=self.x.copy(), velocity=self.v.copy(),
                           omega=self.w.copy(), force=self.total_force(), radius=c["radius"], mass=c["mass"],
                           inertia=c["inertia"], orientation=self.q.copy())

    def contact_stats(self) -> ContactStats:
        f = self.stats_f
        return ContactStats(n_pairs=int(f[K.T_NPAIR]), n_walls=int(f[K.T_NWALL]), max_overlap_ratio=float(f[K.T_MAXOV]),
                            max_closing_speed=float(f[K.T_MAXVC]), elastic_energy=float(f[K.T_ENERGY]))

    def reset_extremes(self) -> None:
        self.stats_f[K.T_MAXOV] = 0.0
        self.stats_f[K.T_MAXVC] = 0.0

    def counters(self) -> dict[str, int]:
        s = self.stats_i
        return {"force_evaluations": int(s[K.S_EVALS]), "steps": int(s[K.S_STEPS]),
                "hertz": int(s[K.S_HERTZ]), "linear": int(s[K.S_LINEAR]), "damping": int(s[K.S_DAMP]),
                "tangential_friction": int(s[K.S_TANG]), "walls": int(s[K.S_WALL]), "gravity": int(s[K.S_GRAV]),
                "rotation": int(s[K.S_ROT]), "neighbour_rebuilds": int(s[K.S_REBUILD])}

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy (J) of the free spheres."""
        free = self.inv_mass > 0
        return float(0.5 * np.sum(self.mass[free] * np.sum(self.v[free] ** 2, axis=1))
                     + 0.5 * np.sum(self.inertia[free] * np.sum(self.w[free] ** 2, axis=1)))
