"""``coupler study buoyancy``: the paper's example 2 (SPEC 4.2), calibrating the MLJ law.

A granite sphere (r_s = 0.015 m) is held fixed at mid depth (z_s = h_f / 2) of still water
h_f = 0.1 m deep (scene ``buoyancy``; 2D, per metre of depth). MLJ with delta_w0 = h and
the stiffness of (P21) from the median pressure force ``F = (h_f - z_s) g rho_f s^(d-1)``.
For each resolution s = 0.01, 0.005, 0.0025 m (h = 1.5 s, r_s/h = 1, 2, 4) and each ghost
mode, ``y_eq`` is found by Brent's method on

    error(y_eq) = <F_z> - rho_f g V          (= exact submerged weight - simulated one)

where <F_z> is the vertical fluid force on the sphere averaged over t in [20 h_f/c_s, t_end]
(after the acoustic transients; c_s = 9.9 m/s so the average runs over 0.2-0.5 s). Each
evaluation is a short run from the initial state. Exact values in 2D: buoyancy rho_f g pi
r_s^2 = 6.934 N/m, submerged weight (rho_s - rho_f) g pi r_s^2 = 11.44 N/m; the same force
error is 1.65x larger as a share of the buoyancy than of the submerged weight.

Outputs in ``--out``: ``buoyancy_study.json`` (every evaluation and the roots),
``buoyancy_study.md`` (the table) and ``buoyancy_yeq_vs_s.png``.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

RHO_F, RHO_S, G, R_S, H_F = 1000.0, 2650.0, 9.81, 0.015, 0.1
SPACINGS = (0.01, 0.005, 0.0025)


@dataclass(frozen=True)
class Evaluation:
    """One short run: the time-averaged vertical fluid force (N/m in 2D) at y_eq."""

    spacing: float
    mode: str
    y_eq: float
    force_z: float
    force_z_std: float
    particles: int
    steps: int
    wall_seconds: float


def exact_buoyancy(dim: int = 2) -> float:
    """rho_f g V (N; N/m in 2D)."""
    return RHO_F * G * (math.pi * R_S ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * R_S ** 3)


def measure(spacing: float, y_eq: float, mode: str = "A", t_end: float = 0.4, scene: str = "buoyancy",
            extra: list[str] | None = None) -> Evaluation:
    """Run the buoyancy scene at (spacing, y_eq, ghost mode); average F_z after 20 h_f/c_s."""
    from ..coupling.stepper import CoupledStepper
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    from ..scene import load_scene
    sc = load_scene(scene, [f"sph.spacing={spacing!r}", f"coupling.y_eq={y_eq!r}", f"coupling.ghost_mode=\"{mode}\"",
                            f"numerics.t_end={t_end!r}", "output.enabled=false", *(extra or [])])
    backend = make_backend("native", sc)
    stepper = CoupledStepper(sc, backend, choose_step(sc).dt)
    t_avg = 20.0 * H_F / sc.fluid.c_s
    if t_avg >= t_end:
        raise ValueError(f"t_end = {t_end} s leaves nothing to average after 20 h_f / c_s = {t_avg:.3g} s")
    up = sc.dimension - 1
    fz, w = [], []
    start = time.perf_counter()
    while stepper.time < t_end:
        dt = stepper.step()
        if stepper.time > t_avg:
            fz.append(stepper.solid.force[0, up])
            w.append(dt)
    wall = time.perf_counter() - start
    stepper.fluid.check_finite()
    fz, w = np.array(fz), np.array(w)
    mean = float(np.sum(fz * w) / np.sum(w))
    return Evaluation(spacing=spacing, mode=mode, y_eq=float(y_eq), force_z=mean,
                      force_z_std=float(np.sqrt(np.sum(w * (fz - mean) ** 2) / np.sum(w))),
                      particles=stepper.fluid.n, steps=stepper.steps, wall_seconds=wall)


class _Found(Exception):
    """An evaluation met the tolerance: stop the root finder."""


class _NotBracketed(Exception):
    """No sign change of the error in the y_eq range searched."""


#: the stiffest calibration tried: k ~ (1 - y_eq)^-4 grows 40x from y_eq = 0 to 0.6 and 150x
#: to 0.75; at s = 1 cm, ghosts B, y_eq = 0.84 threw the first-row particles off faster
#: than c_s and the fluid blew up (the run stops with "the coupled step collapsed")
Y_MAX = 0.8


def calibrate(spacing: float, mode: str = "A", t_end: float = 0.5, tol: float = 0.02, log=print) -> dict:
    """Find y_eq with |error| / buoyancy below ``tol`` (or the Brent bracket below 0.01,
    at most 8 more runs); the evaluation nearest the exact buoyancy is the answer."""
    from scipy.optimize import brentq
    exact = exact_buoyancy(2)
    evals: list[Evaluation] = []

    known: dict[float, float] = {}

    def f(y: float) -> float:
        if y in known:  # Brent re-evaluates the bracket's ends
            return known[y]
        ev = measure(spacing, y, mode, t_end)
        evals.append(ev)
        log(f"  s = {spacing:g} m, mode {mode}: y_eq = {y:+.4f} -> F_z = {ev.force_z:.4f} N/m "
            f"(buoyancy error {ev.force_z / exact - 1:+.2%}, {ev.wall_seconds:.1f} s)")
        known[y] = ev.force_z / exact - 1.0
        if abs(known[y]) < tol:
            raise _Found
        return known[y]

    try:
        lo, hi = 0.0, 0.5
        f_lo, f_hi = f(lo), f(hi)
        for _ in range(4):  # widen until the sign changes (F_z grows with y_eq)
            if f_lo < 0 < f_hi or f_lo > 0 > f_hi:
                break
            if f_lo > 0:
                hi, f_hi = lo, f_lo
                lo = lo - 1.0
                f_lo = f(lo)
            elif hi < Y_MAX:
                lo, f_lo = hi, f_hi
                hi = min(hi + 0.15, Y_MAX)
                f_hi = f(hi)
            else:
                break
        if not (f_lo < 0 < f_hi or f_lo > 0 > f_hi):
            raise _NotBracketed
        try:
            brentq(f, lo, hi, xtol=0.01, rtol=1e-6, maxiter=8)
        except (RuntimeError, ValueError):
            pass  # not converged in maxiter, or a re-run end changed sign (the error is noisy): keep the best
    except _Found:
        pass
    except _NotBracketed:
        log(f"  s = {spacing:g} m, mode {mode}: no sign change up to y_eq = {Y_MAX}; the best run is reported")
    best = min(evals, key=lambda e: abs(e.force_z / exact - 1))
    buoy_err = best.force_z / exact - 1.0
    sub_exact = (RHO_S - RHO_F) * G * math.pi * R_S ** 2
    h = 1.5 * spacing
    return {"spacing": spacing, "mode": mode, "h": h, "r_s_over_h": R_S / h, "y_eq": best.y_eq,
            "within_tolerance": abs(buoy_err) < tol,
            "delta_weq": best.y_eq * h, "force_z": best.force_z, "buoyancy_error": buoy_err,
            "submerged_weight_error": (exact - best.force_z) / sub_exact, "particles": best.particles,
            "wall_seconds_per_run": best.wall_seconds, "runs": len(evals),
            "wall_seconds_total": sum(e.wall_seconds for e in evals), "evaluations": [asdict(e) for e in evals]}


def table(rows: list[dict]) -> str:
    """Markdown table of the calibrated y_eq per resolution and mode."""
    head = ("| s (m) | r_s/h | ghosts | particles | y_eq | delta_weq (mm) | buoyancy error | submerged-weight error "
            "| runs | s per run | total s |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r['spacing']:g} | {r['r_s_over_h']:.0f} | {r['mode']} | {r['particles']} | {r['y_eq']:+.3f} | "
                     f"{1e3 * r['delta_weq']:+.2f} | {r['buoyancy_error']:+.2%} | {r['submerged_weight_error']:+.2%} | "
                     f"{r['runs']} | {r['wall_seconds_per_run']:.1f} | {r['wall_seconds_total']:.1f} |")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> Path:
    """y_eq and delta_weq against s, and the cost of one run against s."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for mode, style in (("A", "o-"), ("B", "s--")):
        rs = sorted((r for r in rows if r["mode"] == mode), key=lambda r: r["spacing"])
        if not rs:
            continue
        s = [r["spacing"] for r in rs]
        axes[0].plot(s, [r["y_eq"] for r in rs], style, label=f"y_eq, ghosts {mode}")
        axes[0].plot(s, [r["delta_weq"] / r["spacing"] for r in rs], style, alpha=0.5,
                     label=f"delta_weq / s, ghosts {mode}")
        axes[1].loglog(s, [r["wall_seconds_per_run"] for r in rs], style, label=f"ghosts {mode}")
    axes[0].set(xscale="log", xlabel="particle spacing s (m)", ylabel="(-)",
                title="Calibrated MLJ equilibrium distance")
    axes[0].axhline(0.0, color="grey", lw=0.6)
    axes[0].legend(fontsize=8)
    axes[1].set(xlabel="particle spacing s (m)", ylabel="wall-clock seconds per 0.5 s run",
                title="Cost of one evaluation")
    axes[1].legend(fontsize=8)
    fig.suptitle("Buoyancy of a fixed granite sphere (2D, r_s = 0.015 m, h_f = 0.1 m)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(out: Path, quick: bool = False, modes: tuple[str, ...] = ("A", "B"), log=print) -> int:
    """Run the study, print the table, write JSON, Markdown and the plot to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    spacings = SPACINGS[:1] if quick else SPACINGS
    rows = []
    for mode in modes:
        for s in spacings:
            rows.append(calibrate(s, mode, log=log))
    text = table(rows)
    log(text)
    (out / "buoyancy_study.md").write_text(text + "\n")
    (out / "buoyancy_study.json").write_text(json.dumps({"exact_buoyancy_N_per_m": exact_buoyancy(2),
                                                         "rows": rows}, indent=1))
    plot(rows, out / "buoyancy_yeq_vs_s.png")
    log(f"wrote {out / 'buoyancy_study.md'}, {out / 'buoyancy_study.json'}, {out / 'buoyancy_yeq_vs_s.png'}")
    return 0
