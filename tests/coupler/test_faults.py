"""Faults that must not lose data (issue 15): a second run into a busy output directory, a
full disk, signals to a supervised LIGGGHTS run, resuming on the other backend, and the guards
that say what a run will cost or that its fluid is being compressed.

The busy-directory and disk-full cases use real second processes and a real (small) tmpfs
where this machine lets root mount one, and injected ENOSPC errors everywhere."""
from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import sphere, tank_scene

from coupler import checkpoint, runner
from coupler.cli import main
from coupler.dem.liggghts.library import available as liggghts_available
from coupler.runner import _toml_text
from coupler.scene import build_scene

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_NUM_THREADS": "2", "PYTHONUNBUFFERED": "1"}
ENV.pop("COUPLER_SUPERVISED", None)
ENV.pop("COUPLER_LOCK_HELD", None)
needs_liggghts = pytest.mark.skipif(not liggghts_available(), reason="LIGGGHTS or mpi4py is not installed here")


def drop(count=200, t_end=0.1, interval=0.001, effects=("gravity", "hertz", "damping", "rotation", "walls"),
         E=5.0e6, spacing=0.0125, name="drop", bottom=0.05, **numerics) -> dict:
    """A lattice of spheres dropping into a box: every frame carries them all."""
    return {"name": name, "dimension": 3, "effects": list(effects),
            "domain": {"lo": [0.0, 0.0, 0.0], "hi": [0.1, 0.1, 0.2], "walls": True},
            "materials": {"soft": {"E": E, "nu": 0.25, "density": 2650.0, "restitution": 0.3, "friction": 0.5}},
            "packs": [{"kind": "lattice", "material": "soft", "radius": 0.005, "spacing": spacing,
                       "lo": [0.0, 0.0, bottom], "hi": [0.1, 0.1, 0.2], "count": count}],
            "numerics": {"t_end": t_end, "output_interval": interval, **numerics},
            "dem": {"force_velocity": "half_step"}}  # LIGGGHTS' choice: the backends then agree to round-off


def write(path: Path, raw: dict) -> Path:
    path.write_text(_toml_text(raw))
    return path


def cli(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "coupler.cli", *args], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def frames_in(path: Path) -> int:
    try:
        with h5py.File(path, "r") as f:
            return int(f.attrs["frames"])
    except (OSError, KeyError):
        return -1


def wait_for(cond, proc=None, timeout=180.0, what="the condition"):
    deadline = time.time() + timeout
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the run ended (status {proc.returncode}) before {what}: {proc.communicate()}")
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def final(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        return {k: f[k][...] for k in ("spheres/time", "spheres/position", "spheres/velocity", "spheres/omega")}


# ----------------------------------------------------------------------------- busy directory
def test_second_run_into_a_busy_directory_is_refused_and_the_first_survives(tmp_path):
    out = tmp_path / "out"
    first = write(tmp_path / "first.toml", drop(count=1000, spacing=0.0101, t_end=0.3, interval=0.01, E=5.0e7))
    second = write(tmp_path / "second.toml", drop(name="second", t_end=0.01))
    a = cli("run", str(first), "--out", str(out), "--no-progress")
    wait_for(lambda: frames_in(out / "drop.checkpoint.h5") >= 1, a, what="the first run's first checkpoint")
    lock = (out / ".coupler.lock").read_text().splitlines()
    assert lock[0] == str(a.pid)  # the lock file names its owner
    b = cli("run", str(second), "--out", str(out), "--no-progress")
    _, err = b.communicate(timeout=120)
    assert a.poll() is None, "the first run ended before the second started: lengthen it"
    assert b.returncode == 2, err
    assert f"in use by another run (process {a.pid}" in err and "Traceback" not in err
    assert not list(out.glob("second*")), "the refused run wrote into the directory"
    _, err_a = a.communicate(timeout=300)
    assert a.returncode == 0, err_a
    with h5py.File(out / "drop.h5", "r") as f:  # the first run's output is whole and readable
        assert f["spheres/time"].shape == (31,)
        assert np.isfinite(f["spheres/position"][...]).all()
    assert frames_in(out / "drop.checkpoint.h5") == 30
    assert not (out / ".coupler.lock").exists()  # released at the end


def test_the_lock_of_a_killed_run_is_stale_and_taken_over(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".coupler.lock").write_text("999999999\nsomewhere\n2020-01-01 00:00:00\ncoupler run old\n")
    scene = write(tmp_path / "s.toml", drop(count=8, t_end=0.004))
    assert main(["run", str(scene), "--out", str(out), "--no-progress", "--dem", "native"]) == 0, capsys.readouterr()
    assert (out / "drop.h5").is_file() and not (out / ".coupler.lock").exists()


# ----------------------------------------------------------------------------- a full disk
def _mount_tmpfs(path: Path, size: str) -> bool:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    path.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    """A 3.7 MB tmpfs (the drop scene's output needs 3.4 MB and its checkpoint 0.5 MB)."""
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "3700k"):
        pytest.skip("cannot mount a tmpfs here (needs root and mount); the injected-ENOSPC tests cover the logic")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


