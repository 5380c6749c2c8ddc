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


def _twins(extra_sph=None):
    """A tank at rest with particle j moved to 1 nm from particle i (its own site left empty)."""
    scene = tank(domain={"lo": [0.0, 0.0], "hi": [0.2, 0.2], "walls": True},
                 fluid=[{"lo": [0.0, 0.0], "hi": [0.2, 0.1]}], extra_sph=extra_sph)
    f = FluidSolver(scene)
    i = int(np.argmin(np.linalg.norm(f.x[:, :2] - [0.105, 0.055], axis=1)))
    j = int(np.argmin(np.linalg.norm(f.x[:, :2] - [0.115, 0.055], axis=1)))
    f.x[j] = f.x[i] + np.array([1e-9, 0.0, 0.0])
    return scene, f, i, j


def test_near_coincident_particles_are_pushed_apart_not_blown_up():
    """Two particles 1 nm apart inside a tank at rest part within 0.01 s and settle about
    one spacing apart (measured 1.03 s at 0.01 s, 1.26 s at 0.1 s), at most 0.32 m/s
    (c_s = 10 m/s): the short-range pair repulsion of sph/kernels.py."""
    scene, f, i, j = _twins()
    s = scene.fluid.spacing
    f.advance_to(0.01)
    assert np.linalg.norm(f.x[i] - f.x[j]) > 0.5 * s
    vmax = 0.0
    while f.time < 0.1 - 1e-12:
        f.step(dt_limit=0.1 - f.time)
        vmax = max(vmax, float(np.abs(f.v).max()))
    assert np.isfinite(f.x).all() and np.isfinite(f.rho).all()
    assert np.linalg.norm(f.x[i] - f.x[j]) > 0.5 * s
    assert vmax < 0.1 * scene.fluid.c_s  # no blow-up: well below the sound speed


def test_without_the_pair_repulsion_coincident_particles_stay_together():
    """Why the repulsion is there: the Gaussian gradient vanishes at r = 0 and continuity
    density does not see the overlap, so the pair feels no mutual force and the lattice
    holds both at one site (measured: within 1e-3 s after 0.1 s)."""
    scene, f, i, j = _twins({"pair_repulsion_distance": 0.0})
    f.advance_to(0.1)
    assert np.linalg.norm(f.x[i] - f.x[j]) < 0.01 * scene.fluid.spacing


def test_pair_repulsion_conserves_momentum():
    scene = tank(effects=["sph", "artificial_viscosity"], domain={"lo": [-1.0, -1.0], "hi": [1.0, 1.0]},
                 fluid=[{"lo": [-0.05, -0.05], "hi": [0.05, 0.05]}])
    f = FluidSolver(scene)
    f.x[1] = f.x[0] + np.array([1e-6, 2e-7, 0.0])  # a near-coincident pair, repelled
    f.v[:, :2] = np.random.default_rng(2).normal(0, 0.3, (f.n, 2))
    p0 = (f.m[:, None] * f.v).sum(axis=0)
    f.advance_to(0.01)
    p1 = (f.m[:, None] * f.v).sum(axis=0)
    assert np.linalg.norm(f.x[1] - f.x[0]) > 0.1 * scene.fluid.spacing
    assert np.abs(p1 - p0).max() < 1e-12 * float((f.m * np.linalg.norm(f.v, axis=1)).sum())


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


def test_exactly_coincident_particles_part_too():
    """r = 0: the repulsion parts the pair along x (no direction is defined)."""
    scene = tank(effects=["sph"], domain={"lo": [-1.0, -1.0], "hi": [1.0, 1.0]},
                 fluid=[{"lo": [0.0, 0.0], "hi": [0.02, 0.01]}])
    f = FluidSolver(scene)
    f.x[1] = f.x[0]
    f.advance_to(0.002)
    assert np.isfinite(f.x).all()
    assert np.linalg.norm(f.x[1] - f.x[0]) > 0.1 * scene.fluid.spacing  # measured 0.23 s


def test_pair_repulsion_ignores_wall_ghosts():
    """The repulsion is between fluid particles only: a particle s/20 off a wall is not
    pushed by its own mirror ghost (the wall's push is the wall_repulsion effect's)."""
    scene = tank(effects=["sph", "wall_ghosts"], domain={"lo": [0.0, 0.0], "hi": [0.2, 0.2], "walls": True},
                 fluid=[{"lo": [0.0, 0.0], "hi": [0.01, 0.01]}])
    f = FluidSolver(scene)
    f.x[0, 1] = 0.05 * scene.fluid.spacing
    f.rho[:] = scene.fluid.rho0  # p = 0: no pressure force either
    r = f.rates(f.x, f.v, f.rho)
    assert r.n_ghosts > 0
    assert np.abs(r.acc[0]).max() == 0.0


NEW = ["laminar_viscosity", "density_diffusion", "particle_shifting"]


@pytest.mark.parametrize("absent", NEW)
def test_absent_new_effect_never_runs(absent):
    """The SPEC section 6 effects: each is counted when listed, and never runs when absent."""
    effects = FX + [e for e in NEW if e != absent]
    f = FluidSolver(tank(effects=effects))
    f.advance_to(0.005)
    c = f.counters
    assert c[absent] == 0
    for e in NEW:
        if e != absent:
            assert c[e] > 0, e


def test_negative_density_is_a_runaway():
    """A density <= 0 has no Tait state: the runaway check catches it like a non-finite one."""
    from sph.kernels import first_runaway
    f = FluidSolver(tank())
    rho = f.rho.copy()
    assert first_runaway(f.x, f.v, rho, f.n, 1e9) == -1
    rho[7] = -1.0
    assert first_runaway(f.x, f.v, rho, f.n, 1e9) == 7
    rho[7] = 0.0
    assert first_runaway(f.x, f.v, rho, f.n, 1e9) == 7


def test_cell_grid_of_a_non_finite_box_is_an_error_not_a_hang():
    """A NaN or infinite position (e.g. in a predictor state) used to grow the cell size for
    ever; it is now a FloatingPointError at once."""
    from sph.cells import grid_of_box
    lo, nc, size, total = grid_of_box(np.zeros(3), np.ones(3), 0.1, 3, 1e6)
    assert list(nc) == [11, 11, 11]
    for bad in (np.inf, np.nan):
        with pytest.raises(FloatingPointError):
            grid_of_box(np.zeros(3), np.array([1.0, bad, 1.0]), 0.1, 2, 1e6)
