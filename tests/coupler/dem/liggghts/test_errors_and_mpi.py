"""LIGGGHTS ending the process is explained; a 2-rank run gives the 1-rank trajectories."""
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from coupler.dem.liggghts.library import available
from coupler.dem.liggghts.supervise import run_supervised

pytestmark = pytest.mark.skipif(not available(), reason="LIGGGHTS (apt-get install liggghts) or mpi4py is not installed here")

ROOT = Path(__file__).resolve().parents[4]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}

CHILD = r'''
import sys
from coupler.scene import load_scene
from coupler.dem import make_backend
scene = load_scene("collision")
b = make_backend("liggghts", scene, dt=1e-6, log_path=sys.argv[1], deck_path=sys.argv[2])
b.advance(1e-5, 10)
# what validation exists to prevent: a value LIGGGHTS refuses, here sent by hand
cmd = "fix broken all property/global youngsModulus peratomtype -5"
b.deck.append((cmd, "materials.granite.E"))
from coupler.dem.liggghts.supervise import write_deck

write_deck(sys.argv[2], b.deck)
b.engine.command(cmd, "materials.granite.E")
b.advance(1e-5, 10)
print("not reached")
'''


def test_liggghts_exit_is_reported_with_its_error_and_scene_key(tmp_path, capfd):
    log, deck = tmp_path / "run.log", tmp_path / "run.in"
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    os.environ["PYTHONPATH"] = ENV["PYTHONPATH"]
    rc = run_supervised([sys.executable, str(script), str(log), str(deck)], log, deck)
    err = capfd.readouterr().err
    assert rc == 3
    assert "LIGGGHTS stopped the run: ERROR" in err
    assert "it came from scene key: materials.granite.E" in err
    assert "not reached" not in capfd.readouterr().out


def test_cli_liggghts_run_is_supervised_and_works(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "coupler.cli", "run", "collision", "--dem", "liggghts", "--out",
                           str(tmp_path), "--no-progress"], capture_output=True, text=True, env=ENV)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "collision.h5") as f:
        assert f.attrs["backend"] == "liggghts"
        np.testing.assert_allclose(f["spheres/velocity"][-1, :, 0], [-0.175, 0.175], rtol=1e-4)
    assert (tmp_path / "collision.liggghts.in").read_text().count("# key:") > 10


@pytest.mark.slow
def test_two_ranks_match_one_rank(tmp_path):
    args = ["run", "pile", "--dem", "liggghts", "--no-progress", "--set", "numerics.t_end=0.06",
            "--set", "numerics.output_interval=0.02"]
    one = subprocess.run([sys.executable, "-m", "coupler.cli", *args, "--out", str(tmp_path / "one")],
                         capture_output=True, text=True, env=ENV)
    assert one.returncode == 0, one.stderr
    two = subprocess.run(["mpirun", "-np", "2", "--oversubscribe", sys.executable, "-m", "coupler.cli", *args,
                          "--out", str(tmp_path / "two")], capture_output=True, text=True, env=ENV, timeout=300)
    assert two.returncode == 0, two.stderr[-2000:]
    with h5py.File(tmp_path / "one" / "pile.h5") as a, h5py.File(tmp_path / "two" / "pile.h5") as b:
        xa, xb = a["spheres/position"][:], b["spheres/position"][:]
        assert xa.shape == xb.shape == (4, 1000, 3)
        # same trajectories up to summation order (measured: identical to 0.06 s, 1e-15 m at 0.08 s)
        assert np.abs(xa - xb).max() < 1e-9
        assert np.abs(xa[-1] - xa[0]).max() > 0.01  # and they did move
