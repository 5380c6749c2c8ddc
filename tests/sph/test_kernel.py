"""The shifted, renormalised Gaussian: unit integral, continuous at 2h, exact gradient,
accurate table, and lattice sums (the density a particle sees) within 0.5 %."""
import math

import numpy as np
import pytest
from scipy import integrate

from sph.kernel import E4, EXP_TABLE, W, dW_over_r, exp_neg, norm_constant


@pytest.mark.parametrize("dim", [2, 3])
def test_unit_integral(dim):
    h = 0.7
    if dim == 2:
        val = integrate.quad(lambda r: W(r, h, 2) * 2 * math.pi * r, 0, 2 * h, epsabs=1e-13)[0]
    else:
        val = integrate.quad(lambda r: W(r, h, 3) * 4 * math.pi * r * r, 0, 2 * h, epsabs=1e-13)[0]
    assert val == pytest.approx(1.0, abs=1e-10)
    # the plain truncated Gaussian would keep 98.2 % (2D) / 95.4 % (3D): a slip that this catches
    assert norm_constant(dim) > (1 / math.pi if dim == 2 else 1 / math.pi ** 1.5)


@pytest.mark.parametrize("dim", [2, 3])
def test_continuous_at_cutoff_and_gradient(dim):
    h = 0.01
    assert W(2 * h * (1 - 1e-12), h, dim) == pytest.approx(0.0, abs=1e-6 * W(0.0, h, dim))
    r = np.linspace(0.05, 1.95, 40) * h
    eps = 1e-7 * h
    fd = (W(r + eps, h, dim) - W(r - eps, h, dim)) / (2 * eps)
    np.testing.assert_allclose(dW_over_r(r, h, dim) * r, fd, rtol=1e-6)


def test_table_matches_exp():
    q2 = np.linspace(0, 4, 100001)
    got = np.array([exp_neg(q, EXP_TABLE) for q in q2])
    assert np.abs(got - np.exp(-q2)).max() < 1.3e-7  # (dq^2)^2 / 8 for 4096 intervals
    assert np.abs(got - np.exp(-q2)).max() < 1e-5 * E4


@pytest.mark.parametrize("dim", [2, 3])
def test_lattice_sum_is_one(dim):
    """sum_b s^d W(r_ab) for a particle inside a lattice of spacing s, h = 1.5 s: the density
    a uniform fluid sees, within 0.5 % of the reference (SPEC)."""
    s, h = 1.0, 1.5
    k = np.arange(-4, 5)
    grid = np.stack(np.meshgrid(*([k] * dim), indexing="ij"), -1).reshape(-1, dim) * s
    total = s ** dim * W(np.linalg.norm(grid, axis=1), h, dim).sum()
    assert total == pytest.approx(1.0, abs=5e-3)


@pytest.mark.parametrize("dim", [2, 3])
def test_wendland_c2_is_normalised_with_the_exact_gradient(dim):
    """Wendland C2 (SPEC section 6): unit integral, zero with zero slope at 2h, gradient
    against finite differences, and its table within the stated error."""
    from sph.kernel import WENDLAND_TABLE, gradient_table, kernel_constants
    from sph.pair_terms import grad_factor, table_scale
    h = 0.7
    shell = (lambda r: 2 * math.pi * r) if dim == 2 else (lambda r: 4 * math.pi * r * r)
    val = integrate.quad(lambda r: W(r, h, dim, "wendland_c2") * shell(r), 0, 2 * h, epsabs=1e-13)[0]
    assert val == pytest.approx(1.0, abs=1e-10)
    assert W(2 * h * (1 - 1e-9), h, dim, "wendland_c2") < 1e-20
    r = np.linspace(0.05, 1.95, 40) * h
    eps = 1e-7 * h
    fd = (W(r + eps, h, dim, "wendland_c2") - W(r - eps, h, dim, "wendland_c2")) / (2 * eps)
    np.testing.assert_allclose(dW_over_r(r, h, dim, "wendland_c2") * r, fd, rtol=1e-6)
    assert gradient_table("wendland_c2") is WENDLAND_TABLE
    _, cg = kernel_constants(h, dim, "wendland_c2")
    for q in (0.05, 0.2, 0.7, 1.3, 1.9):
        exact = float(dW_over_r(q * h, h, dim, "wendland_c2"))
        tol = 4e-4 if q < 0.2 else 1e-5
        assert grad_factor((q * h) ** 2, table_scale(h), cg, WENDLAND_TABLE) == pytest.approx(exact, rel=tol)
