"""Per-sphere and per-material-pair quantities derived from a scene (shared by backends).

Masses: sphere ``4/3 pi r^3 rho``; in 2D a disk of unit depth ``pi r^2 rho`` (kg per metre
of depth: 2D forces are N/m). Moments of inertia: sphere ``2/5 m r^2``; disk ``1/2 m r^2``
(``dem.inertia_2d = "sphere"`` gives 2/5; LIGGGHTS 3.8 uses 1/2 for disks, measured).

Pair values **[choice]**: E* and G* from the two compliances (a rigid wall has none);
restitution and friction the mean of the two materials, linear stiffness their harmonic
mean ``2 c_a c_b / (c_a + c_b)`` (so equal materials give c). A rigid wall lends the
sphere's own restitution, friction and stiffness. Table index M (one past the last
material) is the rigid wall.
"""
from __future__ import annotations

import math

import numpy as np

from ..scene import Scene
from .contact_theory import effective_modulus, effective_shear_modulus
from .native.kernels import LAW_HERTZ, LAW_LINEAR, LAW_NONE, N_PROPS, P_C, P_DAMP, P_ESTAR, P_GSTAR, P_MU
from .restitution import damping_coefficient


def sphere_mass(radius: np.ndarray, density: np.ndarray, dim: int) -> np.ndarray:
    """Mass (kg; kg/m in 2D) of spheres or unit-depth disks."""
    if dim == 3:
        return 4.0 / 3.0 * math.pi * radius ** 3 * density
    return math.pi * radius ** 2 * density


def scene_masses(scene: Scene) -> np.ndarray:
    """Mass (kg) of every sphere of a scene."""
    density = np.array([scene.materials[m].density for m in scene.spheres.material], dtype=float)
    return sphere_mass(scene.spheres.radius, density.reshape(scene.spheres.count), scene.dimension)


def inertia_factor(dim: int, inertia_2d: str) -> float:
    """I = factor m r^2."""
    if dim == 3 or inertia_2d == "sphere":
        return 0.4
    return 0.5


def law_code(scene: Scene) -> int:
    """Kernel code of the scene's contact law."""
    return {"hertz": LAW_HERTZ, "linear": LAW_LINEAR, None: LAW_NONE}[scene.plan.contact_law]


def _mean(a: float | None, b: float | None) -> float | None:
    if a is None:
        return b
    if b is None:
        return a
    return 0.5 * (a + b)


def pair_table(scene: Scene) -> np.ndarray:
    """(M+1, M+1, N_PROPS) table of pair properties; row/column M is the rigid wall."""
    mats = scene.materials
    m = len(mats)
    law = law_code(scene)
    props = np.zeros((m + 1, m + 1, N_PROPS))
    damping = scene.plan.has("damping")
    friction = scene.plan.has("tangential_friction")
    for a in range(m):
        for b in range(m + 1):
            A = mats[a]
            B = mats[b] if b < m else None
            if law == LAW_HERTZ:
                if B is None:
                    props[a, b, P_ESTAR] = effective_modulus(A.E, A.nu)
                    props[a, b, P_GSTAR] = effective_shear_modulus(A.E, A.nu)
                else:
                    props[a, b, P_ESTAR] = effective_modulus(A.E, A.nu, B.E, B.nu)
                    props[a, b, P_GSTAR] = effective_shear_modulus(A.E, A.nu, B.E, B.nu)
            if law == LAW_LINEAR:
                cb = A.stiffness if B is None else B.stiffness
                props[a, b, P_C] = 2.0 * A.stiffness * cb / (A.stiffness + cb)
            if damping:
                e = A.restitution if B is None else _mean(A.restitution, B.restitution)
                props[a, b, P_DAMP] = damping_coefficient(law, e, scene.dem.damping_model,
                                                          scene.dem.clamp_normal_force)
            if friction:
                props[a, b, P_MU] = A.friction if B is None else _mean(A.friction, B.friction)
            if b < m:
                props[b, a] = props[a, b]
    return props


def wall_material_index(scene: Scene) -> np.ndarray:
    """Wall material indices into the pair table (rigid walls -> M)."""
    m = len(scene.materials)
    return np.where(scene.walls.material < 0, m, scene.walls.material).astype(np.int64)
