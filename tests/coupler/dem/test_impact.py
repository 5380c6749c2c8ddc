"""Chung & Ooi (2011) tests 1 and 2 against the Hertz closed form (REFERENCES.md).

Test 1: two equal spheres r = 10 mm at +-10 m/s (closing 20 m/s), no damping. Published:
glass delta_max 2.7411e-4 m, t_c 4.0339e-5 s, F_max 10 697 N; limestone 3.6830e-4 m,
5.4201e-5 s, 7 108.2 N. Test 2: a sphere on a rigid plane, R* = r, m* = m: values computed
here from the closed form. 2D: disks of unit depth, same law, closed form with the disk
mass (per metre of depth) -- a numerical penalty, not line-contact physics.
"""
import pytest

from coupler.dem.impact import Impact, run_impact

GLASS = dict(E=4.8e10, nu=0.20, density=2800.0)
LIMESTONE = dict(E=2.0e10, nu=0.25, density=2500.0)
PUBLISHED = {"glass": (2.7411e-4, 4.0339e-5, 10697.0), "limestone": (3.6830e-4, 5.4201e-5, 7108.2)}


@pytest.mark.parametrize("name, mat", [("glass", GLASS), ("limestone", LIMESTONE)])
def test_closed_form_matches_published_values(name, mat):
    th = Impact(radius=0.01, speed=20.0, **mat).theory()
    for got, ref in zip((th["delta_max"], th["t_contact"], th["F_max"]), PUBLISHED[name]):
        assert got == pytest.approx(ref, rel=2e-4)


@pytest.mark.parametrize("integrator", ["verlet", "predictor_corrector"])
@pytest.mark.parametrize("dim", [3, 2])
@pytest.mark.parametrize("wall", [False, True])
@pytest.mark.parametrize("name, mat", [("glass", GLASS), ("limestone", LIMESTONE)])
def test_impact_within_half_percent_at_fifty_steps(name, mat, wall, dim, integrator):
    imp = Impact(radius=0.01, speed=20.0, dim=dim, wall=wall, integrator=integrator, **mat)
    th = imp.theory()
    res = run_impact(imp, th["t_contact"] / 50)
    assert res.delta_max == pytest.approx(th["delta_max"], rel=5e-3)
    assert res.t_contact == pytest.approx(th["t_contact"], rel=5e-3)
    assert res.F_max == pytest.approx(th["F_max"], rel=5e-3)
    assert res.restitution == pytest.approx(1.0, abs=2e-3)  # undamped: elastic


def test_known_slips_would_be_caught():
    """The factors of REFERENCES.md lie far outside the tolerance used above."""
    imp = Impact(radius=0.01, speed=20.0, **GLASS)
    res = run_impact(imp, imp.theory()["t_contact"] / 50)
    slipped = {"plane-strain E*": 0.758, "r instead of R*": 0.871, "single-sphere speed": 0.574}
    for factor in slipped.values():
        assert abs(res.delta_max / (PUBLISHED["glass"][0] * factor) - 1) > 0.1
