"""Hard cases: isolated particles (a splash) and particles starting almost on top of each
other; and effects that a scene leaves out are never run; momentum is conserved."""
import numpy as np
import pytest

from coupler.scene import build_scene
from helpers import scene_dict
from sph.solver import FluidSolver

FX = ["gravity", "sph", "artificial_viscosity", "wall_ghosts", "wall_repulsion"]


def tank(effects=FX, extra_sph=None, **kw):
    sph = {"spacing": 0.01, "u_ref": 1.0, "alpha": 0.1}
    sph.update(extra_sph or {})
    domain = kw.pop("domain", {"lo": [0.0, 0.0], "hi": [0.5, 0.5], "walls": True})
    raw = scene_dict(dim=2, effects=effects, materials={}, domain=domain,
                     fluid=kw.pop("fluid", [{"lo": [0.0, 0.0], "hi": [0.1, 0.1]}]), sph=sph, numerics={"t_end": 0.1},
                     **kw)
    return build_scene(raw)


def test_isolated_particles_fall_ballistically():
    scene = tank(fluid=[{"lo": [0.0, 0.0], "hi": [0.1, 0.1]}, {"lo": [0.3, 0.4], "hi": [0.312, 0.412]},
                        {"lo": [0.45, 0.3], "hi": [0.462, 0.312]}])
    f = FluidSolver(scene)
    lone = np.flatnonzero(f.x[:, 0] > 0.25)
    assert len(lone) == 2
    y0 = f.x[lone, 1].copy()
    rho0 = f.rho[lone].copy()
    f.advance_to(0.1)
    assert np.isfinite(f.x).all() and np.isfinite(f.rho).all()
    np.testing.assert_allclose(f.x[lone, 1], y0 - 0.5 * 9.81 * 0.01, rtol=1e-9)
    np.testing.assert_allclose(f.rho[lone], rho0, rtol=1e-12)  # no neighbours: density unchanged


def test_near_coincident_particles_do_not_blow_up():
    """Two particles 1 nm apart inside a tank at rest: every force stays finite (the Gaussian
    gradient vanishes at r = 0, as does the viscosity term, regularised by 0.01 h^2) and the
    run stays calm. They are NOT pushed apart: with the Gaussian kernel a coincident pair
    feels no mutual force (measured: they stay within 1e-3 s for 0.4 s); see the closing
    note of the SPH issue."""
    scene = tank(domain={"lo": [0.0, 0.0], "hi": [0.2, 0.2], "walls": True},
                 fluid=[{"lo": [0.0, 0.0], "hi": [0.2, 0.1]}])
    f = FluidSolver(scene)
    i = int(np.argmin(np.linalg.norm(f.x[:, :2] - [0.105, 0.055], axis=1)))
    j = int(np.argmin(np.linalg.norm(f.x[:, :2] - [0.115, 0.055], axis=1)))
    f.x[j] = f.x[i] + np.array([1e-9, 0.0, 0.0])
    f.advance_to(0.1)
    assert np.isfinite(f.x).all() and np.isfinite(f.rho).all()
    assert np.abs(f.v).max() < 0.1 * scene.fluid.c_s  # no blow-up: well below the sound speed


def test_momentum_conserved_without_walls_and_gravity():
    scene = tank(effects=["sph", "artificial_viscosity"], domain={"lo": [-1.0, -1.0], "hi": [1.0, 1.0]},
                 fluid=[{"lo": [-0.05, -0.05], "hi": [0.05, 0.05]}])
    f = FluidSolver(scene)
    rng = np.random.default_rng(1)
    f.v[:, :2] = rng.normal(0, 0.3, (f.n, 2))
    p0 = (f.m[:, None] * f.v).sum(axis=0)
    f.advance_to(0.05)
    p1 = (f.m[:, None] * f.v).sum(axis=0)
    scale = float((f.m * np.linalg.norm(f.v, axis=1)).sum())
    assert np.abs(p1 - p0).max() < 1e-12 * scale


@pytest.mark.parametrize("absent", ["artificial_viscosity", "wall_ghosts", "wall_repulsion", "gravity"])
def test_absent_effect_never_runs(absent):
    effects = [e for e in FX if e != absent]
    f = FluidSolver(tank(effects=effects))
    f.advance_to(0.005)
    c = f.counters
    names = {"artificial_viscosity": "artificial_viscosity", "wall_ghosts": "ghosts_made",
             "wall_repulsion": "wall_repulsion", "gravity": "gravity"}
    assert c[names[absent]] == 0
    for e in effects:
        if e in names:
            assert c[names[e]] > 0, e
