"""Fluid-sphere laws against their closed forms (SPEC P16-P21) and momentum balance."""
import numpy as np
import pytest

from coupler.coupling.laws import (equilibrium_distance, fluid_sphere_forces, friction_magnitude, general_force,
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


def test_kernel_forces_balance_momentum_and_angular_momentum():
    rng = np.random.default_rng(3)
    n = 400
    centre = np.array([[0.0, 0.0, 0.0], [0.05, 0.01, -0.02]])
    r_s = np.array([R_S, 0.01])
    x = centre[rng.integers(0, 2, n)] + rng.normal(0, 0.012, (n, 3))
    v = rng.normal(0, 0.2, (n, 3))
    m = np.full(n, 1e-4)
    v_s = rng.normal(0, 0.1, (2, 3))
    w_s = rng.normal(0, 5.0, (2, 3))
    acc = np.zeros((n, 3))
    f_s = np.zeros((2, 3))
    t_s = np.zeros((2, 3))
    fluid_sphere_forces(x, v, m, n, centre, v_s, w_s, r_s, np.array([0.5, 0.3]), np.array([H, H]),
                        np.array([H, H]), 0.4, 100.0, True, True, acc, f_s, t_s)
    f_fluid = m[:, None] * acc
    assert np.abs(f_fluid).sum() > 1.0  # there were forces
    scale = np.abs(f_fluid).sum()
    np.testing.assert_allclose(f_fluid.sum(axis=0) + f_s.sum(axis=0), 0.0, atol=1e-14 * scale)
    L = np.cross(x, f_fluid).sum(axis=0) + (np.cross(centre, f_s) + t_s).sum(axis=0)
    np.testing.assert_allclose(L, 0.0, atol=1e-14 * scale)
    # MLJ alone is central: no torque
    acc[:] = 0.0
    fluid_sphere_forces(x, v, m, n, centre, v_s, w_s, r_s, np.array([0.5, 0.3]), np.array([H, H]),
                        np.array([H, H]), 0.4, 100.0, True, False, acc, f_s, t_s)
    np.testing.assert_allclose(t_s, 0.0, atol=1e-18)


def test_kernel_mlj_matches_closed_form_and_friction_opposes_slip():
    x = np.array([[R_S + 0.3 * H, 0.0, 0.0]])
    v = np.array([[0.0, 0.5, 0.0]])  # sliding along the surface (+y)
    acc = np.zeros((1, 3))
    f_s, t_s = np.zeros((1, 3)), np.zeros((1, 3))
    fluid_sphere_forces(x, v, np.array([2e-3]), 1, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)),
                        np.array([R_S]), np.array([1.0]), np.array([H]), np.array([H]), 0.2, 10.0, True, True,
                        acc, f_s, t_s)
    f = 2e-3 * acc[0]
    assert f[0] == pytest.approx(float(mlj_force(0.3 * H, 1.0, H, R_S)), rel=1e-12)
    assert f[1] == pytest.approx(-0.2 * 0.5 * np.tanh(5.0), rel=1e-12)  # -mu_s |v_t| tanh(i |v_t|)
    # the sphere is dragged along +y and spun about +z: torque (x - c) x (-F_t) = r_x * 0.0957 z
    assert t_s[0, 2] == pytest.approx(x[0, 0] * 0.2 * 0.5 * np.tanh(5.0), rel=1e-12)
