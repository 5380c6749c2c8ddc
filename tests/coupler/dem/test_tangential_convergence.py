"""The tangential spring converges at second order in dt (velocity Verlet, default settings).

An oblique impact of a sphere on a rigid plane, v_t = v_n = 1 m/s, mu = 0.5, undamped
(Hertz-Mindlin): the contact slides at first (mu < 6 G*/E* v_t/v_n = 1.24), sticks, and
slides again as F_n vanishes; the spin after it, omega' = 0.816 v_t / r, depends on the
whole spring history. The spring is incremented with the midpoint slip velocity
u_t(v_{n+1/2}) while the dampers see the predicted v_{n+1}; incrementing it with v_{n+1}
(before issue 15) was first order: omega' 3.9 % low at the automatic step (t_c / 61.6 here),
order 1.01, while LIGGGHTS and ``force_velocity = "half_step"`` gave 6e-4, order 2.

The contact's start and its stick/slip transitions fall at a different place within a step
for each dt, which scatters a single run's error by a factor of about 3 around C dt^2 (it
can even change sign). Each dt is therefore run with the contact starting at 8 phases of a
step (the initial gap) and the RMS relative error is fitted: measured 3.8e-3, 8.9e-4,
2.1e-4, 5.9e-5 at t_c/25, /50, /100, /200 (slope 2.01; before: 9.7e-2 ... 1.2e-2, slope 1.01).
"""
import math
import warnings

import numpy as np
import pytest

from coupler.dem.contact_theory import hertz_contact_time
from coupler.dem.native.backend import NativeDEM
from coupler.dem.timestep import UnresolvedContactWarning, choose_step
from coupler.scene import build_scene
from helpers import scene_dict, sphere

R, VN, VT, MU, E, NU, RHO = 0.01, 1.0, 1.0, 0.5, 1e10, 0.3, 2500.0
MASS = 4 / 3 * math.pi * R ** 3 * RHO
T_C = hertz_contact_time(MASS, R, E / (1 - NU ** 2), VN)  # rigid plane: R* = r, m* = m
PHASES = 8


def scene(dt=None, gap=0.0, restitution=None, force_velocity="predicted"):
    mat = {"m": {"E": E, "nu": NU, "density": RHO, "friction": MU}}
    effects = ["hertz", "tangential_friction", "rotation", "walls"]
    if restitution is not None:
        mat["m"]["restitution"] = restitution
        effects.append("damping")
    numerics = {"t_end": 1.0} if dt is None else {"t_end": 1.0, "dt": dt, "unresolved": "warn"}
    raw = scene_dict(effects=effects, materials=mat,
                     spheres=[sphere([0.0, 0.0, R + gap], [VT, 0.0, -VN], radius=R, material="m")],
                     walls=[{"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
                     dem={"force_velocity": force_velocity}, numerics=numerics)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnresolvedContactWarning)  # t_c/25 is below the guard on purpose
        return build_scene(raw)


def spin_after(dt, gap, **kw):
    """omega' (rad/s) about y after the impact: 2 t_c past the contact's start."""
    b = NativeDEM(scene(dt, gap, **kw))
    n = int(math.ceil((gap / VN + 2.0 * T_C) / dt))
    b.advance(n * dt, n)
    return float(b.state().omega[0, 1])


def rms_error(dt, ref, **kw):
    """RMS relative error of omega' over contacts starting at PHASES places within a step."""
    e = [(spin_after(dt, VN * dt * (k + 0.5) / PHASES, **kw) - ref) / ref for k in range(PHASES)]
    return float(np.sqrt(np.mean(np.square(e))))


def converged(**kw):
    dt = T_C / 12800
    return spin_after(dt, 0.5 * VN * dt, **kw)


def test_spin_after_oblique_impact_is_second_order():
    ref = converged()
    assert ref * R / VT == pytest.approx(0.8164, abs=2e-4)  # slides, sticks, and reverses the slip
    steps = [T_C / n for n in (25, 50, 100, 200)]
    errs = [rms_error(dt, ref) for dt in steps]
    slope = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert 1.8 < slope < 2.3, (errs, slope)
    # at the automatic step (t_c/61.6: the step resolves the faster 2 |v_0| closing speed):
    # measured RMS 6.2e-4 (before: 3.9e-2)
    auto = choose_step(scene()).dt
    assert 55 < T_C / auto < 70
    assert rms_error(auto, ref) < 1.5e-3


def test_damped_spin_keeps_the_predicted_damper():
    """With damping (e = 0.5) the dampers still see the predicted v_{n+1}: at the automatic
    step omega' is within 9.4e-4 (RMS) of the converged value, against 4.8e-3 with v_{n+1/2}
    for the damper too ("half_step", LIGGGHTS' choice) and 4.4e-3 before issue 15. The order
    stays about 1.25: the normal damper's force grows as delta^(1/4) at the contact's start,
    which limits the restitution itself to order 1.3 (undamped spin: 2)."""
    ref = converged(restitution=0.5)
    auto = choose_step(scene(restitution=0.5)).dt
    assert rms_error(auto, ref, restitution=0.5) < 2e-3
    assert rms_error(auto, ref, restitution=0.5, force_velocity="half_step") > 3e-3


def test_undamped_contacts_do_not_depend_on_force_velocity():
    """Without dampers the predicted velocity is read by nothing: the default then runs
    exactly LIGGGHTS' arithmetic ("half_step"), bit for bit."""
    dt = T_C / 50
    runs = []
    for fv in ("predicted", "half_step"):
        b = NativeDEM(scene(dt, 0.3 * VN * dt, force_velocity=fv))
        b.advance(200 * dt, 200)
        st = b.state()
        runs.append(np.concatenate([st.position.ravel(), st.velocity.ravel(), st.omega.ravel()]))
    assert np.array_equal(runs[0], runs[1])
