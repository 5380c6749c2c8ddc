"""``coupler study settling``: the paper's example 3 (SPEC 4.3), terminal settling velocity.

The granite sphere of the ``settling`` scene (2D, r_s = 0.015 m, released from rest at
0.3 m in 0.4 m of water, tank 0.3 m wide) falls under gravity. MLJ reference force from
the dynamic pressure ``F = 0.5 rho_f w_s^2 s^(d-1)`` (w_s = ``coupling.settling_speed``).
Four scalings of the law: delta_w0 = h (standard), 2h, 3h, 0.5h, each with k from (P19).
**[choice]** ``delta_weq = y_eq delta_w0`` (``coupling.y_eq_of = "delta_w0"``), y_eq the
buoyancy calibration at this resolution: for delta_w0 = h this is the SPEC's y_eq h; the
literal y_eq h is impossible for delta_w0 = 0.5 h whenever y_eq >= 0.5 (P19 needs
delta_weq < delta_w0).

Reported per scaling:

- the terminal velocity: the mean vertical velocity over the window where the sphere has
  fallen at least 4 r_s and is still more than 4 r_s above the bottom, restricted to the
  second half of that span (its standard deviation says how steady it is);
- the share of fluid particles that penetrate the sphere: the time-averaged number with
  their centre inside the sphere divided by the number within one h of the surface (and
  the number inside itself);
- the wall-clock cost.

Drag correlations for comparison: in 2D the sphere is a disk, i.e. an infinite cylinder
per unit depth, so the 2D terminal velocity is compared with a cylinder's (White 1991:
``C_d = 1 + 10 Re^(-2/3)``, 1 < Re < 2e5); the 3D sphere's with Schiller & Naumann (1933):
``C_d = 24/Re (1 + 0.15 Re^0.687)``, Re < 800. The fluid's viscosity is the artificial
viscosity's effective ``nu = alpha h c_s / (2 (d + 2))`` (no physical viscosity is modelled);
the force balance ``(rho_s - rho_f) g V = 1/2 rho_f C_d(Re) A w^2`` (A = D per unit depth
in 2D, pi r^2 in 3D) is solved for w. A cylinder in a channel 10 D wide at Re ~ 10 settles
noticeably slower than in open fluid (wall drag), which the correlation ignores.

Outputs in ``--out``: ``settling_study.json``, ``settling_study.md``,
``settling_velocity_vs_time.png``.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

SCALINGS = (1.0, 2.0, 3.0, 0.5)


def effective_viscosity(alpha: float, h: float, c_s: float, dim: int) -> float:
    """nu (m^2/s) of Monaghan's artificial viscosity: alpha h c_s / (2 (d + 2))."""
    return alpha * h * c_s / (2.0 * (dim + 2))


def drag_coefficient(re: float, dim: int) -> float:
    """White's cylinder correlation in 2D, Schiller-Naumann's sphere in 3D."""
    if dim == 2:
        return 1.0 + 10.0 * re ** (-2.0 / 3.0)
    return 24.0 / re * (1.0 + 0.15 * re ** 0.687)


def correlation_velocity(r_s: float, rho_s: float, rho_f: float, g: float, nu: float, dim: int) -> tuple[float, float]:
    """Terminal velocity (m/s) and its Reynolds number from the drag correlation."""
    from scipy.optimize import brentq
    D = 2.0 * r_s
    weight = (rho_s - rho_f) * g * (math.pi * r_s ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * r_s ** 3)
    area = D if dim == 2 else math.pi * r_s ** 2

    def balance(w: float) -> float:
        return 0.5 * rho_f * drag_coefficient(w * D / nu, dim) * area * w * w - weight
    w = brentq(balance, 1e-12, 100.0, xtol=1e-15, rtol=1e-12)
    return w, w * D / nu


