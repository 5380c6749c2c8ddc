"""The buoyancy and settling studies at their coarsest resolution (the full ones run from
`coupler study buoyancy|settling`; figures in docs/benchmarks.md)."""
import json

import pytest

from coupler.studies import buoyancy, settling


def test_buoyancy_study_finds_y_eq_and_writes_its_outputs(tmp_path):
    assert buoyancy.main(tmp_path, quick=True, modes=("A",), log=lambda *a: None) == 0
    data = json.loads((tmp_path / "buoyancy_study.json").read_text())
    row = data["rows"][0]
    assert data["exact_buoyancy_N_per_m"] == pytest.approx(6.934, rel=1e-3)  # rho_f g pi r_s^2
    # the root finder's best run at s = 1 cm (r_s = h: the force is noisy in y_eq, +-10 %
    # between runs a few hundredths apart; measured -5.6 %)
    assert abs(row["buoyancy_error"]) < 0.08
    assert 0.0 < row["y_eq"] < 0.95  # stiffer than y_eq = 0: the s = 1 cm lattice needs it
    # the same force error, as shares of the buoyancy and of the submerged weight: 1.65x
    assert row["buoyancy_error"] / -row["submerged_weight_error"] == pytest.approx(1.65, rel=1e-6)
    assert (tmp_path / "buoyancy_yeq_vs_s.png").stat().st_size > 10_000
    assert "| 0.01 |" in (tmp_path / "buoyancy_study.md").read_text()


def test_settling_velocity_against_the_cylinder_drag_correlation():
    """At the study's s = 5 mm (delta_w0 = h) the 2D sphere (a cylinder per unit depth)
    settles at White's correlation velocity for the artificial viscosity's
    nu_eff = alpha h c_s / 8 within 25 % (measured -18 %: the tank's walls, 10 D apart,
    add drag the open-fluid correlation leaves out). At s = 1 cm (r_s = h) the velocity
    hinges on y_eq (0.27 m/s at 0.316, 0.37 at 0.365), too coarse for this check."""
    r = settling.run_one(1.0)
    w, re = settling.correlation_velocity(r["r_s"], r["rho_s"], r["rho_f"], r["g"], r["nu_eff"], 2)
    assert r["nu_eff"] == pytest.approx(0.1 * 0.0075 * 20.0 / 8, rel=1e-12)
    assert 1 < re < 10
    assert r["terminal_velocity"] == pytest.approx(w, rel=0.25)
    assert r["terminal_std"] < 0.2 * r["terminal_velocity"]
    assert 0.0 <= r["penetration_share"] < 0.5


def test_drag_correlations_match_their_published_values():
    assert settling.drag_coefficient(1.0, 2) == pytest.approx(11.0)   # White: 1 + 10 Re^(-2/3)
    assert settling.drag_coefficient(100.0, 3) == pytest.approx(24 / 100 * (1 + 0.15 * 100 ** 0.687))
    # Stokes limit of Schiller-Naumann: w = 2/9 (rho_s - rho_f) g r^2 / (rho_f nu)
    w, re = settling.correlation_velocity(1e-5, 2650.0, 1000.0, 9.81, 1e-3, 3)
    assert re < 1e-3
    assert w == pytest.approx(2 / 9 * 1650 * 9.81 * 1e-10 / (1000 * 1e-3), rel=1e-3)
