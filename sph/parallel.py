"""SPH over MPI ranks: recursive coordinate bisection, halos of width 2h, global step size.

Every rank is handed the same particles (the coupler: every rank reads the scene), cuts them into boxes by
recursive coordinate bisection (at each level the ranks are halved and the particles split
at the matching quantile along the longest axis of their bounding box; outer faces are
open, so every point has exactly one owner) and keeps its own particles. Each force
evaluation (two per step) first gets from its neighbour ranks their own particles within
2.1h of its box (2h and a skin for the predictor's move; wider by the force hook's
``halo_reach``, e.g. the coupler's mode-B sphere ghosts, whose parent may be up to
2h + 2 min(2h, r_s) away) (the halo: position, velocity, density, mass); the halo takes part
in the pair sums, the wall ghosts and the hook's forces (mode-B sphere ghosts) as neighbours
only, so each rank gets the rates of its own particles exactly as one process would, up to
summation order.

**Neighbour ranks** (:func:`neighbour_plan`): from the boxes, every rank lists the ranks
whose box, grown by the halo width, touches its own (recomputed whenever the boxes are cut
again, or the width changes); halos and migrating particles travel only between these, as
packed float64 rows (8 per halo particle: position, velocity, density, mass; 9 per migrant,
with its id) in one message per pair and direction (``Isend``; ``Mprobe`` gives the size;
see :data:`EXCHANGE`). The halo arrives in source-rank order, each source's rows in its own
order, as the all-rank exchange that preceded it had it: with the same boxes the results are
bitwise those of that exchange.

**Periodic axes** (SPEC section 6): positions stay in [lo, hi) along a periodic axis; the
halo boxes are closed at the domain's faces there (:func:`halo_boxes`) and the neighbour
test also tries the box shifted by +-L (every combination over the periodic axes:
:func:`period_shifts`). A rank sends to rank s, under shift o, its particles whose copy
x + o lies within the halo width of s's box, shifted by o; where s is the rank itself (its
box spans the period) those copies are its own periodic images, made here without a
message. The solver then makes none of its own (``own_images``), and it makes the wall
ghosts of every halo particle, shifted ones included: for walls on the non-periodic axes,
the wall ghost of an image is the image of the wall ghost, so each image exists once, as in
one process (:func:`sph.kernels.periodic_images`).

The (P6) step uses the global largest speed and acceleration (``Allreduce`` MAX), so all
ranks take the same step. After every step, particles that crossed into another box move
there (a neighbour's: a particle moves far less than the halo width in a step); every
``REBALANCE_EVERY`` steps the ranks compare their compute time (communication waits left
out), and when the busiest is more than 5 % above the mean the boxes are cut again from all
positions (a sample of about 20 000), each weighted by its rank's measured cost per
particle (particles near walls cost more: they carry wall ghosts); then only the particles
whose owner changed move (to any rank: ``Alltoallv``).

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
HALO_COLUMNS = 8  # a halo particle's row: position (3), velocity (3), density, mass
MIGRANT_COLUMNS = 9  # a migrating particle's: the same and its id
TAG_HALO, TAG_MIGRATE = 11, 12
#: **[choice]** how halos and migrants travel: "p2p", Isend to each neighbour rank and, per
#: neighbour, Mprobe + Mrecv (the message carries its size: one message per pair and
#: direction, empty ones included, and only neighbours talk); or "alltoallv", one Alltoall of
#: the counts and one Alltoallv of the rows, in which every rank takes part. Measured
#: (docs/benchmarks.md, "SPH halo exchange"; 2 loaded cores): the two are the same within the
#: noise at 2 and 4 ranks (fastest exchange at 200k on 4 ranks: 1.59 and 1.50 ms; the old
#: pickled all-rank exchange 5.39 ms); p2p is the default because only neighbours talk, so
#: its cost does not grow with the rank count. Re-cut boxes (every REBALANCE_EVERY steps at
#: most) let any particle change owner: that migration always uses Alltoallv.
EXCHANGE = "p2p"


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


@jit
def select_near(x, n, box, width, shift, idx):
    """Indices (into ``idx``, from 0; returns how many) of the first n points x whose copy
    x + shift (m, (3,)) lies within ``width`` (m) of ``box`` (2, 3), closed per axis: the
    test of :func:`near_box` on the shifted points (with a zero shift the very same one)."""
    c = 0
    for i in range(n):
        ok = True
        for k in range(3):
            q = x[i, k] + shift[k]
            if q < box[0, k] - width or q > box[1, k] + width:
                ok = False
                break
        if ok:
            idx[c] = i
            c += 1
    return c


@jit
def pack_rows(x, v, rho, m, ids, idx, count, shift, out, at, with_ids):
    """Rows at..at+count of ``out`` (rows, 8 or 9) from the particles idx[:count]: position
    + shift (m), velocity (m/s), density (kg/m^3), mass (kg) and, with ``with_ids``, the id
    (as a float64: exact below 2^53)."""
    for j in range(count):
        i = idx[j]
        r = at + j
        for k in range(3):
            out[r, k] = x[i, k] + shift[k]
            out[r, 3 + k] = v[i, k]
        out[r, 6] = rho[i]
        out[r, 7] = m[i]
        if with_ids:
            out[r, 8] = ids[i]


def period_shifts(periodic: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray) -> np.ndarray:
    """The copies (K, 3) of space a rank's halo may come from: the zero shift first, then
    every combination of +L_k and -L_k (L_k = box_hi[k] - box_lo[k], m) over the periodic
    axes (2, 8 or 26 more for one, two or three periodic axes)."""
    axes = [k for k in range(3) if periodic[k]]
    out = [np.zeros(3)]
    for combo in np.ndindex(*([3] * len(axes))):
        if not any(combo):
            continue
        o = np.zeros(3)
        for a, c in zip(axes, combo):
            o[a] = (0.0, 1.0, -1.0)[c] * (box_hi[a] - box_lo[a])
        out.append(o)
    return np.array(out)


def halo_boxes(boxes: np.ndarray, periodic: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray) -> np.ndarray:
    """The bisection boxes (ranks, 2, 3) with their open outer faces closed at the domain's
    faces along the periodic axes (a periodic axis's positions stay in [lo, hi), so the
    clipped box holds the same particles; its shifted copies are then finite). Ownership
    keeps the open boxes (:func:`owners`)."""
    out = np.array(boxes, dtype=float)
    for k in range(3):
        if periodic[k]:
            out[:, 0, k] = np.maximum(out[:, 0, k], box_lo[k])
            out[:, 1, k] = np.minimum(out[:, 1, k], box_hi[k])
    return out


def neighbour_plan(boxes: np.ndarray, width: float, shifts: np.ndarray) -> list[list[tuple[int, int]]]:
    """For every rank r, the (s, k) with rank r's box, shifted by shifts[k] and grown by
    ``width`` (m), touching rank s's box (``boxes``: :func:`halo_boxes`), (r, 0) left out:
    the ranks r sends halo particles to, and under which shift. Every rank computes all
    ranks' lists from the same boxes, so what r sends to s, s expects from r. The test is
    widened by a relative 1e-9 (and 1e-300 m), so round-off can only add a pair that
    exchanges nothing, never drop one."""
    ranks = boxes.shape[0]
    w = width * (1.0 + 1e-9) + 1e-300
    out: list[list[tuple[int, int]]] = [[] for _ in range(ranks)]
    lo, hi = boxes[:, 0, :], boxes[:, 1, :]  # (ranks, 3)
    for k, o in enumerate(shifts):
        # touch[r, s]: [lo_r + o - w, hi_r + o + w] meets [lo_s, hi_s] on every axis
        a = (lo[:, None, :] + o - w) <= hi[None, :, :]
        b = lo[None, :, :] <= (hi[:, None, :] + o + w)
        touch = np.all(a & b, axis=2)
        for r in range(ranks):
            for s in np.flatnonzero(touch[r]):
                if k == 0 and s == r:
                    continue
                out[r].append((int(s), k))
    for r in range(ranks):
        out[r].sort()  # by destination, then by shift (the zero shift first)
    return out


class DistributedFluid(FluidSolver):
    """The SPH solver on this rank's particles (see module doc); every rank passes the same
    ``params`` and ``state`` (all particles); comm: an mpi4py communicator."""

    def __init__(self, params: SPHParams, state: FluidState, comm):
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
        # periodic axes: the halo brings the images across a periodic face (from the rank on
        # the other side, shifted by the period; from this rank itself where its box spans
        # the period), so the solver makes none of its own (sph.solver.FluidSolver.rates):
        # each image exists once
        self.own_images = False
        self.shifts = period_shifts(self.periodic, np.asarray(self.box_lo, float), np.asarray(self.box_hi, float)) \
            if self.periodic.any() else np.zeros((1, 3))
        self.exchange = EXCHANGE
        self.halo_counts = []  # halo particles received per evaluation (for the benchmark)
        self._local = None  # (x, v, rho, m) buffers: own particles, then the halo
        self._plan = None  # (key, sends, receives, partners): see _neighbour_ranks
        self._idx_scratch = None  # select_near's index buffer
        self._cut = 0  # bumped whenever the boxes are cut (again)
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
        self._cut += 1
        mine = owners(X, self.boxes) == self.rank
        self._keep(X[mine], V[mine], R[mine], M[mine], I[mine])

    def _neighbour_ranks(self, width: float):
        """The neighbour-rank lists of the current boxes for a halo of ``width`` (m), kept
        until the boxes are cut again or the width changes: (sends: this rank's (s, k)
        pairs, see :func:`neighbour_plan`; receives: the ranks that send to this one,
        ascending; partners: both, ascending, the ranks a migrating particle can go to or
        come from)."""
        key = (self._cut, width)
        if self._plan is None or self._plan[0] != key:
            periods = np.asarray(self.box_hi, float) - np.asarray(self.box_lo, float)
            if self.periodic.any() and width >= periods[self.periodic].min():
                raise ValueError(f"the halo ({width:g} m: 2.1h and the force hook's reach) is as wide as the period "
                                 f"({periods[self.periodic].min():g} m): run this scene in one process")
            self._hboxes = halo_boxes(self.boxes, self.periodic, np.asarray(self.box_lo, float),
                                      np.asarray(self.box_hi, float))
            plan = neighbour_plan(self._hboxes, width, self.shifts)
            sends = plan[self.rank]
            receives = sorted({r for r in range(self.size) if r != self.rank
                               and any(s == self.rank for s, _ in plan[r])})
            partners = sorted(set(receives) | {s for s, _ in sends if s != self.rank})
            self._plan = (key, sends, receives, partners)
        return self._plan[1:]

    def _exchange(self, out: dict[int, np.ndarray], sources: list[int], cols: int, tag: int) -> dict[int, np.ndarray]:
        """Send ``out[d]`` (rows, cols) float64 to each rank d (an empty array too: the
        receiver expects one message from each of its ``sources``) and return what each
        source sent. With ``self.exchange == "p2p"`` only these ranks talk (Isend, then
        per source Mprobe for the size and Mrecv: one message per pair, no count round);
        with "alltoallv" one Alltoall of the counts and one Alltoallv of all ranks' rows
        (every rank takes part; ``out`` may then name any rank)."""
        from mpi4py import MPI
        if self.exchange == "alltoallv":
            return self._alltoallv(out, cols)
        reqs = [self.comm.Isend(np.ascontiguousarray(b), dest=d, tag=tag) for d, b in out.items()]
        got = {}
        status = MPI.Status()
        for s in sources:
            msg = self.comm.mprobe(source=s, tag=tag, status=status)
            buf = np.empty((status.Get_count(MPI.DOUBLE) // cols, cols))
            msg.Recv(buf)
            got[s] = buf
        MPI.Request.Waitall(reqs)
        return got

    def _alltoallv(self, out: dict[int, np.ndarray], cols: int) -> dict[int, np.ndarray]:
        """:meth:`_exchange` over all ranks: counts by Alltoall, rows by Alltoallv."""
        from mpi4py import MPI
        counts = np.zeros(self.size, dtype=np.int64)
        for d, b in out.items():
            counts[d] = b.shape[0] * cols
        incoming = np.empty(self.size, dtype=np.int64)
        self.comm.Alltoall(counts, incoming)
        sbuf = (np.concatenate([out[d].reshape(-1) for d in sorted(out) if counts[d]])
                if counts.any() else np.zeros(0))
        sdisp = np.zeros(self.size, dtype=np.int64)
        sdisp[1:] = np.cumsum(counts)[:-1]
        # out in destination order: the displacement of d is the rows of the ranks before it
        rdisp = np.zeros(self.size, dtype=np.int64)
        rdisp[1:] = np.cumsum(incoming)[:-1]
        rbuf = np.empty(int(incoming.sum()))
        self.comm.Alltoallv([sbuf, (counts.tolist(), sdisp.tolist()), MPI.DOUBLE],
                            [rbuf, (incoming.tolist(), rdisp.tolist()), MPI.DOUBLE])
        return {s: rbuf[rdisp[s]:rdisp[s] + incoming[s]].reshape(-1, cols)
                for s in range(self.size) if s != self.rank and incoming[s]}

    def _migrate(self, everywhere: bool = False) -> None:
        """Send the particles that left this rank's box to their new owners (only those:
        the others stay in place, in their order). After a step a particle moves far less
        than the halo width, so its new owner is a neighbour rank: only neighbours talk.
        ``everywhere`` (after the boxes were cut again): any rank may be the new owner,
        so all ranks exchange (Alltoallv)."""
        leaving = outside_box(self.x, self.boxes[self.rank])
        idx = np.flatnonzero(leaving)
        dest = owners(self.x[idx], self.boxes)
        if len(idx) and (dest < 0).any():
            raise FloatingPointError(f"fluid particle {int(self.ids[idx[dest < 0][0]])} is in no rank's box "
                                     f"(position {self.x[idx[dest < 0][0]].tolist()} m)")
        if everywhere:
            peers = [r for r in range(self.size) if r != self.rank]
        else:
            peers = self._neighbour_ranks(self._width())[2]
            stray = np.setdiff1d(np.unique(dest), peers)
            if len(stray):  # cannot happen below Mach 3 (RUNAWAY_MACH) with beta_s <= 0.5
                raise FloatingPointError(f"fluid particles of rank {self.rank} moved further than the halo width "
                                         f"({self._width():g} m) in one step, into rank {int(stray[0])}'s box")
        out = {}
        for r in peers:
            sel = idx[dest == r]
            buf = np.empty((len(sel), MIGRANT_COLUMNS))
            pack_rows(self.x, self.v, self.rho, self.m, self.ids, sel, len(sel), np.zeros(3), buf, 0, True)
            out[r] = buf
        if everywhere:
            got = self._alltoallv(out, MIGRANT_COLUMNS)
        else:
            got = self._exchange(out, peers, MIGRANT_COLUMNS, tag=TAG_MIGRATE)
        arrived = [got[r] for r in sorted(got) if len(got[r])]  # by source rank
        if not len(idx) and not arrived:
            return
        stay = ~leaving
        rows = np.concatenate(arrived) if arrived else np.zeros((0, MIGRANT_COLUMNS))
        self.x = np.ascontiguousarray(np.concatenate([self.x[stay], rows[:, 0:3]]))
        self.v = np.ascontiguousarray(np.concatenate([self.v[stay], rows[:, 3:6]]))
        self.rho = np.concatenate([self.rho[stay], rows[:, 6]])
        self.m = np.concatenate([self.m[stay], rows[:, 7]])
        self.ids = np.concatenate([self.ids[stay], rows[:, 8].astype(np.int64)])
        if self.n != len(self.ids):
            self.n = int(len(self.ids))
            self.acc = np.zeros((self.n, 3))
            self.drho = np.zeros(self.n)

    # ---------------------------------------------------------------- evaluation
    def _width(self) -> float:
        """The halo width (m): 2.1h and the force hook's halo_reach."""
        return self.halo_width + (self.hook.halo_reach if self.hook is not None else 0.0)

    def local_particles(self, x, v, rho):
        """Own particles, then the halo: from each neighbour rank in rank order (this rank's
        own periodic images in its place), the particles within the halo width of this box
        or, across a periodic face, of its shifted copy (shifted by the period)."""
        t0 = time.perf_counter()
        width = self._width()
        sends, receives, _ = self._neighbour_ranks(width)
        if self._idx_scratch is None or self._idx_scratch.shape[0] < self.n:
            self._idx_scratch = np.empty(int(self.n * 1.25) + 16, dtype=np.int64)
        idx = self._idx_scratch
        # what goes to each neighbour, per shift; rows packed into one float64 buffer per rank
        picked: dict[int, list] = {}
        for s, k in sends:
            c = select_near(x, self.n, self._hboxes[s], width, self.shifts[k], idx)
            picked.setdefault(s, []).append((idx[:c].copy(), k))
        out = {}
        for s, parts in picked.items():
            rows = sum(len(p[0]) for p in parts)
            buf = np.empty((rows, HALO_COLUMNS))
            at = 0
            for sel, k in parts:
                pack_rows(x, v, rho, self.m, self.ids, sel, len(sel), self.shifts[k], buf, at, False)
                at += len(sel)
            out[s] = buf
        mine = out.pop(self.rank, None)  # this rank's own periodic images: no message
        got = self._exchange(out, receives, HALO_COLUMNS, tag=TAG_HALO)
        if mine is not None:
            got[self.rank] = mine
        blocks = [got[r] for r in sorted(got) if len(got[r])]  # by source rank
        halo = sum(len(b) for b in blocks)
        self.halo_counts.append(halo)
        if not halo:
            self.comm_seconds["halo"] += time.perf_counter() - t0
            return x, v, rho, self.m, self.n
        total = self.n + halo
        if self._local is None or self._local[3].shape[0] < total:  # reused: no fresh pages per call
            cap = int(total * 1.25) + 16
            self._local = (np.empty((cap, 3)), np.empty((cap, 3)), np.empty(cap), np.empty(cap))
        xa, va, ra, ma = (a[:total] for a in self._local)
        xa[:self.n], va[:self.n], ra[:self.n], ma[:self.n] = x, v, rho, self.m
        at = self.n
        for b in blocks:
            e = at + len(b)
            xa[at:e], va[at:e], ra[at:e], ma[at:e] = b[:, 0:3], b[:, 3:6], b[:, 6], b[:, 7]
            at = e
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
        self._u_step = float(both[0])  # particle shifting's u_max (sph.shifting): the global one, as in one process
        return p6_step(self.h, self.c_s, self.beta_s, self._u_step, float(both[1]), self.nu)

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
        self._cut += 1  # the neighbour lists follow the new boxes (_neighbour_ranks)
        self._migrate(everywhere=True)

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
