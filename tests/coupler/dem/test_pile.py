"""1000 spheres dropped into a box come to rest: kinetic energy decays, nothing escapes, no NaN."""
import numpy as np

from coupler.dem.native.backend import NativeDEM
from coupler.dem.timestep import choose_step
from coupler.scene import load_scene


def test_thousand_sphere_pile_settles():
    scene = load_scene("pile")
    assert scene.spheres.count == 1000 and scene.numerics.t_end == 0.6
    b = NativeDEM(scene)
    dt = choose_step(scene).dt
    ke = []
    for _ in range(60):
        b.advance(0.01, int(np.ceil(0.01 / dt)))
        ke.append(b.kinetic_energy())
        assert np.isfinite(b.x).all() and np.isfinite(b.v).all()
    ke = np.array(ke)
    assert ke.max() > 0.3  # they did fall: m g h ~ 0.5 J released
    # four orders of magnitude down over the last 0.1 s; what is left is a few spheres rolling
    # on the flat floor (no rolling resistance is modelled), not a pile in motion
    assert ke[-10:].max() < 1e-4 * ke.max()
    speed = np.linalg.norm(b.v, axis=1)
    assert np.median(speed) < 1e-3  # m/s, against ~2 m/s at impact
    assert np.percentile(speed, 99) < 1e-2
    r = b.radius
    inside = (b.x - r[:, None] >= scene.lo - 0.1 * r[:, None]) & (b.x + r[:, None] <= scene.hi + 0.1 * r[:, None])
    assert inside.all()
    # a pile: the centre of mass has dropped well below the initial one
    assert b.x[:, 2].mean() < 0.6 * scene.spheres.position[:, 2].mean()
    assert b.contact_stats().n_pairs > 1500  # a connected packing (about 2 contacts a sphere or more)
