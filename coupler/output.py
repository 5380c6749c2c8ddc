"""HDF5 output of sphere and fluid time series, with an XDMF file beside it for ParaView.

Layout of ``<name>.h5`` (every time series grows by one frame a write; SI units)::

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
    /contacts/outside       (T,)      spheres outside the domain box at the frame
    /fluid/mass             (M,)      kg (kg/m in 2D)
    /fluid/time             (T,)      s
    /fluid/position         (T, M, 3) m
    /fluid/velocity         (T, M, 3) m/s
    /fluid/density          (T, M)    kg/m^3
    /fluid/pressure         (T, M)    Pa
    /fluid/kinetic_energy   (T,)      J (J/m in 2D)
    /fluid/dt               (T,)      s, the last step before the frame
    /fluid/outside          (T,)      fluid particles outside the domain box at the frame

The XDMF file is derived from that layout (per frame, a spatial collection of one
Polyvertex grid per group, its arrays hyperslabs of the HDF5 datasets), rewritten after
every frame, so a run that stops early still opens. Writers never change the simulation.
"""
from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from .dem.backend import ContactStats, SphereState

_CONTACT_FIELDS = ("n_pairs", "n_walls", "max_overlap", "max_closing_speed", "elastic_energy", "kinetic_energy",
                   "outside")
_FLUID_FRAME = ("kinetic_energy", "dt", "outside")


