"""Run a LIGGGHTS job in a child process and explain it if LIGGGHTS ends it.

LIGGGHTS calls ``exit(1)`` on its own errors, with no chance for Python to report. So the
``coupler`` command runs a liggghts job as a child (same command line, with
``COUPLER_SUPERVISED=1``); when the child ends with an unexpected status, this parent reads
the LIGGGHTS log (which echoes every command) and the deck written beside it (each command
with the scene key it came from) and prints the error line and the key.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from .library import fatal_report

ENV_FLAG = "COUPLER_SUPERVISED"
HANDLED = (0, 2, 3, 130)  # success, a reported error, a stability guard, Ctrl-C


def under_mpi() -> bool:
    """True inside an mpirun job (a child could not join its communicator)."""
    return any(k in os.environ for k in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"))


def needs_supervisor() -> bool:
    """True when this process should hand the job to a supervised child."""
    return os.environ.get(ENV_FLAG) != "1" and not under_mpi()


def read_deck(deck_path: Path) -> list[tuple[str, str]]:
    """(command, key) pairs of a deck written by :func:`write_deck`."""
    out = []
    try:
        for line in Path(deck_path).read_text().splitlines():
            cmd, _, key = line.partition("    # key: ")
            out.append((cmd.strip(), key.strip()))
    except OSError:
        pass
    return out


def write_deck(deck_path: Path, commands: list[tuple[str, str]]) -> None:
    """The rendered input deck, one command a line with its scene key as a comment."""
    Path(deck_path).parent.mkdir(parents=True, exist_ok=True)
    Path(deck_path).write_text("".join(f"{cmd}    # key: {key}\n" for cmd, key in commands))


def run_supervised(argv: list[str], log_path: Path, deck_path: Path) -> int:
    """Run ``argv`` as a child; report a LIGGGHTS exit. Returns the child's status."""
    for p in (log_path, deck_path):
        try:
            Path(p).unlink()
        except FileNotFoundError:
            pass
    env = {**os.environ, ENV_FLAG: "1"}
    proc = subprocess.run(argv, env=env)
    if proc.returncode not in HANDLED:
        if Path(log_path).exists():
            print(fatal_report(log_path, read_deck(deck_path)), file=sys.stderr)
        else:
            print(f"the run ended with status {proc.returncode} before LIGGGHTS started", file=sys.stderr)
        return 3
    return proc.returncode
