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


def test_liggghts_coupled_run_interrupted_and_resumed(tmp_path):
    """Checkpoint and --resume on LIGGGHTS (in-process, SIGINT to this process after the
    second checkpoint): the resumed run ends close to the uninterrupted one, not bitwise: the
    forces after LIGGGHTS' setup use the full-step velocity where the run had the half-step
    one, and the fluid amplifies the difference (measured 3.6e-6 m after 0.2 s, one sphere
    having bounced on the bottom)."""
    import os
    import signal
    import threading
    import time

    import h5py

    from coupler.runner import Interrupted, run_scene

    raw = tank_scene([sphere([0.05, 0.015]), sphere([0.14, 0.06])], spacing=0.01, t_end=0.2,
                     effects=["gravity", "sph", "artificial_viscosity", "wall_ghosts", "wall_repulsion", "mlj",
                              "ghosts", "friction", "hertz", "damping", "walls"])
    raw["numerics"]["output_interval"] = 0.01
    raw["output"] = {"directory": str(tmp_path / "ref")}
    ref = run_scene(build_scene(raw), backend_name="liggghts", progress=False, log=lambda *a: None)
    raw["output"] = {"directory": str(tmp_path / "run")}
    ck = tmp_path / "run" / "test.checkpoint.h5"

    def interrupt():
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                with h5py.File(ck, "r") as f:
                    if f.attrs["frames"] >= 2:
                        break
            except (OSError, KeyError):
                pass
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)
    threading.Thread(target=interrupt, daemon=True).start()
    with pytest.raises(Interrupted):
        run_scene(build_scene(raw), backend_name="liggghts", progress=False, log=lambda *a: None)
    with h5py.File(ck, "r") as f:
        assert 2 <= f.attrs["frames"] < 20
    res = run_scene(build_scene(raw), backend_name="liggghts", progress=False, log=lambda *a: None,
                    resume=tmp_path / "run")
    assert res.final.time == pytest.approx(0.2)
    print("resumed vs uninterrupted, max |dx| (m):", np.abs(res.final.position - ref.final.position).max())
    assert np.abs(res.final.position - ref.final.position).max() < 3e-5
    with h5py.File(ref.output) as a, h5py.File(res.output) as b:
        assert a["spheres/time"].shape == b["spheres/time"].shape
        print("fluid max |dx| (m):", np.abs(a["fluid/position"][-1] - b["fluid/position"][-1]).max())
        assert np.abs(a["fluid/position"][-1] - b["fluid/position"][-1]).max() < 1e-3
