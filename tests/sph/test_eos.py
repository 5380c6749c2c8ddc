"""Tait equation of state: B = c^2 rho0 / 7; the hydrostatic density gives p = rho0 g d."""
import numpy as np
import pytest

from sph.eos import density_from_pressure, hydrostatic_density, tait_B, tait_pressure


def test_tait_and_hydrostatic_density():
    rho0, c = 1000.0, 14.0
    B = tait_B(c, rho0)
    assert B == pytest.approx(c * c * rho0 / 7)
    d = np.linspace(0, 0.2, 11)
    rho = hydrostatic_density(d, rho0, B, 9.81)
    p = np.array([tait_pressure(r, rho0, B) for r in rho])
    np.testing.assert_allclose(p, rho0 * 9.81 * d, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(density_from_pressure(p, rho0, B), rho, rtol=1e-14)
    # sound speed at rho0: dp/drho = c^2
    eps = 1e-6
    assert (tait_pressure(rho0 + eps, rho0, B) - tait_pressure(rho0 - eps, rho0, B)) / (2 * eps) == pytest.approx(c * c, rel=1e-6)
