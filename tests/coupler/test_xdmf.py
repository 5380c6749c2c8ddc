"""The XDMF file beside an output file: valid against the HDF5 file (plain XML parse) for a
coupled, an SPH-only and a DEM-only run; loaded whole by ParaView's three XDMF readers
(pvpython, where ParaView is installed); appended frame by frame at a cost that does not
grow with the run, whole after every frame and after a resume."""
import json
import os
import shutil
import subprocess
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import sphere, tank_scene

from coupler import output
from coupler.dem.backend import ContactStats, SphereState
from coupler.output import RunWriter
from coupler.runner import run_scene
from coupler.scene import build_scene, load_scene
from xdmf_checks import check_xdmf, expected_field_data, expected_point_arrays

READERS = ("XDMFReader", "Xdmf3ReaderT", "Xdmf3ReaderS")  # legacy (Xdmf2), and the two Xdmf3 ones
PVPYTHON = shutil.which("pvpython")
needs_pvpython = pytest.mark.skipif(PVPYTHON is None,
                                    reason="ParaView's pvpython not installed: apt-get install paraview")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Short runs of each kind: coupled (2 spheres in a tank), SPH only, DEM only (3-5 frames)."""
    out = tmp_path_factory.mktemp("xdmf_runs")
    raw = tank_scene([sphere([0.1, 0.07]), sphere([0.05, 0.07])], spacing=0.01, t_end=0.01,
                     output={"directory": str(out), "name": "coupled"})
    raw["numerics"]["output_interval"] = 0.005
    return {
        "coupled": run_scene(build_scene(raw), progress=False).output,
        "sph": run_scene(load_scene("hydrostatic_tank", ["numerics.t_end=0.02", "numerics.output_interval=0.01"]),
                         out_dir=out, progress=False).output,
        "dem": run_scene(load_scene("collision", ["numerics.output_interval=2.5e-4"]), out_dir=out,
                         progress=False).output,
    }


@pytest.mark.parametrize("kind, groups", [("coupled", ["spheres", "fluid"]), ("sph", ["fluid"]), ("dem", ["spheres"])])
def test_xdmf_matches_the_hdf5_file(runs, kind, groups):
    shown = check_xdmf(runs[kind])
    assert list(shown) == groups
    with h5py.File(runs[kind]) as f:
        for g in groups:
            assert shown[g]["points"] == f[g]["mass"].shape[0] and len(shown[g]["times"]) >= 3


def _corruptions():
    """Ways to break a valid XDMF file, each of which check_xdmf must catch."""
    def edit(old, new, count=1):
        return lambda text: text.replace(old, new, count) if old in text else pytest.fail(f"{old!r} not in the file")
    return {
        "a frame's Xdmf3 selection off by one": edit("/fluid/position|1 0 0", "/fluid/position|2 0 0"),
        "a hyperslab without its number type": edit('ItemType="Hyperslab" Dimensions="1 192 3" NumberType="Float" ',
                                                    'ItemType="Hyperslab" Dimensions="1 192 3" '),
        "the XDMF 2 spelling of the hyperslab": edit('ItemType="Hyperslab"', 'ItemType="HyperSlab"'),
        "a rank that does not match": edit('Dimensions="1 192 3"', 'Dimensions="192 3"'),
        "a missing dataset": edit(":/fluid/density|", ":/fluid/densities|"),
        "a static array of the wrong length": edit('<DataItem Dimensions="2" NumberType="Float" Precision="8" '
                                                   'Format="HDF">coupled.h5:/spheres/radius',
                                                   '<DataItem Dimensions="3" NumberType="Float" Precision="8" '
                                                   'Format="HDF">coupled.h5:/spheres/radius'),
        "a field left out": edit('<Attribute Name="pressure" AttributeType="Scalar" Center="Node">',
                                 '<Attribute Name="pressure2" AttributeType="Scalar" Center="Node">'),
        "a frame's time": edit('<Time Value="0.005"/>', '<Time Value="0.0050001"/>'),
        "a per-frame number": edit('<Attribute Name="dt" AttributeType="Scalar" Center="Grid"><DataItem '
                                   'Dimensions="1" NumberType="Float" Precision="8" Format="XML">',
                                   '<Attribute Name="dt" AttributeType="Scalar" Center="Grid"><DataItem '
                                   'Dimensions="1" NumberType="Float" Precision="8" Format="XML">1'),
    }


@pytest.mark.parametrize("what", list(_corruptions()))
def test_the_check_catches_a_broken_xdmf(runs, tmp_path, what):
    for suffix in (".h5", ".xdmf"):
        shutil.copy(runs["coupled"].with_suffix(suffix), tmp_path / f"coupled{suffix}")
    path = tmp_path / "coupled.xdmf"
    path.write_text(_corruptions()[what](path.read_text()))
    with pytest.raises(AssertionError):
        check_xdmf(tmp_path / "coupled.h5")


# -- ParaView -------------------------------------------------------------------------------

def _pvpython(xdmf: Path, readers=READERS) -> dict:
    """What ParaView's readers load from ``xdmf`` (see xdmf_pvpython.py)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    script = Path(__file__).with_name("xdmf_pvpython.py")
    # an absolute path: given a bare file name the Xdmf3 readers look for the HDF5 file at
    # "<name>.xdmf<name>.h5" (and abort)
    r = subprocess.run([PVPYTHON, str(script), str(xdmf.resolve()), *readers], capture_output=True, text=True,
                       timeout=300, env=env)
    lines = [line for line in r.stdout.splitlines() if line.startswith("XDMF_CHECK ")]
    assert r.returncode == 0 and lines, f"pvpython failed ({r.returncode}): {r.stderr[-3000:]}"
    for complaint in ("Skipping unrecognized array type", "XDMF Error", "HDF5-DIAG"):
        assert complaint not in r.stdout + r.stderr, r.stderr[-3000:]
    return json.loads(lines[-1][len("XDMF_CHECK "):])


