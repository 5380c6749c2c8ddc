"""Grains binned (issue 14): the sphere and boundary-particle bins list every object where it
acts, the binned passes match a brute-force all-pairs sum with many polydisperse spheres,
their result does not depend on the grid they are binned into, and the sphere loads are the
same, bit for bit, on 1 and 2 threads."""
import numba
import numpy as np
import pytest

from helpers import random_fluid_around, scene_dict, sphere

from coupler.coupling import kernels as K
from coupler.coupling.bins import CellBins
from coupler.coupling.solid import SolidLoad
from coupler.scene import build_scene
from coupler.scene.packs import random_pack
from sph.hooks import CellSort, Evaluation
from sph.kernels import cell_sort

S = 0.004
H = 1.5 * S
L = 0.1  # the box is [-L, L]^d


def many_spheres(dim, count, seed=3):
    """count non-overlapping spheres of radius 2-12 mm (a size ratio of 6), some reaching
    beyond the fluid block (which ends at 0.8 L)."""
    pos, rad = random_pack(np.full(3, -L), np.full(3, L), 0.002, 0.012, count, seed, dim)
    return pos, rad


def make(dim, effects, count):
    pos, rad = many_spheres(dim, count)
    spheres = [sphere(list(p[:dim]), radius=float(r)) for p, r in zip(pos, rad)]
    raw = scene_dict(dim, effects=["gravity", "sph", "artificial_viscosity", *effects], spheres=spheres,
                     domain={"lo": [-L] * dim, "hi": [L] * dim},
                     fluid=[{"lo": [-L] * dim, "hi": [0.8 * L] * dim}],
                     sph={"spacing": S, "c_s": 10.0, "alpha": 0.2, "nu": 1e-3},
                     coupling={"k": 0.5, "friction_mu": 0.4 / S ** (dim - 1), "friction_slope": 10.0})
    scene = build_scene(raw)
    solid = SolidLoad(scene, rad)
    # a jittered lattice over the whole box: particles inside, near and far from the spheres
    return scene, solid, random_fluid_around(solid, pos, dim, L, S)


def run(solid, state, dim, cell=None):
    x, v, rho, p, m = state
    n = len(x)
    cells = CellSort(*cell_sort(x, n, cell or 2.0 * H, dim))
    acc, drho = np.zeros((n, 3)), np.zeros(n)
    solid.counts[:] = 0
    solid(Evaluation(x, v, rho, p, m, n, n, cells), acc, drho)
    return acc, drho, solid.force.copy(), solid.torque.copy(), solid.inside.copy(), solid.counts.copy()


def test_bins_list_every_object_in_every_cell_its_box_touches():
    rng = np.random.default_rng(1)
    for dim in (2, 3):
        x = rng.uniform(-1.0, 1.0, (500, 3))
        if dim == 2:
            x[:, 2] = 0.0
        order, start, nc, lo, size = cell_sort(x, 500, 0.1, dim)
        centre = rng.uniform(-1.3, 1.3, (40, 3))  # some beyond the grid
        half = rng.uniform(0.01, 0.5, 40)
        bins = CellBins()
        bins.build(centre, half, 40, start, nc, lo, size, dim, near=False)
        for q in rng.uniform(-1.0, 1.0, (2000, 3)):
            c = K._cell_of(q[0], q[1], q[2], lo, size, nc, dim)
            listed = set(bins.items[bins.head[c]:bins.head[c + 1]].tolist())
            inside = {o for o in range(40) if np.all(np.abs(q[:dim] - centre[o, :dim]) <= half[o])}
            assert inside <= listed
        # the active cells: fluid and a listed object, each once
        act = bins.active[:bins.n_active]
        assert len(set(act.tolist())) == len(act)
        assert all(start[c + 1] > start[c] and bins.head[c + 1] > bins.head[c] for c in act)


