"""Hard coupled cases (issue 5): a particle inside a sphere, a sphere resting on the bottom,
two touching spheres under water, a sphere released next to a wall."""
import numpy as np
import pytest

from helpers import sphere, tank_scene

from coupler.coupling.stepper import CoupledStepper
from coupler.dem import make_backend
from coupler.dem.timestep import choose_step
from coupler.scene import build_scene

R_S = 0.015


def start(raw):
    scene = build_scene(raw)
    backend = make_backend("native", scene)
    return scene, backend, CoupledStepper(scene, backend, choose_step(scene).dt)


def in_tank(st, scene):
    x = st.fluid.x[:, :2]
    return np.all((x >= scene.lo[:2]) & (x <= scene.hi[:2]))


def test_fluid_particle_inside_a_sphere_is_expelled():
    """A particle put 2 mm from the centre of a fixed sphere: the MLJ force there is finite
    (~k), nothing turns non-finite, and it leaves the sphere within 50 ms."""
    scene, backend, st = start(tank_scene([sphere([0.1, 0.05], fixed=True)], spacing=0.005))
    c = scene.spheres.position[0]
    i = int(np.argmin(np.linalg.norm(st.fluid.x - c, axis=1)))
    st.fluid.x[i] = c + np.array([0.002, 0.0, 0.0])
    k = float(scene.coupling.k[0])
    st.step()
    a = np.linalg.norm(st.fluid.acc[i])
    assert np.isfinite(a) and a * st.fluid.m[i] < 2.5 * k  # finite: about k, not a singularity
    left = None
    while st.time < 0.05:
        st.step()
        if np.linalg.norm(st.fluid.x[i] - c) > R_S and left is None:
            left = st.time
    st.fluid.check_finite()
    assert left is not None and left < 0.05
    assert np.linalg.norm(st.fluid.x[i] - c) > R_S
    assert in_tank(st, scene)


def test_sphere_resting_on_the_bottom_under_water_stays_at_rest():
    """Grain contact (Hertz + damping with the bottom wall) and the fluid together: the
    submerged sphere stays put for 0.3 s (drift below 1 % of r_s, speed below 1 cm/s; measured
    5.5 mm/s at most, in the start-up as the water settles around the carved-out sphere;
    free fall would reach 1.8 m/s)."""
    scene, backend, st = start(tank_scene([sphere([0.1, R_S])], spacing=0.005, t_end=0.3))
    x0 = backend.state().position[0].copy()
    vmax = 0.0
    while st.time < 0.3:
        st.step()
        vmax = max(vmax, float(np.linalg.norm(backend.state().velocity[0])))
    x1 = backend.state().position[0]
    assert np.linalg.norm(x1 - x0) < 0.01 * R_S
    assert vmax < 1e-2
    assert backend.contact_stats().n_walls == 1
    assert in_tank(st, scene)
    st.fluid.check_finite()


def test_two_touching_spheres_under_water():
    """Two spheres side by side on the bottom, touching: they stay in contact and at rest
    and no fluid particle ends up inside either."""
    spheres = [sphere([0.1 - R_S, R_S]), sphere([0.1 + R_S, R_S])]
    scene, backend, st = start(tank_scene(spheres, spacing=0.005, t_end=0.2))
    x0 = backend.state().position.copy()
    st.advance_to(0.2)
    s = backend.state()
    assert np.abs(s.position - x0).max() < 0.02 * R_S
    assert np.abs(s.velocity).max() < 5e-3
    gap = np.linalg.norm(s.position[0] - s.position[1]) - 2 * R_S
    assert abs(gap) < 0.01 * R_S
    for c in s.position:
        assert np.linalg.norm(st.fluid.x - c, axis=1).min() > 0.5 * R_S  # none deep inside
    assert in_tank(st, scene)


def test_sphere_released_next_to_a_wall():
    """Released half a spacing off the left wall: it settles without crossing the wall or
    sticking to it, and the fluid stays in the tank."""
    scene, backend, st = start(tank_scene([sphere([R_S + 0.0025, 0.07])], spacing=0.005, t_end=0.15))
    xmin = np.inf
    while st.time < 0.15:
        st.step()
        xmin = min(xmin, float(backend.state().position[0, 0]))
    s = backend.state()
    assert xmin > 0.99 * R_S  # never more than 1 % of r_s into the wall
    assert s.position[0, 1] < 0.07 - 0.005  # it fell
    assert in_tank(st, scene)
    st.fluid.check_finite()
