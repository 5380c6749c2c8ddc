"""The liggghts backend against closed forms and against the native backend.

- the first half kick of every run sees the new external load: a sphere carrying an
  upward force equal to its weight stays exactly at rest; a torque T spins it up at T/I
  (3D: I = 2/5 m r^2; 2D: LIGGGHTS 3.8 gives disks 1/2 m r^2);
- impacts (undamped and damped) agree with the native backend to round-off and with the
  Hertz closed form to 0.5 % at t_c/50;
- an oblique impact that slides and sticks agrees with the native default to round-off;
- the pile's trajectories agree with native (LIGGGHTS variants) to 1e-12 m early on.
"""
import math

import numpy as np
import pytest

from coupler.dem import make_backend
from coupler.dem.impact import Impact, run_impact
from coupler.dem.timestep import choose_step
from coupler.scene import SceneError, build_scene, load_scene
from helpers import scene_dict, sphere

from coupler.dem.liggghts.library import available

pytestmark = pytest.mark.skipif(not available(), reason="LIGGGHTS (apt-get install liggghts) or mpi4py is not installed here")

MAT = {"m": {"E": 1e8, "nu": 0.3, "density": 2500.0, "restitution": 0.3, "friction": 0.3}}


@pytest.mark.parametrize("dim, factor", [(3, 0.4), (2, 0.5)])
def test_external_load_reaches_the_first_half_kick(dim, factor):
    raw = scene_dict(dim=dim, effects=["gravity", "hertz", "rotation"], materials=MAT,
                     spheres=[sphere([0.0] * dim, material="m", radius=0.01)])
    scene = build_scene(raw)
    b = make_backend("liggghts", scene, dt=1e-4)
    m = b.mass[0]
    assert m == pytest.approx((4 / 3 * math.pi * 1e-6 if dim == 3 else math.pi * 1e-4) * 2500.0, rel=1e-12)
    b.set_external(-m * scene.gravity[None, :], np.array([[0.0, 0.0, 2e-4]]))
    for _ in range(3):
        b.advance(1e-2, 100)
    st = b.state()
    assert np.all(st.position[0] == 0.0) and np.all(st.velocity[0] == 0.0)  # exactly at rest
    assert st.omega[0, 2] == pytest.approx(2e-4 * 0.03 / (factor * m * 1e-4), rel=1e-12)
    b.advance(1e-2, 50)  # a new step size (LIGGGHTS' setup runs): the load must still hold
    st = b.state()
    assert np.all(st.position[0] == 0.0) and np.all(st.velocity[0] == 0.0)
    b.set_external(np.zeros((1, 3)), np.zeros((1, 3)))  # released: free fall from the first step
    b.advance(1e-2, 50)
    np.testing.assert_allclose(b.state().velocity[0], scene.gravity * 1e-2, rtol=1e-12, atol=1e-15)
    b.close()


@pytest.mark.parametrize("restitution", [None, 0.5])
@pytest.mark.parametrize("wall", [False, True])
def test_impact_matches_native_and_closed_form(wall, restitution):
    imp = Impact(E=4.8e10, nu=0.2, density=2800.0, radius=0.01, speed=20.0, wall=wall, restitution=restitution,
                 force_velocity="half_step")
    th = imp.theory()
    dt = th["t_contact"] / 50
    nat = run_impact(imp, dt)
    lig = run_impact(imp, dt, backend="liggghts")
    n = min(len(nat.force), len(lig.force))
    assert np.abs(nat.force[:n] - lig.force[:n]).max() < 1e-3 * nat.F_max  # the target; seen 3e-16
    if restitution is None:
        assert lig.delta_max == pytest.approx(th["delta_max"], rel=5e-3)
        assert lig.t_contact == pytest.approx(th["t_contact"], rel=5e-3)
    else:
        assert lig.restitution == pytest.approx(0.5, rel=0.02)


def test_oblique_impact_default_spring_matches_liggghts():
    """Undamped, sliding then sticking (mu = 0.5, v_t = v_n): the native default (predicted
    velocity for the dampers, midpoint slip for the spring) runs LIGGGHTS' spring
    arithmetic, so the spin after the impact agrees to round-off (seen: 1e-16) at the
    automatic step; before issue 15 the default was 3.9 % off there."""
    r = 0.01
    raw = scene_dict(effects=["hertz", "tangential_friction", "rotation", "walls"],
                     materials={"m": {"E": 1e10, "nu": 0.3, "density": 2500.0, "friction": 0.5}},
                     spheres=[sphere([0.0, 0.0, r + 1e-6], [1.0, 0.0, -1.0], radius=r, material="m")],
                     walls=[{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}])
    scene = build_scene(raw)
    dt = choose_step(scene).dt
    out = []
    for name in ("native", "liggghts"):
        b = make_backend(name, scene, dt=dt)
        b.advance(170 * dt, 170)  # 2.7 contact durations
        st = b.state()
        out.append((st.velocity[0, 0], st.omega[0, 1]))
        b.close()
    assert out[0][1] * r == pytest.approx(0.8164, rel=1.5e-3)  # converged 0.8164; seen 0.8160 (before: 0.7848)
    np.testing.assert_allclose(out[0], out[1], rtol=1e-12)


def test_pile_agrees_with_native_before_chaos():
    scene = load_scene("pile", ['dem.force_velocity="half_step"', 'dem.tangential_model="liggghts"'])
    out = []
    for name in ("native", "liggghts"):
        b = make_backend(name, scene, dt=8e-6)
        b.advance(0.04, 5000)
        out.append(b.state().position)
        b.close()
    assert np.abs(out[0] - out[1]).max() < 1e-12


def test_unsupported_scene_is_refused_before_liggghts():
    raw = scene_dict(effects=["hertz"], materials=MAT, spheres=[sphere([0, 0, 0], material="m")],
                     dem={"integrator": "predictor_corrector"})
    with pytest.raises(SceneError) as exc:
        make_backend("liggghts", build_scene(raw), dt=1e-5)
    assert exc.value.problems[0][0] == "dem.integrator"
    raw = scene_dict(effects=["hertz", "walls"], materials=MAT, spheres=[sphere([0, 0, 0], material="m")],
                     walls=[{"point": [0, -0.5, 0], "normal": [0, 1, 1]}])
    with pytest.raises(SceneError) as exc:
        make_backend("liggghts", build_scene(raw), dt=1e-5)
    assert exc.value.problems[0][0] == "walls[0].normal"
