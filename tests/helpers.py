"""Test helpers: small scenes built from dicts (validated like files)."""
from __future__ import annotations

import copy


GRANITE = {"E": 6.0e10, "nu": 0.25, "density": 2650.0}


def scene_dict(dim: int = 3, effects=("hertz",), spheres=(), materials=None, **extra) -> dict:
    """A minimal valid scene as a dict; keyword arguments replace top-level tables."""
    raw = {
        "name": "test",
        "dimension": dim,
        "effects": list(effects),
        "domain": {"lo": [-1.0] * dim, "hi": [1.0] * dim},
        "materials": copy.deepcopy(materials) if materials else {"granite": dict(GRANITE)},
        "spheres": [dict(s) for s in spheres],
        "numerics": {"t_end": 1e-3},
        "output": {"enabled": False},
    }
    raw.update(copy.deepcopy(extra))
    return raw


def sphere(position, velocity=None, radius=0.015, material="granite", **kw) -> dict:
    out = {"material": material, "radius": radius, "position": list(position)}
    if velocity is not None:
        out["velocity"] = list(velocity)
    out.update(kw)
    return out


