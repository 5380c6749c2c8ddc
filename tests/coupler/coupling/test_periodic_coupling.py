"""Spheres across periodic faces in the fluid (coupler.coupling.images): the fluid-solid
passes, and a coupled run, do not see where the seam is.

Measured (2026-12-20, one thread):

- the passes (MLJ, ghosts A, friction; laminar viscosity with the solid_boundary), 2D and
  3D, with the whole configuration translated by half the box so that a sphere sits on the
  corner of every periodic axis: particle accelerations, density rates, sphere forces and
  torques agree to 2e-14 relative, the counters exactly; without the images they differ by
  O(1);
- a granite disk settling in a tank periodic along x, straddling the seam, against the
  same disk mid-box (h = 1.3 s): the same path to 2e-16 m (position), 7e-14 m/s (velocity)
  and 2e-11 N/m (fluid force, of 30) over its fall and landing (0.2 s, 540 steps). With
  h = 1.5 s the comparison fails for a reason that is not the seam: the lattice then has
  pairs exactly at 2h, where the shifted Gaussian's gradient jumps, and round-off of the
  positions decides whether such a pair counts (1.4 m/s^2 on the tank's bottom row);
- a grain drifting across the seam through still water sees the force history of the same
  grain half a period away, which does not cross, to round-off (measured: 8e-14 of its largest force, 12 N/m);
- fluid and sphere momentum in a doubly periodic box, with the grain shot across a face,
  is conserved to round-off.
"""
import numpy as np
import pytest

from helpers import random_fluid_around, scene_dict, sphere, tank_scene

from coupler.coupling.solid import SolidLoad
from coupler.coupling.stepper import CoupledStepper
from coupler.dem import make_backend
from coupler.dem.liggghts.library import available as liggghts_available
from coupler.dem.timestep import choose_step
from coupler.scene import SceneError, build_scene
from coupler.scene.load import apply_overrides
from sph.hooks import CellSort, Evaluation
from sph.kernels import cell_sort

S = 0.004
H = 1.5 * S
L = 0.1  # the box [-L, L]^d, periodic along every axis


def _wrap(p, dim):
    return np.where(np.arange(3) < dim, -L + np.mod(p + L, 2 * L), p)


def pass_case(dim, effects, shift, images=True):
    """The fluid-solid passes on a jittered lattice filling the periodic box, four spheres
    (r = 6-12 mm) with random motion; everything translated by ``shift`` (m, wrapped).
    Returns (acc, drho, force, torque, inside, counters, mass)."""
    base = np.array([[0.0, 0.0, 0.0], [0.05, -0.04, 0.03], [-0.06, 0.05, -0.02], [0.02, 0.06, 0.05]])
    rad = np.array([0.012, 0.008, 0.006, 0.01])
    if dim == 2:
        base[:, 2] = 0.0
    sh = np.zeros(3)
    sh[:dim] = shift
    pos = _wrap(base + sh, dim)
    raw = scene_dict(dim, effects=["gravity", "sph", "artificial_viscosity", *effects],
                     spheres=[sphere(list(p[:dim]), radius=float(r)) for p, r in zip(pos, rad)],
                     domain={"lo": [-L] * dim, "hi": [L] * dim, "periodic": list("xyz"[:dim])},
                     fluid=[{"lo": [-L] * dim, "hi": [L] * dim}],
                     sph={"spacing": S, "c_s": 10.0, "alpha": 0.2, "nu": 1e-3},
                     coupling={"k": 0.5, "friction_mu": 0.4 / S ** (dim - 1), "friction_slope": 10.0})
    scene = build_scene(raw)
    solid = SolidLoad(scene, rad)
    if not images:
        solid.images = None
    x, v, rho, p, m = random_fluid_around(solid, pos, dim, L, S, shift=sh, wrap=lambda y: _wrap(y, dim))
    n = len(x)
    acc, drho = np.zeros((n, 3)), np.zeros(n)
    cells = CellSort(*cell_sort(x, n, 2.0 * H, dim))
    solid(Evaluation(x, v, rho, p, m, n, n, cells), acc, drho)
    np.testing.assert_array_equal(solid.inside_counts(x, n, cells, pos), solid.inside)  # the output's count
    if images and shift:
        assert solid.images.count > 4 + dim  # the sphere on the corner has 2^d - 1 images
    return acc, drho, solid.force.copy(), solid.torque.copy(), solid.inside.copy(), solid.counts.copy(), m


@pytest.mark.parametrize("dim,effects", [(2, ("mlj", "ghosts", "friction")), (3, ("mlj", "ghosts", "friction")),
                                         (2, ("laminar_viscosity", "solid_boundary")),
                                         (3, ("laminar_viscosity", "solid_boundary"))])
