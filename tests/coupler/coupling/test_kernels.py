"""The fluid-sphere kernel: closed forms of MLJ, friction and the ghost pair, who sees which
ghost, and momentum / angular momentum balance to round-off (SPEC section 3)."""
import numpy as np
import pytest

from helpers import scene_dict, sphere

from coupler.coupling.laws import mlj_force
from coupler.coupling.solid import SolidLoad
from coupler.scene import build_scene
from sph.kernel import dW_over_r

R_S, S = 0.015, 0.005
H = 1.5 * S


def make_scene(dim=3, effects=("mlj", "ghosts", "friction"), mode="A", spheres=None, walls=False, **coupling):
    effects = ["gravity", "sph", "artificial_viscosity", *effects]
    z = [0.0] if dim == 3 else []
    spheres = spheres or [sphere([0.0, 0.0, *z])]
    raw = scene_dict(dim, effects=effects, spheres=spheres,
                     domain={"lo": [-0.1] * dim, "hi": [0.1] * dim, "walls": walls},
                     fluid=[{"lo": [0.05] + [-0.1] * (dim - 1), "hi": [0.1] * dim}],
                     sph={"spacing": S, "c_s": 10.0, "alpha": 0.2},
                     coupling={"k": 0.5, "ghost_mode": mode, "friction_mu": 0.4 / S ** (dim - 1),
                               "friction_slope": 10.0, **coupling})
    if "walls" in effects:
        raw["effects"].append("hertz")
    return build_scene(raw)


def load(scene, centres):
    solid = SolidLoad(scene, np.full(len(centres), R_S))
    solid.set_spheres(np.asarray(centres, float), np.zeros((len(centres), 3)), np.zeros((len(centres), 3)))
    return solid


def test_single_particle_mlj_and_friction_closed_forms():
    scene = make_scene(effects=("mlj", "friction"))
    solid = load(scene, [[0.0, 0.0, 0.0]])
    x = np.array([[R_S + 0.3 * H, 0.0, 0.0]])
    v = np.array([[0.0, 0.5, 0.0]])  # sliding along the surface (+y)
    m = np.array([2e-3])
    acc, drho = solid.evaluate(x, v, np.array([1000.0]), np.array([0.0]), m, H, 3)
    f = m[0] * acc[0]
    assert f[0] == pytest.approx(float(mlj_force(0.3 * H, 0.5, H, R_S)), rel=1e-12)
    assert f[1] == pytest.approx(-0.4 * 0.5 * np.tanh(5.0), rel=1e-12)  # -mu_v s^2 |v_t| tanh(i |v_t|)
    np.testing.assert_allclose(solid.force[0], -f, rtol=1e-14)
    # the sphere is dragged along +y and spun about +z: (x - c) x (-F_t)
    assert solid.torque[0, 2] == pytest.approx(x[0, 0] * 0.4 * 0.5 * np.tanh(5.0), rel=1e-12)
    assert drho[0] == 0.0  # no ghost: no density rate
    # a particle at the centre gets exactly k (finite), and the counter sees it inside
    acc, _ = solid.evaluate(np.zeros((1, 3)), np.zeros((1, 3)), np.array([1000.0]), np.array([0.0]), m, H, 3)
    assert np.linalg.norm(m[0] * acc[0]) == pytest.approx(0.5, rel=1e-12)
    assert solid.counters()["inside"] == 1


@pytest.mark.parametrize("dim", [2, 3])
def test_mode_a_ghost_pair_matches_the_sph_sums(dim):
    """The parent and its mirrored ghost: pressure and viscosity terms of (P2), (P3) with the
    exact kernel (the kernel's table is accurate to 1e-7)."""
    scene = make_scene(dim=dim, effects=("ghosts",))
    solid = load(scene, [[0.0, 0.0, 0.0]])
    dw = 0.4 * H
    e = np.array([0.6, 0.8, 0.0])
    x = (R_S + dw) * e[None, :]
    u = -0.3 * e + np.array([0.8, -0.6, 0.0]) * 0.2  # approaching, plus a tangential part
    m, rho, p = 0.025, 1003.0, 250.0
    acc, drho = solid.evaluate(x, u[None, :], np.array([rho]), np.array([p]), np.array([m]), H, dim)
    r = 2 * dw
    gradr = float(dW_over_r(r, H, dim))  # (dW/dr)/r
    du = 2 * (u @ e) * e  # u_a - u_ghost: the normal part only
    mu = H * (du @ (r * e)) / (r * r + 0.01 * H * H)
    Pi = -0.2 * 10.0 * mu / rho
    a_ref = -m * (2 * p / rho ** 2 + Pi) * gradr * r * e
    drho_ref = rho * (m / rho) * (du @ (r * e)) * gradr
    np.testing.assert_allclose(acc[0], a_ref, rtol=1e-5, atol=1e-9 * np.abs(a_ref).max())
    assert drho[0] == pytest.approx(drho_ref, rel=1e-5)
    assert drho_ref > 0  # approaching the wall compresses
    np.testing.assert_allclose(solid.force[0], -m * acc[0], rtol=1e-13)
    np.testing.assert_allclose(solid.torque[0], 0.0, atol=1e-15)  # the ghost force is radial
    # beyond h (mode A) there is no ghost
    far = (R_S + 1.05 * H) * e[None, :]
    solid.evaluate(far, u[None, :], np.array([rho]), np.array([p]), np.array([m]), H, dim)
    assert solid.counters()["ghosts"] == 1


