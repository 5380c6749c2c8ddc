"""The SPH halo exchange under MPI (:mod:`sph.parallel`): its cost per step at 2 and 4
ranks, against particle count, for each exchange and against another checkout (``--baseline``).

    python -m coupler.bench.halo --sizes 50000 200000 --ranks 2 4 --baseline /path/to/old/checkout

The case is the 2D dam break at about N particles (``coupler bench scaling``'s), one Numba
thread per rank. After 3 warm-up steps each run times ``steps`` steps (ms per step, and of
it the seconds in the halo exchange and in migration, per rank) and then, the fluid at rest
in that state, ``calls`` halo exchanges alone, each after a barrier (``exchange ms``: the
exchange without the wait for the slowest rank's compute, which the in-step halo time
includes; its median and its fastest call, the cost with the least scheduling noise).
Configurations run ``repeats`` times, interleaved; the median run is reported.
``--local 2 4 8 16 64`` measures instead one rank's own work per exchange without transport
(:func:`local_cost`: the selection against every other rank's box and the pickling, before;
against the neighbour ranks' boxes and the packing, now), in one process.
This file runs as the worker too (``mpirun ... python halo.py worker VARIANT N STEPS CALLS``),
importing ``coupler`` and ``sph`` from PYTHONPATH: the baseline's are used as they are, so it
only calls what both have (``local_particles``, ``comm_seconds``).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

A = 0.05715  # the dam break's column width (m): coupler.bench.scaling's spacing rule


def worker(variant: str, particles: int, steps: int, calls: int) -> None:
    """Inside mpirun: rank 0 prints one JSON line (see module doc)."""
    import numpy as np
    from mpi4py import MPI

    import sph.parallel as P
    from coupler.scene import load_scene
    if variant != "baseline":
        P.EXCHANGE = variant
    comm = MPI.COMM_WORLD
    scene = load_scene("dam_break", [f"sph.spacing={A * (2.0 / particles) ** 0.5!r}"])
    f = P.DistributedFluid(*scene.fluid_setup(), comm)
    for _ in range(3):
        f.step()
    comm.Barrier()
    for k in f.comm_seconds:
        f.comm_seconds[k] = 0.0
    f.halo_counts.clear()
    t0 = time.perf_counter()
    for _ in range(steps):
        f.step()
    comm.Barrier()
    wall = time.perf_counter() - t0
    in_step = dict(f.comm_seconds)
    halo = float(np.mean(f.halo_counts))
    alone = []
    for _ in range(calls):
        comm.Barrier()
        t1 = time.perf_counter()
        f.local_particles(f.x, f.v, f.rho)
        alone.append(time.perf_counter() - t1)
    mine = {"own": f.n, "halo": halo, "halo_ms": 1e3 * in_step["halo"] / steps,
            "migrate_ms": 1e3 * in_step["migrate"] / steps, "exchange_ms": 1e3 * float(np.median(alone)),
            "exchange_min_ms": 1e3 * float(np.min(alone))}
    per_rank = comm.gather(mine, root=0)
    if comm.Get_rank() == 0:
        print(json.dumps({"variant": variant, "particles": f.n_global, "ranks": comm.Get_size(), "steps": steps,
                          "ms_per_step": 1e3 * wall / steps, "per_rank": per_rank}))


def local_cost(particles: int, rank_counts: list[int], repeats: int = 5) -> list[dict]:
    """One rank's own work per halo exchange, without transport (one process, no MPI): the
    2D dam break at about ``particles`` particles cut into R boxes; for the rank with the
    most neighbours, the median seconds of (before) testing its particles against every
    other rank's box and pickling the selections, as ``comm.alltoall`` of Python objects
    does, and (now) testing them against its neighbour ranks' boxes only and packing
    float64 rows (:func:`sph.parallel.select_near`, :func:`sph.parallel.pack_rows`)."""
    import pickle

    import numpy as np

    import sph.parallel as P
    from coupler.scene import load_scene
    scene = load_scene("dam_break", [f"sph.spacing={A * (2.0 / particles) ** 0.5!r}"])
    params, state = scene.fluid_setup()
    X, V, R, M = (np.ascontiguousarray(a, dtype=float) for a in (state.position, state.velocity, state.density,
                                                                 state.mass))
    width = 2.1 * params.h
    out = []
    for ranks in rank_counts:
        boxes = P.rcb_boxes(X, ranks, 2)
        plan = P.neighbour_plan(P.halo_boxes(boxes, np.zeros(3, bool), np.zeros(3), np.zeros(3)), width,
                                np.zeros((1, 3)))
        r = int(np.argmax([len({s for s, _ in p}) for p in plan]))
        mine = P.owners(X, boxes) == r
        x, v, rho, m = (np.ascontiguousarray(a[mine]) for a in (X, V, R, M))
        ids = np.flatnonzero(mine)
        idx = np.empty(len(x), dtype=np.int64)

        def before():
            parts = []
            for s in range(ranks):
                if s != r:
                    sel = P.near_box(x, boxes[s], width)
                    parts.append(pickle.loads(pickle.dumps((x[sel], v[sel], rho[sel], m[sel]), protocol=5)))
            return sum(len(q[0]) for q in parts)

        def now():
            rows = 0
            for s, k in plan[r]:
                c = P.select_near(x, len(x), boxes[s], width, np.zeros(3), idx)
                buf = np.empty((c, P.HALO_COLUMNS))
                P.pack_rows(x, v, rho, m, ids, idx[:c].copy(), c, np.zeros(3), buf, 0, False)
                rows += c
            return rows
        before(), now()  # compiled
        t_b, t_n = [], []
        for _ in range(repeats):  # interleaved
            t0 = time.perf_counter()
            nb = before()
            t_b.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            nn = now()
            t_n.append(time.perf_counter() - t0)
        assert nb == nn, (nb, nn)
        row = {"particles": len(X), "ranks": ranks, "own": int(mine.sum()), "neighbours": len({s for s, _ in plan[r]}),
               "halo_sent": nb, "before_ms": 1e3 * float(np.median(t_b)), "now_ms": 1e3 * float(np.median(t_n))}
        print(f"{row['particles']:7d} particles, {ranks:3d} ranks: rank {r} owns {row['own']:6d}, "
              f"{row['neighbours']:2d} neighbours, sends {nb:5d}; before {row['before_ms']:7.3f} ms, "
              f"now {row['now_ms']:7.3f} ms", flush=True)
        out.append(row)
    return out


def run(variant: str, ranks: int, particles: int, steps: int, calls: int, path: str) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               PYTHONPATH=path)
    cmd = ["mpirun", "-np", str(ranks), "--oversubscribe", sys.executable, os.path.abspath(__file__), "worker",
           variant, str(particles), str(steps), str(calls)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-2000:])
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50000, 200000], help="fluid particles (2D dam break)")
    ap.add_argument("--ranks", type=int, nargs="+", default=[2, 4])
    ap.add_argument("--variants", nargs="+", default=["p2p", "alltoallv"], choices=["p2p", "alltoallv"])
    ap.add_argument("--baseline", default=None, help="a checkout of an earlier version, run as 'baseline'")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--calls", type=int, default=20, help="halo exchanges timed alone, after the steps")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    ap.add_argument("--local", type=int, nargs="*", default=None, metavar="R",
                    help="instead: one rank's own work per exchange (no MPI) for these rank counts (local_cost)")
    a = ap.parse_args(argv)
    if a.local is not None:
        rows = [q for n in a.sizes for q in local_cost(n, a.local or [2, 4, 8, 16, 64], max(a.repeats, 5))]
        if a.json:
            from . import write_json
            write_json(a.json, {"local": rows})
        return 0
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    configs = ([("baseline", a.baseline)] if a.baseline else []) + [(v, here) for v in a.variants]
    rows = []
    for n in a.sizes:
        for r in a.ranks:
            runs = {c[0]: [] for c in configs}
            for _ in range(max(1, a.repeats)):
                for variant, path in configs:  # interleaved: a slow spell hits every variant alike
                    runs[variant].append(run(variant, r, n, a.steps, a.calls, path))
            for variant, got in runs.items():
                got.sort(key=lambda q: q["ms_per_step"])
                row = got[len(got) // 2]
                row["ms_per_step_runs"] = [q["ms_per_step"] for q in got]
                row["load"] = open("/proc/loadavg").read().split()[0] if os.path.exists("/proc/loadavg") else "?"
                rows.append(row)
                pr = row["per_rank"]
                mean = {k: sum(q[k] for q in pr) / len(pr)
                        for k in ("halo", "halo_ms", "migrate_ms", "exchange_ms", "exchange_min_ms")}
                print(f"{row['particles']:7d} {r:2d} ranks {variant:>9}: {row['ms_per_step']:8.1f} ms/step, halo "
                      f"{mean['halo']:6.0f} particles, in-step halo {mean['halo_ms']:6.2f} ms, migrate "
                      f"{mean['migrate_ms']:5.2f} ms, exchange alone {mean['exchange_ms']:6.3f} ms (fastest "
                      f"{mean['exchange_min_ms']:6.3f}) (load {row['load']})",
                      flush=True)
    if a.json:
        from . import write_json
        write_json(a.json, {"rows": rows})
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "worker":
        # run as a file, its folder is first on sys.path: its sph.py would hide the package sph
        here_dir = os.path.dirname(os.path.abspath(__file__))
        sys.path[:] = [q for q in sys.path if os.path.abspath(q or ".") != here_dir]
        worker(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]))
    else:
        sys.exit(main())
