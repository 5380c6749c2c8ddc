"""``coupler validate-dem``: the same DEM cases on the native backend and on LIGGGHTS.

Cases: two-sphere head-on impacts (glass and limestone of Chung & Ooi test 1; granite at
three moduli), each undamped and damped (e = 0.5); a glass sphere on a rigid plane (Chung &
Ooi test 2); an oblique impact on a plane with friction (sliding throughout: closed form
from impulse theory), undamped and damped; a 1000-sphere pile settling. All at
dt = t_c / 50 with velocity Verlet.

The native backend runs LIGGGHTS' variants here (``force_velocity = "half_step"``,
``tangential_model = "liggghts"``) so that per-step force histories can be compared; the
notes of the table say where the project's defaults differ. Each row: the quantity on
native, on LIGGGHTS, from the closed form where one exists, and the relative differences.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..dem.impact import Impact, run_impact
from ..scene import build_scene, load_scene

NOTES = [
    "Both backends use velocity Verlet. LIGGGHTS hands damping and friction v(n+1/2); the native default "
    "(force_velocity = \"predicted\") hands the dampers v(n+1/2) + dt/2 a(n) and increments the tangential spring "
    "with v(n+1/2), both second order; here native runs \"half_step\".",
    "Tangential model: LIGGGHTS 3.8 limits only the spring to mu |F_n| and adds the damper while sticking, so a "
    "fast-sliding damped contact transmits more than mu |F_n| (seen: up to 4.5 mu |F_n| at onset, 12 % more "
    "tangential impulse); the native default (tangential_model = \"coulomb\") limits the whole force. Here native "
    "runs \"liggghts\"; the damped oblique row shows the default too.",
    "Damping: LIGGGHTS gets the coefficientRestitution whose Tsuji beta reproduces the native damper, so the "
    "calibrated restitution (exact with the clamp, limitForce on) is run by both.",
    "Rigid walls: LIGGGHTS has no rigid wall; a wall atom type with E = 1e30 Pa stands for it.",
    "Pile: granular piles are chaotic; trajectories part after ~0.1 s from round-off (identical before), so the "
    "pile rows compare settled statistics.",
]

GLASS = dict(E=4.8e10, nu=0.20, density=2800.0, radius=0.01, speed=20.0)
LIMESTONE = dict(E=2.0e10, nu=0.25, density=2500.0, radius=0.01, speed=20.0)


def _granite(E: float) -> dict:
    return dict(E=E, nu=0.25, density=2650.0, radius=0.015, speed=0.35)


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b else abs(a - b)


def impact_rows(name: str, imp: Impact) -> list[dict]:
    th = imp.theory()
    dt = th["t_contact"] / 50
    nat = run_impact(imp, dt)
    lig = run_impact(imp, dt, backend="liggghts")
    n = min(len(nat.force), len(lig.force))
    hist = float(np.abs(nat.force[:n] - lig.force[:n]).max() / max(nat.F_max, 1e-300))
    rows = []
    damped = imp.restitution is not None
    for q, closed in (("delta_max", None if damped else th["delta_max"]),
                      ("t_contact", None if damped else th["t_contact"]),
                      ("F_max", None if damped else th["F_max"]),
                      ("restitution", imp.restitution if damped else 1.0)):
        a, b = getattr(nat, q), getattr(lig, q)
        rows.append({"case": name, "quantity": q, "native": a, "liggghts": b, "closed_form": closed,
                     "native_vs_liggghts": _rel(a, b), "native_vs_closed": _rel(a, closed) if closed else None,
                     "liggghts_vs_closed": _rel(b, closed) if closed else None})
    rows.append({"case": name, "quantity": "force history (max |dF| / F_max)", "native": hist, "liggghts": None,
                 "closed_form": None, "native_vs_liggghts": hist, "native_vs_closed": None,
                 "liggghts_vs_closed": None})
    return rows


def oblique_scene(e: float | None, tangential_model: str):
    r, vn, vt, mu = 0.01, 1.0, 5.0, 0.2
    mat = {"E": 1e10, "nu": 0.3, "density": 2500.0, "friction": mu}
    effects = ["hertz", "tangential_friction", "rotation", "walls"]
    if e is not None:
        mat["restitution"] = e
        effects.append("damping")
    raw = {"name": "oblique", "dimension": 3, "effects": effects,
           "domain": {"lo": [-0.2, -0.2, -0.2], "hi": [0.2, 0.2, 0.2]}, "materials": {"m": mat},
           "spheres": [{"material": "m", "radius": r, "position": [0.0, 0.0, r + 1e-5], "velocity": [vt, 0.0, -vn]}],
           "walls": [{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
           "dem": {"force_velocity": "half_step", "tangential_model": tangential_model},
           "numerics": {"t_end": 1.0}, "output": {"enabled": False}}
    return build_scene(raw, source="oblique"), (r, vn, vt, mu)


def oblique_rows(e: float | None) -> list[dict]:
    from ..dem import make_backend
    name = f"oblique impact on a plane, mu 0.2, {'undamped' if e is None else f'e = {e}'}"
    out = {}
    for label, backend, model in (("native", "native", "liggghts"), ("liggghts", "liggghts", "liggghts"),
                                  ("native default", "native", "coulomb")):
        scene, (r, vn, vt, mu) = oblique_scene(e, model)
        b = make_backend(backend, scene, dt=6e-8)
        b.advance(6e-4, 10000)
        st = b.state()
        b.close()
        out[label] = (st.velocity[0, 0], st.omega[0, 1], st.velocity[0, 2] / vn)
    rest = out["native"][2]
    closed_vt = vt - mu * (1 + rest) * vn
    closed_w = 2.5 * mu * (1 + rest) * vn / r
    rows = []
    for k, (q, closed) in enumerate((("v_t after (m/s)", closed_vt), ("omega after (rad/s)", closed_w))):
        a, b, d = out["native"][k], out["liggghts"][k], out["native default"][k]
        rows.append({"case": name, "quantity": q, "native": a, "liggghts": b, "closed_form": closed,
                     "native_vs_liggghts": _rel(a, b), "native_vs_closed": _rel(a, closed),
                     "liggghts_vs_closed": _rel(b, closed), "native_default": d,
                     "native_default_vs_closed": _rel(d, closed)})
    return rows


def pile_rows(t_end: float = 0.3) -> list[dict]:
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    over = ["dem.force_velocity=\"half_step\"", "dem.tangential_model=\"liggghts\"", f"numerics.t_end={t_end}"]
    scene = load_scene("pile", over)
    dt = choose_step(scene).dt
    res = {}
    for backend in ("native", "liggghts"):
        b = make_backend(backend, scene, dt=dt)
        steps = int(math.ceil(0.05 / dt))
        early = None
        t0 = time.perf_counter()
        n_done = 0
        while b.time < t_end - 1e-12:
            b.advance(steps * dt, steps)
            n_done += steps
            if early is None:
                early = b.state().position.copy()
        wall = time.perf_counter() - t0
        st = b.state()
        cs = b.contact_stats()
        res[backend] = {"mean height (m)": float(st.position[:, 2].mean()), "kinetic energy (J)": st.kinetic_energy(),
                        "sphere-sphere contacts": float(cs.n_pairs),
                        "us per sphere-step": 1e6 * wall / (n_done * b.count), "early": early}
        b.close()
    rows = [{"case": "pile, 1000 spheres, t = 0.05 s", "quantity": "max |x_native - x_liggghts| (m)",
             "native": float(np.abs(res["native"]["early"] - res["liggghts"]["early"]).max()), "liggghts": None,
             "closed_form": None, "native_vs_liggghts": None, "native_vs_closed": None, "liggghts_vs_closed": None}]
    for q in ("mean height (m)", "kinetic energy (J)", "sphere-sphere contacts", "us per sphere-step"):
        a, b = res["native"][q], res["liggghts"][q]
        rows.append({"case": f"pile, 1000 spheres, t = {t_end} s", "quantity": q, "native": a, "liggghts": b,
                     "closed_form": None, "native_vs_liggghts": _rel(a, b), "native_vs_closed": None,
                     "liggghts_vs_closed": None})
    return rows


def run_all(pile: bool = True) -> list[dict]:
    rows: list[dict] = []
    cases = [("glass, Chung & Ooi 1", GLASS), ("limestone, Chung & Ooi 1", LIMESTONE)]
    cases += [(f"granite E = {E:.3g} Pa", _granite(E)) for E in (6.0e10, 6.0e8, 3.44e6)]
    for name, kw in cases:
        for e in (None, 0.5):
            label = f"{name}, {'undamped' if e is None else 'e = 0.5'}"
            rows += impact_rows(label, Impact(restitution=e, force_velocity="half_step", **kw))
    rows += impact_rows("glass on a rigid plane, Chung & Ooi 2", Impact(wall=True, force_velocity="half_step", **GLASS))
    rows += oblique_rows(None)
    rows += oblique_rows(0.5)
    if pile:
        rows += pile_rows()
    return rows


def _f(x) -> str:
    if x is None:
        return "-"
    return f"{x:.6g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"


def table(rows: list[dict]) -> str:
    head = f"{'case':<44} {'quantity':<34} {'native':>12} {'LIGGGHTS':>12} {'closed form':>12} {'nat-lig':>9} {'nat-cf':>9} {'lig-cf':>9}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['case'][:44]:<44} {r['quantity'][:34]:<34} {_f(r['native']):>12} {_f(r['liggghts']):>12} "
                     f"{_f(r['closed_form']):>12} {_f(r['native_vs_liggghts']):>9} {_f(r['native_vs_closed']):>9} "
                     f"{_f(r['liggghts_vs_closed']):>9}")
        if "native_default" in r:
            lines.append(f"{'':<44} {'  (native default: coulomb model)':<34} {_f(r['native_default']):>12} "
                         f"{'':>12} {'':>12} {'':>9} {_f(r['native_default_vs_closed']):>9}")
    return "\n".join(lines)


def main(json_path: str | None = None, pile: bool = True) -> int:
    """Print the table and notes; optionally write JSON."""
    from ..dem.liggghts.library import available
    if not available():
        print("validate-dem needs the liggghts backend (LIGGGHTS and mpi4py); it is not available here")
        return 2
    rows = run_all(pile=pile)
    print(table(rows))
    print("\nnotes:")
    for k, n in enumerate(NOTES, 1):
        print(f"  {k}. {n}")
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps({"rows": rows, "notes": NOTES}, indent=1))
        print(f"\nwrote {json_path}")
    return 0