def _copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".coupler.lock"))
    return dst


def test_a_full_tmpfs_stops_the_run_cleanly_and_resume_is_exact(tmp_path, small_disk):
    scene = write(tmp_path / "drop.toml", drop())
    ref = cli("run", str(scene), "--out", str(tmp_path / "ref"), "--no-progress")
    p = cli("run", str(scene), "--out", str(small_disk), "--no-progress")
    _, err = p.communicate(timeout=300)
    assert p.returncode == 3, err
    assert "no space left on device" in err and "--resume" in err
    assert "Traceback" not in err and "Segmentation" not in err and "RuntimeError" not in err
    done = frames_in(small_disk / "drop.checkpoint.h5")
    assert 10 <= done < 100, err  # stopped part-way, its last checkpoint readable
    with h5py.File(small_disk / "drop.h5", "r") as f:  # and the output closed cleanly
        assert f["spheres/time"].shape[0] >= done + 1
    assert ref.wait(timeout=300) == 0
    moved = _copy_run(small_disk, tmp_path / "moved")  # room found elsewhere: resume there
    r = cli("run", str(scene), "--resume", str(moved), "--no-progress")
    _, err = r.communicate(timeout=300)
    assert r.returncode == 0, err
    got, want = final(moved / "drop.h5"), final(tmp_path / "ref" / "drop.h5")
    for key, value in want.items():
        assert np.array_equal(got[key], value), key  # bitwise, as after any interruption


def test_enospc_inside_hdf5_is_undone_without_a_crash(tmp_path, small_disk):
    """The free-space check off, so HDF5 itself meets ENOSPC mid-frame (before the fix: 7
    tracebacks and SIGSEGV at exit)."""
    scene = write(tmp_path / "drop.toml", drop())
    code = ("import sys, coupler.checkpoint as c\n"
            "c.free_bytes = lambda d: float('inf')\n"
            "from coupler.cli import main\n"
            f"sys.exit(main(['run', {str(scene)!r}, '--out', {str(small_disk)!r}, '--no-progress']))\n")
    p = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True, timeout=300)
    assert p.returncode == 3, p.stderr
    assert "no space left on device while writing" in p.stderr
    assert "Traceback" not in p.stderr and "Segmentation" not in p.stderr
    done = frames_in(small_disk / "drop.checkpoint.h5")
    assert done >= 10
    with h5py.File(small_disk / "drop.h5", "r") as f:
        assert f["spheres/time"].shape[0] >= done + 1
        assert np.isfinite(f["spheres/position"][...]).all()


def _enospc(*_a, **_k):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.fixture
def small_run(tmp_path):
    raw = drop(count=8, t_end=0.01, interval=0.001)
    return write(tmp_path / "drop.toml", raw)


