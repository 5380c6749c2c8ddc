"""A step's second evaluation reuses the first's cell sort and wall-ghost parents (issue 16):
the rates equal a fresh sort's to round-off, a particle that moved beyond the skin makes it
sort afresh, and no pair within the cut-off is lost to the cell edges."""
import numpy as np
from scipy.spatial import cKDTree

from coupler.bench.sph import dam_break
from sph import kernels as K
from sph.solver import FluidSolver


def _solver(n=3000, variant="visc+diff"):
    f = FluidSolver(*dam_break(n, variant).fluid_setup())
    for _ in range(3):
        f.step()
    return f


def _predicted(f):
    """The step's first evaluation (with its skin) and the predictor's state."""
    x0, v0, r0 = f.x.copy(), f.v.copy(), f.rho.copy()
    skin = f._step_skin()
    assert skin > 0.0
    f0 = f.rates(x0, v0, r0, skin=skin)
    dt = f.p6_step(f0.a_max)
    xh, vh, rh = np.empty_like(x0), np.empty_like(v0), np.empty_like(r0)
    K.leapfrog_update(x0, v0, r0, v0, f0.acc, f0.drho, 0.5 * dt, xh, vh, rh, True)
    assert np.max(np.linalg.norm(xh - x0, axis=1)) <= skin
    return xh, vh, rh


def test_reused_sort_gives_the_fresh_rates():
    f = _solver()
    assert f.counters["sorts_reused"] == 2  # the steps after the first (from rest: no skin)
    xh, vh, rh = _predicted(f)
    kept = f.rates(xh, vh, rh, reuse=True)
    acc, drho = kept.acc.copy(), kept.drho.copy()
    assert f.counters["sorts_reused"] == 3
    fresh = f.rates(xh, vh, rh)
    assert kept.n_ghosts == fresh.n_ghosts
    assert np.abs(acc - fresh.acc).max() <= 1e-12 * np.abs(fresh.acc).max()
    assert np.abs(drho - fresh.drho).max() <= 1e-12 * np.abs(fresh.drho).max()


def test_a_move_beyond_the_skin_sorts_afresh():
    f = _solver()
    xh, vh, rh = _predicted(f)
    xh[7, 0] += 0.5 * f.h  # far beyond the skin (~1e-3 h here)
    done = f.counters["sorts_reused"]
    kept = f.rates(xh, vh, rh, reuse=True)
    acc, drho = kept.acc.copy(), kept.drho.copy()
    assert f.counters["sorts_reused"] == done
    fresh = f.rates(xh, vh, rh)
    assert np.array_equal(acc, fresh.acc) and np.array_equal(drho, fresh.drho)


def test_no_pair_within_the_cut_off_falls_two_cells_apart():
    """The initial lattice has neighbours at exactly 3 s = 2h on the cell edges; the pair
    loop's cut-off takes them (r^2 < 4 h^2 (1 + 1e-9)), and so must the cells."""
    f = FluidSolver(*dam_break(3000).fluid_setup())
    for state in range(2):
        ng, order, start, nc, lo, size = f._neighbours(f.x, f.v, f.rho, f.m, f.n, 0.0, None)  # the solver's sort
        x = np.concatenate([f.x, f.gx[:ng]])
        cid = np.empty(len(order), dtype=np.int64)
        cid[order] = np.repeat(np.arange(len(start) - 1), np.diff(start))
        pairs = np.array(sorted(cKDTree(x[:, :2]).query_pairs(2.0 * f.h * (1.0 + 1e-9))))
        d2 = np.sum((x[pairs[:, 0]] - x[pairs[:, 1]]) ** 2, axis=1)
        p = pairs[d2 < 4.0 * f.h * f.h * (1.0 + 1e-9)]
        cx, cy = cid % nc[0], cid // nc[0]
        apart = (np.abs(cx[p[:, 0]] - cx[p[:, 1]]) > 1) | (np.abs(cy[p[:, 0]] - cy[p[:, 1]]) > 1)
        assert not apart.any(), (state, int(apart.sum()))
        f.step()
