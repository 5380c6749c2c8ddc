"""Run by pvpython (ParaView's Python), from test_xdmf.py: open an XDMF file with each
reader named and report what it loads, as JSON on the last line.

    pvpython xdmf_pvpython.py FILE.xdmf READER [READER ...]

For each reader, its time steps and, at the first, a middle and the last step, each leaf
dataset: its block name (None if it has none), points, cells, point arrays (components),
field arrays (values), and the first point's position and velocity."""
import json
import sys

from paraview import servermanager
from paraview import simple


def _open(reader: str, path: str):
    if reader == "XDMFReader":  # the legacy (Xdmf2) reader
        return simple.XDMFReader(FileNames=[path])
    return getattr(simple, reader)(FileName=[path])


def _leaves(data):
    """(name, dataset) of each leaf, in order."""
    if not data.IsA("vtkDataObjectTree"):
        return [(None, data)]
    out = []
    it = data.NewTreeIterator()
    it.VisitOnlyLeavesOn()
    it.InitTraversal()
    while not it.IsDoneWithTraversal():
        meta = it.GetCurrentMetaData() if it.HasCurrentMetaData() else None
        name = meta.Get(data.NAME()) if meta is not None and meta.Has(data.NAME()) else None
        out.append((name, it.GetCurrentDataObject()))
        it.GoToNextItem()
    return out


def _describe(name, ds):
    pd, fd = ds.GetPointData(), ds.GetFieldData()
    arrays = {pd.GetArrayName(i): pd.GetArray(i).GetNumberOfComponents() for i in range(pd.GetNumberOfArrays())}
    fields = {fd.GetArrayName(i): fd.GetArray(i).GetTuple1(0) for i in range(fd.GetNumberOfArrays())
              if fd.GetArray(i).GetNumberOfTuples() == 1}
    first = {}
    if ds.GetNumberOfPoints():
        first["position"] = list(ds.GetPoint(0))
        if pd.GetArray("velocity") is not None:
            first["velocity"] = list(pd.GetArray("velocity").GetTuple3(0))
    return {"name": name, "class": ds.GetClassName(), "points": ds.GetNumberOfPoints(), "cells": ds.GetNumberOfCells(),
            "point_arrays": arrays, "field_data": fields, "first": first}


def main(path: str, readers: list[str]) -> dict:
    out = {}
    for reader in readers:
        r = _open(reader, path)
        steps = r.TimestepValues
        steps = [] if steps is None else [steps] if isinstance(steps, float) else list(steps)
        picks = sorted({0, len(steps) // 2, len(steps) - 1}) if steps else []
        frames = {}
        for k in picks:
            r.UpdatePipeline(steps[k])
            data = servermanager.Fetch(r)
            frames[k] = [_describe(name, ds) for name, ds in _leaves(data)]
        out[reader] = {"steps": steps, "frames": frames}
        simple.Delete(r)
    return out


if __name__ == "__main__":
    print("XDMF_CHECK " + json.dumps(main(sys.argv[1], sys.argv[2:])))
