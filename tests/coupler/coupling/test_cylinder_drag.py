"""Issue 13, item 5: drag with the real viscosity against published data. Stokes flow through
a square array of cylinders (the shipped ``cylinder_array`` scene: one fixed cylinder,
solid fraction phi = 0.02, in a box periodic in x and y, body force along x, nu = 1e-3 m^2/s,
Re = 0.015), with the boundary particles' no-slip surface. At steady state the drag F balances
the body force on the fluid, and F / (mu U) is Sangani & Acrivos's (1982) K(phi), U the
cell-averaged (superficial) velocity; their dilute expansion (Hasimoto's leading terms)
gives K(0.02) = 10.15."""
import math

import numpy as np
import pytest

from coupler.coupling.stepper import CoupledStepper
from coupler.dem import make_backend
from coupler.dem.timestep import choose_step
from coupler.scene import load_scene


def sangani_acrivos(phi: float) -> float:
    """F / (mu U) of a square array of cylinders at solid fraction phi (dilute expansion)."""
    return 4.0 * math.pi / (-0.5 * math.log(phi) - 0.738 + phi - 0.887 * phi ** 2 + 2.039 * phi ** 3)


def test_the_expansion_reproduces_their_table():
    assert sangani_acrivos(0.05) == pytest.approx(15.56, rel=3e-3)
    assert sangani_acrivos(0.10) == pytest.approx(24.83, rel=3e-3)


def steady_drag(spacing: float, t_end: float) -> tuple[float, float, float]:
    """(K measured, force balance F / body force, phi) at t_end."""
    scene = load_scene("cylinder_array", ["output.enabled=false", f"sph.spacing={spacing!r}",
                                          f"numerics.t_end={t_end!r}"])
    stepper = CoupledStepper(scene, make_backend("native", scene), choose_step(scene).dt)
    stepper.advance_to(t_end)
    fl = stepper.fluid
    m = scene.fluid.mass
    L = float(scene.hi[0] - scene.lo[0])
    phi = math.pi * float(scene.spheres.radius[0]) ** 2 / L ** 2
    u_fluid = float(np.sum(m * fl.v[:fl.n, 0]) / np.sum(m))
    u_cell = (1.0 - phi) * u_fluid  # the cylinder's area moves at 0
    F = float(stepper.solid.force[0, 0])
    body = float(np.sum(m)) * float(scene.gravity[0])
    assert np.all(stepper.inside_counts() == 0)
    return F / (1000.0 * scene.fluid.nu * u_cell), F / body, phi


@pytest.mark.slow
def test_stokes_drag_of_a_cylinder_array_matches_sangani_acrivos():
    """Measured (steady to 0.1 % by t = 8 s): K = 9.55 at s = 2 mm (r/s = 4, -6.0 %), 9.73 at
    s = 1 mm (r/s = 8, -4.2 %; 9.54 and -6.0 % if U were the fluid's mean velocity rather than
    the cell's): the drag is low as if the cylinder were 0.3-0.4 s thinner. The suite runs
    r/s = 4 (20 s; r/s = 8, the shipped scene, takes 7 min)."""
    K, balance, phi = steady_drag(0.002, 6.0)
    assert balance == pytest.approx(1.0, abs=0.01)  # steady: the drag carries the body force
    assert K == pytest.approx(sangani_acrivos(phi), rel=0.07)
    assert K < sangani_acrivos(phi)  # the sign of the measured error


def test_periodic_fluid_takes_free_spheres_and_spheres_across_the_faces():
    """Periodic fluid takes a cylinder that moves, or sits on a face (its images act across
    it, coupler.coupling.images); one too large for the period is refused, key named."""
    from coupler.scene import SceneError
    assert not load_scene("cylinder_array", ["spheres.0.fixed=false"]).spheres.fixed[0]
    assert load_scene("cylinder_array", ["spheres.0.position=[0.005, 0.05]"]).spheres.position[0, 0] == 0.005
    with pytest.raises(SceneError) as info:
        load_scene("cylinder_array", ["spheres.0.radius=0.048"])
    assert any(path == "domain.periodic" and "one image of a sphere" in why for path, why in info.value.problems)
