"""Effects: the plan holds exactly what a scene names, and an absent effect's code never runs.

The native kernels count, per effect, how often its code ran (``NativeDEM.counters``): a
scene that leaves an effect out must leave its counter at zero, while the same scene with
the effect listed must not.
"""
import pytest

from coupler.dem.native.backend import NativeDEM
from coupler.effects import REGISTRY, assemble
from coupler.scene import build_scene
from helpers import scene_dict, sphere

MAT = {"m": {"E": 1e8, "nu": 0.3, "density": 2500.0, "restitution": 0.5, "friction": 0.4, "stiffness": 1e5}}
OPTIONAL = ["gravity", "damping", "tangential_friction", "rotation", "walls"]


def run(effects):
    spin = {"omega": [0, 0, 30.0]} if "rotation" in effects else {}
    spheres = [sphere([-0.0101, 0.008, 0.0], [1.0, 0.0, 0.0], radius=0.01, material="m", **spin),
               sphere([0.0101, 0.0, 0.0], [-1.0, 0.0, 0.0], radius=0.01, material="m")]
    raw = scene_dict(effects=effects, materials=MAT, spheres=spheres)
    raw["domain"] = {"lo": [-0.2, -0.011, -0.2], "hi": [0.2, 0.2, 0.2]}
    if "walls" in effects:
        raw["walls"] = [{"point": [0.0, -0.0099, 0.0], "normal": [0.0, 1.0, 0.0]}]
    b = NativeDEM(build_scene(raw))
    b.advance(0.01, 2000)
    return b.counters()


def test_plan_keeps_registry_order_and_only_named_effects():
    plan, problems = assemble(["rotation", "hertz", "gravity"])
    assert problems == []
    assert plan.effects == ("gravity", "hertz", "rotation")
    assert not plan.has("damping")


@pytest.mark.parametrize("law", ["hertz", "linear"])
@pytest.mark.parametrize("absent", OPTIONAL)
def test_absent_effect_never_runs(law, absent):
    effects = [law] + [e for e in OPTIONAL if e != absent]
    counts = run(effects)
    assert counts[absent] == 0
    assert counts[law] > 0
    other = "linear" if law == "hertz" else "hertz"
    assert counts[other] == 0
    for present in effects:
        assert counts[present] > 0, present


def test_contact_law_alone_runs_nothing_else():
    counts = run(["hertz"])
    assert counts["hertz"] > 0
    assert all(counts[e] == 0 for e in OPTIONAL)


def test_every_registered_effect_has_a_doc_and_a_known_stage():
    for eff in REGISTRY.values():
        assert eff.doc and eff.stage in ("force", "integrate")
