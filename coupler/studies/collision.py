"""``coupler study collision``: the paper's example 1 (SPEC 4.1), what accuracy costs in time.

Two granite spheres (r = 0.015 m, rho = 2650 kg/m^3, nu = 0.25) meet head-on at 0.35 m/s,
undamped Hertz, no gravity. For each Young's modulus (6.0e10 down to 3.44e6 Pa) the step is
swept over two decades (dt = t_c/4 ... t_c/400) and each run reports:

- ``delta_max/r``; relative errors of delta_max and t_contact against the closed form and
  of the rebound speed against 0.35 m/s (undamped: exact);
- the force-history error ``F_sim(t_n) - F_ref(t_n)`` over the contact, as RMS and as
  standard deviation, in newtons (the paper's Figure 3 metric) and divided by F_max;
  F_ref is the same impact at dt = t_c/20000 (converged: its error is ~1e-9 F_max),
  interpolated to t_n;
- the wall-clock time of the run advanced in one call, and its step count.

At fixed accuracy (a relative target on std/F_max and an absolute one on std in N) the
step dt*(E) is interpolated in log-log for each modulus, and the exponent p of
``dt* ~ (delta_max/r)^p`` is fitted across moduli. The paper's claim: ~5x penetration buys
~10x step (p ~ 1.43). A second-order scheme gives p = 1 on the normalised metric and
p = 1.5 on the absolute one (10x step for 4.6x penetration), since t_c ~ delta_max and
F_max ~ 1/delta_max at fixed speed.

Outputs in ``--out``: ``collision_study.csv``, ``collision_study.json`` (runs, fits) and
``collision_error_vs_dt.png``, ``collision_error_vs_wallclock.png``,
``collision_step_vs_penetration.png``.
"""
from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..dem.impact import Impact, run_impact

RADIUS = 0.015
SPEED = 0.35
DENSITY = 2650.0
NU = 0.25
REFERENCE_STEPS = 20000
REL_TARGET = 1e-3  # std(F error) / F_max
ABS_TARGET = 1e-2  # std(F error) in N


@dataclass(frozen=True)
class Run:
    """One (modulus, step) run of the study; errors are relative unless in N."""

    E: float
    integrator: str
    dt: float
    steps_per_contact: float
    steps: int
    delta_max_over_r: float
    F_max: float
    err_delta_max: float
    err_t_contact: float
    err_rebound: float
    force_rms_N: float
    force_std_N: float
    force_std_rel: float
    wall_seconds: float


def moduli(quick: bool) -> np.ndarray:
    """Young's moduli (Pa) of the sweep, log-spaced from granite to the paper's softest."""
    return np.geomspace(6.0e10, 3.44e6, 3 if quick else 8)


def steps_per_contact(quick: bool) -> np.ndarray:
    """n in dt = t_c / n: two decades."""
    return np.geomspace(4, 400, 5 if quick else 17)


def one_modulus(E: float, integrator: str, ns: np.ndarray) -> list[Run]:
    """All runs of one modulus against its converged reference."""
    imp = Impact(E=E, nu=NU, density=DENSITY, radius=RADIUS, speed=SPEED, integrator=integrator)
    th = imp.theory()
    t_c, f_max = th["t_contact"], th["F_max"]
    ref = run_impact(imp, t_c / REFERENCE_STEPS)
    runs = []
    for n in ns:
        dt = t_c / n
        res = run_impact(imp, dt, time_it=True)
        f_ref = np.interp(res.times, ref.times, ref.force)
        sel = (res.force > 0) | (f_ref > 0)
        diff = res.force[sel] - f_ref[sel]
        runs.append(Run(
            E=float(E), integrator=integrator, dt=float(dt), steps_per_contact=float(n), steps=len(res.times) - 1,
            delta_max_over_r=th["delta_max"] / RADIUS, F_max=f_max,
            err_delta_max=res.delta_max / th["delta_max"] - 1.0, err_t_contact=res.t_contact / t_c - 1.0,
            err_rebound=res.rebound_speed / SPEED - 1.0,
            force_rms_N=float(np.sqrt(np.mean(diff ** 2))), force_std_N=float(np.std(diff)),
            force_std_rel=float(np.std(diff) / f_max), wall_seconds=res.wall_seconds))
    return runs


