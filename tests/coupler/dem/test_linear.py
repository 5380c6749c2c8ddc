"""Linear law F = c delta against its closed form: contact lasts pi sqrt(m*/c),
peak overlap v sqrt(m*/c)."""
import math

import pytest

from coupler.dem.impact import Impact, run_impact


@pytest.mark.parametrize("wall", [False, True])
@pytest.mark.parametrize("c", [1e4, 1e6])
def test_linear_contact_time_and_overlap(c, wall):
    imp = Impact(E=1e8, nu=0.3, density=2500.0, radius=0.01, speed=0.5, law="linear", stiffness=c, wall=wall)
    m_star = imp.mass if wall else imp.mass / 2
    t_c = math.pi * math.sqrt(m_star / c)
    res = run_impact(imp, t_c / 50)
    assert res.t_contact == pytest.approx(t_c, rel=5e-3)
    assert res.delta_max == pytest.approx(0.5 * math.sqrt(m_star / c), rel=5e-3)
    assert res.restitution == pytest.approx(1.0, abs=2e-3)