def _assert_readers_load_everything(h5: Path, seen: dict) -> None:
    """Every reader: every frame's time; at the frames it was asked for, spheres then
    fluid as separate datasets with all their points (one vertex cell each), every field,
    and the values of that frame."""
    with h5py.File(h5, "r", locking=False) as f:
        groups = [g for g in ("spheres", "fluid") if g in f]
        times = f[groups[0]]["time"][:]
        for reader, got in seen.items():
            assert got["steps"] == times.tolist(), reader
            assert len(got["frames"]) >= 2, reader
            for k, leaves in got["frames"].items():
                k = int(k)
                where = f"{reader}, frame {k}"
                assert len(leaves) == len(groups), where
                for group, leaf in zip(groups, leaves):
                    g = f[group]
                    n = g["mass"].shape[0]
                    if reader == "XDMFReader" and len(groups) > 1:
                        assert leaf["name"] == group, where  # the legacy reader names the blocks
                    assert leaf["points"] == n and leaf["cells"] == n, (where, group, leaf["points"], leaf["cells"])
                    assert leaf["point_arrays"] == expected_point_arrays(f, group), (where, group)
                    per_frame = f["contacts"] if group == "spheres" else g
                    fields = {name: float(f.attrs["h"]) if name == "h" else float(per_frame[name][k])
                              for name in expected_field_data(f, group)}
                    assert leaf["field_data"] == fields, (where, group)
                    assert leaf["first"]["position"] == g["position"][k, 0].tolist(), (where, group)
                    assert leaf["first"]["velocity"] == g["velocity"][k, 0].tolist(), (where, group)


@needs_pvpython
@pytest.mark.parametrize("kind", ["coupled", "sph", "dem"])
def test_paraview_readers_load_every_field_and_frame(runs, kind):
    _assert_readers_load_everything(runs[kind], _pvpython(runs[kind].with_suffix(".xdmf")))


def _old_xdmf(h5: Path) -> str:
    """The XDMF file as it was written before (a temporal collection of spatial ones, and
    hyperslab items with no number type, of another rank than their selection)."""
    with h5py.File(h5) as f:
        times, m = f["fluid/time"][:], f["fluid/mass"].shape[0]
    frames = []
    for k, t in enumerate(times):
        def slab(ds, comps):
            dims, sel, full = ((f"{m} {comps}", f"{k} 0 0 1 1 1 1 {m} {comps}", f"{len(times)} {m} {comps}") if comps
                               else (f"{m}", f"{k} 0 1 1 1 {m}", f"{len(times)} {m}"))
            return (f'<DataItem ItemType="HyperSlab" Dimensions="{dims}" Type="HyperSlab"><DataItem Dimensions='
                    f'"3 {3 if comps else 2}" Format="XML">{sel}</DataItem><DataItem Dimensions="{full}" '
                    f'NumberType="Float" Precision="8" Format="HDF">{h5.name}:/fluid/{ds}</DataItem></DataItem>')
        frames.append(f'<Grid Name="t{k}" GridType="Collection" CollectionType="Spatial"><Time Value="{float(t)!r}"/>'
                      f'<Grid Name="fluid" GridType="Uniform"><Topology TopologyType="Polyvertex" '
                      f'NumberOfElements="{m}"/><Geometry GeometryType="XYZ">{slab("position", 3)}</Geometry>'
                      f'<Attribute Name="density" AttributeType="Scalar" Center="Node">{slab("density", None)}'
                      f'</Attribute></Grid></Grid>')
    return ('<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain><Grid Name="run" GridType="Collection" '
            'CollectionType="Temporal">\n' + "\n".join(frames) + "\n</Grid></Domain></Xdmf>\n")


