"""Periodic axes on LIGGGHTS (``boundary p``) against the native backend.

LIGGGHTS 3.8 wraps an atom that crosses a periodic face at its next re-neighbouring only
(``Domain::pbc``), counting the wrap in the atom's image flag; the backend reads positions
back wrapped into the box, so both backends hand the coupler the same state. Measured: a
pair meeting across the corner of two periodic axes agrees with native (LIGGGHTS' tangential
model and half-step velocities) to 1.4e-17 m in position and 1.5e-14 rad/s in spin.
"""
import numpy as np
import pytest

from coupler.dem import make_backend
from coupler.periodic import minimum_image, periodic_box
from coupler.dem.liggghts import deck
from coupler.dem.liggghts.library import available
from coupler.scene import SceneError, build_scene
from helpers import PERIODIC_HI, PERIODIC_LO, PERIODIC_MAT, oblique_pair, scene_dict, sphere

pytestmark = pytest.mark.skipif(not available(), reason="LIGGGHTS (apt-get install liggghts) or mpi4py is not installed here")

LIGGGHTS_MODEL = {"force_velocity": "half_step", "tangential_model": "liggghts"}


def _trajectories(scene, name, frames=40):
    b = make_backend(name, scene, dt=2e-6)
    out = []
    for _ in range(frames):
        b.advance(1e-4, 50)
        st = b.state()
        out.append(np.concatenate([st.position, st.velocity, st.omega], axis=1))
    b.close()
    return np.array(out)


def test_contact_across_the_seam_matches_native():
    scene = oblique_pair([0.1, 0.1, 0.0], **LIGGGHTS_MODEL)
    assert deck.boundary_style(scene) == "p p m"
    nat, lig = _trajectories(scene, "native"), _trajectories(scene, "liggghts")
    pb = periodic_box(scene)
    assert np.abs(minimum_image(lig[:, :, :3] - nat[:, :, :3], pb)).max() < 1e-14
    assert np.abs(lig[:, :, 3:6] - nat[:, :, 3:6]).max() < 1e-13  # m/s, of 0.3
    assert np.abs(lig[:, :, 6:] - nat[:, :, 6:]).max() < 1e-11  # rad/s, of 5
    assert np.abs(nat[-1, 0, 3:6] - [0.3, 0.05, 0.0]).max() > 0.1  # they met
    lo, hi = np.array(PERIODIC_LO), np.array(PERIODIC_HI)
    assert np.all((lig[:, :, :2] >= lo[:2]) & (lig[:, :, :2] < hi[:2]))


def test_a_crossing_sphere_is_read_back_wrapped_and_its_image_flag_counts_the_wrap():
    raw = scene_dict(3, effects=["hertz", "rotation"], materials=PERIODIC_MAT,
                     spheres=[sphere([0.095, 0.0, 0.0], [2.0, -0.5, 0.0], radius=0.01, material="m")],
                     domain={"lo": PERIODIC_LO, "hi": PERIODIC_HI, "periodic": ["x"]})
    scene = build_scene(raw)
    out = {}
    for name in ("native", "liggghts"):
        b = make_backend(name, scene, dt=1e-5)
        b.advance(0.05, 5000)
        out[name] = b.state()
        if name == "liggghts":
            image = b.engine.local_images()
            raw_x = b.engine.local_vectors("x").copy()
        b.close()
    assert out["liggghts"].position[0, 0] == pytest.approx(-0.005, abs=1e-12)  # 0.195 wrapped by 0.2
    np.testing.assert_allclose(out["liggghts"].position, out["native"].position, atol=1e-15)
    assert out["liggghts"].velocity[0].tolist() == pytest.approx([2.0, -0.5, 0.0], abs=1e-15)
    assert image[0].tolist() == [1, 0, 0]  # wrapped once along x
    assert raw_x[0, 0] + image[0, 0] * 0.2 == pytest.approx(0.195, abs=1e-12)  # x + image L: unwrapped


def test_box_data_and_refusals():
    scene = oblique_pair([0.1, 0.1, 0.0])
    lo, hi = deck.box(scene)
    assert lo.tolist() == [-0.1, -0.1, -0.11] and hi.tolist() == [0.1, 0.1, 0.11]  # periodic: the domain itself
    assert deck.sphere_problems(scene) == []
    raw = scene_dict(2, effects=["hertz"], materials=PERIODIC_MAT,
                     spheres=[sphere([-0.1, 0.0], radius=0.01, material="m")],
                     domain={"lo": [-0.1, -0.1], "hi": [0.1, 0.1], "periodic": ["x"]})
    scene2 = build_scene(raw)
    assert deck.boundary_style(scene2) == "p m p" and deck.sphere_problems(scene2) == []  # x = lo is inside