def test_mode_b_layer_is_seen_by_same_side_neighbours_only():
    scene = make_scene(dim=2, effects=("ghosts",), mode="B")
    solid = load(scene, [[0.0, 0.0, 0.0]])
    a = np.array([R_S + 0.5 * H, 0.0, 0.0])        # parent, ghost at R_S - 0.5 H
    b = np.array([R_S + 1.2 * H, 0.4 * H, 0.0])    # same side, no own ghost within min(2h, r_s)? it has one
    c = np.array([-(R_S + 0.5 * H), 0.0, 0.0])     # other side
    x = np.array([a, b, c])
    v = np.zeros((3, 3))
    rho = np.full(3, 1000.0)
    p = np.array([300.0, 200.0, 300.0])
    m = np.full(3, 0.025)
    acc, _ = solid.evaluate(x, v, rho, p, m, H, 2)
    # reference: each real particle sums every same-side ghost within 2h (mass curvature-scaled)
    ref = np.zeros((3, 3))
    ghosts = []
    for i in range(3):
        r = np.linalg.norm(x[i])
        dw = r - R_S
        if 0 < dw < min(2 * H, R_S):
            e = x[i] / r
            ghosts.append((i, (R_S - dw) * e, m[i] * ((R_S - dw) / (R_S + dw)), p[i] / rho[i] ** 2, e))
    assert len(ghosts) == 3
    for j in range(3):
        for i, g, mg, prg, e in ghosts:
            if x[j] @ e <= 0:
                continue
            d = x[j] - g
            rr = np.linalg.norm(d)
            if rr < 2 * H:
                ref[j] += -mg * (p[j] / rho[j] ** 2 + prg) * float(dW_over_r(rr, H, 2)) * d
    np.testing.assert_allclose(acc, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())
    assert np.abs(ref[1]).max() > 0 and np.abs(acc[2, 1]) < 1e-12  # b sees ghosts; c only its own (radial)


@pytest.mark.parametrize("mode", ["A", "B"])
def test_forces_balance_momentum_and_angular_momentum(mode):
    rng = np.random.default_rng(3)
    n = 600
    centres = np.array([[0.0, 0.0, 0.0], [0.04, 0.01, -0.02]])
    scene = make_scene(mode=mode, spheres=[sphere(c.tolist()) for c in centres])
    solid = SolidLoad(scene, np.full(2, R_S))
    solid.set_spheres(centres, rng.normal(0, 0.1, (2, 3)), rng.normal(0, 5.0, (2, 3)), rng.normal(0, 1, (2, 3)))
    x = centres[rng.integers(0, 2, n)] + rng.normal(0, 0.012, (n, 3))
    v = rng.normal(0, 0.2, (n, 3))
    m = np.full(n, 1e-4)
    rho = rng.uniform(990, 1010, n)
    p = rng.uniform(-100, 500, n)
    acc, _ = solid.evaluate(x, v, rho, p, m, H, 3)
    c = solid.counters()
    assert c["mlj"] > 50 and c["friction"] > 50 and c["ghost_pairs"] > 50
    f_fluid = m[:, None] * acc
    scale = np.abs(f_fluid).sum()
    np.testing.assert_allclose(f_fluid.sum(axis=0) + solid.force.sum(axis=0), 0.0, atol=1e-14 * scale)
    L = np.cross(x, f_fluid).sum(axis=0) + (np.cross(centres, solid.force) + solid.torque).sum(axis=0)
    np.testing.assert_allclose(L, 0.0, atol=1e-14 * scale)


def test_ghost_inside_another_sphere_is_dropped():
    """Two spheres overlapping by 80 % of r_s (an extreme contact): particles around the neck
    whose mirror point falls inside the other sphere get no ghost there. (A ghost lies between
    its sphere's centre and the particle, so for a sphere whose centre is on the fluid side it
    can never fall behind a plane wall.)"""
    scene = make_scene(dim=2, effects=("ghosts",), mode="B")
    centres = np.array([[0.0, 0.0, 0.0], [1.2 * R_S, 0.0, 0.0]])
    solid = load(scene, centres)
    phi = np.linspace(0.2, 1.2, 41)
    x = np.zeros((2 * len(phi), 3))
    x[: len(phi), 0], x[: len(phi), 1] = (R_S + 0.3 * H) * np.cos(phi), (R_S + 0.3 * H) * np.sin(phi)
    x[len(phi):] = centres[1] + (x[: len(phi)] - centres[0]) * np.array([-1.0, 1.0, 1.0])  # mirror image
    outside = np.all(np.linalg.norm(x[:, None, :] - centres[None], axis=2) > R_S, axis=1)
    x = x[outside]
    expected, dropped = 0, 0
    for j in range(2):
        for xa in x:
            r = np.linalg.norm(xa - centres[j])
            dw = r - R_S
            if 0 < dw < min(2 * H, R_S):
                g = centres[j] + (R_S - dw) * (xa - centres[j]) / r
                if np.linalg.norm(g - centres[1 - j]) < R_S:
                    dropped += 1
                else:
                    expected += 1
    assert dropped >= 4 and expected >= 10  # the geometry tests both branches
    n = len(x)
    solid.evaluate(x, np.zeros((n, 3)), np.full(n, 1000.0), np.full(n, 100.0), np.full(n, 0.025), H, 2)
    assert solid.counters()["ghosts"] == expected
