"""Fluid-sphere laws against their closed forms (SPEC P16-P21)."""
import numpy as np
import pytest

from coupler.coupling.laws import (equilibrium_distance, friction_magnitude, general_force,
                                   mlj_force, stiffness_for_equilibrium, stiffness_p21)

R_S, H = 0.015, 0.0075


def test_mlj_values_at_centre_surface_and_range():
    k, d0 = 3.0, H
    assert mlj_force(-R_S, k, d0, R_S) == pytest.approx(k)  # at the centre: exactly k
    assert mlj_force(0.0, k, d0, R_S) == pytest.approx(k * (d0 / (d0 + R_S)) ** 4)
    assert mlj_force(d0, k, d0, R_S) == 0.0 and mlj_force(2 * d0, k, d0, R_S) == 0.0


def test_equilibrium_and_stiffness_round_trip():
    F = 0.02  # N
    for y_eq in (-0.5, 0.0, 0.4, 0.8):
        k = stiffness_p21(F, H, R_S, y_eq)
        assert k == pytest.approx(stiffness_for_equilibrium(F, H, R_S, y_eq * H))
        d_eq = equilibrium_distance(F, k, H, R_S)
        assert d_eq == pytest.approx(y_eq * H, abs=1e-15)
        assert mlj_force(d_eq, k, H, R_S) == pytest.approx(F, rel=1e-12)
    # calibrated, the law no longer depends on r_s: F ((d0 - d)/(d0 - d_eq))^4
    k = stiffness_p21(F, H, R_S, 0.3)
    d = np.linspace(-0.5 * H, H, 7)
    np.testing.assert_allclose(mlj_force(d, k, H, R_S), np.where(d < H, F * ((H - d) / (H - 0.3 * H)) ** 4, 0),
                               rtol=1e-12)
    with pytest.raises(ValueError):
        stiffness_for_equilibrium(F, H, R_S, 1.5 * H)


def test_general_law_reduces_to_p17_and_vanishes_smoothly():
    k, r0 = 2.0, R_S + H
    r = np.linspace(0.0, 1.2 * r0, 50)
    np.testing.assert_allclose(general_force(r, k, r0, r0), mlj_force(r - R_S, k, H, R_S), rtol=1e-12, atol=1e-15)
    R = r0 + 0.5 * H
    assert general_force(0.0, k, r0, R) == pytest.approx(k)
    assert general_force(r0, k, r0, R) == pytest.approx(0.0, abs=1e-15)
    assert general_force(0.5 * (r0 + R), k, r0, R) < 0  # attraction between r0 and R
    eps = 1e-9
    slope = (general_force(R, k, r0, R) - general_force(R - eps, k, r0, R)) / eps
    assert abs(slope) < 1e-6 * k / H


def test_friction_quadratic_then_linear():
    mu, s, i = 2e-3 / 0.005, 0.005, 100.0  # mu_v ~ 2 eta / s
    slow, fast = 1e-4, 1.0
    assert friction_magnitude(slow, mu, s, 2, i) == pytest.approx(mu * s * i * slow ** 2, rel=1e-4)
    assert friction_magnitude(fast, mu, s, 2, i) == pytest.approx(mu * s * fast, rel=1e-12)
