"""One coupled scene on both DEM backends: the coupler drives either through the same
interface, and the sphere trajectories agree: one sphere resting on the bottom wall (Hertz +
damping, LIGGGHTS' variants on the native side) and one settling freely."""
import numpy as np
import pytest

from helpers import sphere, tank_scene

from coupler.coupling.stepper import CoupledStepper
from coupler.dem import make_backend
from coupler.dem.liggghts.library import available
from coupler.dem.timestep import choose_step
from coupler.scene import build_scene

pytestmark = pytest.mark.skipif(not available(), reason="LIGGGHTS (apt-get install liggghts) or mpi4py is not installed here")


def trajectory(name, t_end=0.15):
    raw = tank_scene([sphere([0.05, 0.015]), sphere([0.14, 0.06])], spacing=0.01, t_end=t_end,
                     dem={"force_velocity": "half_step", "tangential_model": "liggghts"})
    scene = build_scene(raw)
    dt = choose_step(scene).dt
    backend = make_backend(name, scene, dt=dt)
    st = CoupledStepper(scene, backend, dt)
    ys, vs = [], []
    while st.time < t_end:
        st.step()
        s = backend.state()
        ys.append(s.position.copy())
        vs.append(s.velocity.copy())
    backend.close()
    return np.array(ys), np.array(vs), st


def test_native_and_liggghts_give_the_same_coupled_trajectory():
    yn, vn, sn = trajectory("native")
    yl, vl, sl = trajectory("liggghts")
    assert len(yn) == len(yl)
    assert sn.backend.contact_stats().n_walls == 1  # the resting one is in contact throughout
    assert yn[-1, 1, 1] < 0.06 - 0.01  # the other one fell
    print("max |dx| (m)", np.abs(yn - yl).max(), "max |dv| (m/s)", np.abs(vn - vl).max())
    assert np.abs(yn - yl).max() < 1e-9   # m; measured: see the closing note
    assert np.abs(vn - vl).max() < 1e-7   # m/s
    np.testing.assert_allclose(sn.fluid.x, sl.fluid.x, atol=1e-9)
