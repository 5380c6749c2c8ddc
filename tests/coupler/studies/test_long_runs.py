"""The long hard cases (issue 7) at the size CI affords; `coupler study long` runs them at
full size (300 disks held 10 s, the tank at s = 5 mm for 10 s; figures in docs/benchmarks.md)."""
import pytest

from coupler.studies.long_runs import fast_impacts, granite_pile, resting_sphere_tank


def test_granite_pile_held_at_rest_never_gains_energy():
    """100 granite disks (E = 6e10 Pa), settled 0.6 s, then held 1 s (~1e6 steps): the
    total energy (kinetic + elastic + potential) never rises by more than 1e-6 of the energy
    of lifting the pile by one radius between frames, and the pile does not collapse: it
    creeps less than a quarter radius. Disks without rolling resistance creep, chaotically:
    over 13 seeds 0.0002-1.3 r (median 0.08) with the second-order tangential spring and
    0.002-0.55 r (median 0.06) with the old first-order one, which exceeded 5 % on 8 of them
    and on this seed at a 2 % smaller step (measured here: 11.7 %; 1.3 % before)."""
    r = granite_pile(100, hold=1.0)
    assert r["max_energy_rise_per_frame"] < 1e-6
    assert r["energy_change"] < 1e-7  # lower at the end than at the start
    assert r["max_drift_over_r"] < 0.25
    assert r["kinetic_over_potential_scale"] < 1e-4
    assert r["contacts"] > 100


def test_impacts_at_10_m_per_s_with_the_automatic_step():
    undamped, damped = fast_impacts(10.0)
    assert undamped["finite"] and damped["finite"]
    assert undamped["steps_per_contact"] >= 20
    assert undamped["rebound_error"] == pytest.approx(0.0, abs=1e-3)  # energy conserved: 10 m/s back
    assert damped["rebound_error"] == pytest.approx(0.0, abs=0.02)    # e = 0.5: 5 m/s back


def test_sphere_resting_under_water_for_10_s_leaks_nothing():
    """s = 1 cm (194 particles), 10 s (~27 000 coupled steps, ~1.2e6 DEM steps): no fluid
    particle leaves the tank, the sphere stays put, the water stays still. The model has no
    rolling resistance, so the fluid's small horizontal noise rolls the sphere slowly
    (measured: 10 % of r_s, 1 mm, in 10 s, at up to 6.7 mm/s; between 3.9 and 15 % in
    earlier versions whose noise differed: the sphere only rolls; free fall would reach
    m/s)."""
    r = resting_sphere_tank(0.01, 10.0)
    assert r["max_outside"] == 0
    assert r["max_sphere_speed"] < 1e-2
    assert r["max_drift_over_r"] < 0.25
    assert r["final_fluid_ke_per_mgH"] < 1e-4
    assert 990.0 < r["density_range"][0] and r["density_range"][1] < 1030.0
