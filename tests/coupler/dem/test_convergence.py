"""Velocity Verlet on undamped Hertz is second order in the force history
(REFERENCES.md: RMS force error / F_max about 0.6 (dt/t_c)^2)."""
import numpy as np
import pytest

from coupler.dem.impact import Impact, run_impact


def rms_force_error(imp, dt, ref):
    res = run_impact(imp, dt)
    f_ref = np.interp(res.times, ref.times, ref.force)
    sel = (res.force > 0) | (f_ref > 0)
    return float(np.sqrt(np.mean((res.force[sel] - f_ref[sel]) ** 2)))


@pytest.mark.parametrize("integrator", ["verlet", "predictor_corrector"])
def test_force_error_converges_at_second_order(integrator):
    imp = Impact(E=6e10, nu=0.25, density=2650.0, radius=0.015, speed=0.35, integrator=integrator)
    t_c = imp.theory()["t_contact"]
    f_max = imp.theory()["F_max"]
    ref = run_impact(imp, t_c / 4000)
    ratios = [t_c / 10, t_c / 20, t_c / 40, t_c / 80]
    errs = [rms_force_error(imp, dt, ref) for dt in ratios]
    slope = np.polyfit(np.log(ratios), np.log(errs), 1)[0]
    assert 1.8 < slope < 2.3
    if integrator == "verlet":
        # magnitude as measured with LIGGGHTS: about 0.6 (dt/t_c)^2 of F_max
        assert errs[1] / f_max == pytest.approx(0.6 * (1 / 20) ** 2, rel=0.5)