class _Series:
    """One group of per-point time series: vectors (T, N, 3), scalars (T, N), and
    per-frame numbers (T,)."""

    def __init__(self, group: h5py.Group, n: int, vectors: tuple[str, ...], scalars: tuple[str, ...],
                 per_frame: tuple[str, ...] = (), extra: dict[str, int] | None = None, create: bool = True):
        self.g, self.n = group, n
        self.vectors, self.scalars, self.per_frame = vectors, scalars, per_frame
        self.extra = extra or {}
        if not create:  # an existing file, reopened to continue (see RunWriter.reopen)
            return
        rows = max(1, min(64, 2 ** 20 // max(1, n * 24)))
        group.create_dataset("time", shape=(0,), maxshape=(None,), dtype="f8")
        for name in vectors:
            group.create_dataset(name, shape=(0, n, 3), maxshape=(None, n, 3), dtype="f8",
                                 chunks=(rows, n, 3) if n else None)
        for name, comps in self.extra.items():
            group.create_dataset(name, shape=(0, n, comps), maxshape=(None, n, comps), dtype="f8",
                                 chunks=(rows, n, comps) if n else None)
        for name in scalars:
            group.create_dataset(name, shape=(0, n), maxshape=(None, n), dtype="f8", chunks=(rows, n) if n else None)
        for name in per_frame:
            group.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8")

    def truncate(self, frames: int) -> None:
        """Drop the frames after the first ``frames`` (written after the last checkpoint)."""
        for name, ds in self.g.items():
            if isinstance(ds, h5py.Dataset) and ds.maxshape and ds.maxshape[0] is None and ds.shape[0] > frames:
                ds.resize((frames,) + ds.shape[1:])

    def append(self, t: float, values: dict) -> int:
        g, k = self.g, self.g["time"].shape[0]
        g["time"].resize((k + 1,))
        g["time"][k] = t
        for name in self.vectors:
            g[name].resize((k + 1, self.n, 3))
            g[name][k] = values[name]
        for name, comps in self.extra.items():
            g[name].resize((k + 1, self.n, comps))
            g[name][k] = values[name]
        for name in self.scalars:
            g[name].resize((k + 1, self.n))
            g[name][k] = values[name]
        for name in self.per_frame:
            g[name].resize((k + 1,))
            g[name][k] = values[name]
        return k + 1


class RunWriter:
    """Appends frames of spheres and/or fluid to one HDF5 file and keeps its XDMF current.

    spheres: the initial SphereState, or None; fluid_mass: (M,) masses, or None."""

    @classmethod
    def reopen(cls, path: str | Path, frames: int) -> "RunWriter":
        """Continue an existing output file after its first ``frames`` frames (a resumed run:
        later frames, written after the checkpoint, are dropped)."""
        self = cls.__new__(cls)
        self.path = Path(path)
        self.xdmf_path = self.path.with_suffix(".xdmf")
        try:
            self.file = h5py.File(self.path, "a")
        except OSError as exc:
            from .checkpoint import CheckpointError
            raise CheckpointError(f"the output file {self.path} cannot be reopened ({exc}); the checkpoint is "
                                  "intact: move the file away to resume into a new one") from None
        self.sphere_series = self.contact_series = self.fluid_series = None
        self.n_spheres = self.n_fluid = 0
        f = self.file
        if "spheres" in f:
            g = f["spheres"]
            self.n_spheres = int(g["id"].shape[0])
            extra = {"orientation": 4} if "orientation" in g else {}
            self.sphere_series = _Series(g, self.n_spheres, ("position", "velocity", "omega", "force"), (), (), extra,
                                         create=False)
            self.contact_series = _Series(f["contacts"], 0, (), (), _CONTACT_FIELDS, create=False)
        if "fluid" in f:
            g = f["fluid"]
            self.n_fluid = int(g["mass"].shape[0])
            self.fluid_series = _Series(g, self.n_fluid, ("position", "velocity"), ("density", "pressure"),
                                        _FLUID_FRAME, create=False)
        times = None
        for series in (self.sphere_series, self.contact_series, self.fluid_series):
            if series is not None:
                if series.g["time"].shape[0] < frames:
                    from .checkpoint import CheckpointError
                    self.file.close()
                    raise CheckpointError(f"the output file {self.path} holds {series.g['time'].shape[0]} frames, "
                                          f"fewer than the checkpoint's {frames}")
                series.truncate(frames)
                times = series.g["time"][:]
        self.times = [float(t) for t in times[:frames]] if times is not None else []
        self._write_xdmf()
        return self

    def __init__(self, path: str | Path, attrs: dict, scene_toml: str = "", spheres: SphereState | None = None,
                 fluid_mass: np.ndarray | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.xdmf_path = self.path.with_suffix(".xdmf")
        self.file = h5py.File(self.path, "w")
        for k, v in attrs.items():
            self.file.attrs[k] = v
        self.file["scene_toml"] = scene_toml
        self.sphere_series = None
        self.contact_series = None
        self.fluid_series = None
        self.n_spheres = 0
        self.n_fluid = 0
        if spheres is not None:
            g = self.file.create_group("spheres")
            g["id"] = np.asarray(spheres.ids, dtype=np.int64)
            g["radius"] = spheres.radius
            g["mass"] = spheres.mass
            self.n_spheres = len(spheres.ids)
            extra = {"orientation": 4} if spheres.orientation is not None else {}
            self.sphere_series = _Series(g, self.n_spheres, ("position", "velocity", "omega", "force"), (), (), extra)
            self.contact_series = _Series(self.file.create_group("contacts"), 0, (), (), _CONTACT_FIELDS)
        if fluid_mass is not None:
            g = self.file.create_group("fluid")
            g["mass"] = fluid_mass
            self.n_fluid = len(fluid_mass)
            self.fluid_series = _Series(g, self.n_fluid, ("position", "velocity"), ("density", "pressure"),
                                        _FLUID_FRAME)
        self.times: list[float] = []

    def write(self, t: float, spheres: SphereState | None = None, stats: ContactStats | None = None,
              fluid: dict | None = None, spheres_outside: int = 0) -> None:
        """Append one frame (spheres with their contact stats and the number outside the
        domain, and/or the fluid's fields: position, velocity, density, pressure,
        kinetic_energy, dt, outside) and flush."""
        if self.sphere_series is not None and spheres is not None:
            values = {"position": spheres.position, "velocity": spheres.velocity, "omega": spheres.omega,
                      "force": spheres.force}
            if spheres.orientation is not None:
                values["orientation"] = spheres.orientation
            self.sphere_series.append(t, values)
            self.contact_series.append(t, {"n_pairs": stats.n_pairs, "n_walls": stats.n_walls,
                                           "max_overlap": stats.max_overlap_ratio,
                                           "max_closing_speed": stats.max_closing_speed,
                                           "elastic_energy": stats.elastic_energy,
                                           "kinetic_energy": spheres.kinetic_energy(),
                                           "outside": spheres_outside})
        if self.fluid_series is not None and fluid is not None:
            self.fluid_series.append(t, fluid)
        self.times.append(t)
        self.file.flush()
        self._write_xdmf()

    def _write_xdmf(self) -> None:
        h5 = self.path.name
        total = len(self.times)
        frames = []
        for k, t in enumerate(self.times):
            grids = []
            if self.sphere_series is not None:
                n = self.n_spheres
                attrs = [_attr(name, "Vector", _slab(h5, f"/spheres/{name}", k, total, n, 3))
                         for name in ("velocity", "omega", "force")]
                for name in ("radius", "mass", "id"):
                    kind = "Int" if name == "id" else "Float"
                    attrs.append(f'<Attribute Name="{name}" AttributeType="Scalar" Center="Node">'
                                 f'<DataItem Dimensions="{n}" NumberType="{kind}" Precision="8" Format="HDF">'
                                 f'{h5}:/spheres/{name}</DataItem></Attribute>')
                grids.append(_grid("spheres", n, _slab(h5, "/spheres/position", k, total, n, 3), attrs))
            if self.fluid_series is not None:
                n = self.n_fluid
                attrs = [_attr("velocity", "Vector", _slab(h5, "/fluid/velocity", k, total, n, 3))]
                attrs += [_attr(name, "Scalar", _slab(h5, f"/fluid/{name}", k, total, n, None))
                          for name in ("density", "pressure")]
                grids.append(_grid("fluid", n, _slab(h5, "/fluid/position", k, total, n, 3), attrs))
            frames.append(f'<Grid Name="t{k}" GridType="Collection" CollectionType="Spatial">'
                          f'<Time Value="{t:.12g}"/>' + "".join(grids) + "</Grid>")
        text = ('<?xml version="1.0" ?>\n<Xdmf Version="3.0"><Domain>'
                '<Grid Name="run" GridType="Collection" CollectionType="Temporal">\n'
                + "\n".join(frames) + "\n</Grid></Domain></Xdmf>\n")
        tmp = self.xdmf_path.with_suffix(".xdmf.tmp")
        tmp.write_text(text)
        os.replace(tmp, self.xdmf_path)

    def close(self) -> None:
        if self.file:
            self.file.close()
            self.file = None


def _grid(name: str, n: int, geometry: str, attrs: list[str]) -> str:
    return (f'<Grid Name="{name}" GridType="Uniform"><Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
            f'<Geometry GeometryType="XYZ">{geometry}</Geometry>' + "".join(attrs) + "</Grid>")


def _slab(h5: str, ds: str, k: int, total: int, n: int, comps: int | None) -> str:
    if comps is None:
        return (f'<DataItem ItemType="HyperSlab" Dimensions="{n}" Type="HyperSlab">'
                f'<DataItem Dimensions="3 2" Format="XML">{k} 0 1 1 1 {n}</DataItem>'
                f'<DataItem Dimensions="{total} {n}" NumberType="Float" Precision="8" Format="HDF">{h5}:{ds}</DataItem>'
                f'</DataItem>')
    return (f'<DataItem ItemType="HyperSlab" Dimensions="{n} {comps}" Type="HyperSlab">'
            f'<DataItem Dimensions="3 3" Format="XML">{k} 0 0 1 1 1 1 {n} {comps}</DataItem>'
            f'<DataItem Dimensions="{total} {n} {comps}" NumberType="Float" Precision="8" Format="HDF">{h5}:{ds}</DataItem>'
            f'</DataItem>')


def _attr(name: str, kind: str, item: str) -> str:
    return f'<Attribute Name="{name}" AttributeType="{kind}" Center="Node">{item}</Attribute>'
