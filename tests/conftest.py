"""Shared fixtures (helpers live in tests/helpers.py, on the path via pytest's pythonpath)."""
import os

import pytest

from coupler.scene import build_scene
from helpers import scene_dict

# mpirun refuses root without these (CI runs as root)
os.environ.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
os.environ.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")


@pytest.fixture
def make_scene():
    """make_scene(**kwargs) -> validated Scene (see helpers.scene_dict)."""
    def _make(**kw):
        return build_scene(scene_dict(**kw), source="test")
    return _make
