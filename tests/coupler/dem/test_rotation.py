"""Rotation and friction against closed forms.

- A torque T spins a free sphere up at T/I: I = 2/5 m r^2 (sphere), 1/2 m r^2 (disk of unit
  depth, as LIGGGHTS 3.8), or 2/5 m r^2 for a disk with dem.inertia_2d = "sphere".
- A sphere sliding without spin on a plane under gravity and Coulomb friction rolls without
  slipping after t = 2 v0 / (7 mu g) at v = 5/7 v0 (sphere) or v = 2/3 v0 (disk).
"""
import math

import numpy as np
import pytest

from coupler.dem.native.backend import NativeDEM
from coupler.scene import build_scene
from helpers import scene_dict, sphere

MAT = {"m": {"E": 1e8, "nu": 0.3, "density": 2500.0, "restitution": 0.3, "friction": 0.3}}


@pytest.mark.parametrize("dim, inertia_2d, factor", [(3, "disk", 0.4), (2, "disk", 0.5), (2, "sphere", 0.4)])
def test_spin_up_under_torque(dim, inertia_2d, factor):
    pos = [0.0] * dim
    raw = scene_dict(dim=dim, effects=["rotation"], materials=MAT, spheres=[sphere(pos, material="m", radius=0.01)],
                     dem={"inertia_2d": inertia_2d})
    b = NativeDEM(build_scene(raw))
    torque = np.array([[0.0, 0.0, 2e-4]])
    b.set_external(np.zeros((1, 3)), torque)
    b.advance(0.1, 100)
    # mass from first principles, not from the code under test: sphere 4/3 pi r^3 rho,
    # disk of unit depth pi r^2 rho (kg per metre)
    mass = (4 / 3 * math.pi * 0.01 ** 3 if dim == 3 else math.pi * 0.01 ** 2) * 2500.0
    assert b.mass[0] == pytest.approx(mass, rel=1e-12)
    inertia = factor * mass * 0.01 ** 2
    assert b.state().omega[0, 2] == pytest.approx(2e-4 * 0.1 / inertia, rel=1e-12)


@pytest.mark.parametrize("dim, ratio", [(3, 5 / 7), (2, 2 / 3)])
@pytest.mark.parametrize("integrator", ["verlet", "predictor_corrector"])
def test_sliding_sphere_starts_rolling(dim, ratio, integrator):
    r, v0, mu, g = 0.01, 1.0, 0.3, 9.81
    up = dim - 1
    pos = [0.0] * dim
    vel = [0.0] * dim
    vel[0] = v0
    mass = (4 / 3 * math.pi * r ** 3 if dim == 3 else math.pi * r ** 2) * 2500.0
    E_star = 1e8 / (1 - 0.09)
    delta_static = (mass * g / (4 / 3 * E_star * math.sqrt(r))) ** (2 / 3)
    pos[up] = r - delta_static
    normal = [0.0] * dim
    normal[up] = 1.0
    raw = scene_dict(dim=dim, effects=["gravity", "hertz", "damping", "tangential_friction", "rotation", "walls"],
                     materials=MAT, spheres=[sphere(pos, vel, material="m", radius=r)],
                     walls=[{"point": [0.0] * dim, "normal": normal}], dem={"integrator": integrator})
    raw["domain"]["lo"][up] = -0.001
    b = NativeDEM(build_scene(raw))
    t_roll = 2 * v0 / (7 * mu * g) if dim == 3 else v0 / (3 * mu * g)
    b.advance(1.5 * t_roll, 20000)
    st = b.state()
    vx = st.velocity[0, 0]
    # rolling without slip: contact point at rest, v_x = omega_y r (3D, z up) or
    # v_x = -omega_z r (2D, y up)
    rolling_speed = st.omega[0, 1] * r if dim == 3 else -st.omega[0, 2] * r
    assert vx == pytest.approx(ratio * v0, rel=0.01)
    assert rolling_speed == pytest.approx(vx, rel=0.01)


def test_orientation_follows_a_steady_spin():
    """A sphere spinning at omega about z turns by omega t: q = (cos(wt/2), 0, 0, sin(wt/2))."""
    raw = scene_dict(effects=["hertz", "rotation"], materials=MAT,
                     spheres=[sphere([0.0, 0.0, 0.0], material="m", radius=0.01, omega=[0.0, 0.0, 3.0])])
    b = NativeDEM(build_scene(raw))
    b.advance(0.7, 350)
    q = b.state().orientation[0]
    np.testing.assert_allclose(q, [math.cos(1.05), 0.0, 0.0, math.sin(1.05)], atol=1e-12)