def run_one(delta_w0_h: float, y_eq: float | None = None, t_end: float | None = None, scene: str = "settling",
            extra: list[str] | None = None) -> dict:
    """One settling run; returns its series and summary."""
    from ..coupling.stepper import CoupledStepper
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    from ..scene import load_scene
    over = [f"coupling.delta_w0_h={delta_w0_h!r}", "coupling.y_eq_of=\"delta_w0\"", "output.enabled=false"]
    if y_eq is not None:
        over.append(f"coupling.y_eq={y_eq!r}")
    if t_end is not None:
        over.append(f"numerics.t_end={t_end!r}")
    sc = load_scene(scene, over + list(extra or []))
    backend = make_backend("native", sc)
    stepper = CoupledStepper(sc, backend, choose_step(sc).dt)
    up = sc.dimension - 1
    r_s = float(sc.spheres.radius[0])
    h = sc.fluid.h
    bottom = float(sc.lo[up])
    y0 = float(sc.spheres.position[0, up])
    t, y, w, inside, near = [], [], [], [], []
    start = time.perf_counter()
    while stepper.time < sc.numerics.t_end:
        stepper.step()
        st = backend.state()
        d = np.linalg.norm(stepper.fluid.x - st.position[0], axis=1) - r_s
        t.append(stepper.time)
        y.append(float(st.position[0, up]))
        w.append(float(st.velocity[0, up]))
        inside.append(int(np.count_nonzero(d < 0.0)))
        near.append(int(np.count_nonzero(d < h)))
        if y[-1] - bottom < 2.0 * r_s:
            break
    wall = time.perf_counter() - start
    t, y, w = np.array(t), np.array(y), np.array(w)
    inside, near = np.array(inside), np.array(near)
    span = np.flatnonzero((y0 - y >= 4.0 * r_s) & (y - bottom > 4.0 * r_s))
    if len(span) < 10:
        raise RuntimeError(f"delta_w0 = {delta_w0_h} h: the sphere fell less than 4 r_s in {t[-1]:.3g} s; "
                           "no terminal phase (lengthen numerics.t_end)")
    window = span[len(span) // 2:]
    terminal = float(-np.mean(w[window]))
    cp = sc.coupling
    return {"delta_w0_h": delta_w0_h, "delta_w0": float(cp.delta_w0[0]), "k": float(cp.k[0]), "y_eq": cp.y_eq,
            "spacing": sc.fluid.spacing, "particles": stepper.fluid.n, "terminal_velocity": terminal,
            "terminal_std": float(np.std(w[window])), "window": [float(t[window[0]]), float(t[window[-1]])],
            "inside_mean": float(np.mean(inside[window])),
            "penetration_share": float(np.sum(inside[window]) / max(np.sum(near[window]), 1)),
            "wall_seconds": wall, "steps": stepper.steps, "dem_steps": stepper.dem_steps,
            "timers": dict(stepper.timers),
            "series": {"t": t[::10].tolist(), "y": y[::10].tolist(), "w": w[::10].tolist()},
            "nu_eff": effective_viscosity(sc.fluid.alpha, h, sc.fluid.c_s, sc.dimension),
            "dimension": sc.dimension, "rho_s": sc.materials[int(sc.spheres.material[0])].density,
            "rho_f": sc.fluid.rho0, "r_s": r_s, "g": float(np.linalg.norm(sc.gravity))}


def table(rows: list[dict], w_corr: float, re_corr: float) -> str:
    """Markdown table of the four scalings against the correlation."""
    head = ("| delta_w0 | k (N/m) | terminal w (m/s) | std (m/s) | vs correlation | Re | particles inside | "
            "penetrating share | wall s |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        re = r["terminal_velocity"] * 2 * r["r_s"] / r["nu_eff"]
        lines.append(f"| {r['delta_w0_h']:g} h | {r['k']:.4g} | {r['terminal_velocity']:.4f} | {r['terminal_std']:.4f} "
                     f"| {r['terminal_velocity'] / w_corr - 1:+.1%} | {re:.1f} | {r['inside_mean']:.1f} | "
                     f"{r['penetration_share']:.1%} | {r['wall_seconds']:.1f} |")
    lines.append(f"\nCorrelation ({'White cylinder' if rows[0]['dimension'] == 2 else 'Schiller-Naumann sphere'}, "
                 f"nu_eff = {rows[0]['nu_eff']:.3g} m^2/s): w = {w_corr:.4f} m/s at Re = {re_corr:.1f}")
    return "\n".join(lines)


def plot(rows: list[dict], w_corr: float, path: Path) -> Path:
    """Sphere velocity against time for each scaling, with the correlation's terminal velocity."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, r in enumerate(rows):
        ax.plot(r["series"]["t"], -np.array(r["series"]["w"]), color=f"C{k}", lw=1,
                label=f"δw0 = {r['delta_w0_h']:g} h: w_t = {r['terminal_velocity']:.3f} m/s")
        ax.axvspan(*r["window"], color=f"C{k}", alpha=0.06)
    ax.axhline(w_corr, color="k", ls=":", label=f"drag correlation {w_corr:.3f} m/s")
    ax.set(xlabel="t (s)", ylabel="settling velocity (m/s)",
           title="Settling granite sphere (r_s = 0.015 m) in SPH water")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(out: Path, quick: bool = False, y_eq: float | None = None, log=print) -> int:
    """Run the four scalings (two with ``quick``), print and write the table, JSON and plot."""
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for f in (SCALINGS[:2] if quick else SCALINGS):
        r = run_one(f, y_eq=y_eq, t_end=0.3 if quick else None)
        log(f"  delta_w0 = {f:g} h: terminal velocity {r['terminal_velocity']:.4f} m/s, "
            f"{r['penetration_share']:.1%} of the near-surface particles inside, {r['wall_seconds']:.1f} s")
        rows.append(r)
    r0 = rows[0]
    w_corr, re_corr = correlation_velocity(r0["r_s"], r0["rho_s"], r0["rho_f"], r0["g"], r0["nu_eff"], r0["dimension"])
    text = table(rows, w_corr, re_corr)
    log(text)
    (out / "settling_study.md").write_text(text + "\n")
    (out / "settling_study.json").write_text(json.dumps({"correlation": {"w": w_corr, "Re": re_corr}, "rows": rows},
                                                        indent=1))
    plot(rows, w_corr, out / "settling_velocity_vs_time.png")
    log(f"wrote {out / 'settling_study.md'}, {out / 'settling_study.json'}, {out / 'settling_velocity_vs_time.png'}")
    return 0
