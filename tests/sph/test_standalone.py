"""`sph` stands on its own: it imports nothing of the coupler and runs from its own
parameters and arrays."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]

STANDALONE = r"""
import sys
sys.modules["coupler"] = None          # any `import coupler...` now fails
import numpy as np
import sph, sph.solver, sph.parallel, sph.kernels, sph.pair_terms, sph.eos, sph.hooks, sph.cells
assert sph.__file__.startswith(sys.argv[1]), sph.__file__
from sph.eos import tait_B
from sph.params import FluidState, SPHParams
from sph.solver import FluidSolver

# a 10 x 10 block of water at p = 0 translating at u: every pair term vanishes (u_ab = 0,
# p = 0), so it must move rigidly at u with the sound-speed step beta_s h / c_s
s, c_s, u = 0.01, 20.0, np.array([0.3, -0.1, 0.0])
g = (np.arange(10) + 0.5) * s
x = np.zeros((100, 3)); x[:, 0] = np.tile(g, 10); x[:, 1] = np.repeat(g, 10)
params = SPHParams(dim=2, h=1.3 * s, rho0=1000.0, c_s=c_s, B=tait_B(c_s, 1000.0), alpha=0.1,
                   artificial_viscosity=True, pair_d0=0.25 * s)
f = FluidSolver(params, FluidState(x, np.tile(u, (100, 1)), np.full(100, 1000.0), np.full(100, 1000.0 * s * s)))
for _ in range(10):
    dt = f.step()
assert abs(dt - 0.25 * 1.3 * s / c_s) < 1e-18, dt
assert np.abs(f.x - (x + u * f.time)).max() < 1e-15, np.abs(f.x - (x + u * f.time)).max()
assert np.abs(f.rho - 1000.0).max() == 0.0
print("standalone ok", f.steps, f.time)
"""


def test_sph_imports_and_runs_without_the_coupler(tmp_path):
    """The package copied alone onto a path without ``coupler`` (and ``coupler`` blocked,
    in case an installed copy is on the path): every module imports and a block of water
    translating at constant speed moves rigidly, at the (P6) sound-speed step."""
    shutil.copytree(REPO / "sph", tmp_path / "sph", ignore=shutil.ignore_patterns("__pycache__"))
    assert not (tmp_path / "coupler").exists()
    run = subprocess.run([sys.executable, "-c", STANDALONE, str(tmp_path)], cwd=tmp_path, capture_output=True,
                         text=True, env=dict(os.environ, PYTHONPATH=str(tmp_path)), timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "standalone ok 10" in run.stdout


def test_no_module_of_sph_names_the_coupler_in_code():
    """Only comments and docstrings of sph/ may mention the coupler (the arrow runs
    coupler -> sph)."""
    import ast
    for path in sorted((REPO / "sph").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert not any(a.name.split(".")[0] == "coupler" for a in node.names), path
            if isinstance(node, ast.ImportFrom):
                assert (node.module or "").split(".")[0] != "coupler", path


def test_scene_and_hand_built_solvers_agree():
    """The coupler's scene -> SPHParams translation carries every setting: a dam break
    built from the scene and from its SPHParams/FluidState give bitwise the same rates."""
    from coupler.scene import load_scene
    from sph.params import FluidState, SPHParams
    from sph.solver import FluidSolver
    scene = load_scene("dam_break")
    a = FluidSolver(scene)
    fl = scene.fluid
    params = SPHParams(dim=2, h=fl.h, rho0=fl.rho0, c_s=fl.c_s, B=fl.B, alpha=fl.alpha, beta=fl.beta,
                       beta_s=fl.beta_s, artificial_viscosity=True, wall_ghosts=True, wall_repulsion=True,
                       gravity=scene.gravity, wall_points=scene.walls.point, wall_normals=scene.walls.normal,
                       wall_k=fl.wall_k, wall_d0=fl.wall_d0, ghost_hydrostatic=fl.ghost_hydrostatic,
                       no_slip=fl.no_slip, pair_d0=fl.pair_d0)
    b = FluidSolver(params, FluidState(fl.position, fl.velocity, fl.density, fl.mass))
    ra, rb = a.rates(a.x, a.v, a.rho), b.rates(b.x, b.v, b.rho)
    assert np.array_equal(ra.acc, rb.acc) and np.array_equal(ra.drho, rb.drho)
    assert np.abs(ra.acc[:, 1]).max() > 1.0  # gravity and the walls act: the comparison is not of zeros
