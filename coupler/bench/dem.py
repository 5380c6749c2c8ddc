"""``coupler bench dem``: cost of a DEM step on the native backend and on LIGGGHTS.

A pile: N spheres (r = 5 mm, E = 5e7 Pa) on a simple cubic lattice resting in a walled box
under gravity, with Hertz, damping, tangential friction, rotation and walls. After a
warm-up (compilation and the first contacts), a fixed number of steps is timed.

Reported per size and backend: sphere-steps per second, microseconds per sphere-step, ms
per step, contacts per sphere, and the process's peak resident memory. The native backend
runs LIGGGHTS' variants (``force_velocity = "half_step"``, ``tangential_model =
"liggghts"``) so both do the same arithmetic. More tables:

- the cost of one exchange (set the external force and torque, advance one step, read the
  state) minus one DEM step, at 10, 1000 and 20 000 spheres;

- the same scene with 20 extra effects *registered* but not named by the scene (the step
  must cost the same: absent effects are not paid for);
- the step cost of gravity + Hertz + walls alone and with each other DEM effect added, at
  the smallest size.
"""
from __future__ import annotations

import resource
import time

import numpy as np

from ..effects import REGISTRY, Effect
from ..scene import build_scene
from . import write_json

ALL = ["gravity", "hertz", "damping", "tangential_friction", "rotation", "walls"]


def pile_scene(n: int, effects=None, same_as_liggghts: bool = True):
    """A lattice pile of about n spheres in a walled box (side chosen for n)."""
    r = 0.005
    side = int(round(n ** (1 / 3)))
    layers = int(np.ceil(n / side ** 2))
    width = side * 2 * r
    raw = {"name": f"bench_pile_{n}", "dimension": 3, "effects": list(effects or ALL),
           "domain": {"lo": [0.0, 0.0, 0.0], "hi": [width, width, (layers + 2) * 2 * r], "walls": True},
           "materials": {"g": {"E": 5e7, "nu": 0.25, "density": 2650.0, "restitution": 0.3, "friction": 0.5}},
           "packs": [{"kind": "lattice", "material": "g", "radius": r, "count": n, "spacing": 2 * r,
                      "lo": [0.0, 0.0, 0.0], "hi": [width, width, (layers + 2) * 2 * r]}],
           "numerics": {"t_end": 1.0}, "output": {"enabled": False}}
    if same_as_liggghts:
        raw["dem"] = {"force_velocity": "half_step", "tangential_model": "liggghts"}
    if "walls" not in raw["effects"]:
        raw["domain"]["walls"] = False
    return build_scene(raw, source="bench")


