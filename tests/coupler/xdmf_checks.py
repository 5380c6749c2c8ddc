"""Checks of the XDMF file beside an output file against the HDF5 file it describes, by a
plain XML parse (no ParaView): used by test_output.py and test_xdmf.py."""
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np

# what each group shows: per-point arrays (name: components), and field data (one number)
POINT_ARRAYS = {
    "spheres": {"velocity": 3, "omega": 3, "force": 3, "radius": 1, "mass": 1, "id": 1},
    "fluid": {"velocity": 3, "density": 1, "pressure": 1, "mass": 1},
}
FIELD_DATA = {
    "spheres": ("n_pairs", "n_walls", "max_overlap", "max_closing_speed", "elastic_energy", "kinetic_energy",
                "outside"),
    "fluid": ("kinetic_energy", "dt", "outside", "h"),
}
_TYPES = {("Float", 8): "f8", ("Float", 4): "f4", ("Int", 8): "i8", ("Int", 4): "i4", ("UInt", 4): "u4",
          ("UInt", 8): "u8"}


def expected_point_arrays(f: h5py.File, group: str) -> dict[str, int]:
    out = dict(POINT_ARRAYS[group])
    if group == "spheres" and "orientation" in f["spheres"]:
        out["orientation"] = 4
    return out


def expected_field_data(f: h5py.File, group: str) -> tuple[str, ...]:
    return tuple(name for name in FIELD_DATA[group] if name != "h" or "h" in f.attrs)


def _dims(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split())


def _dtype(item: ET.Element) -> str:
    key = (item.get("NumberType"), int(item.get("Precision")))
    assert key in _TYPES, f"DataItem without a known NumberType/Precision: {item.attrib}"
    return _TYPES[key]


def _hdf_item(f: h5py.File, h5name: str, item: ET.Element) -> h5py.Dataset:
    """A plain HDF DataItem: its dataset exists with the declared shape and number type."""
    assert item.get("Format") == "HDF" and item.get("ItemType") in (None, "Uniform"), item.attrib
    file, ds = item.text.strip().split(":", 1)
    assert file == h5name and ds in f, f"{item.text!r} names no dataset of {h5name}"
    assert _dims(item.get("Dimensions")) == f[ds].shape, (ds, item.get("Dimensions"), f[ds].shape)
    assert np.dtype(_dtype(item)) == f[ds].dtype, (ds, item.attrib, f[ds].dtype)
    return f[ds]


def _slab_item(f: h5py.File, h5name: str, item: ET.Element, k: int) -> tuple[h5py.Dataset, tuple[int, ...]]:
    """A frame of a time series, written for both XDMF libraries (see coupler.output._slab):
    its Xdmf3 form (the content) and its Xdmf2 form (the children) select the same frame
    ``k`` of a dataset that exists with the declared number type; returns the dataset and
    the selection's count."""
    assert item.get("ItemType") == "Hyperslab" and item.get("Format") == "HDF", item.attrib
    outer = _dims(item.get("Dimensions"))
    dtype = _dtype(item)
    # Xdmf3: file:/dataset|start:stride:count:dataspace
    path, selection = item.text.strip().split("|")
    file, ds = path.split(":", 1)
    assert file == h5name and ds in f, f"{item.text!r} names no dataset of {h5name}"
    start, stride, count, space = (_dims(part) for part in selection.split(":"))
    # Xdmf2: the children, (start, stride, count) then the dataset
    children = item.findall("DataItem")
    assert len(children) == 2, item.attrib
    sel, data = children
    assert sel.get("Format") == "XML" and sel.get("NumberType") in ("Int", "UInt")
    rank = len(count)
    assert _dims(sel.get("Dimensions")) == (3, rank)
    values = _dims(sel.text)
    assert (values[:rank], values[rank:2 * rank], values[2 * rank:]) == (start, stride, count)
    assert data.get("Format") == "HDF" and data.text.strip() == path and _dims(data.get("Dimensions")) == space
    assert _dtype(data) == dtype
    dataset = f[ds]
    assert np.dtype(dtype) == dataset.dtype, (ds, dtype, dataset.dtype)
    # the selection: frame k, whole; the declared dataspace: the series as it was at frame k
    assert outer == count and len(space) == dataset.ndim == rank
    assert start == (k,) + (0,) * (rank - 1) and stride == (1,) * rank
    assert count == (1,) + dataset.shape[1:], (ds, count, dataset.shape)
    assert space == (k + 1,) + dataset.shape[1:] and space[0] <= dataset.shape[0], (ds, space, dataset.shape)
    return dataset, count


