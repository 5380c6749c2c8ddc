"""Laminar viscosity, no-slip and moving walls, periodic boundaries: channel flows against
their series solutions (Morris, Fox & Zhu 1997), run from the shipped scenes."""
import numpy as np
import pytest

from coupler.scene import load_scene
from sph.kernel import dW_over_r
from sph.solver import FluidSolver

L, NU, F, U_WALL = 1e-3, 1e-6, 1e-4, 1.25e-5
U_MAX = F * L ** 2 / (8 * NU)


def poiseuille_series(y, t, terms=200):
    """Start-up of plane Poiseuille flow from rest."""
    u = F / (2 * NU) * y * (L - y)
    for n in range(terms):
        k = 2 * n + 1
        u -= 4 * F * L ** 2 / (NU * np.pi ** 3 * k ** 3) * np.sin(np.pi * y * k / L) * np.exp(-k * k * np.pi ** 2 * NU
                                                                                                    * t / L ** 2)
    return u


def couette_series(y, t, terms=400):
    """Start-up of Couette flow, the wall at y = L sliding at U_WALL from t = 0."""
    u = U_WALL * y / L
    for n in range(1, terms):
        u += 2 * U_WALL / (n * np.pi) * (-1) ** n * np.sin(n * np.pi * y / L) * np.exp(-NU * n * n * np.pi ** 2 * t
                                                                                        / L ** 2)
    return u


def lattice_viscosity_sum(h_over_s: float) -> float:
    """-sum_b V_b F(r) r_y^2 r^2 / (r^2 + 0.01 h^2) over a square lattice: the factor by which
    the SPH viscous operator (sph.pair_terms) scales nu * u'' on a lattice (1 in the continuum)."""
    g = np.arange(-8, 9, dtype=float)
    X, Y = np.meshgrid(g, g)
    r2 = X ** 2 + Y ** 2
    m = (r2 > 0) & (r2 < 4 * h_over_s ** 2 * (1 + 1e-9))
    return float(-(dW_over_r(np.sqrt(r2[m]), h_over_s, 2) * Y[m] ** 2 * r2[m] / (r2[m] + 0.01 * h_over_s ** 2)).sum())


def test_poiseuille_start_up_and_steady_profile():
    """40 particles across (the scene's h = 1.3 s): the profile within 2 % of u_max of the
    series at three times of the start-up and at steady state (measured 0.1 %)."""
    f = FluidSolver(load_scene("poiseuille"))
    for t in (0.0225, 0.1125, 1.0):
        f.advance_to(t)
        err = np.abs(f.v[:, 0] - poiseuille_series(f.x[:, 1], t)).max() / U_MAX
        assert err < 0.02, (t, err)
    assert np.abs(f.v[:, 1]).max() < 1e-3 * U_MAX  # no cross flow
    assert np.abs(f.x[:, 0] - 2e-4).max() <= 2e-4  # the periodic axis keeps every particle in the box


def test_paper_kernel_width_under_resolves_the_viscosity_by_its_lattice_sum():
    """At the paper's h = 1.5 s the viscous operator's lattice sum is 0.947, not 1: the steady
    channel flow runs that much too fast (+5.6 %), which is what the solver does (so scenes with
    laminar viscosity use h = 1.3 s, where the sum is 1.002, or the Wendland kernel)."""
    assert lattice_viscosity_sum(1.3) == pytest.approx(1.0, abs=0.005)
    s15 = lattice_viscosity_sum(1.5)
    assert s15 == pytest.approx(0.947, abs=0.002)
    f = FluidSolver(load_scene("poiseuille", ["sph.h_factor=1.5", "sph.spacing=5e-5", "domain.hi=[8e-4, 1e-3]",
                                              "fluid.0.hi=[8e-4, 1e-3]"]))
    f.advance_to(1.0)
    centre = np.abs(f.x[:, 1] - 0.5 * L) < 0.6 * 5e-5
    ratio = f.v[centre, 0].mean() / U_MAX
    assert ratio == pytest.approx(1.0 / s15, rel=0.01), (ratio, 1.0 / s15)


@pytest.mark.parametrize("kernel, h_factor", [("gaussian", 1.3), ("gaussian", 1.5), ("wendland_c2", 1.5)])
def test_couette_start_up(kernel, h_factor):
    """The top wall sliding at U (no-slip ghosts carry 2 u_w - u_f): profiles at three times
    within 3 % of U (measured 0.1 %, 1.4 %, 0.5 %)."""
    f = FluidSolver(load_scene("couette", [f"sph.kernel='{kernel}'", f"sph.h_factor={h_factor}"]))
    for t in (0.0225, 0.045, 0.1125):
        f.advance_to(t)
        err = np.abs(f.v[:, 0] - couette_series(f.x[:, 1], t)).max() / U_WALL
        assert err < 0.03, (t, err)


def test_viscous_step_bound():
    """(P6) with a viscosity: dt <= 0.125 h^2 / nu (here below the sound-speed bound)."""
    f = FluidSolver(load_scene("poiseuille"))
    dt = f.step()
    assert dt == pytest.approx(0.125 * f.h ** 2 / NU, rel=1e-12)
