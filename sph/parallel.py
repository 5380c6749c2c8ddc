"""SPH over MPI ranks: recursive coordinate bisection, halos of width 2h, global step size.

Every rank is handed the same particles (the coupler: every rank reads the scene), cuts them into boxes by
recursive coordinate bisection (at each level the ranks are halved and the particles split
at the matching quantile along the longest axis of their bounding box; outer faces are
open, so every point has exactly one owner) and keeps its own particles. Each force
evaluation (two per step) first sends every rank the own particles within 2.1h of its box
(2h and a skin for the predictor's move; wider by the force hook's ``halo_reach``, e.g. the
coupler's mode-B sphere ghosts, whose parent may be up to 2h + 2 min(2h, r_s) away) (the
halo: position, velocity, density, mass); the halo takes part in the pair sums, the wall
ghosts and the hook's forces (mode-B sphere ghosts) as neighbours only, so each rank gets the rates of
its own particles exactly as one process would, up to summation order. The (P6) step uses
the global largest speed and acceleration (``allreduce`` MAX), so all ranks take the same
step. After every step, particles that crossed into another box move there; every
``REBALANCE_EVERY`` steps the ranks compare their compute time (communication waits left
out), and when the busiest is more than 5 % above the mean the boxes are cut again from all
positions (a sample of about 20 000), each weighted by its rank's measured cost per
particle (particles near walls cost more: they carry wall ghosts); then only the particles
whose owner changed move.

A hook's per-rank results (the coupler's force and torque on the spheres) are summed over
ranks with :meth:`DistributedFluid.reduce_load` (``allreduce``) before they are used. Output is gathered to rank 0 in
particle-id order (:meth:`DistributedFluid.gathered`); rank 0 writes one file.
"""
from __future__ import annotations

import time

import numpy as np

from ._numba import jit

from .params import FluidState, SPHParams
from .solver import FluidSolver, StateMismatchError
from .timestep import p6_step

REBALANCE_EVERY = 25
IMBALANCE = 1.05  # re-cut when the busiest rank computes 5 % longer than the mean
REBALANCE_SAMPLE = 20000  # positions the new cuts are computed from


def rcb_boxes(x: np.ndarray, ranks: int, dim: int, weights: np.ndarray | None = None) -> np.ndarray:
    """Boxes (ranks, 2, 3) of a recursive coordinate bisection of the points x (N, 3); with
    ``weights`` (N,) each cut splits the total weight (the measured cost) instead of the count."""
    boxes = np.empty((ranks, 2, 3))
    w_all = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=float)

    def split(idx: np.ndarray, first: int, count: int, lo: np.ndarray, hi: np.ndarray) -> None:
        if count == 1:
            boxes[first, 0], boxes[first, 1] = lo, hi
            return
        left = count // 2
        pts = x[idx]
        axis = int(np.argmax(pts[:, :dim].max(axis=0) - pts[:, :dim].min(axis=0))) if len(pts) else 0
        coords = pts[:, axis]
        order = np.argsort(coords, kind="stable")
        cum = np.cumsum(w_all[idx][order])
        k = int(np.searchsorted(cum, cum[-1] * left / count, side="right")) if len(cum) else 0
        if len(coords) == 0:
            cut = 0.5 * (max(lo[axis], -1e30) + min(hi[axis], 1e30))
        elif k <= 0:
            cut = coords[order[0]]
        elif k >= len(coords):
            cut = np.nextafter(coords[order[-1]], np.inf)
        else:
            cut = 0.5 * (coords[order[k - 1]] + coords[order[k]])
        hl, lh = hi.copy(), lo.copy()
        hl[axis] = cut
        lh[axis] = cut
        split(idx[coords < cut], first, left, lo, hl)
        split(idx[coords >= cut], first + left, count - left, lh, hi)
    split(np.arange(len(x)), 0, ranks, np.full(3, -np.inf), np.full(3, np.inf))
    return boxes


