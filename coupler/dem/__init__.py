"""DEM backends behind one interface (:class:`coupler.dem.backend.DEMBackend`).

``make_backend(name, scene)`` builds one by name; ``available_backends()`` lists those that
can run on this machine.
"""
from __future__ import annotations

from .backend import ContactStats, DEMBackend, SphereState


def available_backends() -> list[str]:
    """Names of the DEM backends usable here."""
    return ["native"]


def make_backend(name: str, scene) -> DEMBackend:
    """The backend ``name`` ("native") for a validated scene."""
    if name == "native":
        from .native.backend import NativeDEM
        return NativeDEM(scene)
    raise ValueError(f"DEM backend {name!r} is not available here; available: {', '.join(available_backends())}")


__all__ = ["ContactStats", "DEMBackend", "SphereState", "available_backends", "make_backend"]