def check_xdmf(h5_path: str | Path) -> dict:
    """Check the XDMF file of ``h5_path`` against it; returns, per group, its number of
    points, and its frames' times."""
    h5_path = Path(h5_path)
    root = ET.parse(h5_path.with_suffix(".xdmf")).getroot()
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    domain = root.find("Domain")
    # unlocked, as the writer holds it (HDF5 refuses to open a file twice in a process with
    # other locking), so that the check can read a file still being written
    with h5py.File(h5_path, "r", locking=False) as f:
        groups = [g for g in ("spheres", "fluid") if g in f]
        collections = domain.findall("Grid")
        assert [c.get("Name") for c in collections] == groups
        out = {}
        for c, group in zip(collections, groups):
            assert c.get("GridType") == "Collection" and c.get("CollectionType") == "Temporal"
            g = f[group]
            n = g["mass"].shape[0]
            times = g["time"][:]
            grids = c.findall("Grid")
            assert len(grids) == len(times), (group, len(grids), len(times))
            per_frame = f["contacts"] if group == "spheres" else g
            for k, grid in enumerate(grids):
                assert grid.get("Name") == group and grid.get("GridType") == "Uniform"
                assert float(grid.find("Time").get("Value")) == times[k]  # exactly
                top = grid.find("Topology")
                assert top.get("TopologyType") == "Polyvertex" and int(top.get("NumberOfElements")) == n
                cells = _hdf_item(f, h5_path.name, top.find("DataItem"))
                np.testing.assert_array_equal(cells[:], np.arange(n))
                geo = grid.find("Geometry")
                assert geo.get("GeometryType") == "XYZ"
                ds, count = _slab_item(f, h5_path.name, geo.find("DataItem"), k)
                assert ds.name == f"/{group}/position" and count == (1, n, 3)
                points, fields = {}, {}
                for a in grid.findall("Attribute"):
                    name, item = a.get("Name"), a.find("DataItem")
                    if a.get("Center") == "Grid":
                        assert item.get("Format") == "XML" and _dims(item.get("Dimensions")) == (1,)
                        assert _dtype(item) == "f8"
                        fields[name] = float(item.text)
                        continue
                    assert a.get("Center") == "Node", a.attrib
                    if item.get("ItemType") == "Hyperslab":
                        ds, count = _slab_item(f, h5_path.name, item, k)
                    else:
                        ds = _hdf_item(f, h5_path.name, item)
                        count = ds.shape
                    assert ds.name == f"/{group}/{name}", (name, ds.name)
                    assert count[-2 if len(count) == 3 else -1] == n, (name, count)
                    comps = count[2] if len(count) == 3 else 1
                    kind = {1: "Scalar", 3: "Vector"}.get(comps, "Matrix")
                    assert a.get("AttributeType") == kind, (name, a.attrib)
                    points[name] = comps
                assert points == expected_point_arrays(f, group), (group, k, points)
                assert tuple(fields) == expected_field_data(f, group), (group, k, tuple(fields))
                for name, value in fields.items():
                    stored = f.attrs["h"] if name == "h" else per_frame[name][k]
                    assert value == stored, (group, k, name, value, stored)  # exactly
            out[group] = {"points": n, "times": times.tolist()}
    return out
