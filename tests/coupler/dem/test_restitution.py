"""Damping from restitution: the requested e is returned over e = 0.1 ... 0.9.

Measured here (dimensionless impact, RK4): the closed-form (Tsuji/LIGGGHTS) coefficient
returns e exactly without the clamp, and with the clamp F_n >= 0 returns
e = 0.1 -> 0.253, 0.3 -> 0.397, 0.5 -> 0.550, 0.7 -> 0.718, 0.9 -> 0.902, for both laws;
the default "calibrated" model solves the coefficient for the law as run.

The simulated restitution of a damped contact converges at FIRST order in dt: the clamp
puts a kink in the force at separation, and the linear law's damper switches on at full
strength at first touch. Worst relative error over six contact phases (dt = t_c/n, t_c the
undamped duration), measured here:

    n            50      100     200     400
    linear 0.1   8.0 %   3.9 %   2.0 %   1.0 %
    linear 0.3   3.2 %   1.6 %   0.8 %   0.4 %
    hertz  0.1   2.4 %   1.1 %   0.5 %   0.2 %
    hertz  0.3   0.9 %   0.4 %   0.2 %   0.1 %

so these runs use n = 400 for the linear law below e = 0.5, n = 100 for Hertz below 0.5,
and n = 50 otherwise.
"""

import pytest

from coupler.dem.contact_theory import beta_from_restitution
from coupler.dem.impact import Impact, run_impact
from coupler.dem.restitution import LAW_HERTZ, LAW_LINEAR, calibrated_coefficient, restitution_of, tsuji_coefficient

E_VALUES = [0.1, 0.3, 0.5, 0.7, 0.9]


@pytest.mark.parametrize("law", ["hertz", "linear"])
@pytest.mark.parametrize("wall", [False, True])
@pytest.mark.parametrize("e", E_VALUES)
def test_simulated_restitution_within_two_percent(law, wall, e):
    imp = Impact(E=1e8, nu=0.3, density=2500.0, radius=0.01, speed=1.0, law=law, stiffness=2e5, restitution=e,
                 wall=wall)
    n = 50 if e >= 0.5 else (400 if law == "linear" else 100)
    res = run_impact(imp, imp.theory()["t_contact"] / n)
    assert res.restitution == pytest.approx(e, rel=0.02)


@pytest.mark.parametrize("speed", [0.1, 1.0, 10.0])
def test_hertz_restitution_independent_of_speed(speed):
    imp = Impact(E=1e8, nu=0.3, density=2500.0, radius=0.01, speed=speed, restitution=0.5)
    res = run_impact(imp, imp.theory()["t_contact"] / 50)
    assert res.restitution == pytest.approx(0.5, rel=0.02)


@pytest.mark.parametrize("e", E_VALUES)
def test_linear_closed_form_without_clamp(e):
    """zeta = -ln e / sqrt(pi^2 + ln^2 e) is exact for the unclamped linear law."""
    assert restitution_of(LAW_LINEAR, 2.0 * beta_from_restitution(e), False) == pytest.approx(e, abs=1e-4)


def test_clamp_raises_restitution_of_the_closed_form():
    got = restitution_of(LAW_HERTZ, tsuji_coefficient(LAW_HERTZ, 0.1), True)
    assert got == pytest.approx(0.253, abs=0.005)
    assert restitution_of(LAW_HERTZ, calibrated_coefficient(LAW_HERTZ, 0.1, True), True) == pytest.approx(0.1, abs=1e-4)


def test_damping_model_tsuji_in_a_run_matches_measured_table():
    imp = Impact(E=1e8, nu=0.3, density=2500.0, radius=0.01, speed=1.0, restitution=0.3, damping_model="tsuji")
    res = run_impact(imp, imp.theory()["t_contact"] / 50)
    assert res.restitution == pytest.approx(0.397, rel=0.02)
    unclamped = Impact(E=1e8, nu=0.3, density=2500.0, radius=0.01, speed=1.0, restitution=0.3,
                       damping_model="tsuji", clamp=False)
    assert run_impact(unclamped, imp.theory()["t_contact"] / 50).restitution == pytest.approx(0.3, rel=0.02)
