"""DEM backends behind one interface (:class:`coupler.dem.backend.DEMBackend`).

``make_backend(name, scene)`` builds one by name; ``available_backends()`` lists those that
can run on this machine.
"""
from __future__ import annotations

from .backend import ContactStats, DEMBackend, SphereState


class BackendUnavailable(RuntimeError):
    """The requested DEM backend cannot run on this machine."""


def available_backends() -> list[str]:
    """Names of the DEM backends usable here ("liggghts" needs libliggghts and mpi4py)."""
    from .liggghts.library import available
    return ["native"] + (["liggghts"] if available() else [])


def make_backend(name: str, scene, dt: float | None = None, log_path=None, deck_path=None, comm=None) -> DEMBackend:
    """The backend ``name`` for a validated scene. dt (s): the step it will mostly run
    (LIGGGHTS sets it up with it); log_path/deck_path: where LIGGGHTS writes its log and
    the rendered deck; comm: the mpi4py communicator for LIGGGHTS (default COMM_WORLD)."""
    if name == "native":
        from .native.backend import NativeDEM
        return NativeDEM(scene)
    if name == "liggghts":
        from .liggghts.library import available
        if not available():
            raise BackendUnavailable("the liggghts backend needs LIGGGHTS (apt-get install liggghts "
                                     "libliggghts-dev) and mpi4py built against the system MPI (./dev.sh setup)")
        from .liggghts.backend import LiggghtsDEM
        return LiggghtsDEM(scene, comm=comm, log_path=log_path, dt=dt, deck_path=deck_path)
    raise BackendUnavailable(f"DEM backend {name!r} is not available here; available: {', '.join(available_backends())}")


__all__ = ["BackendUnavailable", "ContactStats", "DEMBackend", "SphereState", "available_backends", "make_backend"]