def time_steps(scene, steps: int, warmup: int = 200, backend: str = "native", repeats: int = 3) -> dict:
    """Time ``steps`` DEM steps after ``warmup`` steps, in one advance call; the best of
    ``repeats`` consecutive timings (the first call of a process also pays cache loading)."""
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    dt = choose_step(scene).dt
    b = make_backend(backend, scene, dt=dt)
    b.advance(warmup * dt, warmup)
    wall = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        b.advance(steps * dt, steps)
        wall = min(wall, time.perf_counter() - t0)
    n = b.count
    out = {"backend": backend, "spheres": n, "steps": steps, "dt": dt, "seconds": wall,
           "ms_per_step": 1e3 * wall / steps, "us_per_sphere_step": 1e6 * wall / (steps * n),
           "sphere_steps_per_s": steps * n / wall, "contacts_per_sphere": 2.0 * b.contact_stats().n_pairs / n,
           "peak_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    b.close()
    return out


def exchange_cost(n: int, backend: str, cycles: int = 200) -> dict:
    """Seconds of one exchange (set_external + advance 1 step + state) beyond one DEM step."""
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    scene = pile_scene(n)
    dt = choose_step(scene).dt
    b = make_backend(backend, scene, dt=dt)
    b.advance(50 * dt, 50)
    force = np.zeros((b.count, 3))
    t0 = time.perf_counter()
    b.advance(cycles * dt, cycles)
    per_step = (time.perf_counter() - t0) / cycles
    t0 = time.perf_counter()
    for k in range(cycles):
        force[:, 2] = 1e-6 * k
        b.set_external(force, force)
        b.advance(dt, 1)
        b.state()
    per_cycle = (time.perf_counter() - t0) / cycles
    b.close()
    return {"backend": backend, "spheres": b.count, "dem_step_us": 1e6 * per_step,
            "exchange_us": 1e6 * max(per_cycle - per_step, 0.0)}


def registry_comparison(n: int, steps: int) -> dict:
    """Step cost with the normal registry, and with 20 extra effects registered."""
    base = time_steps(pile_scene(n), steps)
    added = []
    try:
        for k in range(20):
            added.append(f"bench_unused_{k}")
            REGISTRY[added[-1]] = Effect(added[-1], "dem", "force", "registered for the benchmark, never named")
        extra = time_steps(pile_scene(n), steps)
    finally:
        for name in added:
            REGISTRY.pop(name, None)
    return {"spheres": n, "ms_per_step_plain": base["ms_per_step"], "ms_per_step_20_more_registered": extra["ms_per_step"],
            "ratio": extra["ms_per_step"] / base["ms_per_step"]}


def per_effect(n: int, steps: int) -> list[dict]:
    """Step cost of a resting pile with gravity, Hertz and walls, then with each optional
    effect added."""
    rows = []
    base = ["gravity", "hertz", "walls"]
    for extra in [None, "damping", "tangential_friction", "rotation"]:
        eff = base + ([extra] if extra else [])
        r = time_steps(pile_scene(n, eff), steps)
        rows.append({"effects": "+".join(eff), "ms_per_step": r["ms_per_step"]})
    r = time_steps(pile_scene(n), steps)
    rows.append({"effects": "all", "ms_per_step": r["ms_per_step"]})
    return rows


def main(sizes: list[int], steps: int, json_path: str | None) -> int:
    """Print the benchmark tables; optionally write them as JSON."""
    from ..dem import available_backends
    backends = [b for b in ("native", "liggghts") if b in available_backends()]
    results = [time_steps(pile_scene(n), steps, backend=b) for n in sizes for b in backends]
    print(f"{'backend':>9} {'spheres':>8} {'steps':>6} {'ms/step':>9} {'us/sphere-step':>15} {'sphere-steps/s':>15} "
          f"{'contacts/sphere':>15} {'peak RSS MiB':>12}")
    for r in results:
        print(f"{r['backend']:>9} {r['spheres']:8d} {r['steps']:6d} {r['ms_per_step']:9.3f} {r['us_per_sphere_step']:15.4f} "
              f"{r['sphere_steps_per_s']:15.3e} {r['contacts_per_sphere']:15.2f} {r['peak_rss_MiB']:12.1f}")
    ratios = []
    if "liggghts" in backends:
        for n in sizes:
            nat = next(r for r in results if r["spheres"] >= 0.9 * n and r["backend"] == "native" and r["spheres"] <= 1.1 * n)
            lig = next(r for r in results if r["spheres"] == nat["spheres"] and r["backend"] == "liggghts")
            ratios.append({"spheres": nat["spheres"], "native_over_liggghts": nat["us_per_sphere_step"] / lig["us_per_sphere_step"]})
            print(f"  {nat['spheres']} spheres: native / LIGGGHTS time per sphere-step = {ratios[-1]['native_over_liggghts']:.2f}")
    exchange = [exchange_cost(n, b) for n in (10, 1000, 20000) for b in backends]
    print(f"\n{'backend':>9} {'spheres':>8} {'DEM step (us)':>14} {'exchange (us)':>14}")
    for r in exchange:
        print(f"{r['backend']:>9} {r['spheres']:8d} {r['dem_step_us']:14.1f} {r['exchange_us']:14.1f}")
    reg = registry_comparison(sizes[0], steps)
    print(f"\nunused effects registered ({reg['spheres']} spheres, native): {reg['ms_per_step_plain']:.3f} ms/step plain, "
          f"{reg['ms_per_step_20_more_registered']:.3f} ms/step with 20 more registered (ratio {reg['ratio']:.3f})")
    eff = per_effect(sizes[0], steps)
    print(f"\nstep cost by effect ({sizes[0]} spheres, native):")
    for row in eff:
        print(f"  {row['effects']:<44} {row['ms_per_step']:8.3f} ms/step")
    write_json(json_path, {"sizes": results, "native_over_liggghts": ratios, "exchange": exchange, "registry": reg,
                           "per_effect": eff})
    return 0
