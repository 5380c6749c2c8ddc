"""The command line: bad scenes give a message and status 2, never a traceback."""
import os
import subprocess
import sys


from coupler.cli import main


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "coupler.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "PYTHONPATH": os.getcwd()})


def test_validate_shipped_scene_prints_plan(capsys):
    assert main(["validate", "collision", "--plan"]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "hertz" in out and "rotation" in out


def test_bad_scene_reports_keys_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\ndimension = 3\neffects = ["hertz", "magic"]\n'
                   '[domain]\nlo = [0, 0, 0]\nhi = [1, 1, 1]\n'
                   '[materials.a]\ndensity = -1.0\n'
                   '[[spheres]]\nmaterial = "a"\nradius = 0.1\nposition = [0.5, 0.5, 0.5]\n'
                   '[numerics]\nt_end = 1.0\n')
    proc = run_cli("validate", str(bad))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "effects[1]: unknown effect 'magic'" in proc.stderr
    assert "materials.a.density: input should be greater than or equal to 0.1 (found -1.0)" in proc.stderr


def test_run_refuses_unresolved_step_with_message(tmp_path):
    proc = run_cli("run", "collision", "--out", str(tmp_path), "--set", "numerics.dt=2e-5",
                   "--set", "numerics.unresolved=refuse")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "only 6.0 steps" in proc.stderr
    assert not (tmp_path / "collision.h5").exists()


def test_run_with_override_writes_output(tmp_path, capsys):
    assert main(["run", "collision", "--out", str(tmp_path), "--no-progress", "--set", "numerics.t_end=2e-4"]) == 0
    out = capsys.readouterr().out
    assert "steps of" in out and (tmp_path / "collision.h5").exists() and (tmp_path / "collision.xdmf").exists()


def test_bad_override_is_reported(capsys):
    assert main(["validate", "collision", "--set", "numerics.t_end=-1"]) == 2
    assert "numerics.t_end: input should be greater than 0" in capsys.readouterr().err


def test_scenes_lists_shipped(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "collision" in out and "pile" in out and "INVALID" not in out