def test_passes_do_not_see_the_seam(dim, effects):
    mid = pass_case(dim, effects, 0.0)
    seam = pass_case(dim, effects, L)  # the largest sphere on the corner of the box
    for a, b in zip(mid[:4], seam[:4]):
        assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()
    np.testing.assert_array_equal(mid[4], seam[4])
    np.testing.assert_array_equal(mid[5], seam[5])
    assert np.count_nonzero(mid[4]) > 0 and np.abs(mid[2]).max() > 0
    acc, f, m = seam[0], seam[2], seam[6]
    fluid_f = m[:, None] * acc  # equal and opposite across the seam too
    np.testing.assert_allclose(fluid_f.sum(axis=0) + f.sum(axis=0), 0.0, atol=1e-13 * np.abs(fluid_f).sum())
    blind = pass_case(dim, effects, L, images=False)  # the test can fail: without images the seam shows
    assert np.abs(blind[2][0] - mid[2][0]).max() > 0.1 * np.abs(mid[2][0]).max()


def settling(x0, backend="native", t_end=0.2, frames=10):
    """A granite disk (r = 2 cm) released at (x0, 0.06) in a 0.2 m wide tank periodic along
    x (walls top and bottom, water 0.1 m deep, s = 1 cm, h = 1.3 s): (frames, 6) of x, y,
    v_x, v_y and the fluid force (N/m), and the stepper."""
    raw = tank_scene([sphere([x0, 0.06], radius=0.02)], spacing=0.01, width=0.2, depth=0.1, t_end=t_end,
                     domain={"lo": [0.0, 0.0], "hi": [0.2, 0.14], "walls": True, "periodic": ["x"]},
                     sph={"spacing": 0.01, "u_ref": 1.0, "alpha": 0.1, "h_factor": 1.3})
    scene = build_scene(raw)
    b = make_backend(backend, scene)
    st = CoupledStepper(scene, b, choose_step(scene).dt)
    out = []
    for k in range(frames):
        st.advance_to(t_end * (k + 1) / frames)
        s = b.state()
        out.append(np.r_[s.position[0, :2], s.velocity[0, :2], st.solid.force[0, :2]])
    b.close()
    return np.array(out), st


def _shifted(a, shift):
    d = a.copy()
    d[:, 0] = np.mod(d[:, 0] - shift + 0.1, 0.2) - 0.1  # x through the seam, relative to the shift
    return d


def test_grain_straddling_the_seam_settles_as_in_the_middle():
    seam, st = settling(0.0)
    mid, _ = settling(0.1)
    assert st.solid.images is not None and st.solid.images.count == 2
    assert seam[-1, 1] < 0.025 and seam[0, 1] > 0.055  # it fell 3.5 cm and landed (r = 2 cm)
    d = _shifted(seam, 0.0) - _shifted(mid, 0.1)
    assert np.abs(d[:, :2]).max() < 1e-12  # m; measured 2e-16
    assert np.abs(d[:, 2:4]).max() < 1e-10  # m/s; measured 7e-14
    assert np.abs(d[:, 4:]).max() < 1e-8 * np.abs(mid[:, 4:]).max()  # measured 5e-13 relative
    assert np.all(st.inside_counts() == 0)


@pytest.mark.skipif(not liggghts_available(), reason="LIGGGHTS (apt-get install liggghts) or mpi4py is not installed here")
def test_grain_straddling_the_seam_on_liggghts_settles_as_native_mid_box():
    lig, _ = settling(0.0, backend="liggghts", t_end=0.1, frames=5)
    nat, _ = settling(0.1, t_end=0.1, frames=5)
    d = _shifted(lig, 0.0) - _shifted(nat, 0.1)
    assert np.abs(d[:, :2]).max() < 1e-12
    assert np.abs(d[:, 4:]).max() < 1e-8 * np.abs(nat[:, 4:]).max()


def drifting(x0, steps=300):
    """A neutrally buoyant disk (r = 1.5 cm) drifting at 0.2 m/s through still water in a
    closed channel periodic along x (no gravity; 0.2 x 0.08 m, s = 5 mm), braked by it: its
    x and fluid force (N/m) after every step."""
    raw = scene_dict(2, effects=["sph", "artificial_viscosity", "wall_ghosts", "wall_repulsion", "mlj", "ghosts",
                                 "friction", "hertz", "walls"],
                     materials={"light": {"E": 6e10, "nu": 0.25, "density": 1000.0}},
                     spheres=[sphere([x0, 0.04], velocity=[0.2, 0.0], radius=0.015, material="light")],
                     domain={"lo": [0.0, 0.0], "hi": [0.2, 0.08], "walls": True, "periodic": ["x"]},
                     fluid=[{"lo": [0.0, 0.0], "hi": [0.2, 0.08]}],
                     sph={"spacing": 0.005, "u_ref": 1.0, "alpha": 0.1, "h_factor": 1.3},
                     coupling={"reference_force": 0.05, "y_eq": 0.4}, numerics={"t_end": 1.0, "max_closing_speed": 1.0})
    scene = build_scene(raw)
    b = make_backend("native", scene)
    st = CoupledStepper(scene, b, choose_step(scene).dt)
    out = []
    for _ in range(steps):
        st.step()
        out.append([b.state().position[0, 0], st.solid.force[0, 0], st.solid.force[0, 1]])
    return np.array(out)