@pytest.mark.parametrize("dim", [2, 3])
def test_mlj_friction_and_inside_counts_match_all_pairs(dim):
    scene, solid, state = make(dim, ["mlj", "friction"], 40 if dim == 2 else 25)
    acc, drho, f, t, inside, counts = run(solid, state, dim)
    x, v, rho, p, m = state
    # brute force over every (particle, sphere) pair, from the laws' closed forms (SPEC P17, P20)
    ref_acc, ref_f, ref_t = np.zeros_like(acc), np.zeros_like(f), np.zeros_like(t)
    ref_inside = np.zeros(len(solid.radius), dtype=int)
    for j, (c, rs) in enumerate(zip(solid.centre, solid.radius)):
        r_vec = x - c
        r = np.linalg.norm(r_vec, axis=1)
        dw = r - rs
        e = r_vec / r[:, None]
        ref_inside[j] = np.count_nonzero(dw < 0)
        force = np.zeros_like(x)
        near = dw < solid.d0[j]
        force[near] += (solid.k[j] * ((solid.d0[j] - dw[near]) / (solid.d0[j] + rs)) ** 4)[:, None] * e[near]
        surf = solid.velocity[j] + rs * np.cross(solid.omega[j], e)
        u = v - surf
        ut = u - np.sum(u * e, axis=1)[:, None] * e
        vt = np.linalg.norm(ut, axis=1)
        fr = dw < solid.d_visc[j]
        mu, slope = solid.par[K.P_MUS], solid.par[K.P_ISLOPE]
        force[fr] -= (mu * np.tanh(slope * vt[fr]))[:, None] * ut[fr]
        ref_acc += force / m[:, None]
        ref_f[j] = -force.sum(axis=0)
        ref_t[j] = -np.cross(r_vec, force).sum(axis=0)
    assert np.count_nonzero(ref_inside) > 5 and np.count_nonzero(np.any(ref_acc != 0, axis=1)) > 100
    np.testing.assert_allclose(acc, ref_acc, rtol=1e-10, atol=1e-12 * np.abs(ref_acc).max())
    np.testing.assert_allclose(f, ref_f, rtol=1e-9, atol=1e-11 * np.abs(ref_f).max())
    np.testing.assert_allclose(t, ref_t, rtol=1e-9, atol=1e-11 * np.abs(ref_t).max())
    np.testing.assert_array_equal(inside, ref_inside)
    assert counts[K.C_INSIDE] == ref_inside.sum()
    assert np.all(drho == 0.0)


@pytest.mark.parametrize("dim,effects", [(2, ("mlj", "ghosts", "friction")), (3, ("mlj", "ghosts", "friction")),
                                         (2, ("laminar_viscosity", "solid_boundary")),
                                         (3, ("laminar_viscosity", "solid_boundary"))])
def test_binned_passes_balance_and_do_not_depend_on_the_grid_or_the_thread_count(dim, effects):
    """The same sums over a grid of 2h cells and one of 7h cells (other bins, other chunks);
    momentum and angular momentum balanced over the bed; and the same result, bit for bit,
    on 1 and 2 threads."""
    scene, solid, state = make(dim, list(effects), 30 if dim == 2 else 15)
    fine = run(solid, state, dim)
    coarse = run(solid, state, dim, cell=7.0 * H)
    for a, b in zip(fine[:4], coarse[:4]):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-11 * max(np.abs(a).max(), 1e-300))
    np.testing.assert_array_equal(fine[4], coarse[4])
    np.testing.assert_array_equal(fine[5], coarse[5])
    assert np.abs(fine[2]).max() > 0 and fine[5][K.C_GHOST_PAIRS] > 100
    # momentum and angular momentum balance over the whole bed, to round-off
    x, m = state[0], state[4]
    acc, f, t = fine[0], fine[2], fine[3]
    fluid_f = m[:, None] * acc
    scale = np.abs(fluid_f).sum()
    np.testing.assert_allclose(fluid_f.sum(axis=0) + f.sum(axis=0), 0.0, atol=1e-12 * scale)
    ang = np.cross(x, fluid_f).sum(axis=0) + (t + np.cross(solid.centre, f)).sum(axis=0)
    np.testing.assert_allclose(ang, 0.0, atol=1e-12 * scale * L)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run(solid, state, dim)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = run(solid, state, dim)
    finally:
        numba.set_num_threads(threads)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)
