"""The collision study (quick settings) recovers the second-order scaling exponents:
dt* ~ (delta_max/r)^p with p = 1 on the normalised force error and p = 1.5 on the
absolute one, and writes its table and plots."""
import json

import pytest

from coupler.studies.collision import main, run_study


def test_exponents_quick():
    runs, fits = run_study(quick=True)
    by_metric = {f["metric"]: f for f in fits}
    assert by_metric["force_std_rel"]["p"] == pytest.approx(1.0, abs=0.05)
    assert by_metric["force_std_N"]["p"] == pytest.approx(1.5, abs=0.07)
    # softest modulus ~5 % penetration, granite ~0.1 %
    ratios = sorted({r.delta_max_over_r for r in runs})
    assert ratios[0] == pytest.approx(9.5e-4, rel=0.05) and ratios[-1] == pytest.approx(0.0475, rel=0.05)
    # converged runs agree with the closed form
    fine = [r for r in runs if r.steps_per_contact >= 399]
    assert all(abs(r.err_delta_max) < 1e-4 and abs(r.err_t_contact) < 1e-4 for r in fine)


def test_writes_outputs(tmp_path):
    assert main(tmp_path, quick=True) == 0
    data = json.loads((tmp_path / "collision_study.json").read_text())
    assert len(data["runs"]) == 2 * 3 * 5 and len(data["fits"]) == 4
    for name in ("collision_study.csv", "collision_error_vs_dt.png", "collision_error_vs_wallclock.png",
                 "collision_step_vs_penetration.png"):
        assert (tmp_path / name).stat().st_size > 1000
