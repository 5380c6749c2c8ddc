"""Friction against closed forms (impulse theory of a contact that slides throughout).

A contact with normal impulse J_n = m*(1 + e) v_n that slides the whole time carries the
tangential impulse mu J_n (Coulomb). Hence:

- sphere on a rigid plane, 3D: dv_t = -mu (1 + e) v_n, omega = 5/2 mu (1 + e) v_n / r;
- two equal spheres: each dv_t = -mu (1 + e) v_n / 2, each omega = 5/4 mu (1 + e) v_n / r;
- while sliding on a plane under gravity the sphere decelerates at mu g.

These fail for a factor-two slip in mu, in (1 + e), in the lever arm, or a sign error in the
torque or in the rotational part of the slip velocity.
"""
import math

import pytest

from coupler.dem.native.backend import NativeDEM
from coupler.scene import build_scene
from helpers import scene_dict, sphere

MU, E_REST, R = 0.2, 0.5, 0.01
MAT = {"m": {"E": 1e10, "nu": 0.3, "density": 2500.0, "restitution": E_REST, "friction": MU}}
EFFECTS = ["hertz", "damping", "tangential_friction", "rotation"]


def run(scene, t, steps=10000):
    """Advance t (s): several contact durations (t_c is about 0.13 ms here)."""
    b = NativeDEM(scene)
    b.advance(t, steps)
    return b.state()


@pytest.mark.parametrize("integrator", ["verlet", "predictor_corrector"])
def test_oblique_impact_on_a_plane(integrator):
    vn, vt = 1.0, 5.0
    raw = scene_dict(effects=EFFECTS + ["walls"], materials=MAT,
                     spheres=[sphere([0.0, 0.0, R + 1e-5], [vt, 0.0, -vn], radius=R, material="m")],
                     walls=[{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}], dem={"integrator": integrator})
    st = run(build_scene(raw), 6e-4)
    assert st.velocity[0, 2] == pytest.approx(E_REST * vn, rel=0.01)
    assert st.velocity[0, 0] == pytest.approx(vt - MU * (1 + E_REST) * vn, rel=0.002)
    # sliding +x over a floor: friction -x at the bottom spins the sphere about +y
    assert st.omega[0, 1] == pytest.approx(2.5 * MU * (1 + E_REST) * vn / R, rel=0.01)


def test_oblique_impact_of_two_spheres():
    """Stiff spheres (E = 1e12 Pa, t_c ~ 20 us) so that they pass each other by only ~1e-4 r
    during the contact: the impulse theory assumes a fixed normal."""
    vn, vt = 1.0, 2.0
    gap = 1e-6
    mat = {"m": dict(MAT["m"], E=1e12)}
    raw = scene_dict(effects=EFFECTS, materials=mat,
                     spheres=[sphere([-R - gap, 0.0, 0.0], [vn / 2, vt / 2, 0.0], radius=R, material="m"),
                              sphere([R + gap, 0.0, 0.0], [-vn / 2, -vt / 2, 0.0], radius=R, material="m")])
    st = run(build_scene(raw), 1e-4)
    dv = MU * (1 + E_REST) * vn / 2
    assert st.velocity[1, 0] - st.velocity[0, 0] == pytest.approx(E_REST * vn, rel=0.01)
    assert st.velocity[0, 1] == pytest.approx(vt / 2 - dv, rel=0.002)
    assert st.velocity[1, 1] == pytest.approx(-vt / 2 + dv, rel=0.002)
    # sphere 0 (left) moves +y; friction on it is -y at its contact point +r x:
    # torque (r x) x (-F y) = -r F z, so both spheres spin about -z
    w = 1.25 * MU * (1 + E_REST) * vn / R
    assert st.omega[0, 2] == pytest.approx(-w, rel=0.01)
    assert st.omega[1, 2] == pytest.approx(-w, rel=0.01)


def test_sliding_deceleration_is_mu_g():
    g, v0 = 9.81, 1.0
    m = 4 / 3 * math.pi * R ** 3 * 2500.0
    delta = (m * g / (4 / 3 * 1e10 / (1 - 0.09) * math.sqrt(R))) ** (2 / 3)
    raw = scene_dict(effects=EFFECTS + ["walls", "gravity"], materials=MAT,
                     spheres=[sphere([0.0, 0.0, R - delta], [v0, 0.0, 0.0], radius=R, material="m")],
                     walls=[{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}])
    t = 0.5 * 2 * v0 / (7 * MU * g)  # half-way to rolling
    b = NativeDEM(build_scene(raw))
    b.advance(t, 20000)
    assert b.state().velocity[0, 0] == pytest.approx(v0 - MU * g * t, rel=0.003)


def test_unclamped_attractive_phase_still_opposes_slip():
    """Without the clamp the damper pulls at the end of the contact: friction uses |F_n|
    and still opposes the slip, so the tangential speed only drops (by at least the
    clamped amount)."""
    vn, vt = 1.0, 5.0
    mat = {"m": dict(MAT["m"], restitution=0.3)}
    raw = scene_dict(effects=EFFECTS + ["walls"], materials=mat,
                     spheres=[sphere([0.0, 0.0, R + 1e-5], [vt, 0.0, -vn], radius=R, material="m")],
                     walls=[{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
                     dem={"clamp_normal_force": False, "damping_model": "tsuji"})
    st = run(build_scene(raw), 6e-4)
    e = st.velocity[0, 2] / vn
    assert e == pytest.approx(0.3, rel=0.02)
    assert vt - MU * (1 + e) * vn * 1.3 < st.velocity[0, 0] < vt - MU * (1 + e) * vn + 1e-3
    assert st.omega[0, 1] > 0
