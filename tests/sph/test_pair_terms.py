"""The shared pair terms (sph.pair_terms), the Tait law's kernel forms and the (P6) step,
against their closed forms written out by hand."""
import math

import numpy as np
import pytest

from sph.eos import density_from_pressure, tait_B, tait_density, tait_pressure
from sph.kernel import EXP_TABLE, dW_over_r, kernel_constants
from sph.pair_terms import (av_factors, diffusion_factor, diffusion_term, grad_factor, mlj_law, pair_coefficients,
                             table_scale, viscous_coefficient, viscous_factor)
from sph.timestep import p6_step

H = 0.013


@pytest.mark.parametrize("dim", [2, 3])
def test_grad_factor_is_the_gaussian_gradient(dim):
    _, cg = kernel_constants(H, dim)
    for r in np.linspace(0.0, 1.999 * H, 37):
        got = grad_factor(r * r, table_scale(H), cg, EXP_TABLE)
        assert got == pytest.approx(float(dW_over_r(r, H, dim)), rel=2e-6, abs=1e-6 * abs(cg))


def monaghan(r_ab, u_ab, p_a, p_b, rho_a, rho_b, alpha, beta, c_s, h, F):
    """SPEC P2/P3 as printed: Pi_ab for approaching pairs, C = F (p_a/rho_a^2 + p_b/rho_b^2 + Pi)."""
    w = float(np.dot(u_ab, r_ab))
    mu = h * w / (float(np.dot(r_ab, r_ab)) + 0.01 * h * h)
    pi = (-alpha * c_s * mu + beta * mu * mu) / (0.5 * (rho_a + rho_b)) if w < 0 else 0.0
    return F * (p_a / rho_a ** 2 + p_b / rho_b ** 2 + pi), w * F


@pytest.mark.parametrize("u_ab", [(-0.7, 0.2, 0.1), (0.7, 0.2, 0.1), (0.0, 0.0, 0.0)])
def test_pair_coefficients_are_monaghans_terms(u_ab):
    r_ab, u = np.array([0.004, -0.011, 0.002]), np.array(u_ab)
    p_a, p_b, rho_a, rho_b, alpha, beta, c_s = 1200.0, -300.0, 1001.2, 999.1, 0.1, 0.2, 20.0
    F = -123.4
    av_a, av_b, eps = av_factors(alpha, beta, c_s, H, True)
    C, V = pair_coefficients(float(r_ab @ r_ab), float(u @ r_ab), F, p_a / rho_a ** 2, p_b / rho_b ** 2, rho_a, rho_b,
                             av_a, av_b, eps)
    C_ref, V_ref = monaghan(r_ab, u, p_a, p_b, rho_a, rho_b, alpha, beta, c_s, H, F)
    assert C == pytest.approx(C_ref, rel=1e-13)
    assert V == pytest.approx(V_ref, rel=1e-13, abs=1e-300)
    # the effect off: no viscous term at all
    C0, _ = pair_coefficients(float(r_ab @ r_ab), float(u @ r_ab), F, p_a / rho_a ** 2, p_b / rho_b ** 2, rho_a,
                              rho_b, *av_factors(alpha, beta, c_s, H, False))
    assert C0 == pytest.approx(F * (p_a / rho_a ** 2 + p_b / rho_b ** 2), rel=1e-13)


def test_mlj_law_is_the_quartic():
    assert mlj_law(16.0, 0.5, 1.0) == pytest.approx(1.0, rel=1e-15)
    assert mlj_law(3.0, 0.0, 2.0) == 0.0
    # the sphere law (P17) at the centre is k: gap delta_w0 + r_s over the same width
    assert mlj_law(7.0, 0.01 + 0.015, 0.01 + 0.015) == pytest.approx(7.0, rel=1e-15)


def test_tait_density_inverts_the_pressure():
    rho0, B = 1000.0, tait_B(20.0, 1000.0)
    for rho in (970.0, 1000.0, 1003.3, 1050.0):
        p = tait_pressure(rho, rho0, B)
        assert tait_density(p, rho0, 1.0 / B, -1.0) == pytest.approx(rho, rel=1e-13)
        assert tait_density(p, rho0, 1.0 / B, -1.0) == pytest.approx(float(density_from_pressure(p, rho0, B)),
                                                                      rel=1e-14)
    # below -B the law has no density: the fallback (the ghost keeps its parent's)
    assert tait_density(-1.5 * B, rho0, 1.0 / B, 998.0) == 998.0


def test_p6_step():
    h, c_s, beta_s = 0.01, 20.0, 0.25
    assert p6_step(h, c_s, beta_s, 3.0, 0.0) == pytest.approx(beta_s * h / c_s, rel=1e-15)  # sound-speed bound
    assert p6_step(h, c_s, beta_s, 40.0, 0.0) == pytest.approx(beta_s * h / 40.0, rel=1e-15)  # faster than c_s
    a = 1e5  # sqrt(h / a) = 3.2e-4 s < h / c_s = 5e-4 s
    assert p6_step(h, c_s, beta_s, 1.0, a) == pytest.approx(beta_s * math.sqrt(h / a), rel=1e-15)


def test_laminar_viscosity_is_morris_operator_for_constant_nu():
    """SPEC section 6: m_b (mu_a + mu_b)/(rho_a rho_b) (r.grad W)/(r^2 + eta^2) u_ab with
    mu = rho nu; Lo & Shao's 4 nu / (rho_a + rho_b) form differs by ((rho_a - rho_b)/(rho_a +
    rho_b))^2, and it decelerates a relative to b."""
    nu, rho_a, rho_b, F = 1e-6, 1001.0, 999.5, -3.0e7
    r_ab = np.array([0.004, -0.011, 0.002])
    r2 = float(r_ab @ r_ab)
    eps = 0.01 * H * H
    K = viscous_coefficient(r2, F, rho_a, rho_b, viscous_factor(nu, True), eps)
    morris = (rho_a * nu + rho_b * nu) / (rho_a * rho_b) * F * r2 / (r2 + eps)
    assert K == pytest.approx(morris, rel=2 * ((rho_a - rho_b) / (rho_a + rho_b)) ** 2 + 1e-14)
    assert K < 0  # a moving faster than b is slowed: du_a/dt = m_b K u_ab opposes u_ab
    assert viscous_factor(nu, False) == 0.0


def test_density_diffusion_moves_density_towards_the_neighbour():
    """delta-SPH (SPEC section 6): 2 delta h c_s V_b (rho_a - rho_b) (r.grad W)/(r^2 + eta^2)."""
    delta, c_s, F = 0.1, 20.0, -3.0e7
    r2, eps = 1.2e-4, 0.01 * H * H
    dd = diffusion_factor(delta, H, c_s, True)
    assert dd == pytest.approx(2 * delta * H * c_s, rel=1e-15)
    D = diffusion_term(r2, F, 1003.0, 1001.0, dd, eps)
    assert D == pytest.approx(2 * delta * H * c_s * 2.0 * F * r2 / (r2 + eps), rel=1e-14)
    assert D < 0  # the denser particle a loses density to b
    assert diffusion_factor(delta, H, c_s, False) == 0.0


def test_p6_viscous_bound():
    h, c_s, beta_s, nu = 1e-3, 20.0, 0.25, 0.1  # viscous bound 1.25e-6 s, sound 1.25e-5 s
    assert p6_step(h, c_s, beta_s, 0.0, 0.0, nu) == pytest.approx(0.125 * h * h / nu, rel=1e-15)
    assert p6_step(h, c_s, 0.1, 0.0, 0.0, 1e-9) == pytest.approx(0.1 * h / c_s, rel=1e-15)
