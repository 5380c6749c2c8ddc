"""Step control: (P10) and the contact-duration bound; unresolved steps are reduced,
refused or warned about, never run silently."""
import math

import pytest

from coupler.dem.contact_theory import effective_modulus, hertz_contact_time
from coupler.dem.native.backend import NativeDEM
from coupler.dem.timestep import (UnresolvedContactError, UnresolvedContactWarning, check_observed, choose_step,
                                  p10_step)
from coupler.scene import build_scene
from helpers import scene_dict, sphere

R = 0.015


def collision(numerics):
    raw = scene_dict(spheres=[sphere([-R - 1e-4, 0, 0], [0.175, 0, 0]), sphere([R + 1e-4, 0, 0], [-0.175, 0, 0])],
                     numerics={"t_end": 1e-3, **numerics})
    scene = build_scene(raw)
    b = NativeDEM(scene)
    return scene, b, lambda s=scene: choose_step(s)


def granite_tc(v=0.35):
    m = 4 / 3 * math.pi * R ** 3 * 2650
    return hertz_contact_time(m / 2, R / 2, effective_modulus(6e10, 0.25, 6e10, 0.25), v)


def test_automatic_step_resolves_the_granite_contact():
    scene, b, choose = collision({})
    c = choose()
    assert c.t_contact == pytest.approx(granite_tc(), rel=1e-9)
    assert c.t_contact == pytest.approx(1.2e-4, rel=0.02)  # SPEC: granite at 0.35 m/s
    assert c.dt == pytest.approx(c.t_contact / 50, rel=1e-9)


def test_fixed_step_too_large_is_refused_with_a_clear_message():
    scene, b, choose = collision({"dt": 2e-5, "unresolved": "refuse"})
    with pytest.raises(UnresolvedContactError, match="only 6.0 steps; at least 20"):
        choose()


def test_fixed_step_too_large_is_reduced_by_default():
    scene, b, choose = collision({"dt": 2e-5})
    c = choose()
    assert c.source == "reduced" and c.dt == pytest.approx(granite_tc() / 50)
    assert "reduced to" in c.message


def test_warn_policy_runs_it_and_says_so():
    scene, b, choose = collision({"dt": 2e-5, "unresolved": "warn"})
    with pytest.warns(UnresolvedContactWarning):
        c = choose()
    assert c.dt == 2e-5


def test_fixed_step_that_resolves_is_kept():
    scene, b, choose = collision({"dt": 1e-6})
    assert choose().dt == 1e-6


def test_observed_faster_impact_triggers_the_guard():
    scene, b, choose = collision({"dt": 5e-6, "unresolved": "refuse", "max_closing_speed": 0.35})
    c = choose()
    assert c.steps_per_contact == pytest.approx(granite_tc() / 5e-6)
    # 1000x the expected speed: the contact is 4x shorter and no longer resolved
    with pytest.raises(UnresolvedContactError):
        check_observed(c, 350.0, scene)
    assert check_observed(c, 0.3, scene) is c


def test_p10():
    assert p10_step(0.2, 0.01, 2.0, 9.81) == pytest.approx(0.2 * min(0.005, math.sqrt(0.01 / 9.81)))
    assert math.isinf(p10_step(0.2, 0.01, 0.0, 0.0))
