"""HDF5 output layout (README) and the XDMF file ParaView reads (its readers: test_xdmf.py)."""
import tomllib

import h5py
import pytest
import numpy as np

from coupler.runner import run_scene
from coupler.scene import load_scene
from xdmf_checks import check_xdmf


def test_collision_output_layout_and_xdmf(tmp_path):
    scene = load_scene("collision", ["numerics.output_interval=2.5e-4"])
    result = run_scene(scene, out_dir=tmp_path, progress=False)
    with h5py.File(result.output) as f:
        assert f.attrs["scene"] == "collision" and f.attrs["backend"] == "native"
        g = f["spheres"]
        assert g["id"][:].tolist() == [1, 2]
        assert g["time"].shape == (5,)
        np.testing.assert_allclose(g["time"][:], [0, 2.5e-4, 5e-4, 7.5e-4, 1e-3], atol=1e-15)
        g_times = g["time"][:].tolist()
        for name in ("position", "velocity", "omega", "force"):
            assert g[name].shape == (5, 2, 3)
        np.testing.assert_allclose(g["radius"][:], 0.015)
        np.testing.assert_allclose(g["mass"][:], 4 / 3 * np.pi * 0.015 ** 3 * 2650)
        # the spheres met and separated: velocities reversed, momentum zero
        np.testing.assert_allclose(g["velocity"][-1, :, 0], [-0.175, 0.175], rtol=1e-3)
        c = f["contacts"]
        assert c["n_pairs"].shape == (5,) and c["max_overlap"][:].max() > 0
        ke0 = c["kinetic_energy"][0]
        assert abs(c["kinetic_energy"][-1] / ke0 - 1) < 1e-3
        scene_back = tomllib.loads(f["scene_toml"][()].decode())
        assert scene_back["numerics"]["output_interval"] == 2.5e-4
    # the XDMF: one temporal collection of the 5 frames, every array a valid reference
    shown = check_xdmf(result.output)
    assert list(shown) == ["spheres"] and shown["spheres"]["points"] == 2
    assert shown["spheres"]["times"] == g_times


def test_fluid_output_layout_and_xdmf(tmp_path):
    scene = load_scene("hydrostatic_tank", ["numerics.t_end=0.02", "numerics.output_interval=0.01"])
    result = run_scene(scene, out_dir=tmp_path, progress=False)
    with h5py.File(result.output) as f:
        g = f["fluid"]
        assert g["position"].shape == (3, 800, 3) and g["density"].shape == (3, 800)
        np.testing.assert_allclose(g["time"][:], [0.0, 0.01, 0.02], atol=1e-12)
        np.testing.assert_allclose(g["mass"][:], 1000.0 * 0.01 ** 2)
        # pressure at the bottom layer ~ rho g (H - s/2)
        bottom = g["position"][0, :, 1] < 0.01
        assert g["pressure"][0][bottom].mean() == pytest.approx(1000 * 9.81 * 0.195, rel=1e-3)
        assert "spheres" not in f
    shown = check_xdmf(result.output)
    assert list(shown) == ["fluid"] and shown["fluid"]["points"] == 800 and len(shown["fluid"]["times"]) == 3
