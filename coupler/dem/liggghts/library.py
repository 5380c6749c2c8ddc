"""ctypes binding of the LIGGGHTS 3.8 library (``library.h``): everything ctypes lives here.

Facts this relies on (``shared/notes/LIGGGHTS.md``): ``lammps_open`` takes an mpi4py
communicator as a pointer (OpenMPI's MPI_Comm is a pointer); per-atom arrays from
``lammps_extract_*`` are in LOCAL order (each rank holds its own atoms, in an order that
changes with sorting and migration) and may move after a run; LIGGGHTS ends the process
(``exit(1)``) on most errors: commands are echoed into the log, and :func:`fatal_report`
turns the log into a message for whoever supervises the process.

Reading atoms ordered by id on every rank (:meth:`Liggghts.gather_by_id`) packs each rank's
local atoms into one buffer, by id, and sums it over the ranks in ONE ``MPI_Allreduce``,
whatever the number of fields (``lammps_gather_atoms``, used before, cost one all-atom
reduction per field and needed ids 1..N without gaps, else garbage).
"""
from __future__ import annotations

import ctypes
import ctypes.util
from pathlib import Path

import numpy as np

from .exchange import count_owners, put_rows, put_values

_LIB: ctypes.CDLL | None = None
_NAMES = ("libliggghts.so.3", "libliggghts.so")


def load() -> ctypes.CDLL:
    """Load libliggghts once (RTLD_GLOBAL: it needs MPI's symbols)."""
    global _LIB
    if _LIB is not None:
        return _LIB
    errors = []
    for name in (*_NAMES, ctypes.util.find_library("liggghts")):
        if not name:
            continue
        try:
            lib = ctypes.CDLL(name, mode=ctypes.RTLD_GLOBAL)
            break
        except OSError as exc:
            errors.append(str(exc))
    else:
        raise OSError("LIGGGHTS library not found (apt-get install liggghts): " + "; ".join(errors))
    vp, cp, ci = ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int
    lib.lammps_open.argtypes = [ci, ctypes.POINTER(cp), vp, ctypes.POINTER(vp)]
    lib.lammps_open.restype = None
    lib.lammps_close.argtypes = [vp]
    lib.lammps_command.argtypes = [vp, cp]
    lib.lammps_command.restype = cp
    lib.lammps_extract_atom.argtypes = [vp, cp]
    lib.lammps_extract_atom.restype = vp
    lib.lammps_extract_global.argtypes = [vp, cp]
    lib.lammps_extract_global.restype = vp
    lib.lammps_extract_fix.argtypes = [vp, cp, ci, ci, ci, ci]
    lib.lammps_extract_fix.restype = vp
    lib.lammps_get_natoms.argtypes = [vp]
    lib.lammps_get_natoms.restype = ci
    _LIB = lib
    return lib


def available() -> bool:
    """True when the LIGGGHTS library and mpi4py can be loaded."""
    try:
        load()
        import mpi4py  # noqa: F401
    except (OSError, ImportError):
        return False
    return True


def fatal_report(log_path: Path, deck: list[tuple[str, str]] | None = None) -> str:
    """What to tell the user after LIGGGHTS has ended a process: its ERROR line, the last
    command it read (the log echoes them) and the scene key that command came from."""
    try:
        text = Path(log_path).read_text(errors="replace").splitlines()
    except OSError:
        text = []
    where = [k for k, ln in enumerate(text) if "ERROR" in ln]
    lines = ["LIGGGHTS stopped the run: " + (text[where[-1]].strip() if where else "(no ERROR line in its log)")]
    if where:
        before = [ln.strip() for ln in text[: where[-1]] if ln.strip()]
        keys = {cmd: key for cmd, key in (deck or [])}
        for ln in reversed(before):
            if ln in keys or ln.split()[0] in ("run", "fix", "pair_style", "read_data", "create_atoms", "set", "timestep"):
                lines.append(f"  last command: {ln}")
                if keys.get(ln):
                    lines.append(f"  it came from scene key: {keys[ln]}")
                break
    lines.append(f"  log: {log_path}")
    return "\n".join(lines)


