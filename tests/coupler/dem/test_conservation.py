"""Conservation laws of the native DEM: momentum to round-off, energy without damping."""
import numpy as np
import pytest

from coupler.dem.native.backend import NativeDEM
from coupler.scene import build_scene
from helpers import scene_dict

SOFT = {"soft": {"E": 1e7, "nu": 0.3, "density": 2500.0, "restitution": 0.4, "friction": 0.5}}


def gas(n, effects, seed=3, walls=False, integrator="verlet", steps_per_contact=50.0):
    raw = scene_dict(effects=effects, materials=SOFT,
                     packs=[{"kind": "random", "material": "soft", "radius": 0.01, "radius_max": 0.015, "count": n,
                             "lo": [-0.15] * 3, "hi": [0.15] * 3, "seed": seed}],
                     numerics={"t_end": 0.1, "max_closing_speed": 4.0, "steps_per_contact": steps_per_contact})
    raw["domain"] = {"lo": [-0.15] * 3, "hi": [0.15] * 3, "walls": walls}
    raw["dem"] = {"integrator": integrator}
    scene = build_scene(raw)
    rng = np.random.default_rng(seed)
    b = NativeDEM(scene)
    b.v[:] = rng.normal(0.0, 1.0, b.v.shape)
    if "rotation" in effects:
        b.w[:] = rng.normal(0.0, 50.0, b.w.shape)
    return scene, b


def momenta(b):
    p = (b.mass[:, None] * b.v).sum(axis=0)
    L = (b.mass[:, None] * np.cross(b.x, b.v)).sum(axis=0) + (b.inertia[:, None] * b.w).sum(axis=0)
    return p, L


@pytest.mark.parametrize("integrator", ["verlet", "predictor_corrector"])
def test_linear_and_angular_momentum_to_round_off(integrator):
    """Linear momentum: both integrators to round-off (forces are pairwise opposite).
    Angular momentum: velocity Verlet to round-off (lever arms meet in the overlap's middle);
    the predictor-corrector (explicit midpoint) does not conserve it exactly: the update
    x_n + dt v_h pairs positions and forces of different times (measured drift 3e-9)."""
    scene, b = gas(120, ["hertz", "damping", "tangential_friction", "rotation"], integrator=integrator)
    p0, L0 = momenta(b)
    scale_p = float(np.sum(b.mass * np.linalg.norm(b.v, axis=1)))
    scale_L = float(np.sum(b.mass * np.linalg.norm(np.cross(b.x, b.v), axis=1)) + np.sum(b.inertia * np.linalg.norm(b.w, axis=1)))
    b.advance(0.05, 5000)
    assert b.counters()["tangential_friction"] > 100  # there were frictional contacts
    p1, L1 = momenta(b)
    assert np.abs(p1 - p0).max() < 1e-13 * scale_p
    tol_L = 1e-12 if integrator == "verlet" else 1e-7
    assert np.abs(L1 - L0).max() < tol_L * scale_L


def total_energy(b):
    return b.kinetic_energy() + b.contact_stats().elastic_energy


def test_energy_conserved_without_damping():
    """Frictionless undamped Hertz gas in a walled box: total energy (kinetic + elastic)
    stays within 1e-4 over hundreds of collisions."""
    scene, b = gas(80, ["hertz", "walls"], walls=True, steps_per_contact=100.0)
    b.advance(1e-6, 1)
    e0 = total_energy(b)
    worst = 0.0
    for _ in range(50):
        b.advance(2e-3, 400)
        worst = max(worst, abs(total_energy(b) / e0 - 1.0))
    assert b.counters()["hertz"] > 1000 and b.counters()["walls"] > 100
    assert worst < 1e-4
