"""``coupler bench scaling``: strong scaling of the SPH decomposition from 1 to N ranks.

Cases: the 2D dam break at about ``particles`` particles (default 200k) and the coupled
settling scene (s = 2.5 mm, ~19k particles, one sphere, native DEM). Each is run as
``mpirun -np R`` with one Numba thread per rank (R ranks use R cores), after 3 warm-up
steps; also 1 rank with R threads, the shared-memory alternative. Each configuration runs
``repeats`` times, interleaved, and the median is reported. Reported per run: ms
per step, speed-up over 1 rank x 1 thread, and per rank the own particle count (load
balance), the mean halo received per evaluation and the seconds in halo exchange,
migration and reductions.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

from . import write_json

A = 0.05715


def worker(case: str, particles: int, steps: int) -> None:
    """Run inside mpirun: time ``steps`` steps, rank 0 prints one JSON line."""
    from ..runner import _fluid_solver, mpi_world_size
    from ..scene import load_scene
    if case == "dam_break":
        s = A * (2.0 / particles) ** 0.5
        scene = load_scene("dam_break", [f"sph.spacing={s!r}"])
        solver = _fluid_solver(scene)

        def step():
            solver.step()
    else:
        from ..coupling.stepper import CoupledStepper
        from ..dem import make_backend
        from ..dem.timestep import choose_step
        scene = load_scene("settling", ["sph.spacing=0.0025"])
        backend = make_backend("native", scene)
        solver = _fluid_solver(scene)
        stepper = CoupledStepper(scene, backend, choose_step(scene).dt, fluid=solver)

        def step():
            stepper.step()
    for _ in range(3):
        step()
    comm = getattr(solver, "comm", None)
    if comm is not None:
        comm.Barrier()
        for k in solver.comm_seconds:
            solver.comm_seconds[k] = 0.0
        solver.halo_counts.clear()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    if comm is not None:
        comm.Barrier()
    wall = time.perf_counter() - t0
    mine = {"own": solver.n, "halo_mean": (sum(solver.halo_counts) / max(len(solver.halo_counts), 1)
                                             if comm is not None else 0.0),
            **({f"{k}_s": v for k, v in solver.comm_seconds.items()} if comm is not None else {})}
    per_rank = comm.gather(mine, root=0) if comm is not None else [mine]
    if comm is None or comm.Get_rank() == 0:
        n = getattr(solver, "n_global", solver.n)
        print(json.dumps({"case": case, "particles": n, "ranks": mpi_world_size(), "steps": steps,
                          "ms_per_step": 1e3 * wall / steps, "per_rank": per_rank}))


def run(case: str, ranks: int, threads: int, particles: int, steps: int) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = [sys.executable, "-m", "coupler.bench.scaling", case, str(particles), str(steps)]
    if ranks > 1:
        cmd = ["mpirun", "-np", str(ranks), "--oversubscribe", "--bind-to", "core"] + cmd
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-2000:])
    row = json.loads(p.stdout.strip().splitlines()[-1])
    row["threads"] = threads
    return row


def main(particles: int, steps: int, ranks: int, json_path: str | None, repeats: int = 3) -> int:
    """Each configuration ``repeats`` times, interleaved (so a slow spell of a shared machine
    hits all three alike); the row is the median run, with every run's ms/step kept."""
    rows = []
    configs = [(1, 1), (1, ranks), (ranks, 1)]
    for case in ("dam_break", "settling"):
        runs = {c: [] for c in configs}
        for _ in range(max(1, repeats)):
            for c in configs:  # the settling step is ~10x cheaper: 5x the steps for a steadier time
                runs[c].append(run(case, c[0], c[1], particles, steps if case == "dam_break" else 5 * steps))
        picked = []
        for c in configs:
            ordered = sorted(runs[c], key=lambda r: r["ms_per_step"])
            row = ordered[len(ordered) // 2]
            row["ms_per_step_runs"] = [r["ms_per_step"] for r in runs[c]]
            picked.append(row)
        for r in picked:
            r["speedup"] = picked[0]["ms_per_step"] / r["ms_per_step"]
        rows += picked
    print(f"{'case':>10} {'particles':>9} {'ranks':>5} {'threads':>7} {'ms/step':>9} {'speed-up':>8}  per rank: own / "
          f"halo / halo s / migrate s / reduce s")
    for r in rows:
        ranks_txt = "; ".join(f"{q['own']} / {q['halo_mean']:.0f} / {q.get('halo_s', 0):.2f} / "
                              f"{q.get('migrate_s', 0):.2f} / {q.get('reduce_s', 0):.2f}" for q in r["per_rank"])
        print(f"{r['case']:>10} {r['particles']:9d} {r['ranks']:5d} {r['threads']:7d} {r['ms_per_step']:9.2f} "
              f"{r['speedup']:8.2f}  {ranks_txt}")
    write_json(json_path, {"rows": rows})
    return 0


if __name__ == "__main__":
    worker(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
