"""p_h's force on a sphere in closed form (coupler.coupling.solid.rest_buoyancy) against a
quadrature of the pressure over its surface."""
import math

import numpy as np
import pytest

from coupler.coupling.solid import rest_buoyancy

RHO, G = 1000.0, 9.81


def _quadrature_2d(c, r, level, slope, k=20000):
    """-int p_h n dl around the circle, p_h = rho g (level + slope (x - c_x) - y) where positive
    (the water below the surface plane), 0 above (N/m)."""
    th = (np.arange(k) + 0.5) * 2 * math.pi / k
    n = np.c_[np.cos(th), np.sin(th)]
    p = c + r * n
    ph = np.maximum(RHO * G * (level + slope * (p[:, 0] - c[0]) - p[:, 1]), 0.0)
    return -(ph[:, None] * n).sum(axis=0) * (2 * math.pi * r / k)


@pytest.mark.parametrize("depth", [0.05, 0.004, 0.0, -0.004])
def test_disk_under_a_level_surface(depth):
    """Fully submerged: Archimedes of the whole disk; cut by the surface: of its segment
    below (quadrature to 1e-6)."""
    r, c = 0.01, np.array([0.1, 0.2])
    f = rest_buoyancy(np.array([[c[0], c[1], 0.0]]), np.array([r]), np.array([0.0, -G, 0.0]),
                      np.array([0.0, c[1] + depth, 0.0]), RHO, 2)
    q = _quadrature_2d(c, r, c[1] + depth, 0.0)
    assert f[0, 1] == pytest.approx(q[1], rel=1e-6, abs=1e-9)
    if depth > r:
        assert f[0, 1] == pytest.approx(RHO * G * math.pi * r * r, rel=1e-12)
    assert f[0, 0] == 0.0 and f[0, 2] == 0.0


def test_sloping_surface_pushes_down_the_slope():
    """Under a surface of slope 0.1 the submerged disk also gets -rho g V slope along x:
    the horizontal pressure gradient of the sloping surface (quadrature to 1e-6)."""
    r, c = 0.01, np.array([0.1, 0.2])
    level, slope = 0.3, 0.1
    f = rest_buoyancy(np.array([[c[0], c[1], 0.0]]), np.array([r]), np.array([0.0, -G, 0.0]),
                      np.array([[c[0], level, 0.0]]), RHO, 2, slope=np.array([[slope, 0.0, 0.0]]))
    q = _quadrature_2d(c, r, level, slope)
    assert f[0, :2] == pytest.approx(q, rel=1e-6)
    assert f[0, 0] == pytest.approx(-RHO * G * math.pi * r * r * slope, rel=1e-12)


def test_sphere_cap_3d():
    r = 0.01
    f = rest_buoyancy(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.array([r, r]), np.array([0.0, 0.0, -G]),
                      np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), RHO, 3)
    assert f[0, 2] == pytest.approx(RHO * G * 4 / 3 * math.pi * r ** 3, rel=1e-12)
    assert f[1, 2] == pytest.approx(0.5 * f[0, 2], rel=1e-12)