def step_at_target(runs: list[Run], key: str, target: float) -> float | None:
    """dt (s) at which ``key`` error equals ``target``, interpolated in log-log over the
    monotone (small-step) branch; None when the sweep does not bracket it."""
    pts = sorted(((r.dt, getattr(r, key)) for r in runs), key=lambda p: p[0])
    for (d0, e0), (d1, e1) in zip(pts, pts[1:]):
        if e0 <= target <= e1 and e1 > e0 > 0:
            w = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(d0) + w * (math.log(d1) - math.log(d0)))
    return None


def fit_exponent(runs: list[Run], key: str, target: float) -> dict:
    """Fit log dt* = p log(delta_max/r) + c across moduli."""
    by_E: dict[float, list[Run]] = {}
    for r in runs:
        by_E.setdefault(r.E, []).append(r)
    xs, ys, rows = [], [], []
    for E, rs in sorted(by_E.items()):
        dt = step_at_target(rs, key, target)
        rows.append({"E": E, "delta_max_over_r": rs[0].delta_max_over_r, "dt_at_target": dt})
        if dt is not None:
            xs.append(math.log(rs[0].delta_max_over_r))
            ys.append(math.log(dt))
    p = float(np.polyfit(xs, ys, 1)[0]) if len(xs) >= 2 else float("nan")
    return {"metric": key, "target": target, "p": p, "step_gain_for_5x_penetration": 5.0 ** p if p == p else None,
            "penetration_for_10x_step": 10.0 ** (1.0 / p) if p == p and p != 0 else None, "points": rows}


