"""Periodic axes on the native DEM (``domain.periodic``; coupler.dem.native.kernels module doc):

- a contact straddling the seam (here a corner of two periodic axes) is the same contact as
  the pair translated to the middle of the box: force, spin and trajectory to round-off
  (measured: positions 4.5e-15 m (verlet) and 7.9e-15 m (predictor-corrector) apart, spins
  1.5e-12 relative), with damping and tangential friction, both integrators;
- a sphere crossing the seam is wrapped into the box and keeps its momentum exactly;
- the neighbour list holds every pair within r_i + r_j + skin through the seam, once, as a
  brute-force minimum-image search finds them.
"""
import numpy as np
import pytest

from coupler.dem import make_backend
from coupler.periodic import minimum_image, periodic_box
from coupler.dem.native import kernels as K
from coupler.scene import build_scene
from helpers import PERIODIC_HI, PERIODIC_LO, PERIODIC_MAT, oblique_pair, scene_dict, sphere

LO, HI = np.array(PERIODIC_LO), np.array(PERIODIC_HI)


@pytest.mark.parametrize("integrator", ["verlet", "predictor_corrector"])
def test_contact_across_the_seam_is_the_contact_in_the_middle(integrator):
    seam = oblique_pair([0.1, 0.1, 0.0], integrator)  # straddles the corner of the x and y seams
    assert seam.spheres.position[0, 0] > 0.08 and seam.spheres.position[1, 0] < -0.08
    mid = oblique_pair([0.0, 0.0, 0.0], integrator)
    A, B = make_backend("native", mid, dt=2e-6), make_backend("native", seam, dt=2e-6)
    pb = periodic_box(seam)
    peak = 0.0
    for _ in range(40):
        A.advance(1e-4, 50)
        B.advance(1e-4, 50)
        x, y = A.state(), B.state()
        assert np.abs(minimum_image(y.position - x.position - [0.1, 0.1, 0.0], pb)).max() < 1e-13
        assert np.abs(y.force - x.force).max() <= 1e-9 * max(np.abs(x.force).max(), 1e-30)
        assert np.abs(y.omega - x.omega).max() <= 1e-10 * np.abs(x.omega).max()
        peak = max(peak, float(np.abs(x.force).max()))
        assert np.all((y.position[:, :2] >= LO[:2]) & (y.position[:, :2] < HI[:2]))  # wrapped into the box
    assert peak > 1.0  # they did collide (a few newtons)
    assert np.abs(x.velocity[0] - [0.3, 0.05, 0.0]).max() > 0.1  # and the collision changed their motion
    assert abs(x.omega[0, 2] - 5.0) > 1.0  # friction turned the spin


def test_a_sphere_crossing_the_seam_keeps_its_momentum():
    raw = scene_dict(3, effects=["hertz", "rotation"], materials=PERIODIC_MAT,
                     spheres=[sphere([0.095, 0.0, 0.0], [2.0, -0.5, 0.0], radius=0.01, material="m",
                                     omega=[0.0, 0.0, 3.0])],
                     domain={"lo": LO.tolist(), "hi": HI.tolist(), "periodic": ["x"]})
    b = make_backend("native", build_scene(raw), dt=1e-5)
    b.advance(0.05, 5000)  # 0.1 m along x: across the seam at x = 0.1
    st = b.state()
    assert st.position[0, 0] == pytest.approx(-0.005, abs=1e-12)  # 0.095 + 0.1 wrapped by 0.2
    assert st.position[0, 1] == pytest.approx(-0.025, abs=1e-12)  # the other axis is not wrapped
    assert st.velocity[0].tolist() == [2.0, -0.5, 0.0]
    assert st.omega[0].tolist() == [0.0, 0.0, 3.0]


@pytest.mark.parametrize("dim", [2, 3])
def test_neighbour_list_is_the_minimum_image_search(dim):
    rng = np.random.default_rng(4)
    n = 300
    x = np.zeros((n, 3))
    x[:, :dim] = rng.uniform(-0.1, 0.1, (n, dim))
    r = rng.uniform(0.004, 0.008, n)
    skin = 0.003
    pbox = np.zeros((2, 3))
    pbox[0] = -0.1
    pbox[1, :dim] = 0.2
    pbox[1, dim - 1] = 0.0  # periodic along x (and y in 3D), not along the last axis
    domain = np.array([[-0.1] * 3, [0.1] * 3])
    start, idx = K.neighbours(x, r, skin, dim, domain, pbox)
    found = set()
    for i in range(n):
        for p in range(start[i], start[i + 1]):
            j = int(idx[p])
            assert j > i and (i, j) not in found  # the half list, each pair once
            found.add((i, j))
    d = minimum_image(x[:, None, :] - x[None, :, :], pbox)
    close = np.linalg.norm(d, axis=2) < r[:, None] + r[None, :] + skin
    want = {(i, j) for i, j in zip(*np.nonzero(np.triu(close, 1)))}
    assert found == want
    across = [(i, j) for i, j in want if np.linalg.norm(x[i] - x[j]) >= r[i] + r[j] + skin]
    assert len(across) > 5  # pairs that meet only through the seam are in the test
    plain = K.neighbours(x, r, skin, dim, domain, np.zeros((2, 3)))
    ref = K.build_neighbours(x, r, skin, dim, domain)
    assert np.array_equal(plain[0], ref[0]) and np.array_equal(plain[1], ref[1])  # no periodic axis: the same list
