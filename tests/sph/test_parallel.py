"""SPH over MPI ranks (sph/parallel.py): the bisection and its neighbour-rank lists, and 2-4
ranks against 1 under mpirun (dam-break front, settling trajectory on both DEM backends, a
periodic channel and a doubly periodic vortex)."""
import os
import shutil
import subprocess
import sys

import json

import h5py
import numpy as np
import pytest

from sph.parallel import halo_boxes, near_box, neighbour_plan, owners, period_shifts, rcb_boxes

ENV = dict(os.environ, NUMBA_NUM_THREADS="1", OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")


def have_mpi() -> bool:
    if shutil.which("mpirun") is None:
        return False
    try:
        import mpi4py  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.parametrize("ranks", [2, 3, 4, 7])
def test_bisection_gives_every_point_one_owner_and_balances(ranks):
    rng = np.random.default_rng(1)
    x = np.zeros((5000, 3))
    x[:, :2] = rng.random((5000, 2)) * [3.0, 1.0]  # a long domain: the first cut is along x
    boxes = rcb_boxes(x, ranks, 2)
    own = owners(x, boxes)
    assert np.all(own >= 0)
    counts = np.bincount(own, minlength=ranks)
    assert counts.max() - counts.min() <= 2
    if ranks == 2:
        assert np.isfinite(boxes[0, 1, 0]) and not np.isfinite(boxes[0, 1, 1])  # cut in x
    # halo selection: the points within w of a box
    w = 0.05
    sel = near_box(x, boxes[0], w)
    assert sel[own == 0].all() and sel.sum() > counts[0]


@pytest.mark.parametrize("ranks,periodic", [(4, False), (7, False), (7, True), (3, True)])
def test_neighbour_lists_hold_every_rank_a_halo_needs(ranks, periodic):
    """neighbour_plan against brute force: every (rank, shift) to which some particle of
    rank r belongs as halo is in r's list; the lists are shorter than all ranks on a long
    domain; and what r sends s under a shift, s expects from r (the reverse shift)."""
    rng = np.random.default_rng(2)
    x = np.zeros((4000, 3))
    x[:, :2] = rng.random((4000, 2)) * [6.0, 1.0]
    lo, hi = np.zeros(3), np.array([6.0, 1.0, 0.0])
    per = np.array([periodic, False, False])
    boxes = rcb_boxes(x, ranks, 2)
    hb = halo_boxes(boxes, per, lo, hi)
    shifts = period_shifts(per, lo, hi) if periodic else np.zeros((1, 3))
    assert np.all(shifts[0] == 0) and len(shifts) == (3 if periodic else 1)
    width = 0.1
    plan = neighbour_plan(hb, width, shifts)
    own = owners(x, boxes)
    for r in range(ranks):
        mine = x[own == r]
        for s in range(ranks):
            for k, o in enumerate(shifts):
                if s == r and k == 0:
                    continue
                needed = near_box(mine + o, hb[s], width).any()
                assert not needed or (s, k) in plan[r], (r, s, k)
        for s, k in plan[r]:
            back = int(np.flatnonzero(np.all(shifts == -shifts[k], axis=1))[0])
            assert (r, back) in plan[s]
    if ranks == 7:  # cut into strips along x: a strip's neighbours are the strips beside it
        assert max(len({s for s, _ in p}) for p in plan) < ranks - 1
    if periodic:  # the first strip sends the last its particles near lo, shifted by +L
        first, last = int(np.argmin(boxes[:, 0, 0])), int(np.argmax(boxes[:, 1, 0]))
        assert any(s == last and shifts[k][0] > 0 for s, k in plan[first])  # x + L lies beyond hi


def mpirun(ranks, args, out):
    cmd = ([] if ranks == 1 else ["mpirun", "-np", str(ranks), "--oversubscribe"]) + \
        [sys.executable, "-m", "coupler.cli", "run", *args, "--no-progress", "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return p.stdout


@pytest.mark.skipif(not have_mpi(), reason="mpirun or mpi4py is not installed")
def test_dam_break_on_two_ranks_matches_one(tmp_path):
    args = ["dam_break", "--set", "numerics.t_end=0.12", "--set", "sph.spacing=0.003",
            "--set", "numerics.output_interval=0.04"]
    mpirun(1, args, tmp_path / "one")
    mpirun(2, args, tmp_path / "two")
    with h5py.File(tmp_path / "one" / "dam_break.h5") as a, h5py.File(tmp_path / "two" / "dam_break.h5") as b:
        xa, xb = a["fluid/position"][:], b["fluid/position"][:]
        assert b.attrs["ranks"] == 2 and xa.shape == xb.shape
        front_a = np.percentile(xa[-1, :, 0], 99.5)
        front_b = np.percentile(xb[-1, :, 0], 99.5)
        assert front_a > 1.3 * np.percentile(xa[0, :, 0], 99.5)  # the surge moved
        # summation order differs and the surge amplifies it: measured 0.58 mm (0.4 %) after 0.12 s
        assert abs(front_a - front_b) < 0.01 * front_a
        # the kinetic energy: equal to 1e-6 while the column collapses; by 0.12 s the surge
        # has amplified the summation-order differences, and 2-rank runs are not repeatable
        # (the boxes are re-cut from measured compute times): five repeats gave 1.559-1.646 J/m
        # against 1.561 on one rank (deterministic), so the last frame is held to 8 %
        ke_a, ke_b = a["fluid/kinetic_energy"][:], b["fluid/kinetic_energy"][:]
        np.testing.assert_allclose(ke_b[:-1], ke_a[:-1], rtol=1e-6)
        np.testing.assert_allclose(ke_b[-1], ke_a[-1], rtol=0.08)


@pytest.mark.skipif(not have_mpi(), reason="mpirun or mpi4py is not installed")
@pytest.mark.parametrize("dem", ["native", "liggghts"])
def test_settling_on_two_ranks_matches_one(tmp_path, dem):
    if dem == "liggghts":
        from coupler.dem.liggghts.library import available
        if not available():
            pytest.skip("LIGGGHTS is not installed")
    args = ["settling", "--dem", dem, "--set", "numerics.t_end=0.1", "--set", "sph.spacing=0.01",
            "--set", "numerics.output_interval=0.02"]
    mpirun(1, args, tmp_path / "one")
    out = mpirun(2, args, tmp_path / "two")
    assert "1194 fluid particles" in out
    with h5py.File(tmp_path / "one" / "settling.h5") as a, h5py.File(tmp_path / "two" / "settling.h5") as b:
        ya, yb = a["spheres/position"][:], b["spheres/position"][:]
        assert ya[0, 0, 1] - ya[-1, 0, 1] > 0.01  # it fell
        assert np.abs(ya - yb).max() < 1e-4  # measured 2.2e-6 m after 0.1 s
        assert np.abs(a["spheres/velocity"][:] - b["spheres/velocity"][:]).max() < 2e-3


@pytest.mark.skipif(not have_mpi(), reason="mpirun or mpi4py is not installed")
def test_sedimentation_on_two_ranks_matches_one(tmp_path):
    """30 grains of the sedimentation scene (issue 14; the test's small version) falling as a
    cloud for 0.1 s: the binned fluid-solid passes with the fluid split over 2 ranks (halos
    from the other rank) against 1 rank."""
    from coupler.studies.sedimentation import SMALL
    args = ["sedimentation", "--dem", "native", *[a for o in SMALL[:-1] for a in ("--set", o)],
            "--set", "numerics.t_end=0.1", "--set", "numerics.output_interval=0.02"]
    mpirun(1, args, tmp_path / "one")
    mpirun(2, args, tmp_path / "two")
    with h5py.File(tmp_path / "one" / "sedimentation.h5") as a, h5py.File(tmp_path / "two" / "sedimentation.h5") as b:
        assert b.attrs["ranks"] == 2
        ya, yb = a["spheres/position"][:], b["spheres/position"][:]
        assert (ya[0, :, 1] - ya[-1, :, 1]).mean() > 0.005  # they fell
        # measured 2.7e-6 m and 2.5e-4 m/s (summation order, amplified by the grains' collisions)
        assert np.abs(ya - yb).max() < 1e-4
        assert np.abs(a["spheres/velocity"][:] - b["spheres/velocity"][:]).max() < 5e-3
        assert a["coupling/inside"][:].max() == b["coupling/inside"][:].max() == 0


@pytest.mark.skipif(not have_mpi(), reason="mpirun or mpi4py is not installed")
def test_two_rank_run_killed_and_resumed(tmp_path):
    """Checkpoints under MPI: the fluid is gathered to rank 0 (one file); a 2-rank run
    killed part-way and resumed on 2 ranks ends where the uninterrupted run does (not
    bitwise: the resumed fluid is cut into boxes afresh, so sums are reordered)."""
    import signal
    import time
    args = ["settling", "--dem", "native", "--set", "numerics.t_end=0.12", "--set", "sph.spacing=0.01",
            "--set", "numerics.output_interval=0.01"]
    mpirun(2, args, tmp_path / "ref")
    out = tmp_path / "run"
    cmd = ["mpirun", "-np", "2", "--oversubscribe", sys.executable, "-m", "coupler.cli", "run", *args,
           "--no-progress", "--out", str(out)]
    p = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    ck = out / "settling.checkpoint.h5"
    deadline = time.time() + 240
    while True:
        try:
            with h5py.File(ck, "r") as f:
                if f.attrs["frames"] >= 4:
                    break
        except (OSError, KeyError):
            pass
        assert p.poll() is None and time.time() < deadline
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.communicate()
    with h5py.File(ck, "r") as f:
        assert 4 <= f.attrs["frames"] < 12 and f["fluid/x"].shape == (1194, 3)
    mpirun(2, args + ["--resume", str(out)], out)
    with h5py.File(tmp_path / "ref" / "settling.h5") as a, h5py.File(out / "settling.h5") as b:
        assert a["spheres/time"].shape == b["spheres/time"].shape
        assert np.abs(a["spheres/position"][:] - b["spheres/position"][:]).max() < 1e-4


def _mpirun_script(ranks, script, *args):
    cmd = ["mpirun", "-np", str(ranks), "--oversubscribe", sys.executable, script, *map(str, args)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not have_mpi(), reason="mpirun or mpi4py is not installed")
@pytest.mark.parametrize("ranks", [1, 3, 4])
def test_doubly_periodic_vortex_on_ranks_matches_one_process(ranks):
    """Periodic along x and y (a Taylor-Green vortex with viscosity, density diffusion and
    shifting; boxes never re-cut): 1 rank (its halo is its own periodic images), 3 ranks
    (uneven boxes) and 4 (each box meets the others across faces and corners) against the
    plain solver, 40 steps. Measured: 2.2e-16 m, 1.4e-15 m/s (of 1 m/s), 2.3e-13 kg/m^3 on
    each: summation order only, so no image is missing or counted twice."""
    got = _mpirun_script(ranks, os.path.join(os.path.dirname(__file__), "periodic_ranks.py"), 30, 40)
    assert got["ranks"] == ranks and got["time"][0] == got["time"][1]
    assert min(got["halo"]) > 0
    assert got["dx"] < 1e-13 and got["dv"] < 1e-12 and got["drho"] < 1e-9


@pytest.mark.skipif(not have_mpi(), reason="mpirun or mpi4py is not installed")
def test_periodic_channel_on_two_ranks_matches_one(tmp_path):
    """The poiseuille scene (periodic along x, no-slip walls, laminar viscosity) made 2 mm
    long, so the 2-rank cut runs across the flow and each rank's halo comes across the cut
    and across the periodic face from the other rank; boxes re-cut from measured times.
    Measured over 0.2 s (1516 steps; the test runs the first 0.1 s): positions bitwise,
    velocity 3.4e-21 m/s of a 1.1e-5 m/s peak (3e-16), density 1.1e-13 kg/m^3."""
    args = ["poiseuille", "--set", "domain.hi=[2.0e-3,1.0e-3]", "--set", "fluid.0.hi=[2.0e-3,1.0e-3]",
            "--set", "numerics.t_end=0.1", "--set", "numerics.output_interval=0.025"]
    mpirun(1, args, tmp_path / "one")
    mpirun(2, args, tmp_path / "two")
    with h5py.File(tmp_path / "one" / "poiseuille.h5") as a, h5py.File(tmp_path / "two" / "poiseuille.h5") as b:
        assert b.attrs["ranks"] == 2
        va, vb = a["fluid/velocity"][:], b["fluid/velocity"][:]
        u_max = np.abs(va[-1, :, 0]).max()
        assert u_max > 5e-6  # the flow started
        assert np.abs(va - vb).max() < 1e-12 * u_max
        assert np.abs(a["fluid/position"][:] - b["fluid/position"][:]).max() < 1e-15
        assert np.abs(a["fluid/density"][:] - b["fluid/density"][:]).max() < 1e-9


@pytest.mark.skipif(not have_mpi(), reason="mpirun or mpi4py is not installed")
def test_periodic_fluid_with_spheres_refused_under_mpi(tmp_path):
    cmd = ["mpirun", "-np", "2", "--oversubscribe", sys.executable, "-m", "coupler.cli", "run", "cylinder_array",
           "--dem", "native", "--no-progress", "--out", str(tmp_path)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=300)
    assert p.returncode != 0
    assert "domain.periodic: periodic fluid with spheres runs in one process only" in p.stdout + p.stderr
