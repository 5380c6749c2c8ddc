"""``coupler bench coupled``: where a coupled step's time goes.

A 2D tank 1 m wide with water 0.5 m deep at the spacing that gives about N fluid particles
(20k at s = 5 mm) and a 10 x 10 lattice of granite spheres (r = 0.015 m, 8 cm apart) in
the water, settling from rest under MLJ, ghosts (mode A), friction, Hertz contacts with
damping and the walls. After a few warm-up steps (compilation excluded), ``steps`` coupled
steps are timed on each DEM backend available, split into ``sph`` (the fluid step without
the fluid-solid kernel), ``solid`` (MLJ, ghosts, friction), ``dem`` (the backend's
substeps) and ``exchange`` (sphere state read, midpoint prediction, load hand-over).
"""
from __future__ import annotations

import resource
import time

import numpy as np

from ..scene import build_scene
from . import write_json

WIDTH, DEPTH, R_S = 1.0, 0.5, 0.015


def tank(n_fluid: int, n_side: int = 10, mode: str = "subcycled") -> dict:
    """The benchmark scene as a dict: about n_fluid particles, n_side^2 spheres."""
    s = ((WIDTH * DEPTH - n_side ** 2 * np.pi * R_S ** 2) / n_fluid) ** 0.5  # n_fluid after carving the spheres
    xs = 0.5 * WIDTH + 0.08 * (np.arange(n_side) - 0.5 * (n_side - 1))
    ys = 0.05 + 0.04 * np.arange(n_side)
    spheres = [{"material": "granite", "radius": R_S, "position": [float(x), float(y)]} for y in ys for x in xs]
    return {
        "name": "bench_coupled", "dimension": 2,
        "effects": ["gravity", "sph", "artificial_viscosity", "wall_ghosts", "wall_repulsion", "mlj", "ghosts",
                    "friction", "hertz", "damping", "walls"],
        "domain": {"lo": [0.0, 0.0], "hi": [WIDTH, 0.6], "walls": True},
        "materials": {"granite": {"E": 6.0e10, "nu": 0.25, "density": 2650.0, "restitution": 0.5}},
        "spheres": spheres,
        "fluid": [{"lo": [0.0, 0.0], "hi": [WIDTH, DEPTH]}],
        "sph": {"spacing": float(s), "u_ref": 2.3, "alpha": 0.1},
        "coupling": {"reference_force": "dynamic", "settling_speed": 0.45, "y_eq": 0.36, "mode": mode},
        "numerics": {"t_end": 1.0, "max_closing_speed": 1.0},
        "output": {"enabled": False},
    }


def run_one(backend_name: str, n_fluid: int, steps: int) -> dict:
    from ..coupling.stepper import CoupledStepper
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    scene = build_scene(tank(n_fluid))
    dt = choose_step(scene).dt
    backend = make_backend(backend_name, scene, dt=dt)
    st = CoupledStepper(scene, backend, dt)
    for _ in range(3):
        st.step()
    for k in st.timers:
        st.timers[k] = 0.0
    sub0 = st.dem_steps
    t0 = time.perf_counter()
    for _ in range(steps):
        st.step()
    wall = time.perf_counter() - t0
    backend.close()
    tm = st.timers
    return {"backend": backend_name, "fluid_particles": st.fluid.n, "spheres": scene.spheres.count, "steps": steps,
            "dem_substeps_per_step": (st.dem_steps - sub0) / steps, "ms_per_step": 1e3 * wall / steps,
            **{f"{k}_ms": 1e3 * v / steps for k, v in tm.items()},
            **{f"{k}_share": v / wall for k, v in tm.items()},
            "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main(sizes: list[int], steps: int, json_path: str | None) -> int:
    from ..dem import available_backends
    rows = [run_one(b, n, steps) for n in sizes for b in available_backends()]
    print(f"{'backend':>9} {'fluid':>7} {'spheres':>7} {'DEM sub':>7} {'ms/step':>8} {'sph ms':>7} {'solid ms':>8} "
          f"{'dem ms':>7} {'exch ms':>7} {'exchange %':>10} {'peak MiB':>8}")
    for r in rows:
        print(f"{r['backend']:>9} {r['fluid_particles']:7d} {r['spheres']:7d} {r['dem_substeps_per_step']:7.1f} "
              f"{r['ms_per_step']:8.2f} {r['sph_ms']:7.2f} {r['solid_ms']:8.3f} {r['dem_ms']:7.3f} "
              f"{r['exchange_ms']:7.3f} {100 * r['exchange_share']:10.2f} {r['peak_rss_MiB']:8.1f}")
    write_json(json_path, {"rows": rows})
    return 0