def test_injected_enospc_in_a_checkpoint_keeps_the_last_one(tmp_path, small_run, monkeypatch, capsys):
    args = ["run", str(small_run), "--no-progress", "--dem", "native"]
    assert main([*args, "--out", str(tmp_path / "ref")]) == 0
    writes = [0]
    real = checkpoint._write_file

    def fill_up(path, data):
        writes[0] += 1
        if writes[0] == 4:  # half the fourth checkpoint reaches the disk, then it is full
            path.write_bytes(bytes(data[: len(data) // 2]))
            _enospc()
        real(path, data)
    monkeypatch.setattr(checkpoint, "_write_file", fill_up)
    out = tmp_path / "out"
    capsys.readouterr()
    assert main([*args, "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "no space left on device while writing the checkpoint" in err
    assert f"the last good checkpoint is {out / 'drop.checkpoint.h5'} (frame 3)" in err
    assert frames_in(out / "drop.checkpoint.h5") == 3 and not list(out.glob("*.tmp"))
    with h5py.File(out / "drop.checkpoint.h5", "r") as f:
        assert f.attrs["backend"] == "native"  # the checkpoint records its backend
    monkeypatch.setattr(checkpoint, "_write_file", real)
    assert main([*args, "--resume", str(out)]) == 0
    got, want = final(out / "drop.h5"), final(tmp_path / "ref" / "drop.h5")
    for key, value in want.items():
        assert np.array_equal(got[key], value), key


def test_injected_enospc_in_an_output_frame_stops_with_the_file_closed(tmp_path, small_run, monkeypatch, capsys):
    from coupler.output import RunWriter
    calls = [0]
    real = RunWriter.write

    def fill_up(self, *a, **k):
        calls[0] += 1
        if calls[0] == 5:
            _enospc()
        return real(self, *a, **k)
    monkeypatch.setattr(RunWriter, "write", fill_up)
    out = tmp_path / "out"
    assert main(["run", str(small_run), "--out", str(out), "--no-progress", "--dem", "native"]) == 3
    err = capsys.readouterr().err
    assert "no space left on device while writing frame 4" in err and "(frame 3)" in err
    assert not runner.HDF5_UNCLEAN
    with h5py.File(out / "drop.h5", "r") as f:
        assert f["spheres/time"].shape == (4,)


# ----------------------------------------------------------------------------- signals (LIGGGHTS)
def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (an orphan's zombie may wait for a reaper)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _slow_liggghts(tmp_path) -> tuple[Path, Path]:
    """1000 spheres, 6000 steps a frame: frames of about a second (well over 0.25 s)."""
    raw = drop(count=1000, spacing=0.0101, t_end=0.5, interval=0.05, E=5.0e7)
    return write(tmp_path / "slow.toml", raw), tmp_path / "out"


@needs_liggghts
def test_ctrl_c_on_slow_liggghts_frames_saves_before_the_child_exits(tmp_path):
    scene, out = _slow_liggghts(tmp_path)
    ck = out / "drop.checkpoint.h5"
    p = cli("run", str(scene), "--dem", "liggghts", "--out", str(out), "--no-progress", start_new_session=True)
    try:
        wait_for(lambda: frames_in(ck) >= 1, p, what="the first checkpoint")
        t1 = time.time()
        wait_for(lambda: frames_in(ck) >= 2, p, what="the second checkpoint")
        frame_seconds = time.time() - t1
        assert frame_seconds > 0.25, f"frames of {frame_seconds:.2f} s: too quick to show the bug"
        os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert "interrupted at t =" in err and "--resume" in err and "Traceback" not in err
    assert frames_in(ck) >= 3  # the child finished its frame and saved


@needs_liggghts
def test_sigterm_to_the_supervisor_reaches_the_liggghts_child(tmp_path):
    scene, out = _slow_liggghts(tmp_path)
    ck = out / "drop.checkpoint.h5"
    p = cli("run", str(scene), "--dem", "liggghts", "--out", str(out), "--no-progress")
    kids = []
    try:
        wait_for(lambda: frames_in(ck) >= 1, p, what="the first checkpoint")
        kids = _children(p.pid)
        assert kids, "no supervised child"
        p.send_signal(signal.SIGTERM)  # the parent only (a batch system's kill)
        _, err = p.communicate(timeout=120)
        assert p.returncode == 130, err
        assert "interrupted at t =" in err
        assert frames_in(ck) >= 2
        time.sleep(0.2)
        assert not any(_alive(k) for k in kids), "the child runs on without its parent"
    finally:
        for k in kids:
            try:
                os.kill(k, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if p.poll() is None:
            p.kill()


@needs_liggghts
def test_a_killed_supervisor_takes_its_child_with_it_after_a_save(tmp_path):
    """SIGKILL cannot be forwarded: the child gets SIGTERM from the kernel (PDEATHSIG)."""
    scene, out = _slow_liggghts(tmp_path)
    ck = out / "drop.checkpoint.h5"
    p = cli("run", str(scene), "--dem", "liggghts", "--out", str(out), "--no-progress")
    kids = []
    try:
        wait_for(lambda: frames_in(ck) >= 1, p, what="the first checkpoint")
        kids = _children(p.pid)
        p.kill()
        _, err = p.communicate(timeout=120)  # the pipes close when the child has gone too
        assert "interrupted at t =" in err, err  # the child's own message: it saved and stopped
        assert frames_in(ck) >= 2
        assert not any(_alive(k) for k in kids)
    finally:
        for k in kids:
            try:
                os.kill(k, signal.SIGKILL)
            except ProcessLookupError:
                pass


# ----------------------------------------------------------------------------- resume on the other backend
def _interrupted(raw: dict, out: Path, backend: str, monkeypatch, after: int = 3):
    """Run to ``after`` frames, then stop as Ctrl-C would (a checkpoint saved)."""
    with monkeypatch.context() as m:
        m.setattr(runner._Checkpoints, "should_stop", lambda self: self.saved >= after)
        with pytest.raises(runner.Interrupted):
            runner.run_scene(build_scene(raw), out_dir=out, backend_name=backend, progress=False, log=lambda *a: None)


@needs_liggghts
@pytest.mark.parametrize("first, then", [("native", "liggghts"), ("liggghts", "native")])
def test_resume_on_the_other_backend_continues_the_same_spheres(first, then, tmp_path, monkeypatch):
    raw = drop(count=100, t_end=0.02, interval=0.002, bottom=0.0, spacing=0.0101)  # resting on the floor: contacts
    ref = runner.run_scene(build_scene(raw), out_dir=tmp_path / "ref", backend_name="native", progress=False,
                           log=lambda *a: None)
    out = tmp_path / "out"
    _interrupted(raw, out, first, monkeypatch)
    with h5py.File(out / "drop.checkpoint.h5", "r") as f:
        assert f.attrs["backend"] == first
    said = []
    res = runner.run_scene(build_scene(raw), out_dir=out, backend_name=then, progress=False, log=said.append,
                           resume=out)
    assert any(f"resuming a {first} checkpoint on the {then} backend" in m for m in said), said
    assert res.final.time == pytest.approx(0.02)
    dx = np.abs(res.final.position - ref.final.position).max()
    print(f"{first} -> {then}: max |dx| against an uninterrupted native run: {dx:.3g} m")
    assert dx < 1e-8  # measured 6e-11 m (the forces rebuilt from full-step velocities); spheres moved 1.3e-4 m
    with h5py.File(out / "drop.h5", "r") as f:
        assert f["spheres/time"].shape == (11,)


def test_a_liggghts_checkpoint_without_tangential_history_is_refused_on_native(tmp_path, monkeypatch, capsys):
    """The path the liggghts refusal used to recommend (then KeyError: 'w'): a checkpoint in
    LIGGGHTS' layout (no contact history) of a scene with tangential friction."""
    raw = drop(count=20, t_end=0.01, effects=("gravity", "hertz", "damping", "tangential_friction", "rotation",
                                               "walls"))
    out = tmp_path / "out"
    _interrupted(raw, out, "native", monkeypatch)
    ck = out / "drop.checkpoint.h5"
    groups, attrs = checkpoint.load(ck)
    d = groups["dem"]
    groups["dem"] = {"x": d["x"], "v": d["v"], "omega": d["w"], "time": d["time"], "f_ext": d["f_ext"],
                     "t_ext": d["t_ext"], "dt": attrs["dt"]}
    del attrs["backend"]  # as written before checkpoints recorded it
    checkpoint.save(ck, groups, attrs)
    scene = write(tmp_path / "drop.toml", raw)
    capsys.readouterr()
    assert main(["run", str(scene), "--resume", str(out), "--no-progress", "--dem", "native"]) == 2
    err = capsys.readouterr().err
    assert "written by the liggghts backend, which cannot save its tangential contact history" in err
    assert "Traceback" not in err and "KeyError" not in err


@needs_liggghts
def test_liggghts_with_tangential_friction_keeps_no_checkpoint_it_could_not_resume(tmp_path, monkeypatch, capsys):
    raw = drop(count=20, t_end=0.01, effects=("gravity", "hertz", "damping", "tangential_friction", "rotation",
                                               "walls"))
    out = tmp_path / "out"
    with monkeypatch.context() as m:
        m.setattr(runner._Checkpoints, "should_stop", lambda self: True)
        with pytest.raises(runner.Interrupted) as exc:
            runner.run_scene(build_scene(raw), out_dir=out, backend_name="liggghts", progress=False,
                             log=lambda *a: None)
    assert exc.value.checkpoint is None and "tangential contact history" in exc.value.why_not
    assert not (out / "drop.checkpoint.h5").exists()
    # and a native checkpoint of that scene resumed on liggghts: refused, pointing to native
    _interrupted(raw, out, "native", monkeypatch)
    from coupler.checkpoint import CheckpointError
    with pytest.raises(CheckpointError, match="resume this scene with --dem native"):
        runner.run_scene(build_scene(raw), out_dir=out, backend_name="liggghts", progress=False,
                         log=lambda *a: None, resume=out)


# ----------------------------------------------------------------------------- guards and the plan
def test_a_fast_sphere_compressing_the_fluid_is_warned_about(tmp_path):
    def run(speed):
        raw = tank_scene([sphere([0.1, 0.08], velocity=[0.0, -speed])], spacing=0.01, t_end=0.002)
        raw["numerics"].update(output_interval=0.001, max_closing_speed=max(speed, 1.0) * 1.25)
        raw["output"] = {"directory": str(tmp_path / f"v{speed}")}
        said = []
        res = runner.run_scene(build_scene(raw), progress=False, log=said.append)
        with h5py.File(res.output, "r") as f:
            return said, float(f.attrs["max_density_ratio"]), res
    said, ratio, res = run(20.0)
    warned = [m for m in said if "the fluid is compressed by" in m]
    assert warned and ratio > 1.1, said
    assert "weakly compressible" in warned[0] and "sph.c_s" in warned[0]
    assert warned[0] in res.messages
    said, ratio, _ = run(0.0)
    assert ratio < 1.03 and not [m for m in said if "compressed" in m], said


def test_run_prints_its_plan_and_refuses_one_of_days(tmp_path, capsys):
    scene = write(tmp_path / "s.toml", drop(count=8, t_end=0.004))
    assert main(["run", str(scene), "--out", str(tmp_path / "o"), "--no-progress", "--dem", "native"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("plan: about 1") and "DEM steps of" in out and "of wall time (estimate)" in out
    long = write(tmp_path / "long.toml", drop(t_end=1.0e5, interval=100.0))  # 200 spheres, 4.7e9 steps
    assert main(["validate", str(long)]) == 2
    err = capsys.readouterr().err
    assert "numerics.max_steps: the run needs about 4.73e+09 steps" in err and "days of wall time" in err
    assert main(["validate", str(long), "--set", "numerics.max_steps=10000000000", "--plan"]) == 0
    assert "plan: about 4.73e+09 DEM steps" in capsys.readouterr().out


def test_memory_estimate_refuses_above_half_the_machine(tmp_path):
    from coupler.scene.budget import memory_problems
    from coupler.scene.schema import SceneSpec
    raw = tank_scene([], spacing=0.001, effects=["gravity", "sph"])  # 0.2 x 0.1 m at 1 mm: 20 000 particles
    raw.pop("coupling")
    spec = SceneSpec(**raw)
    assert memory_problems(spec, 2, memory=1e9) == []  # 20 MB of 1 GB
    (key, reason), = memory_problems(spec, 2, memory=3e7)  # more than 15 MB of 30 MB
    assert key == "fluid[0]" and "2e+04 fluid particles need about 20 MB of memory" in reason


def test_dem_auto_does_not_rename_an_out_directory_called_auto(tmp_path):
    scene = write(tmp_path / "s.toml", drop(count=8, t_end=0.002))
    p = cli("run", str(scene), "--dem", "auto", "--out", "auto", "--no-progress", cwd=tmp_path)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert (tmp_path / "auto" / "drop.h5").is_file()
    assert not (tmp_path / "liggghts").exists() and not (tmp_path / "native").exists()


@pytest.mark.parametrize("args, says", [
    (("bench", "dem", "--sizes", "0"), "argument --sizes: 0 is not above 0"),
    (("bench", "sph", "--steps", "-3"), "argument --steps: -3 is not above 0"),
    (("study", "collision", "--quick", "--out", "/dev/null"), "error: --out: /dev/null is a device, not a directory"),
])
def test_bad_bench_and_study_arguments_exit_2_without_a_traceback(args, says):
    p = subprocess.run([sys.executable, "-m", "coupler.cli", *args], env=ENV, capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2, p.stderr
    assert says in p.stderr and "Traceback" not in p.stderr
