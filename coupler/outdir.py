"""The output directory of a run: checked up front, and locked while the run owns it.

A run takes ``<out>/.coupler.lock`` before it writes anything: an exclusive ``flock`` on
that file, which holds the owner's pid, host, start time and command line. A second run
into the same directory finds the lock held and refuses at once (:class:`OutputBusy`,
naming the owner), before it opens, truncates or deletes any file there. The kernel
releases a ``flock`` when its holder dies, so a lock left behind by a killed run is stale
by construction and the next run takes it over; no pid has to be guessed at.

The lock is re-entrant within a process (``coupler run`` takes it, then ``run_scene``), and
a supervised LIGGGHTS child (:mod:`coupler.dem.liggghts.supervise`) runs under its parent's
lock: the parent names the directory in ``COUPLER_LOCK_HELD``.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import socket
import sys
import time
from pathlib import Path

LOCK_NAME = ".coupler.lock"
ENV_HELD = "COUPLER_LOCK_HELD"

_held: dict[str, list] = {}  # resolved directory -> [fd, depth]


class OutputDirError(ValueError):
    """An output directory that cannot be used (a file, /dev/null, or not creatable)."""


class OutputBusy(RuntimeError):
    """Another live run holds the output directory's lock."""


def prepare(directory: str | Path, key: str = "--out") -> Path:
    """Create ``directory`` (with its parents) or check that it is one; ``key`` (the option
    or scene key it came from) heads the error."""
    d = Path(directory)
    if d.exists() and not d.is_dir():
        what = "a device" if d.is_char_device() or d.is_block_device() else "a file"
        raise OutputDirError(f"{key}: {d} is {what}, not a directory")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        if exc.errno == errno.ENOTDIR:
            reason = "a part of the path is a file, not a directory"
        raise OutputDirError(f"{key}: cannot create the directory {d}: {reason}") from None
    if not os.access(d, os.W_OK | os.X_OK):
        raise OutputDirError(f"{key}: the directory {d} is not writable")
    return d


def _owner(path: Path) -> str:
    try:
        lines = path.read_text().splitlines()
    except OSError:
        return "another process"
    pid = lines[0] if lines else "?"
    host = lines[1] if len(lines) > 1 else "?"
    since = lines[2] if len(lines) > 2 else "?"
    command = lines[3] if len(lines) > 3 else ""
    where = "" if host == socket.gethostname() else f" on {host}"
    return f"process {pid}{where}, since {since}" + (f": {command}" if command else "")


def _acquire(d: Path, key: str) -> int:
    path = d / LOCK_NAME
    for _ in range(10):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise OutputDirError(f"{key}: cannot create the lock file {path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputBusy(f"{key}: the output directory {d} is in use by another run ({_owner(path)}; lock "
                                 f"file {path}): wait for it to end, or choose another output directory") from None
            raise OutputDirError(f"{key}: cannot lock {path}: {exc.strerror or exc}") from None
        # the file may have been unlinked by its last owner between our open and flock
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            info = (f"{os.getpid()}\n{socket.gethostname()}\n{time.strftime('%Y-%m-%d %H:%M:%S')}\n"
                    f"{' '.join(sys.argv)[:500]}\n")
            os.ftruncate(fd, 0)
            os.write(fd, info.encode(errors="replace"))
            return fd
        os.close(fd)
    raise OutputBusy(f"{key}: the lock file {path} keeps changing hands: another run is starting there")


@contextlib.contextmanager
def output_lock(directory: str | Path, key: str = "--out"):
    """Hold ``directory``'s lock for the block (created with :func:`prepare`); raises
    :class:`OutputBusy` when a live run holds it, :class:`OutputDirError` when the directory
    is unusable."""
    d = prepare(directory, key)
    name = os.path.realpath(d)
    if os.environ.get(ENV_HELD) == name:  # a supervised child: the parent holds it
        yield d
        return
    entry = _held.get(name)
    if entry is not None:
        entry[1] += 1
    else:
        _held[name] = entry = [_acquire(d, key), 1]
    try:
        yield d
    finally:
        entry[1] -= 1
        if entry[1] == 0:
            del _held[name]
            try:
                (d / LOCK_NAME).unlink()
            except OSError:
                pass
            os.close(entry[0])


def held_env(directory: str | Path) -> dict[str, str]:
    """The environment entry telling a child that this process holds ``directory``'s lock."""
    return {ENV_HELD: os.path.realpath(directory)}