def test_grain_carried_across_the_seam_sees_no_jump_in_its_force():
    crossing = drifting(0.198)  # crosses x = 0.2 after about 100 steps
    far = drifting(0.098)  # the same, half a period away: no crossing
    assert crossing[0, 0] > 0.198 and crossing[-1, 0] < 0.1  # it did cross (and was wrapped)
    assert np.all(np.diff(far[:, 0]) > 0)
    d = np.mod(crossing[:, 0] - far[:, 0], 0.2)
    assert np.abs(d - 0.1).max() < 1e-12
    scale = np.abs(far[:, 1:]).max()
    assert scale > 0  # the water does push it
    assert np.abs(crossing[:, 1:] - far[:, 1:]).max() < 1e-8 * scale
    # and no step-to-step jump where it crosses beyond the largest elsewhere
    jump = np.abs(np.diff(crossing[:, 1:], axis=0)).max(axis=1)
    at = int(np.argmax(np.diff(crossing[:, 0]) < 0))
    assert jump[at] <= 1.01 * np.abs(np.diff(far[:, 1:], axis=0)).max()


def test_momentum_of_fluid_and_sphere_is_conserved_across_the_seam():
    """No gravity, no walls, periodic along x and y: a sphere shot through the water and
    across a face; fluid and sphere exchange momentum exactly, the total stays to round-off."""
    raw = scene_dict(2, effects=["sph", "artificial_viscosity", "mlj", "ghosts", "friction"],
                     spheres=[sphere([0.085, 0.0], velocity=[1.0, 0.3])],
                     domain={"lo": [-0.1, -0.1], "hi": [0.1, 0.1], "periodic": ["x", "y"]},
                     fluid=[{"lo": [-0.1, -0.1], "hi": [0.1, 0.1]}],
                     sph={"spacing": 0.005, "c_s": 20.0, "alpha": 0.2, "h_factor": 1.3},
                     coupling={"reference_force": 0.5, "y_eq": 0.3, "friction_mu": 2.0},
                     numerics={"t_end": 0.04})
    scene = build_scene(raw)
    backend = make_backend("native", scene)
    st = CoupledStepper(scene, backend, choose_step(scene).dt)

    def momentum():
        s = backend.state()
        return (st.fluid.m[:, None] * st.fluid.v).sum(axis=0) + (s.mass[:, None] * s.velocity).sum(axis=0)
    p0 = momentum()
    st.advance_to(0.04)
    s = backend.state()
    assert s.position[0, 0] < 0.0  # across the face at x = 0.1
    assert s.velocity[0, 0] < 0.95  # braked by the water
    np.testing.assert_allclose(momentum(), p0, atol=1e-12 * np.abs(p0).max())


@pytest.mark.parametrize("change,key,words", [
    (["coupling.ghost_mode='B'"], "coupling.ghost_mode", "not periodic"),
    (["domain.hi=[0.05, 0.14]", "fluid.0.hi=[0.05, 0.1]"], "domain.periodic", "fluid particle meets one image"),
    (["dem.skin=0.07"], "domain.periodic", "two spheres meet through one image"),
    (["spheres.0.position=[0.2, 0.06]"], "spheres[0]", "[lo, hi)"),
    (["walls=[{point = [0.0, 0.0], normal = [1.0, 1.0]}]"], "walls[0].normal", "periodic axis x"),
])
def test_periodic_spheres_refused_with_the_key(change, key, words):
    raw = tank_scene([sphere([0.0, 0.06], radius=0.02)], spacing=0.01, width=0.2, depth=0.1,
                     domain={"lo": [0.0, 0.0], "hi": [0.2, 0.14], "walls": True, "periodic": ["x"]})
    build_scene(raw)  # as it is: accepted (a moving grain on the seam)
    with pytest.raises(SceneError) as err:
        build_scene(apply_overrides(raw, change))
    assert any(path == key and words in reason for path, reason in err.value.problems), err.value.problems
