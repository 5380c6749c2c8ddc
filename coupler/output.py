"""HDF5 output of sphere time series, with an XDMF file beside it for ParaView.

Layout of ``<name>.h5`` (every dataset grows by one frame a write; SI units)::

    /attrs                  scene name, dimension, backend, dt (s), source scene file
    /scene_toml             the scene as run (TOML text, overrides applied)
    /spheres/id             (N,)      int64, 1..N
    /spheres/radius         (N,)      m
    /spheres/mass           (N,)      kg (kg per metre of depth in 2D)
    /spheres/time           (T,)      s
    /spheres/position       (T, N, 3) m
    /spheres/velocity       (T, N, 3) m/s
    /spheres/omega          (T, N, 3) rad/s
    /spheres/force          (T, N, 3) N (N/m in 2D): contacts + external + gravity at the
                                      last force evaluation (predictor-corrector: the step's
                                      midpoint)
    /spheres/orientation    (T, N, 4) unit quaternion (s, x, y, z) from the start (native
                                      backend only; not in the XDMF)
    /contacts/time          (T,)      s
    /contacts/n_pairs       (T,)      sphere-sphere contacts
    /contacts/n_walls       (T,)      sphere-wall contacts
    /contacts/max_overlap   (T,)      max delta / R* since the previous frame
    /contacts/max_closing_speed (T,)  m/s, since the previous frame
    /contacts/elastic_energy (T,)     J
    /contacts/kinetic_energy (T,)     J

The XDMF file is derived from that layout (a temporal collection of Polyvertex grids whose
arrays are hyperslabs of the HDF5 datasets), rewritten after every frame, so a run that
stops early still opens. Writers never change the simulation state.
"""
from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from .dem.backend import ContactStats, SphereState

_VEC_FIELDS = ("position", "velocity", "omega", "force")
_CONTACT_FIELDS = ("n_pairs", "n_walls", "max_overlap", "max_closing_speed", "elastic_energy", "kinetic_energy")


class SphereWriter:
    """Appends frames of sphere state and contact statistics to an HDF5 file."""

    def __init__(self, path: str | Path, state: SphereState, attrs: dict, scene_toml: str = ""):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.xdmf_path = self.path.with_suffix(".xdmf")
        self.n = len(state.ids)
        self.frames = 0
        self.file = h5py.File(self.path, "w")
        for k, v in attrs.items():
            self.file.attrs[k] = v
        self.file["scene_toml"] = scene_toml
        g = self.file.create_group("spheres")
        g["id"] = state.ids.astype(np.int64)
        g["radius"] = state.radius
        g["mass"] = state.mass
        g.create_dataset("time", shape=(0,), maxshape=(None,), dtype="f8")
        chunk_rows = max(1, min(64, 2 ** 20 // max(1, self.n * 24)))
        for name in _VEC_FIELDS:
            g.create_dataset(name, shape=(0, self.n, 3), maxshape=(None, self.n, 3), dtype="f8",
                             chunks=(chunk_rows, self.n, 3) if self.n else None)
        self.has_orientation = state.orientation is not None
        if self.has_orientation:
            g.create_dataset("orientation", shape=(0, self.n, 4), maxshape=(None, self.n, 4), dtype="f8",
                             chunks=(chunk_rows, self.n, 4) if self.n else None)
        c = self.file.create_group("contacts")
        c.create_dataset("time", shape=(0,), maxshape=(None,), dtype="f8")
        for name in _CONTACT_FIELDS:
            c.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8")

    def write(self, state: SphereState, stats: ContactStats, kinetic_energy: float) -> None:
        """Append one frame and flush (the file stays readable if the run dies later)."""
        g = self.file["spheres"]
        k = self.frames
        g["time"].resize((k + 1,))
        g["time"][k] = state.time
        for name in _VEC_FIELDS:
            ds = g[name]
            ds.resize((k + 1, self.n, 3))
            ds[k] = getattr(state, name)
        if self.has_orientation:
            g["orientation"].resize((k + 1, self.n, 4))
            g["orientation"][k] = state.orientation
        c = self.file["contacts"]
        values = {"n_pairs": stats.n_pairs, "n_walls": stats.n_walls, "max_overlap": stats.max_overlap_ratio,
                  "max_closing_speed": stats.max_closing_speed, "elastic_energy": stats.elastic_energy,
                  "kinetic_energy": kinetic_energy}
        c["time"].resize((k + 1,))
        c["time"][k] = state.time
        for name in _CONTACT_FIELDS:
            c[name].resize((k + 1,))
            c[name][k] = values[name]
        self.frames += 1
        self.file.flush()
        self._write_xdmf(g["time"][:])

    def _write_xdmf(self, times: np.ndarray) -> None:
        h5 = self.path.name
        n = self.n
        grids = []
        for k, t in enumerate(times):
            attrs = []
            for name in ("velocity", "omega", "force"):
                attrs.append(_attr(name, "Vector", _slab(h5, f"/spheres/{name}", k, len(times), n, 3)))
            for name in ("radius", "mass", "id"):
                kind = "Int" if name == "id" else "Float"
                prec = 8
                attrs.append(f'<Attribute Name="{name}" AttributeType="Scalar" Center="Node">'
                             f'<DataItem Dimensions="{n}" NumberType="{kind}" Precision="{prec}" Format="HDF">'
                             f'{h5}:/spheres/{name}</DataItem></Attribute>')
            grids.append(
                f'<Grid Name="t{k}" GridType="Uniform"><Time Value="{t:.12g}"/>'
                f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
                f'<Geometry GeometryType="XYZ">{_slab(h5, "/spheres/position", k, len(times), n, 3)}</Geometry>'
                + "".join(attrs) + "</Grid>")
        text = ('<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain>'
                '<Grid Name="spheres" GridType="Collection" CollectionType="Temporal">\n'
                + "\n".join(grids) + "\n</Grid></Domain></Xdmf>\n")
        tmp = self.xdmf_path.with_suffix(".xdmf.tmp")
        tmp.write_text(text)
        os.replace(tmp, self.xdmf_path)

    def close(self) -> None:
        if self.file:
            self.file.close()
            self.file = None


def _slab(h5: str, ds: str, k: int, total: int, n: int, comps: int) -> str:
    return (f'<DataItem ItemType="HyperSlab" Dimensions="{n} {comps}" Type="HyperSlab">'
            f'<DataItem Dimensions="3 3" Format="XML">{k} 0 0 1 1 1 1 {n} {comps}</DataItem>'
            f'<DataItem Dimensions="{total} {n} {comps}" NumberType="Float" Precision="8" Format="HDF">{h5}:{ds}</DataItem>'
            f'</DataItem>')


def _attr(name: str, kind: str, item: str) -> str:
    return f'<Attribute Name="{name}" AttributeType="{kind}" Center="Node">{item}</Attribute>'
