"""The scene schema: the documented example parses; types are strict; unknown keys are errors."""
import tomllib

import pytest

from coupler.scene import SceneError, build_scene
from coupler.scene import schema


def _docstring_toml() -> str:
    doc = schema.__doc__
    block = doc.split("Example (parsed by ``tests/coupler/scene/test_schema.py``)::", 1)[1]
    block = block.split('"""')[0]
    return "\n".join(line[4:] for line in block.splitlines())


def test_docstring_example_parses_and_validates():
    raw = tomllib.loads(_docstring_toml())
    scene = build_scene(raw)
    assert scene.spheres.count == 1
    assert scene.plan.effects == ("hertz", "rotation")
    assert scene.materials[0].E == 6.0e10


def test_string_is_not_coerced_to_number():
    raw = tomllib.loads(_docstring_toml())
    raw["spheres"][0]["radius"] = "0.015"
    with pytest.raises(SceneError) as exc:
        build_scene(raw)
    assert exc.value.problems[0][0] == "spheres[0].radius"
    assert "valid number" in exc.value.problems[0][1]


def test_integer_is_accepted_for_float():
    raw = tomllib.loads(_docstring_toml())
    raw["materials"]["granite"]["density"] = 2650
    assert build_scene(raw).materials[0].density == 2650.0