def plots(runs: list[Run], fits: list[dict], out: Path) -> list[Path]:
    """Error vs dt per modulus, error vs wall-clock, and dt* vs penetration (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_E: dict[tuple[float, str], list[Run]] = {}
    for r in runs:
        by_E.setdefault((r.E, r.integrator), []).append(r)
    styles = {"verlet": "o-", "predictor_corrector": "s--"}
    colours = {E: f"C{k}" for k, E in enumerate(sorted({r.E for r in runs}, reverse=True))}
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (E, integ), rs in sorted(by_E.items(), reverse=True):
        label = f"E = {E:.3g} Pa (δ/r = {rs[0].delta_max_over_r:.2%})" if integ == "verlet" else None
        kw = dict(color=colours[E], label=label, ms=4)
        axes[0].loglog([r.dt for r in rs], [r.force_std_N for r in rs], styles[integ], **kw)
        axes[1].loglog([r.dt for r in rs], [r.force_std_rel for r in rs], styles[integ], **kw)
    axes[0].axhline(ABS_TARGET, color="grey", ls=":")
    axes[1].axhline(REL_TARGET, color="grey", ls=":")
    axes[0].set(xlabel="dt (s)", ylabel="std of force error (N)", title="absolute")
    axes[1].set(xlabel="dt (s)", ylabel="std of force error / F_max", title="normalised")
    axes[0].legend(fontsize=7)
    fig.suptitle("Granite spheres, 0.35 m/s, undamped Hertz: force-history error against step size\n"
                 "(solid: velocity Verlet, dashed: predictor-corrector)", fontsize=10)
    fig.tight_layout()
    paths.append(out / "collision_error_vs_dt.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for (E, integ), rs in sorted(by_E.items(), reverse=True):
        ax.loglog([max(r.wall_seconds, 1e-7) for r in rs], [r.force_std_rel for r in rs], styles[integ],
                  color=colours[E], ms=4, label=f"E = {E:.3g} Pa" if integ == "verlet" else None)
    ax.set(xlabel="wall-clock time of the run (s)", ylabel="std of force error / F_max",
           title="What accuracy costs: error against wall-clock time")
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(out / "collision_error_vs_wallclock.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for fit, marker in zip(fits, "oOsS"):
        pts = [q for q in fit["points"] if q["dt_at_target"] is not None]
        x = np.array([q["delta_max_over_r"] for q in pts])
        y = np.array([q["dt_at_target"] for q in pts])
        ax.loglog(x, y, marker.lower(), mfc="none" if marker.isupper() else None,
                  label=f"{fit['integrator']}, {fit['metric']} = {fit['target']:g}: p = {fit['p']:.2f}")
        if len(x) >= 2:
            c = np.polyfit(np.log(x), np.log(y), 1)
            xx = np.geomspace(x.min(), x.max(), 20)
            ax.loglog(xx, np.exp(np.polyval(c, np.log(xx))), "-", color="grey", lw=0.8)
    ax.set(xlabel="δ_max / r", ylabel="dt at fixed accuracy (s)", title="dt ~ (δ_max/r)^p")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "collision_step_vs_penetration.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def run_study(quick: bool = False, integrators=("verlet",)) -> tuple[list[Run], list[dict]]:
    """All runs and the exponent fits (relative and absolute), per integrator."""
    runs: list[Run] = []
    fits: list[dict] = []
    for integ in integrators:
        these = []
        for E in moduli(quick):
            these += one_modulus(float(E), integ, steps_per_contact(quick))
        runs += these
        for key, target in (("force_std_rel", REL_TARGET), ("force_std_N", ABS_TARGET)):
            fit = fit_exponent(these, key, target)
            fit["integrator"] = integ
            fits.append(fit)
    return runs, fits


def table(runs: list[Run]) -> str:
    """Plain-text table of the runs."""
    head = (f"{'integrator':<11} {'E (Pa)':>9} {'d/r':>8} {'t_c/dt':>7} {'dt (s)':>9} {'err dmax':>9} {'err t_c':>9} "
            f"{'err v_out':>9} {'std F (N)':>10} {'std/Fmax':>9} {'wall (ms)':>9}")
    lines = [head, "-" * len(head)]
    for r in runs:
        lines.append(f"{r.integrator:<11} {r.E:9.3g} {r.delta_max_over_r:8.2e} {r.steps_per_contact:7.1f} {r.dt:9.2e} "
                     f"{r.err_delta_max:9.1e} {r.err_t_contact:9.1e} {r.err_rebound:9.1e} {r.force_std_N:10.3e} "
                     f"{r.force_std_rel:9.2e} {1e3 * r.wall_seconds:9.3f}")
    return "\n".join(lines)


def main(out: Path, quick: bool = False) -> int:
    """Run the study and write table, JSON and plots into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    runs, fits = run_study(quick, integrators=("verlet", "predictor_corrector"))
    elapsed = time.perf_counter() - start
    print(table(runs))
    print()
    for f in fits:
        gain = f["step_gain_for_5x_penetration"]
        pen = f["penetration_for_10x_step"]
        print(f"{f['integrator']:<20} {f['metric']:<14} at {f['target']:g}: p = {f['p']:.3f}  "
              f"(5x penetration buys {gain:.1f}x step; 10x step costs {pen:.1f}x penetration)")
    with open(out / "collision_study.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(asdict(runs[0])))
        w.writeheader()
        for r in runs:
            w.writerow(asdict(r))
    (out / "collision_study.json").write_text(json.dumps(
        {"runs": [asdict(r) for r in runs], "fits": fits, "study_seconds": elapsed,
         "setup": {"radius": RADIUS, "speed": SPEED, "density": DENSITY, "nu": NU,
                   "reference_steps_per_contact": REFERENCE_STEPS}}, indent=1))
    paths = plots(runs, fits, out)
    print(f"\nwrote {out / 'collision_study.csv'}, collision_study.json and {', '.join(p.name for p in paths)} "
          f"({elapsed:.1f} s)")
    return 0