@needs_pvpython
def test_the_paraview_check_catches_the_old_xdmf(runs, tmp_path):
    """A control: the file written before loads in the legacy reader only; in ParaView 5.11
    the Xdmf3 readers load 0 points from it, which the check above does not let pass."""
    shutil.copy(runs["sph"], tmp_path / runs["sph"].name)
    old = tmp_path / runs["sph"].with_suffix(".xdmf").name
    old.write_text(_old_xdmf(runs["sph"]))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    r = subprocess.run([PVPYTHON, str(Path(__file__).with_name("xdmf_pvpython.py")), str(old), "Xdmf3ReaderT"],
                       capture_output=True, text=True, timeout=300, env=env)
    seen = json.loads([line for line in r.stdout.splitlines() if line.startswith("XDMF_CHECK ")][-1][11:])
    assert [leaf["points"] for leaf in seen["Xdmf3ReaderT"]["frames"]["0"]] == [0]
    with pytest.raises(AssertionError):
        _assert_readers_load_everything(tmp_path / runs["sph"].name, seen)


# -- appending ------------------------------------------------------------------------------

def _synthetic_writer(path: Path, n: int = 3, m: int = 5, spheres=True, fluid=True):
    """A RunWriter of n spheres (with orientations) and m fluid particles, and a function
    writing its next frame of random data."""
    rng = np.random.default_rng(1)

    def state():
        return SphereState(time=0.0, ids=np.arange(1, n + 1), position=rng.random((n, 3)),
                           velocity=rng.random((n, 3)), omega=rng.random((n, 3)), force=rng.random((n, 3)),
                           radius=np.full(n, 0.01), mass=np.ones(n), inertia=np.ones(n),
                           orientation=rng.random((n, 4)))
    w = RunWriter(path, {"h": 0.0125}, spheres=state() if spheres else None,
                  fluid_mass=np.full(m, 0.1) if fluid else None)

    def frame(k):
        fl = {"position": rng.random((m, 3)), "velocity": rng.random((m, 3)), "density": rng.random(m),
              "pressure": rng.random(m), "kinetic_energy": rng.random(), "dt": rng.random(), "outside": k % 3}
        w.write(k * 1e-3, spheres=state() if spheres else None,
                stats=ContactStats(k, k + 1, rng.random(), rng.random(), rng.random()) if spheres else None,
                fluid=fl if fluid else None, spheres_outside=k % 2)
    return w, frame


def _grids(xdmf: Path) -> list[bytes]:
    root = ET.parse(xdmf).getroot()
    return [ET.tostring(grid) for c in root.find("Domain").findall("Grid") for grid in c.findall("Grid")]


@pytest.mark.parametrize("spheres, fluid", [(True, True), (False, True), (True, False)])
def test_the_xdmf_is_whole_after_every_frame(tmp_path, monkeypatch, spheres, fluid):
    """Opened after any frame, while the run still writes (the writer is not closed), the
    file holds every frame so far, including when appending has to rewrite it (little room:
    every few frames); what was appended is what a rewrite writes."""
    monkeypatch.setattr(output, "_ROOM_MIN", 2000)
    w, frame = _synthetic_writer(tmp_path / "run.h5", spheres=spheres, fluid=fluid)
    rewrites = 0
    for k in range(40):
        before = w._xdmf.bytes_written if w._xdmf else 0
        frame(k)
        size = (tmp_path / "run.xdmf").stat().st_size
        rewrites += w._xdmf.bytes_written - before >= size  # the whole file was written
        shown = check_xdmf(tmp_path / "run.h5")
        assert all(len(s["times"]) == k + 1 for s in shown.values())
    if spheres and fluid:
        assert rewrites >= 3  # the rewrite path was taken, and the file stayed whole
    else:
        assert rewrites == 1  # the first frame; a single collection only ever grows at the end
    appended = _grids(tmp_path / "run.xdmf")
    w._rewrite_xdmf()
    assert _grids(tmp_path / "run.xdmf") == appended
    w.close()