def owners(x: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The rank owning each point: lo <= x < hi on every axis (outer faces open)."""
    out = np.full(len(x), -1, dtype=np.int64)
    for r in range(boxes.shape[0]):
        inside = np.all((x >= boxes[r, 0]) & (x < boxes[r, 1]), axis=1)
        out[inside & (out < 0)] = r
    return out


@jit
def outside_box(x, box):
    """Points not in the half-open box lo <= x < hi: a boolean mask."""
    out = np.empty(x.shape[0], dtype=np.bool_)
    for i in range(x.shape[0]):
        inside = True
        for k in range(3):
            if not (box[0, k] <= x[i, k] < box[1, k]):
                inside = False
                break
        out[i] = not inside
    return out


@jit
def near_box(x, box, width):
    """Points within ``width`` of a box (closed, per axis): a boolean mask."""
    out = np.empty(x.shape[0], dtype=np.bool_)
    for i in range(x.shape[0]):
        ok = True
        for k in range(3):
            if x[i, k] < box[0, k] - width or x[i, k] > box[1, k] + width:
                ok = False
                break
        out[i] = ok
    return out


class DistributedFluid(FluidSolver):
    """The SPH solver on this rank's particles (see module doc); every rank passes the same
    ``params`` and ``state`` (all particles); comm: an mpi4py communicator."""

    def __init__(self, params: SPHParams, state: FluidState, comm):
        if any(params.periodic):
            raise ValueError("periodic boundaries are not yet decomposed over MPI ranks: run this scene in one "
                             "process (threads: NUMBA_NUM_THREADS)")
        super().__init__(params, state)
        self.comm = comm
        if self.surface is not None:  # the free surface's column tops: the maximum over the ranks
            self.reduce_max = self._reduce_max
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        self.ids = np.arange(self.n, dtype=np.int64)
        self.n_global = self.n
        self.mass0 = float(self.m[0]) if self.n else 0.0  # rho0 s^d, the same for every particle
        # halo width: 2h, plus a skin for the predictor's move before migration (0.1 h: Mach 0.8
        # at beta_s = 0.25), plus the force hook's halo_reach (see local_particles)
        self.halo_width = 2.1 * self.h
        self.halo_counts = []  # halo particles received per evaluation (for the benchmark)
        self._local = None  # (x, v, rho, m) buffers: own particles, then the halo
        self.comm_seconds = {"halo": 0.0, "migrate": 0.0, "reduce": 0.0}
        self._busy = 0.0  # compute seconds since the last balance check
        self.rebalances = 0
        self._repartition(self.x.copy(), self.v.copy(), self.rho.copy(), self.m.copy(), self.ids.copy())

    # ---------------------------------------------------------------- decomposition
    def _keep(self, x, v, rho, m, ids) -> None:
        order = np.argsort(ids, kind="stable")  # deterministic local order
        self.x, self.v, self.rho, self.m, self.ids = (np.ascontiguousarray(a[order]) for a in (x, v, rho, m, ids))
        self.n = int(len(self.ids))
        self.acc = np.zeros((self.n, 3))
        self.drho = np.zeros(self.n)

    def _repartition(self, x, v, rho, m, ids) -> None:
        """The first boxes, from all particles (every rank holds them all at the start);
        keep what this rank owns."""
        X, V, R, M, I = x, v, rho, m, ids
        self.boxes = rcb_boxes(X, self.size, self.dim)
        mine = owners(X, self.boxes) == self.rank
        self._keep(X[mine], V[mine], R[mine], M[mine], I[mine])

    def _migrate(self) -> None:
        """Send the particles that left this rank's box to their new owners (only those:
        the others stay in place, in their order)."""
        leaving = outside_box(self.x, self.boxes[self.rank])
        out = [None] * self.size
        if leaving.any():
            idx = np.flatnonzero(leaving)
            dest = owners(self.x[idx], self.boxes)
            for r in range(self.size):
                sel = idx[dest == r]
                if r != self.rank and len(sel):
                    out[r] = (self.x[sel], self.v[sel], self.rho[sel], self.m[sel], self.ids[sel])
        got = [g for g in self.comm.alltoall(out) if g is not None]
        if not leaving.any() and not got:
            return
        stay = ~leaving
        parts = [(self.x[stay], self.v[stay], self.rho[stay], self.m[stay], self.ids[stay])] + got
        self.x, self.v, self.rho, self.m, self.ids = (np.ascontiguousarray(np.concatenate([p[k] for p in parts]))
                                                      for k in range(5))
        if self.n != len(self.ids):
            self.n = int(len(self.ids))
            self.acc = np.zeros((self.n, 3))
            self.drho = np.zeros(self.n)

    # ---------------------------------------------------------------- evaluation
    def local_particles(self, x, v, rho):
        """Own particles, then the halo from every other rank (within 2h of this box)."""
        t0 = time.perf_counter()
        width = self.halo_width + (self.hook.halo_reach if self.hook is not None else 0.0)
        out = [None] * self.size
        for r in range(self.size):
            if r == self.rank:
                out[r] = None
                continue
            sel = near_box(x, self.boxes[r], width)
            out[r] = (x[sel], v[sel], rho[sel], self.m[sel])
        got = [g for g in self.comm.alltoall(out) if g is not None]
        halo = sum(len(g[0]) for g in got)
        self.halo_counts.append(halo)
        if not halo:
            self.comm_seconds["halo"] += time.perf_counter() - t0
            return x, v, rho, self.m, self.n
        total = self.n + halo
        if self._local is None or self._local[3].shape[0] < total:  # reused: no fresh pages per call
            cap = int(total * 1.25) + 16
            self._local = (np.empty((cap, 3)), np.empty((cap, 3)), np.empty(cap), np.empty(cap))
        xa, va, ra, ma = (a[:total] for a in self._local)
        for dst, own, k in ((xa, x, 0), (va, v, 1), (ra, rho, 2), (ma, self.m, 3)):
            dst[:self.n] = own
            at = self.n
            for g in got:
                dst[at:at + len(g[k])] = g[k]
                at += len(g[k])
        self.comm_seconds["halo"] += time.perf_counter() - t0
        return xa, va, ra, ma, total

    def _reduce_max(self, values: np.ndarray) -> None:
        """The element-wise maximum over the ranks of ``values`` (float64), in place."""
        from mpi4py import MPI
        self.comm.Allreduce(MPI.IN_PLACE, values, op=MPI.MAX)

    def p6_step(self, a_max: float) -> float:
        """(P6) with the largest speed and acceleration over all ranks: one step for all."""
        from mpi4py import MPI
        from . import kernels as K
        t0 = time.perf_counter()
        both = np.array([K.max_speed(self.v, self.n), a_max], dtype=float)
        self.comm.Allreduce(MPI.IN_PLACE, both, op=MPI.MAX)  # one buffer reduction, no pickling
        self.comm_seconds["reduce"] += time.perf_counter() - t0
        return p6_step(self.h, self.c_s, self.beta_s, float(both[0]), float(both[1]), self.nu)

    def first_runaway(self, x, v, rho) -> int:
        """The local runaway index, agreed on by all ranks (every rank stops together)."""
        from mpi4py import MPI
        local = super().first_runaway(x, v, rho)
        flag = np.array([self.rank if local >= 0 else -1], dtype=np.int64)
        self.comm.Allreduce(MPI.IN_PLACE, flag, op=MPI.MAX)
        if local < 0 and flag[0] >= 0:
            from .solver import RunawayError
            raise RunawayError(f"a fluid particle on rank {int(flag[0])} ran away in step {self.steps + 1} "
                               f"(t = {self.time:g} s); that rank reports it. The run stops at the last good state.")
        return local

    def force_breakdown(self, i, x, v, rho) -> dict[str, float]:
        return {}  # its evaluations are collective; only one rank would ask

    def step(self, dt_limit=None, dt_rule=None, at_half=None) -> float:
        t_start, comm_start = time.perf_counter(), sum(self.comm_seconds.values())
        dt = super().step(dt_limit=dt_limit, dt_rule=dt_rule, at_half=at_half)
        t0 = time.perf_counter()
        self._busy += (t0 - t_start) - (sum(self.comm_seconds.values()) - comm_start)
        self._migrate()
        if self.steps % REBALANCE_EVERY == 0:
            self._rebalance()
        self.comm_seconds["migrate"] += time.perf_counter() - t0
        return dt

    def _rebalance(self) -> None:
        """Re-cut the boxes when the ranks' compute time (waits excluded) differs by more
        than IMBALANCE, weighting each particle by its rank's cost per particle."""
        busy = self.comm.allgather((self._busy, self.n))
        self._busy = 0.0
        times = np.array([b[0] for b in busy])
        if times.max() <= IMBALANCE * times.mean():
            return
        self.rebalances += 1
        cost = max(times[self.rank], 1e-12) / max(self.n, 1)
        # the cuts from a sample (every stride-th particle of each rank, ~REBALANCE_SAMPLE in
        # all), then only the particles whose owner changed move
        stride = max(1, int(sum(b[1] for b in busy) // REBALANCE_SAMPLE))
        sample = self.comm.allgather((self.x[::stride], cost))
        X = np.concatenate([p[0] for p in sample])
        W = np.concatenate([np.full(len(p[0]), p[1]) for p in sample])
        self.boxes = rcb_boxes(X, self.size, self.dim, W)
        self._migrate()

    def check_finite(self) -> None:
        bad = self.comm.allgather(not (np.isfinite(self.x).all() and np.isfinite(self.v).all()
                                       and np.isfinite(self.rho).all()))
        if any(bad):
            if bad[self.rank]:
                super().check_finite()
            raise FloatingPointError(f"a fluid particle on rank {bad.index(True)} became non-finite by "
                                     f"t = {self.time:g} s")

    def reduce_load(self, force: np.ndarray, torque: np.ndarray) -> None:
        """Sum a hook's per-rank force and torque arrays over ranks (in place)."""
        from mpi4py import MPI
        self.comm.Allreduce(MPI.IN_PLACE, force, op=MPI.SUM)
        self.comm.Allreduce(MPI.IN_PLACE, torque, op=MPI.SUM)

    # ---------------------------------------------------------------- checkpoints
    def checkpoint_state(self) -> dict:
        """All particles' state in id order, gathered to rank 0 (collective; the other ranks
        get their own part, unused)."""
        state = super().checkpoint_state()
        parts = self.comm.gather((self.ids, self.x, self.v, self.rho), root=0)
        if self.rank == 0:
            order = np.argsort(np.concatenate([p[0] for p in parts]))
            for k, name in enumerate(("x", "v", "rho"), start=1):
                state[name] = np.concatenate([p[k] for p in parts])[order]
        return state

    def restore_state(self, d: dict) -> None:
        """Continue from a checkpoint's global arrays: cut them into boxes afresh (so the
        summation order, and hence the last bits, may differ from the interrupted run)."""
        if d["x"].shape[0] != self.n_global:
            raise StateMismatchError(f"the checkpoint has {d['x'].shape[0]} fluid particles, the scene {self.n_global}")
        self.time, self.steps = float(d["time"]), int(d["steps"])
        self.last_dt, self.last_p6, self.last_a_max = float(d["last_dt"]), float(d["last_p6"]), float(d["last_a_max"])
        n = self.n_global
        self._repartition(np.asarray(d["x"], float), np.asarray(d["v"], float), np.asarray(d["rho"], float),
                          np.full(n, self.mass0), np.arange(n, dtype=np.int64))

    # ---------------------------------------------------------------- output
    def gathered(self) -> dict | None:
        """All particles' position, velocity, density, pressure in id order, on rank 0
        (None elsewhere): the output's fields."""
        parts = self.comm.gather((self.ids, self.x, self.v, self.rho, self.pressure()), root=0)
        if self.rank != 0:
            return None
        ids = np.concatenate([p[0] for p in parts])
        order = np.argsort(ids)
        return {"position": np.concatenate([p[1] for p in parts])[order],
                "velocity": np.concatenate([p[2] for p in parts])[order],
                "density": np.concatenate([p[3] for p in parts])[order],
                "pressure": np.concatenate([p[4] for p in parts])[order]}

    def kinetic_energy(self) -> float:
        return float(self.comm.allreduce(super().kinetic_energy()))

    def balance(self) -> list[int]:
        """Own particle count per rank."""
        return self.comm.allgather(self.n)
