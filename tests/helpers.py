"""Test helpers: small scenes built from dicts (validated like files)."""
from __future__ import annotations

import copy


GRANITE = {"E": 6.0e10, "nu": 0.25, "density": 2650.0}


def scene_dict(dim: int = 3, effects=("hertz",), spheres=(), materials=None, **extra) -> dict:
    """A minimal valid scene as a dict; keyword arguments replace top-level tables."""
    raw = {
        "name": "test",
        "dimension": dim,
        "effects": list(effects),
        "domain": {"lo": [-1.0] * dim, "hi": [1.0] * dim},
        "materials": copy.deepcopy(materials) if materials else {"granite": dict(GRANITE)},
        "spheres": [dict(s) for s in spheres],
        "numerics": {"t_end": 1e-3},
        "output": {"enabled": False},
    }
    raw.update(copy.deepcopy(extra))
    return raw


def sphere(position, velocity=None, radius=0.015, material="granite", **kw) -> dict:
    out = {"material": material, "radius": radius, "position": list(position)}
    if velocity is not None:
        out["velocity"] = list(velocity)
    out.update(kw)
    return out




def tank_scene(spheres, spacing=0.01, width=0.2, depth=0.1, height=None, effects=None, coupling=None,
               t_end=0.1, materials=None, **extra) -> dict:
    """A 2D water tank (walls on every face) of ``width`` x ``depth`` with spheres: the
    coupled scenes of the tests."""
    effects = effects or ["gravity", "sph", "artificial_viscosity", "wall_ghosts", "wall_repulsion", "mlj", "ghosts",
                          "friction", "hertz", "damping", "tangential_friction", "rotation", "walls"]
    mats = materials or {"granite": dict(GRANITE, restitution=0.5, friction=0.5)}
    raw = scene_dict(2, effects=effects, spheres=spheres, materials=mats,
                     domain={"lo": [0.0, 0.0], "hi": [width, height or 1.4 * depth], "walls": True},
                     fluid=[{"lo": [0.0, 0.0], "hi": [width, depth]}],
                     sph={"spacing": spacing, "u_ref": 1.0, "alpha": 0.1},
                     coupling=dict(coupling or {"y_eq": 0.4}),
                     numerics={"t_end": t_end, "max_closing_speed": 1.0})
    raw.update(copy.deepcopy(extra))
    return raw


PERIODIC_MAT = {"m": {"E": 1e8, "nu": 0.3, "density": 2500.0, "restitution": 0.5, "friction": 0.4}}
PERIODIC_LO, PERIODIC_HI = [-0.1, -0.1, -0.1], [0.1, 0.1, 0.1]


def oblique_pair(centre, integrator="verlet", effects=("hertz", "damping", "tangential_friction", "rotation"),
                 **dem):
    """A 3D scene periodic along x and y (the box [-0.1, 0.1]^3): two spheres (r = 1 cm)
    about to meet obliquely around ``centre`` (wrapped into the box), one spinning; ``dem``:
    more [dem] keys."""
    import numpy as np
    from coupler.scene import build_scene
    lo, hi = np.array(PERIODIC_LO), np.array(PERIODIC_HI)
    c = np.asarray(centre, dtype=float)

    def wrap(p):
        return np.where([True, True, False], lo + np.mod(p - lo, hi - lo), p).tolist()

    a, b = c + [-0.0099, -0.003, 0.0], c + [0.0099, 0.003, 0.0]
    raw = scene_dict(3, effects=list(effects), materials=PERIODIC_MAT,
                     spheres=[sphere(wrap(a), [0.3, 0.05, 0.0], radius=0.01, material="m", omega=[0.0, 0.0, 5.0]),
                              sphere(wrap(b), [-0.3, 0.0, 0.01], radius=0.01, material="m")],
                     domain={"lo": PERIODIC_LO, "hi": PERIODIC_HI, "periodic": ["x", "y"]},
                     dem={"integrator": integrator, **dem})
    return build_scene(raw)


def random_fluid_around(solid, pos, dim, half, spacing, shift=None, wrap=None, seed=7):
    """The state of the fluid-solid pass tests (tests/coupler/coupling): random sphere
    motion (0.2 m/s, 5 rad/s) set on ``solid`` at ``pos`` (S, 3), and a jittered lattice of
    ``spacing`` over [-half, half]^d (particles inside, near and far from the spheres; moved
    by ``shift`` and put back by ``wrap(x)`` when given) with random velocity, density and
    pressure: (x, v, rho, p, m)."""
    import numpy as np
    rng = np.random.default_rng(seed)
    n_s = len(pos)
    vel = rng.normal(0.0, 0.2, (n_s, 3))
    omega = rng.normal(0.0, 5.0, (n_s, 3))
    if dim == 2:
        vel[:, 2] = 0.0
        omega[:, :2] = 0.0
    solid.set_spheres(pos, vel, omega)
    axes = [np.arange(-half + 0.5 * spacing, half, spacing)] * dim
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    x = np.zeros((len(grid), 3))
    x[:, :dim] = grid + rng.uniform(-0.3 * spacing, 0.3 * spacing, grid.shape)
    if shift is not None:
        x = wrap(x + shift)
    n = len(x)
    v = np.zeros((n, 3))
    v[:, :dim] = rng.normal(0.0, 0.1, (n, dim))
    rho = 1000.0 + rng.uniform(-5.0, 5.0, n)
    return x, v, rho, 50.0 * (rho - 1000.0), np.full(n, 1000.0 * spacing ** dim)
