"""``coupler study long``: the long hard cases (issue 7), at full size; the test suite runs
the same functions at the size CI affords (``tests/coupler/studies/test_long_runs.py``).

1. **Granite pile at rest**: 2D disks of granite (E = 6e10 Pa, r = 4-6 mm, e = 0.5,
   mu = 0.5) settle in a box, then are held for ``hold`` seconds. Recorded every 10 ms of
   the hold: the total energy E = kinetic + elastic (contacts) + m g y, the largest
   displacement since the settled state, the kinetic energy.
2. **Impacts at 10 m/s**: a granite sphere (3D, r = 0.015 m) hits the floor at 10 m/s with
   the automatic step (no dt given), undamped and at e = 0.5: overlap and contact time
   against the Hertz closed form, rebound speed against e v.
3. **Sphere resting under water**: a 2D tank 0.2 m x 0.1 m of water with a granite sphere on
   the bottom (Hertz + damping + friction with the wall; MLJ, ghosts and fluid friction),
   run for ``t_end`` seconds: fluid particles outside the tank (must stay 0), the sphere's
   drift and largest speed, the fluid's kinetic energy at the end.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

GRANITE = {"E": 6.0e10, "nu": 0.25, "density": 2650.0, "restitution": 0.5, "friction": 0.5}


def granite_pile(count: int = 200, hold: float = 10.0, settle: float = 0.6, seed: int = 3) -> dict:
    """Settle ``count`` granite disks, hold them ``hold`` s; energy and drift figures."""
    from ..dem.native.backend import NativeDEM
    from ..dem.timestep import choose_step
    from ..scene import build_scene
    width = 0.01 * math.sqrt(count) * 1.6
    raw = {"name": "granite_pile", "dimension": 2,
           "effects": ["gravity", "hertz", "damping", "tangential_friction", "rotation", "walls"],
           "domain": {"lo": [0.0, 0.0], "hi": [width, 2.0 * width], "walls": True},
           "materials": {"granite": dict(GRANITE)},
           "packs": [{"kind": "random", "material": "granite", "radius": 0.004, "radius_max": 0.006,
                      "count": count, "lo": [0.0, 0.0], "hi": [width, 2.0 * width], "seed": seed}],
           "numerics": {"t_end": settle + hold}, "output": {"enabled": False}}
    scene = build_scene(raw)
    dt = choose_step(scene).dt
    b = NativeDEM(scene)
    start = time.perf_counter()
    frame = 0.01
    n_settle = int(round(settle / frame))
    for _ in range(n_settle):
        b.advance(frame, max(1, math.ceil(frame / dt)))
    m, g = b.mass, float(np.linalg.norm(scene.gravity))

    def energy():
        st = b.state()
        return st.kinetic_energy() + b.contact_stats().elastic_energy + float(np.sum(m * g * st.position[:, 1]))
    x0 = b.x.copy()
    e, drift, ke = [energy()], [0.0], [b.kinetic_energy()]
    for _ in range(int(round(hold / frame))):
        b.advance(frame, max(1, math.ceil(frame / dt)))
        e.append(energy())
        drift.append(float(np.abs(b.x - x0).max()))
        ke.append(b.kinetic_energy())
    e = np.array(e)
    scale = float(np.sum(m) * g * 0.005)  # the whole pile lifted by one radius
    return {"count": count, "hold_s": hold, "dt": dt, "steps": b.counters()["steps"],
            "max_energy_rise_per_frame": float(np.max(np.diff(e))) / scale, "energy_change": float(e[-1] - e[0]) / scale,
            "max_drift_over_r": max(drift) / 0.004, "max_kinetic_energy": max(ke[1:]), "final_kinetic_energy": ke[-1],
            "kinetic_over_potential_scale": max(ke[1:]) / scale, "contacts": b.contact_stats().n_pairs,
            "wall_seconds": time.perf_counter() - start}


def fast_impacts(speed: float = 10.0) -> list[dict]:
    """Granite sphere on the floor at ``speed`` with the automatic step, e = 1 and 0.5."""
    from ..runner import run_scene
    from ..scene import build_scene
    from ..dem.impact import Impact
    out = []
    for e in (None, 0.5):
        mat = dict(GRANITE)
        mat.pop("friction")
        if e is None:
            mat.pop("restitution")
        effects = ["hertz", "walls"] + (["damping"] if e is not None else [])
        r = 0.015
        raw = {"name": "impact", "dimension": 3, "effects": effects,
               "domain": {"lo": [-0.05, -0.05, 0.0], "hi": [0.05, 0.05, 0.1], "walls": True},
               "materials": {"granite": mat},
               "spheres": [{"material": "granite", "radius": r, "position": [0.0, 0.0, r + 0.001],
                            "velocity": [0.0, 0.0, -speed]}],
               "numerics": {"t_end": 0.001 / speed + 2e-4, "output_interval": 1e-5}, "output": {"enabled": False}}
        scene = build_scene(raw)
        res = run_scene(scene, progress=False, log=lambda *a: None)
        th = Impact(E=GRANITE["E"], nu=GRANITE["nu"], density=GRANITE["density"], radius=r, speed=speed,
                    wall=True).theory()
        v_out = float(res.final.velocity[0, 2])
        out.append({"restitution": e, "dt": res.step.dt, "steps_per_contact": res.step.steps_per_contact,
                    "rebound_speed": v_out, "rebound_error": v_out / ((e or 1.0) * speed) - 1.0,
                    "theory_delta_max_over_r": th["delta_max"] / r, "finite": bool(np.isfinite(res.final.position).all())})
    return out


def resting_sphere_tank(spacing: float = 0.005, t_end: float = 10.0) -> dict:
    """A granite sphere on the bottom of a still 2D tank for t_end seconds."""
    from ..coupling.stepper import CoupledStepper
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    from ..runner import outside_counts
    from ..scene import build_scene
    r = 0.015
    raw = {"name": "resting_sphere", "dimension": 2,
           "effects": ["gravity", "sph", "artificial_viscosity", "wall_ghosts", "wall_repulsion", "mlj", "ghosts",
                       "friction", "hertz", "damping", "tangential_friction", "rotation", "walls"],
           "domain": {"lo": [0.0, 0.0], "hi": [0.2, 0.14], "walls": True},
           "materials": {"granite": dict(GRANITE)},
           "spheres": [{"material": "granite", "radius": r, "position": [0.1, r]}],
           "fluid": [{"lo": [0.0, 0.0], "hi": [0.2, 0.1]}],
           "sph": {"spacing": spacing, "u_ref": 1.0, "alpha": 0.1},
           "coupling": {"y_eq": 0.4},
           "numerics": {"t_end": t_end, "max_closing_speed": 1.0}, "output": {"enabled": False}}
    scene = build_scene(raw)
    b = make_backend("native", scene)
    st = CoupledStepper(scene, b, choose_step(scene).dt)
    x0 = b.state().position[0].copy()
    start = time.perf_counter()
    outside, vmax, drift = 0, 0.0, 0.0
    frame = 0.05
    for k in range(int(round(t_end / frame))):
        st.advance_to((k + 1) * frame)
        s = b.state()
        outside = max(outside, outside_counts(scene, st.fluid.x)["fluid particles"])
        vmax = max(vmax, float(np.linalg.norm(s.velocity[0])))
        drift = max(drift, float(np.linalg.norm(s.position[0] - x0)))
    fl = st.fluid
    return {"spacing": spacing, "t_end": t_end, "particles": fl.n, "steps": st.steps, "dem_steps": st.dem_steps,
            "max_outside": outside, "max_sphere_speed": vmax, "max_drift_over_r": drift / r,
            "final_fluid_ke_per_mgH": fl.kinetic_energy() / (float(np.sum(fl.m)) * 9.81 * 0.1),
            "density_range": [float(fl.rho.min()), float(fl.rho.max())], "wall_seconds": time.perf_counter() - start}


def main(out: Path, quick: bool = False, log=print) -> int:
    out.mkdir(parents=True, exist_ok=True)
    res = {"granite_pile": granite_pile(100 if quick else 300, 1.0 if quick else 10.0, settle=0.6 if quick else 2.0),
           "fast_impacts": fast_impacts(10.0),
           "resting_sphere_tank": resting_sphere_tank(0.01 if quick else 0.005, 2.0 if quick else 10.0)}
    text = json.dumps(res, indent=1)
    log(text)
    (out / "long_runs.json").write_text(text)
    return 0
