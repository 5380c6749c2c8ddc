"""``coupler bench sph``: throughput of the SPH solver on a 2D dam break.

The shipped ``dam_break`` scene's column (a x 2a) at the spacing that gives about N
particles, run a few steps to warm up (compilation is excluded), then ``steps`` full
predictor-corrector steps (two force evaluations each) timed, with 1 and 2 threads.
Reported: particle-steps per second, pair interactions per second (pairs within 2h, both
directions, both evaluations, ghosts included), ms per step, and peak resident memory.
"""
from __future__ import annotations

import resource
import time

import numba
import numpy as np

from ..scene import load_scene
from . import write_json

A = 0.05715


def dam_break(n: int):
    """The dam-break scene with about n fluid particles."""
    s = A * (2.0 / n) ** 0.5
    return load_scene("dam_break", [f"sph.spacing={s!r}"])


def count_pairs(solver) -> int:
    """Pairs within 2h (each direction) seen by the real particles in one evaluation."""
    from scipy.spatial import cKDTree
    ghosts = solver.ghost_positions(solver.rates(solver.x, solver.v, solver.rho).n_ghosts)
    d = solver.dim
    x = np.concatenate([solver.x, ghosts])[:, :d]
    found = cKDTree(x).query_ball_point(x[: solver.n], 2.0 * solver.h, return_length=True)
    return int(np.sum(found) - solver.n)


def run_one(n: int, threads: int, steps: int) -> dict:
    from sph.solver import FluidSolver
    numba.set_num_threads(threads)
    solver = FluidSolver(*dam_break(n).fluid_setup())
    for _ in range(3):
        solver.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        solver.step()
    wall = time.perf_counter() - t0
    pairs = count_pairs(solver)
    return {"particles": solver.n, "threads": threads, "steps": steps, "ms_per_step": 1e3 * wall / steps,
            "particle_steps_per_s": solver.n * steps / wall, "pairs_per_s": 2 * pairs * steps / wall,
            "pairs_per_particle": pairs / solver.n,
            "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main(sizes: list[int], steps: int, json_path: str | None, threads: list[int] | None = None) -> int:
    threads = threads or sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)})
    rows = [run_one(n, t, steps) for n in sizes for t in threads]
    print(f"{'particles':>10} {'threads':>7} {'ms/step':>9} {'M particle-steps/s':>19} {'M pairs/s':>10} "
          f"{'pairs/particle':>14} {'peak RSS MiB':>12}")
    for r in rows:
        print(f"{r['particles']:10d} {r['threads']:7d} {r['ms_per_step']:9.2f} {r['particle_steps_per_s'] / 1e6:19.3f} "
              f"{r['pairs_per_s'] / 1e6:10.1f} {r['pairs_per_particle']:14.1f} {r['peak_rss_MiB']:12.1f}")
    write_json(json_path, {"rows": rows})
    return 0
