"""Checkpoints: a run killed part-way (SIGKILL) or interrupted (SIGINT, as Ctrl-C) and
resumed ends in the same state as an uninterrupted one, bitwise, on the native backend."""
import os
import signal
import subprocess
import sys
import time
import tomllib

import h5py
import numpy as np
import pytest

from helpers import sphere, tank_scene

from coupler.runner import _toml_text

ENV = dict(os.environ, NUMBA_NUM_THREADS="2", PYTHONUNBUFFERED="1")


def write_scene(path, raw):
    text = _toml_text(raw)
    tomllib.loads(text)
    path.write_text(text)
    return path


def coupled_scene(tmp_path):
    raw = tank_scene([sphere([0.06, 0.015]), sphere([0.13, 0.06])], spacing=0.01, t_end=0.3)
    raw["numerics"]["output_interval"] = 0.01
    raw["name"] = "ck"
    del raw["output"]
    return write_scene(tmp_path / "ck.toml", raw)


def run(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "coupler.cli", "run", *args, "--no-progress"], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def frames_in_checkpoint(path):
    try:
        with h5py.File(path, "r") as f:
            return int(f.attrs["frames"])
    except (OSError, KeyError):
        return 0


def interrupt_after(scene, out, frames, sig):
    p = run([str(scene), "--out", str(out)])
    ck = out / "ck.checkpoint.h5"
    deadline = time.time() + 240
    while frames_in_checkpoint(ck) < frames:
        assert p.poll() is None, p.communicate()
        assert time.time() < deadline
        time.sleep(0.05)
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=120)
    return p.returncode, stderr, ck


def final_state(path):
    with h5py.File(path, "r") as f:
        return {k: f[k][...] for k in ("spheres/time", "spheres/position", "spheres/velocity", "spheres/omega",
                                       "fluid/position", "fluid/velocity", "fluid/density")}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    scene = coupled_scene(tmp)
    p = run([str(scene), "--out", str(tmp / "out")])
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    return scene, final_state(tmp / "out" / "ck.h5")


def test_sigkill_then_resume_is_bitwise_identical(reference, tmp_path):
    scene, ref = reference
    out = tmp_path / "out"
    rc, _, ck = interrupt_after(scene, out, 5, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    done = frames_in_checkpoint(ck)
    assert 5 <= done < 30  # the last complete checkpoint is readable after the kill
    p = run([str(scene), "--resume", str(out)])
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    got = final_state(out / "ck.h5")
    assert got["spheres/time"].shape == ref["spheres/time"].shape  # frames after the checkpoint were redone once
    np.testing.assert_array_equal(got["spheres/time"], ref["spheres/time"])
    for key, value in ref.items():
        assert np.array_equal(got[key], value), key  # bitwise


def test_ctrl_c_saves_a_checkpoint_and_exits_cleanly(reference, tmp_path):
    scene, ref = reference
    out = tmp_path / "out"
    rc, stderr, ck = interrupt_after(scene, out, 3, signal.SIGINT)
    assert rc == 130
    assert "interrupted at t =" in stderr and "--resume" in stderr and "Traceback" not in stderr
    with h5py.File(out / "ck.h5", "r") as f:  # the output is readable and ends at the checkpoint
        assert f["spheres/time"].shape[0] == frames_in_checkpoint(ck) + 1
    p = run([str(scene), "--resume", str(out)])
    _, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    got = final_state(out / "ck.h5")
    for key, value in ref.items():
        assert np.array_equal(got[key], value), key


def test_resume_refuses_another_scene(reference, tmp_path):
    scene, _ = reference
    out = tmp_path / "out"
    interrupt_after(scene, out, 1, signal.SIGKILL)
    p = run([str(scene), "--resume", str(out), "--set", "sph.alpha=0.2"])
    _, stderr = p.communicate(timeout=120)
    assert p.returncode == 2
    assert "scene differs" in stderr and "Traceback" not in stderr
    p = run([str(scene), "--resume", str(tmp_path / "nowhere")])
    _, stderr = p.communicate(timeout=120)
    assert p.returncode == 2 and "no checkpoint" in stderr
