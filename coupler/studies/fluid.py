"""``coupler study fluid``: the water beyond the paper (SPEC section 6), against closed forms.

1. **Channel flows** (Morris, Fox & Zhu 1997; the shipped ``poiseuille`` and ``couette``
   scenes): the largest velocity error against the series solutions at three start-up
   times and at steady state, in units of the peak velocity, for the Gaussian at h = 1.3 s
   and 1.5 s (the paper's width) and Wendland C2 at 1.5 s.
2. **Taylor-Green vortex** (periodic box, Re = 100, 50 x 50 particles, c_s = 10 U, h = 1.3 s):
   the kinetic-energy decay rate fitted over one decay time against 16 pi^2 nu / L^2, with
   density diffusion, with and without particle shifting.
3. **Dam break** (the shipped ``dam_break`` scene, Martin & Moyce 1952) with each option on:
   the front against the experiment at T = 1.63 ... 2.51; the pressure at a probe on the
   left wall at 0.2 a (Shepard average of the particles within 2h), sampled every 0.5 ms, its
   roughness = RMS of (raw - 5 ms moving average); and close pairs (closer than 0.2 s, with
   the pair repulsion off: counted per frame every 5 ms, with the share in tension,
   p_a + p_b < 0).

Writes ``fluid_study.md`` (the tables), ``fluid_study.json`` and plots
``fluid_channel_profiles.png``, ``fluid_taylor_green.png``, ``fluid_dam_break_probe.png``.
``--quick`` runs coarser versions (a smoke test, about a minute).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..scene import load_scene

L_CHANNEL, NU_CHANNEL, F_CHANNEL, U_WALL = 1e-3, 1e-6, 1e-4, 1.25e-5
A_DAM, G = 0.05715, 9.81
T_MM = np.array([1.63, 1.83, 1.98, 2.20, 2.32, 2.51])
Z_MM = np.array([1.89, 2.11, 2.33, 2.56, 2.78, 3.00])


def poiseuille_series(y, t, terms: int = 200):
    """Start-up of plane Poiseuille flow from rest (m/s)."""
    L, nu, F = L_CHANNEL, NU_CHANNEL, F_CHANNEL
    u = F / (2 * nu) * y * (L - y)
    for n in range(terms):
        k = 2 * n + 1
        u -= 4 * F * L ** 2 / (nu * np.pi ** 3 * k ** 3) * np.sin(np.pi * y * k / L) * np.exp(-k * k * np.pi ** 2 * nu
                                                                                                    * t / L ** 2)
    return u


def couette_series(y, t, terms: int = 400):
    """Start-up of Couette flow, the wall at y = L sliding at U_WALL (m/s)."""
    L, nu = L_CHANNEL, NU_CHANNEL
    u = U_WALL * y / L
    for n in range(1, terms):
        u += 2 * U_WALL / (n * np.pi) * (-1) ** n * np.sin(n * np.pi * y / L) * np.exp(-nu * n * n * np.pi ** 2 * t
                                                                                        / L ** 2)
    return u


def channel(name: str, kernel: str, h_factor: float, across: int, times) -> dict:
    """One channel run: errors (in units of the peak velocity) at ``times``, profiles, wall time."""
    from sph.solver import FluidSolver
    s = L_CHANNEL / across
    length = 16 * s
    f = FluidSolver(load_scene(name, [f"sph.kernel='{kernel}'", f"sph.h_factor={h_factor}", f"sph.spacing={s!r}",
                                      f"domain.hi=[{length!r}, {L_CHANNEL!r}]",
                                      f"fluid.0.hi=[{length!r}, {L_CHANNEL!r}]"]))
    series, scale = ((poiseuille_series, F_CHANNEL * L_CHANNEL ** 2 / (8 * NU_CHANNEL)) if name == "poiseuille"
                     else (couette_series, U_WALL))
    t0 = time.perf_counter()
    errors, profiles = [], []
    for t in times:
        f.advance_to(t)
        errors.append(float(np.abs(f.v[:, 0] - series(f.x[:, 1], t)).max() / scale))
        profiles.append((f.x[:, 1].tolist(), f.v[:, 0].tolist()))
    return {"case": name, "kernel": kernel, "h_over_s": h_factor, "across": across, "times": list(times),
            "errors": errors, "steps": f.steps, "wall_seconds": time.perf_counter() - t0, "profiles": profiles}


def taylor_green_setup(n: int, shifting: bool, diffusion: bool = True, re: float = 100.0) -> tuple:
    """The Taylor-Green vortex's fluid: (SPHParams, FluidState) of n x n particles in the
    periodic unit box (U = 1 m/s, nu = U L / re, c_s = 10 U, h = 1.3 s, laminar viscosity)."""
    from sph.eos import density_from_pressure, tait_B
    from sph.params import FluidState, SPHParams
    L = U = 1.0
    nu, c_s, rho0, s = U * L / re, 10.0 * U, 1000.0, L / n
    g = (np.arange(n) + 0.5) * s
    X, Y = np.meshgrid(g, g)
    x = np.zeros((n * n, 3))
    x[:, 0], x[:, 1] = X.ravel(), Y.ravel()
    k = 2 * np.pi / L
    v = np.zeros_like(x)
    v[:, 0] = -U * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])
    v[:, 1] = U * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])
    p = -rho0 * U * U / 4 * (np.cos(2 * k * x[:, 0]) + np.cos(2 * k * x[:, 1]))
    B = tait_B(c_s, rho0)
    params = SPHParams(dim=2, h=1.3 * s, rho0=rho0, c_s=c_s, B=B, laminar_viscosity=True, nu=nu,
                       density_diffusion=diffusion, particle_shifting=shifting, spacing=s, pair_d0=0.25 * s,
                       periodic=(True, True, False), box_lo=np.zeros(3), box_hi=np.array([L, L, 0.0]))
    return params, FluidState(x, v, density_from_pressure(p, rho0, B), np.full(n * n, rho0 * s * s))


def taylor_green(n: int, shifting: bool, diffusion: bool = True, fraction: float = 1.0, re: float = 100.0) -> dict:
    """The Taylor-Green vortex in a periodic unit box (U = 1): fitted decay rate of the kinetic
    energy over ``fraction`` of a decay time against 16 pi^2 nu."""
    from sph.solver import FluidSolver
    L = 1.0
    f = FluidSolver(*taylor_green_setup(n, shifting, diffusion, re))
    nu = f.params.nu
    rate = 16 * np.pi ** 2 * nu / L ** 2
    ts, kes = [0.0], [f.kinetic_energy()]
    t0 = time.perf_counter()
    for j in range(1, 21):
        f.advance_to(j * fraction / rate / 20)
        ts.append(f.time)
        kes.append(f.kinetic_energy())
    ts, kes = np.array(ts), np.array(kes)
    fit = float(-np.polyfit(ts, np.log(kes / kes[0]), 1)[0])
    return {"n": n, "shifting": shifting, "diffusion": diffusion, "rate": fit, "exact_rate": rate,
            "rate_error": fit / rate - 1.0, "steps": f.steps, "wall_seconds": time.perf_counter() - t0,
            "rho_range": [float(f.rho.min()), float(f.rho.max())], "t": ts.tolist(), "ke": (kes / kes[0]).tolist()}


DAM_OPTIONS = {
    "paper (AV 0.1)": [],
    "+ density diffusion": ["+density_diffusion"],
    "+ diffusion + viscosity": ["+density_diffusion", "+laminar_viscosity"],
    "+ diffusion + viscosity + shifting": ["+density_diffusion", "+laminar_viscosity", "+particle_shifting"],
}


def dam_break(label: str, extra: list[str], repulsion: bool, spacing: float | None = None,
              t_end: float | None = None) -> dict:
    """The dam break with the effects ``extra`` added: front errors, probe roughness, close pairs."""
    from sph.solver import FluidSolver
    base = load_scene("dam_break")
    effects = list(base.plan.effects) + [e[1:] for e in extra]
    over = [f"effects={effects!r}".replace("'", '"')]
    if spacing is not None:
        over.append(f"sph.spacing={spacing!r}")
    if not repulsion:
        over.append("sph.pair_repulsion_distance=0.0")
    scene = load_scene("dam_break", over)
    f = FluidSolver(scene)
    s, h = scene.fluid.spacing, scene.fluid.h
    t_end = t_end or T_MM[-1] * np.sqrt(A_DAM / (2 * G))
    probe = np.array([0.0, 0.2 * A_DAM])
    times, signal, pairs, tension = [], [], [], []
    front = {}
    t0 = time.perf_counter()
    k = 0
    while f.time < t_end - 1e-12:
        f.advance_to(min(t_end, (k + 1) * 5e-4))
        k += 1
        near = np.linalg.norm(f.x[:, :2] - probe, axis=1) < 2 * h
        p = f.pressure()
        times.append(f.time)
        signal.append(float(p[near].mean()) if near.any() else 0.0)
        if k % 10 == 0:  # every 5 ms: close pairs and their pressure sign
            close = np.array(sorted(cKDTree(f.x[:, :2]).query_pairs(0.2 * s)), dtype=int).reshape(-1, 2)
            pairs.append(len(close))
            tension.append(int(((p[close[:, 0]] + p[close[:, 1]]) < 0).sum()) if len(close) else 0)
        T = f.time * np.sqrt(2 * G / A_DAM)
        for j, Tm in enumerate(T_MM):
            if j not in front and T >= Tm - 1e-9:
                d, _ = cKDTree(f.x[:, :2]).query(f.x[:, :2], k=2)
                attached = d[:, 1] < 1.5 * s
                front[j] = float(((f.x[attached, 0].max() + 0.5 * s) / A_DAM) / Z_MM[j] - 1.0)
    signal = np.array(signal)
    window = 10  # 5 ms of 0.5 ms samples
    smooth = np.convolve(signal, np.ones(window) / window, mode="same")
    inner = slice(window, len(signal) - window)
    return {"option": label, "repulsion": repulsion, "particles": f.n, "steps": f.steps,
            "wall_seconds": time.perf_counter() - t0,
            "front_errors": [front.get(j) for j in range(len(T_MM))],
            "probe_rms_Pa": float(np.sqrt(np.mean((signal[inner] - smooth[inner]) ** 2))),
            "probe_mean_Pa": float(np.mean(signal[inner])),
            "close_pairs_per_frame": float(np.mean(pairs)) if pairs else 0.0,
            "close_pairs_in_tension": float(np.sum(tension) / max(np.sum(pairs), 1)),
            "probe_t": times, "probe_p": signal.tolist()}


def tables(chan: list[dict], tgv: list[dict], dams: list[dict]) -> str:
    lines = ["## Channel flows (largest |u - u_series| / u_peak)", "",
             "| flow | kernel | h/s | across | " + " | ".join(f"t = {t:g} s" for t in chan[0]["times"])
             + " | steps | wall s |", "|---" * (6 + len(chan[0]["times"])) + "|"]
    for r in chan:
        lines.append(f"| {r['case']} | {r['kernel']} | {r['h_over_s']:g} | {r['across']} | "
                     + " | ".join(f"{100 * e:.2f} %" for e in r["errors"]) + f" | {r['steps']} | {r['wall_seconds']:.1f} |")
    lines += ["", "## Taylor-Green vortex, Re = 100 (decay rate of the kinetic energy)", "",
              "| particles | diffusion | shifting | fitted rate | exact | error | density range | wall s |",
              "|---|---|---|---|---|---|---|---|"]
    for r in tgv:
        lines.append(f"| {r['n']}^2 | {r['diffusion']} | {r['shifting']} | {r['rate']:.4f} | {r['exact_rate']:.4f} | "
                     f"{100 * r['rate_error']:+.1f} % | {r['rho_range'][0]:.1f}-{r['rho_range'][1]:.1f} | "
                     f"{r['wall_seconds']:.1f} |")
    lines += ["", "## Dam break (front vs Martin & Moyce; left-wall probe at 0.2 a; close pairs < 0.2 s)", "",
              "| option | pair repulsion | front error T = " + ", ".join(f"{t:g}" for t in T_MM)
              + " | probe RMS (raw - 5 ms mean) Pa | probe mean Pa | close pairs / frame | in tension | wall s |",
              "|---|---|---|---|---|---|---|---|"]
    for r in dams:
        fe = ", ".join("-" if e is None else f"{100 * e:+.1f}" for e in r["front_errors"])
        lines.append(f"| {r['option']} | {'on' if r['repulsion'] else 'off'} | {fe} % | {r['probe_rms_Pa']:.1f} | "
                     f"{r['probe_mean_Pa']:.0f} | {r['close_pairs_per_frame']:.1f} | "
                     f"{100 * r['close_pairs_in_tension']:.0f} % | {r['wall_seconds']:.1f} |")
    return "\n".join(lines)


def plots(chan, tgv, dams, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, case, series in ((axes[0], "poiseuille", poiseuille_series), (axes[1], "couette", couette_series)):
        r = next(c for c in chan if c["case"] == case)
        y = np.linspace(0, L_CHANNEL, 200)
        for t, (py, pu) in zip(r["times"], r["profiles"]):
            ax.plot(series(y, t), y * 1e3, "k-", lw=0.8)
            ax.plot(pu, np.array(py) * 1e3, ".", ms=2, label=f"t = {t:g} s")
        ax.set_title(f"{case}: SPH (dots) and series (lines), {r['kernel']} h = {r['h_over_s']:g} s")
        _label(ax, "u (m/s)", "y (mm)")
    paths.append(_save(fig, out / "fluid_channel_profiles.png"))
    fig, ax = plt.subplots(figsize=(6, 4))
    for r in tgv:
        ax.semilogy(r["t"], r["ke"], label=f"{r['n']}^2, shifting {r['shifting']}: {100 * r['rate_error']:+.0f} %")
    t = np.array(tgv[0]["t"])
    ax.semilogy(t, np.exp(-tgv[0]["exact_rate"] * t), "k--", label="exp(-16 pi^2 nu t)")
    _label(ax, "t (s)", "KE / KE(0)")
    paths.append(_save(fig, out / "fluid_taylor_green.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in dams:
        if r["repulsion"]:
            ax.plot(r["probe_t"], r["probe_p"], lw=0.8, label=f"{r['option']} (RMS {r['probe_rms_Pa']:.0f} Pa)")
    _label(ax, "t (s)", "p at the left-wall probe (Pa)")
    paths.append(_save(fig, out / "fluid_dam_break_probe.png"))
    return paths


def _label(ax, xlabel: str, ylabel: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(out: Path, quick: bool = False, log=print) -> int:
    """Run the three parts (coarser with ``quick``), print and write the tables, JSON and plots."""
    out.mkdir(parents=True, exist_ok=True)
    across = 20 if quick else 40
    times = (0.0225, 0.1125) if quick else (0.0225, 0.1125, 1.0)
    chan = []
    for case in ("poiseuille", "couette"):
        for kernel, hf in ((("gaussian", 1.3),) if quick else (("gaussian", 1.3), ("gaussian", 1.5),
                                                               ("wendland_c2", 1.5))):
            chan.append(channel(case, kernel, hf, across, times))
            log(f"  {case} {kernel} h = {hf} s: errors {[round(100 * e, 2) for e in chan[-1]['errors']]} %")
    n_tgv = 24 if quick else 50
    tgv = [taylor_green(n_tgv, shifting, fraction=0.3 if quick else 1.0) for shifting in (False, True)]
    for r in tgv:
        log(f"  Taylor-Green {r['n']}^2 shifting {r['shifting']}: rate error {100 * r['rate_error']:+.1f} %")
    dams = []
    spacing, t_end = (0.0028, 0.05) if quick else (None, None)
    for label, extra in DAM_OPTIONS.items():
        for repulsion in ((True,) if quick else (True, False)):
            dams.append(dam_break(label, extra, repulsion, spacing, t_end))
            log(f"  dam break {label}, repulsion {repulsion}: probe RMS {dams[-1]['probe_rms_Pa']:.1f} Pa, "
                f"{dams[-1]['close_pairs_per_frame']:.1f} close pairs per frame")
    text = tables(chan, tgv, dams)
    log(text)
    (out / "fluid_study.md").write_text(text + "\n")
    slim = {"channel": [{k: v for k, v in r.items() if k != "profiles"} for r in chan], "taylor_green": tgv,
            "dam_break": [{k: v for k, v in r.items() if not k.startswith("probe_") or k.endswith("Pa")}
                          for r in dams]}
    (out / "fluid_study.json").write_text(json.dumps(slim, indent=1))
    paths = plots(chan, tgv, dams, out)
    log(f"wrote {out / 'fluid_study.md'}, {out / 'fluid_study.json'}, " + ", ".join(str(p) for p in paths))
    return 0