def test_appending_costs_the_same_at_any_frame_count(tmp_path):
    """What a frame writes to the XDMF file does not grow with the frames before it (bytes,
    exactly; time, roughly), and rewrites when room runs out double the room, so the file
    is written about twice over in all. (Writing it whole every frame, as before, costs
    frame k about k times frame 1's bytes.)"""
    w, frame = _synthetic_writer(tmp_path / "run.h5", n=20, m=200)
    spent, written, sizes, content = [], [], [], []
    original = w._append_xdmf

    def timed(new):
        t0 = time.perf_counter()
        original(new)
        spent.append(time.perf_counter() - t0)
    w._append_xdmf = timed
    for k in range(1200):
        before = w._xdmf.bytes_written if w._xdmf else 0
        frame(k)
        written.append(w._xdmf.bytes_written - before)
        sizes.append((tmp_path / "run.xdmf").stat().st_size)
        content.append(sizes[-1] - sum(w._xdmf.room.values()))  # the file less its room
    w.close()
    written, sizes, content, spent = np.array(written), np.array(sizes), np.array(content), np.array(spent)
    rewrite = written >= sizes  # the whole file written
    assert rewrite[0] and 2 <= rewrite.sum() <= 2 + np.log2(len(written))
    # an appended frame writes its grids and a few bytes of markup more
    extra = (written - np.diff(content, prepend=0))[~rewrite]
    assert extra.min() >= 0 and extra.max() <= 64
    # the same at any frame count (the frame number's digits aside)
    appended = written[~rewrite]
    assert appended[-100:].mean() <= 1.05 * appended[100:200].mean()
    assert written.sum() <= 4 * sizes[-1]
    early, late = np.median(spent[100:300][~rewrite[100:300]]), np.median(spent[-200:][~rewrite[-200:]])
    assert late < 3 * early + 2e-4, (early, late)


def test_a_resumed_run_rewrites_the_xdmf_for_the_frames_kept(tmp_path):
    w, frame = _synthetic_writer(tmp_path / "run.h5")
    for k in range(6):
        frame(k)
    w.close()
    w = RunWriter.reopen(tmp_path / "run.h5", 4)  # frames after the checkpoint's are dropped
    shown = check_xdmf(tmp_path / "run.h5")
    assert [len(s["times"]) for s in shown.values()] == [4, 4]
    rng = np.random.default_rng(2)
    for k in (4, 5):
        s = SphereState(time=0.0, ids=np.arange(1, 4), position=rng.random((3, 3)), velocity=rng.random((3, 3)),
                        omega=rng.random((3, 3)), force=rng.random((3, 3)), radius=np.full(3, 0.01), mass=np.ones(3),
                        inertia=np.ones(3), orientation=rng.random((3, 4)))
        w.write(k * 1e-3, spheres=s, stats=ContactStats(0, 0, 0.0, 0.0, 0.0),
                fluid={"position": rng.random((5, 3)), "velocity": rng.random((5, 3)), "density": rng.random(5),
                       "pressure": rng.random(5), "kinetic_energy": 0.0, "dt": 0.0, "outside": 0})
    shown = check_xdmf(tmp_path / "run.h5")
    assert [s["times"] for s in shown.values()] == [[k * 1e-3 for k in range(6)]] * 2
    w.close()


@needs_pvpython
def test_paraview_opens_a_run_while_it_is_written(tmp_path):
    """Mid-run (the writer open, as a crashed run leaves it): ParaView reads the frames so far."""
    w, frame = _synthetic_writer(tmp_path / "run.h5", n=4, m=7)
    for k in range(3):
        frame(k)
    seen = _pvpython(tmp_path / "run.xdmf")
    _assert_readers_load_everything(tmp_path / "run.h5", seen)
    frame(3)
    seen = _pvpython(tmp_path / "run.xdmf", ("Xdmf3ReaderT",))
    assert len(seen["Xdmf3ReaderT"]["steps"]) == 4
    w.close()
