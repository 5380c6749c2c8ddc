"""The package as a user installs it: a built wheel, outside the checkout, run from another
directory (the LIGGGHTS templates are package data; the supervised child imports the same
package, never a ./coupler in the current directory); its versions in --version and in
every output file."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

from coupler.dem.liggghts.library import available as liggghts_available

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(not liggghts_available(), reason="LIGGGHTS or mpi4py is not installed here")
def test_wheel_installed_elsewhere_runs_liggghts_from_another_directory(tmp_path):
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                            str(wheels), str(REPO)], capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-2000:]
    wheel = next(wheels.glob("sph_dem_coupler-*.whl"))
    target = tmp_path / "site"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                           str(wheel)], capture_output=True, text=True, timeout=600)
    assert inst.returncode == 0, inst.stderr[-2000:]
    assert (target / "coupler" / "dem" / "liggghts" / "templates" / "box.in").is_file()
    work = tmp_path / "elsewhere"
    (work / "coupler").mkdir(parents=True)  # a decoy package in the current directory
    (work / "coupler" / "__init__.py").write_text("raise ImportError('the decoy coupler in the current directory')\n")
    env = dict(os.environ, PYTHONPATH=str(target), OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    run = subprocess.run([sys.executable, "-P", "-m", "coupler.cli", "run", "collision", "--dem", "liggghts", "--out",
                          str(work / "out"), "--no-progress", "--set", "numerics.t_end=0.0002"], cwd=work, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, (run.stdout[-2000:], run.stderr[-2000:])
    with h5py.File(work / "out" / "collision.h5", "r") as f:
        assert f.attrs["backend"] == "liggghts" and f["spheres/time"].shape[0] >= 2
    version = subprocess.run([sys.executable, "-P", "-m", "coupler.cli", "--version"], cwd=work, env=env,
                             capture_output=True, text=True, timeout=120)
    assert version.returncode == 0 and version.stdout.startswith("coupler 0.1.0 (Python ")


def test_output_file_records_the_versions(tmp_path):
    from coupler.runner import run_scene
    from coupler.scene import load_scene
    run_scene(load_scene("collision", ["numerics.t_end=0.0002"]), out_dir=tmp_path, backend_name="native",
              progress=False, log=lambda *a, **k: None)
    with h5py.File(tmp_path / "collision.h5", "r") as f:
        import numba
        assert f.attrs["code_version"] == "0.1.0"
        assert f.attrs["numba"] == numba.__version__ and int(f.attrs["numba_threads"]) >= 1
        assert {"python", "numpy", "h5py"} <= set(f.attrs)
