"""Grains settling into a bed (issue 14, the ``sedimentation`` scene): the bed's history and
profile, as numbers and a figure.

``python -m coupler.studies.sedimentation [--full | --3d] [--out DIR]`` runs the shipped
scene on the native DEM, by default in the test's small version (30 grains in a 0.12 m wide
tank: tests/coupler/coupling/test_sedimentation.py; minutes), with ``--full`` as shipped
(1000 grains, ~70k fluid particles: about 3 hours on one thread), with ``--3d`` the coarse
3D scene ``sedimentation_3d`` (30 spheres; ``sedimentation_3d.json``/``.png``). Every 0.05 s it records the grains' mean
and largest speed, the mean height of their centres, the fluid's vertical force on all of
them over their Archimedes ``rho_f g sum V`` and the fluid particles inside any grain. It
writes ``sedimentation.json`` and ``sedimentation.png`` (the bed at three times, grains as
disks over the fluid particles coloured by pressure, and the history) into ``--out``
(default ``docs/figures``).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

#: the test's small version of the scene (the physics unchanged)
SMALL = ["domain.hi=[0.12, 0.17]", "packs.0.count=30", "packs.0.lo=[0.0, 0.04]", "packs.0.hi=[0.12, 0.125]",
         "fluid.0.hi=[0.12, 0.14]", "numerics.t_end=1.8"]


def run(overrides: list[str], every: float = 0.05, snapshots: int = 3, scene_name: str = "sedimentation") -> dict:
    """The history of the scene ``scene_name`` with ``overrides`` (module doc), with
    ``snapshots`` frames of grains and fluid at equally spaced times for the figure (in 3D
    the fluid of the slab one spacing either side of the tank's mid-plane y, grains
    projected onto x-z)."""
    from ..coupling.stepper import CoupledStepper
    from ..dem import make_backend
    from ..dem.timestep import choose_step
    from ..scene import load_scene
    scene = load_scene(scene_name, ["output.enabled=false", *overrides])
    stepper = CoupledStepper(scene, make_backend("native", scene), choose_step(scene).dt)
    r = np.asarray(scene.spheres.radius, dtype=float)
    dim = scene.dimension
    volume = math.pi * r ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * r ** 3
    archimedes = scene.fluid.rho0 * float(np.linalg.norm(scene.gravity)) * float(volume.sum())
    t_end = scene.numerics.t_end
    up = dim - 1  # gravity along -y in 2D, -z in 3D
    plane = [0, up]
    mid = 0.5 * float(scene.lo[1] + scene.hi[1])
    shots = set(np.round(np.linspace(0.0, t_end, snapshots) / every).astype(int).tolist())
    hist = {"t": [], "v_mean": [], "v_max": [], "y_mean": [], "fluid_force_over_archimedes": [], "inside": []}
    frames = []
    k = 0
    while True:
        st = stepper.backend.state()
        if k in shots:
            fl = stepper.fluid
            xs = fl.x[:fl.n]
            slab = np.ones(fl.n, dtype=bool) if dim == 2 else np.abs(xs[:, 1] - mid) < scene.fluid.spacing
            frames.append({"t": stepper.time, "grains": np.c_[st.position[:, plane], r].tolist(),
                           "fluid": np.c_[xs[slab][:, plane], fl.pressure()[:fl.n][slab]].tolist()})
        if k > 0:
            speed = np.linalg.norm(st.velocity, axis=1)
            hist["t"].append(stepper.time)
            hist["v_mean"].append(float(speed.mean()))
            hist["v_max"].append(float(speed.max()))
            hist["y_mean"].append(float(st.position[:, up].mean()))
            hist["fluid_force_over_archimedes"].append(float(stepper.solid.force[:, up].sum()) / archimedes)
            hist["inside"].append(int(stepper.inside_counts().sum()))
        if stepper.time >= t_end - 1e-9:
            break
        stepper.advance_to(min(t_end, stepper.time + every))
        k += 1
    base = float(np.prod(np.asarray(scene.hi[:up]) - np.asarray(scene.lo[:up])))  # the floor's width (area)
    y_mean = hist["y_mean"][-1]
    return {"scene": scene_name, "overrides": overrides, "grains": int(len(r)), "fluid_particles": int(stepper.fluid.n),
            "archimedes_N_per_m": archimedes, "history": hist, "frames": frames,
            "bed_solid_fraction": float(volume.sum()) / (base * 2.0 * y_mean)}


def plot(result: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle
    frames = result["frames"]
    fig, axes = plt.subplots(1, len(frames) + 1, figsize=(4 * (len(frames) + 1), 4.2))
    for ax, fr in zip(axes, frames):
        f = np.asarray(fr["fluid"])
        ax.scatter(f[:, 0], f[:, 1], s=1, c=f[:, 2], cmap="viridis")
        g = np.asarray(fr["grains"])
        ax.add_collection(PatchCollection([Circle((x, y), rr) for x, y, rr in g], facecolor="0.45", edgecolor="k",
                                          lw=0.3))
        ax.set_aspect("equal")
        ax.set_title(f"t = {fr['t']:.2f} s")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("height (m)")
    h = result["history"]
    ax = axes[-1]
    ax.plot(h["t"], h["v_mean"], label="mean grain speed (m/s)")
    ax.plot(h["t"], h["v_max"], label="largest grain speed (m/s)")
    ax.plot(h["t"], np.asarray(h["y_mean"]) * 10, label="mean centre height (dm)")
    ax.plot(h["t"], np.asarray(h["fluid_force_over_archimedes"]) / 10,
            label="fluid force / Archimedes / 10", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7)
    fig.suptitle(f"{result.get('scene', 'sedimentation')}: {result['grains']} grains, {result['fluid_particles']} fluid particles "
                 "(fluid coloured by pressure)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="the scene as shipped (about 3 h on one thread), not the small version")
    ap.add_argument("--3d", dest="three_d", action="store_true",
                    help="the coarse 3D scene sedimentation_3d (30 spheres, ~17k particles) instead")
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "sedimentation_3d" if args.three_d else "sedimentation"
    result = run([] if (args.full or args.three_d) else SMALL, scene_name=name)
    plot(result, out / f"{name}.png")
    h = result["history"]
    rest = np.asarray(h["t"]) > h["t"][-1] - 0.2
    summary = {k: v for k, v in result.items() if k not in ("frames",)}
    summary["rest"] = {"v_mean_max": float(np.max(np.asarray(h["v_mean"])[rest])),
                       "v_max_max": float(np.max(np.asarray(h["v_max"])[rest])),
                       "fluid_force_over_archimedes_mean": float(np.mean(np.asarray(h["fluid_force_over_archimedes"])[rest]))}
    (out / f"{name}.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary["rest"]), f"bed solid fraction {summary['bed_solid_fraction']}",
          f"largest inside count {max(h['inside'])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
