"""Checkpoints: the whole state of a run in one HDF5 file, written atomically.

``<out>/<name>.checkpoint.h5`` holds, after every ``output.checkpoint_every``-th frame:

- ``/dem/*``: the native DEM's arrays (positions, velocities, spins, orientations, the
  forces of the last evaluation that the next half kick uses, external load, the contact
  history tables, the neighbour list and its reference positions, statistics, time);
- ``/fluid/*``: positions, velocities, densities, time, step count, last step sizes;
- ``/stepper/*``: the coupled stepper's counters and DEM step;
- attributes: the frame count written, the step choice (dt, t_contact, v_close), the
  scene as run (TOML text, which ``--resume`` must match).

There is no random state to keep: packs are drawn from their seed when the scene is
built. A checkpoint is composed in memory (an HDF5 image), checked against the free space
of its file system, written to ``<file>.tmp`` with plain writes, fsynced, then renamed over
the previous one (``os.replace`` is atomic on POSIX), so a crash or SIGKILL at any moment
leaves the last complete checkpoint readable, and a full disk (``ENOSPC``) is a plain
:class:`NoSpaceError` that leaves it untouched (the partial ``.tmp`` is removed; HDF5 never
holds a half-written file). The file records the DEM backend that wrote it (attribute
``backend``). On the native backend a resumed run is
bitwise identical to an uninterrupted one (one process, same thread count: the SPH pair
sums add per-thread buffers in a fixed order). On the liggghts backend the atoms are put
back and LIGGGHTS' setup rebuilds the forces, so the resumed run agrees to round-off growth;
its tangential contact history is out of reach, so scenes with ``tangential_friction`` are
refused there. Under MPI the distributed fluid is gathered to rank 0, which writes.
"""
from __future__ import annotations

import errno
import io
import os
import shutil
from pathlib import Path

import h5py
import numpy as np


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used (missing, unreadable, or of another scene)."""


class NoSpaceError(OSError):
    """The output's file system is full (or the quota is spent): nothing more was written;
    the message says what was being written and where the last good checkpoint is."""

    def __init__(self, message: str):
        super().__init__(errno.ENOSPC, message)
        self.message = message

    def __str__(self) -> str:
        return self.message


def is_no_space(exc: BaseException) -> bool:
    """True for a full disk or quota, from the OS (errno) or from HDF5 (its message)."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    text = str(exc)
    return "No space left on device" in text or "errno = 28," in text or "Disk quota exceeded" in text


def free_bytes(directory: Path) -> float:
    """Free bytes for an unprivileged writer on the file system of ``directory``."""
    try:
        st = os.statvfs(directory)
        return float(st.f_bavail) * st.f_frsize
    except OSError:
        return float(shutil.disk_usage(directory).free)


def _write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (plain writes; fsynced)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def checkpoint_path(directory: str | Path, stem: str) -> Path:
    return Path(directory) / f"{stem}.checkpoint.h5"


def save(path: Path, groups: dict[str, dict], attrs: dict) -> None:
    """Write {group: {name: array or scalar}} and file attributes atomically to ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    image = io.BytesIO()
    with h5py.File(image, "w") as f:
        for k, v in attrs.items():
            f.attrs[k] = v
        for gname, items in groups.items():
            g = f.create_group(gname)
            for name, value in items.items():
                g[name] = value
    data = image.getbuffer()
    free = free_bytes(path.parent)
    if free < len(data):
        raise NoSpaceError(f"no space left on device: the checkpoint {path} needs {len(data) / 1e6:.3g} MB, "
                           f"{free / 1e6:.3g} MB are free")
    try:
        _write_file(tmp, data)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        if is_no_space(exc):
            raise NoSpaceError(f"no space left on device while writing the checkpoint {path} "
                               f"({len(data) / 1e6:.3g} MB)") from None
        raise
    os.replace(tmp, path)


def load(path: Path) -> tuple[dict[str, dict], dict]:
    """Read a checkpoint: ({group: {name: array}}, attributes)."""
    if not path.is_file():
        raise CheckpointError(f"no checkpoint {path} (runs write one after every frame; see output.checkpoint_every)")
    try:
        with h5py.File(path, "r") as f:
            attrs = dict(f.attrs)
            groups = {g: {n: (ds[()] if ds.shape == () else ds[...]) for n, ds in f[g].items()} for g in f}
    except OSError as exc:
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from None
    return groups, attrs


def restore_arrays(target, items: dict, names: tuple[str, ...]) -> None:
    """Copy saved arrays into ``target``'s attributes in place (same shape and dtype),
    or set scalars."""
    for name in names:
        value = items[name]
        current = getattr(target, name)
        if isinstance(current, np.ndarray):
            if current.shape != np.shape(value):
                raise CheckpointError(f"checkpoint array {name} has shape {np.shape(value)}, the run {current.shape}")
            current[...] = value
        else:
            setattr(target, name, type(current)(value))
