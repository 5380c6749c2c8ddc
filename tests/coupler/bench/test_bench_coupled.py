"""The coupled benchmark runs and splits the step (a tiny size: speed is not asserted)."""
from coupler.bench.coupled import run_one


def test_coupled_benchmark_splits_the_step():
    r = run_one("native", 2000, 3)
    assert 1800 < r["fluid_particles"] < 2200 and r["spheres"] == 100
    parts = sum(r[f"{k}_share"] for k in ("sph", "solid", "dem", "exchange"))
    assert 0.8 < parts <= 1.0 + 1e-9  # the four parts account for the step
    assert r["dem_substeps_per_step"] >= 1