class Liggghts:
    """One LIGGGHTS instance on an mpi4py communicator, with a log file."""

    def __init__(self, log_path: Path, comm=None):
        from mpi4py import MPI
        self.lib = load()
        self.comm = comm if comm is not None else MPI.COMM_WORLD
        self.log_path = Path(log_path)
        args = [b"liggghts", b"-log", str(self.log_path).encode(), b"-screen", b"none", b"-echo", b"log"]
        argv = (ctypes.c_char_p * len(args))(*args)
        handle = ctypes.c_void_p()
        comm_ptr = ctypes.c_void_p.from_address(MPI._addressof(self.comm))
        self.lib.lammps_open(len(args), argv, comm_ptr, ctypes.byref(handle))
        self.handle = handle

    def command(self, text: str, key: str = "") -> None:
        """Send one command (``key``: the scene key it came from, kept by the caller's deck)."""
        self.lib.lammps_command(self.handle, text.encode())

    def natoms(self) -> int:
        return int(self.lib.lammps_get_natoms(self.handle))

    def nlocal(self) -> int:
        p = self.lib.lammps_extract_global(self.handle, b"nlocal")
        return ctypes.c_int.from_address(p).value

    def local_ids(self, n: int | None = None) -> np.ndarray:
        """Ids of this rank's atoms, in local order (0-based: id - 1); ``n``: nlocal if known."""
        n = self.nlocal() if n is None else n
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        p = self.lib.lammps_extract_atom(self.handle, b"tag")
        if not p:
            p = self.lib.lammps_extract_atom(self.handle, b"id")
        return np.subtract(_view(p, (n,), "<i4"), 1, dtype=np.int64)

    def local_images(self, n: int | None = None) -> np.ndarray:
        """Image flags (nlocal, 3) of this rank's atoms, in local order: how many periods each
        has been wrapped by along x, y, z since the start (LIGGGHTS 3.8 packs them into one
        32-bit int per atom, 10 bits an axis with an offset of 512: ``IMGMAX``, ``IMGBITS``
        of its lmptype.h); the unwrapped position is ``x + image * period``."""
        n = self.nlocal() if n is None else n
        if n == 0:
            return np.zeros((0, 3), dtype=np.int64)
        p = self.lib.lammps_extract_atom(self.handle, b"image")
        if not p:
            raise RuntimeError("LIGGGHTS has no per-atom array 'image'")
        packed = _view(p, (n,), "<i4").astype(np.int64)
        return np.stack([(packed & 1023) - 512, ((packed >> 10) & 1023) - 512, (packed >> 20) - 512], axis=1)

    def local_scalars(self, name: str, n: int | None = None) -> np.ndarray:
        """View (nlocal,) of a per-atom double* array (radius in m, rmass in kg, density in
        kg/m^3); ``n``: nlocal if known."""
        n = self.nlocal() if n is None else n
        if n == 0:
            return np.zeros(0)
        p = self.lib.lammps_extract_atom(self.handle, name.encode())
        if not p:
            raise RuntimeError(f"LIGGGHTS has no per-atom array {name!r}")
        return _view(p, (n,), "<f8")

    def gather_by_id(self, fields: list[tuple[str, int]], natoms: int) -> dict[str, np.ndarray]:
        """Every atom's ``fields`` ((name, 1) for a per-atom double*: radius, rmass; (name, 3)
        for a double**: x, v, omega, f, torque), ordered by id (row id - 1), on every rank.
        Collective over the instance's communicator: ONE ``MPI_Allreduce`` (sum) of a buffer
        of ``natoms`` x (1 + components) doubles, into which each rank has put its local
        atoms by id (all other entries zero, so the sum is exact). The buffer's first
        ``natoms`` entries count the owners of each id, then come the fields, one block each:
        every id 1..natoms must be owned exactly once, else RuntimeError on every rank alike
        (a lost atom, a duplicate, or ids with gaps).
        Returns contiguous arrays, (natoms,) or (natoms, 3), views of that new block (SI:
        m, m/s, rad/s, N, N m, kg, kg/m^3)."""
        n = self.nlocal()
        ids = self.local_ids(n)  # ids outside 1..natoms are skipped below, and so reported
        width = 1 + sum(c for _, c in fields)
        block = np.zeros(natoms * width)
        owners = block[:natoms]
        count_owners(ids, owners)
        out, at = {}, natoms
        for name, comps in fields:
            view = block[at: at + natoms * comps].reshape(natoms, comps) if comps > 1 else block[at: at + natoms]
            at += natoms * comps
            if len(ids):
                if comps > 1:
                    put_rows(ids, self.local_vectors(name, n), view)
                else:
                    put_values(ids, self.local_scalars(name, n), view)
            out[name] = view
        if self.comm.Get_size() > 1:
            from mpi4py import MPI
            self.comm.Allreduce(MPI.IN_PLACE, block, op=MPI.SUM)
        if natoms and not (owners == 1.0).all():
            bad = np.flatnonzero(owners != 1.0)
            raise RuntimeError(f"LIGGGHTS atoms are not ids 1..{natoms} owned once each: id {bad[0] + 1} has "
                               f"{owners[bad[0]]:g} owners ({len(bad)} ids wrong; see {self.log_path})")
        return out

    def local_vectors(self, name: str, n: int | None = None) -> np.ndarray:
        """View (nlocal, 3) of a per-atom double** array (f, torque, x, v, omega); ``n``:
        nlocal if known."""
        n = self.nlocal() if n is None else n
        p = self.lib.lammps_extract_atom(self.handle, name.encode())
        return _rows(p, n)

    def fix_vectors(self, fix_id: str, n: int | None = None) -> np.ndarray:
        """View (nlocal, 3) of a fix's per-atom array (style 1 = per-atom, type 2 = array);
        ``n``: nlocal if known."""
        n = self.nlocal() if n is None else n
        p = self.lib.lammps_extract_fix(self.handle, fix_id.encode(), 1, 2, 0, 0)
        if not p:
            raise RuntimeError(f"LIGGGHTS has no per-atom array of fix {fix_id!r}")
        return _rows(p, n)

    def close(self) -> None:
        if self.handle:
            self.lib.lammps_close(self.handle)
            self.handle = None


class _Memory:
    """Numpy's array interface over memory LIGGGHTS owns (no copy)."""

    def __init__(self, address: int, shape: tuple[int, ...], typestr: str):
        self.__array_interface__ = {"data": (address, False), "shape": shape, "typestr": typestr, "version": 3}


def _view(p: int, shape: tuple[int, ...], typestr: str) -> np.ndarray:
    """An array view of ``shape`` at address ``p`` (valid until LIGGGHTS reallocates: re-fetch
    after every run). ``np.ctypeslib.as_array`` does the same at about 5 us a call."""
    return np.asarray(_Memory(p, shape, typestr))


def _rows(p: int, n: int) -> np.ndarray:
    """A double** of n rows of 3, as an (n, 3) view of the contiguous block behind it."""
    if n == 0:
        return np.zeros((0, 3))
    return _view(ctypes.c_void_p.from_address(p).value, (n, 3), "<f8")
