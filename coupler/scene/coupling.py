"""Build the fluid-sphere coupling of a scene: per-sphere MLJ stiffness and ranges, and the
fluid carved out of the spheres.

**[choice]** Fluid particles whose centre starts inside a sphere (delta_w < 0) are removed
when the scene is built; those just outside are kept and pushed to the MLJ equilibrium in
the first acoustic transient (the studies average after it).

Stiffness (SPEC P19/P21): ``k = F ((delta_w0 + r_s) / (delta_w0 - y_eq h))^4`` with the
reference force F of the scene's example: "hydrostatic" ``(h_f - z_s) g rho_f s^(d-1)``
(the buoyancy example, one k per sphere from its own depth), "dynamic"
``0.5 rho_f w_s^2 s^(d-1)`` (the settling example), or a number.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .model import Coupling, Fluid, Spheres
from .schema import SceneSpec

COUPLING_EFFECTS = ("mlj", "ghosts", "solid_boundary", "friction")
WATER_VISCOSITY = 1.0e-3  # Pa s, for the default friction coefficient mu_v = 2 eta_f / s


def carve_spheres(fluid: Fluid, spheres: Spheres, pbox: np.ndarray | None = None) -> Fluid:
    """The fluid without the particles whose centre lies inside a sphere (through the
    periodic axes of ``pbox``, coupler.dem.backend.periodic_box, where given: a sphere
    straddling the seam carves the fluid on both sides)."""
    if spheres.count == 0:
        return fluid
    from ..periodic import minimum_image
    keep = np.ones(fluid.count, dtype=bool)
    for c, r in zip(spheres.position, spheres.radius):
        d = fluid.position - c
        if pbox is not None:
            d = minimum_image(d, pbox)
        keep &= np.sum(d ** 2, axis=1) >= r * r
    if keep.all():
        return fluid
    return dataclasses.replace(fluid, position=fluid.position[keep], velocity=fluid.velocity[keep],
                               density=fluid.density[keep], mass=fluid.mass[keep])


def build_coupling(spec: SceneSpec, effects: tuple[str, ...], dim: int, gravity: np.ndarray, fluid: Fluid | None,
                   spheres: Spheres, problems: list) -> Coupling | None:
    """The :class:`Coupling` of a scene, or None without coupling effects; problems are
    appended as (key path, reason)."""
    listed = [e for e in COUPLING_EFFECTS if e in effects]
    if fluid is not None and spheres.count and not listed:
        problems.append(("effects", "the scene has fluid and spheres but no fluid-sphere law: list \"mlj\" "
                                    "(and \"ghosts\", \"friction\") or they pass through each other"))
        return None
    if not listed:
        if spec.coupling is not None:
            problems.append(("coupling", f"a [coupling] table needs one of the effects {', '.join(COUPLING_EFFECTS)}"))
        return None
    if fluid is None or spheres.count == 0:
        problems.append((f"effects", f"effect {listed[0]!r} couples fluid and spheres: the scene needs both "
                                     "[[fluid]] blocks and spheres"))
        return None
    cs = spec.coupling or _default_coupling()
    h, s = fluid.h, fluid.spacing
    n = spheres.count
    r_s = spheres.radius
    d0 = np.full(n, cs.delta_w0_h * h)
    g = float(np.linalg.norm(gravity))
    ref = np.full(n, np.nan)
    k = np.zeros(n)
    if "mlj" in listed:
        if cs.k is not None:
            k[:] = cs.k
        else:
            if cs.reference_force == "hydrostatic":
                if g == 0.0:
                    problems.append(("coupling.reference_force", "\"hydrostatic\" needs gravity; give a number"))
                    return None
                up = -gravity / g
                top = float(np.max(fluid.position @ up)) + 0.5 * s
                depth = top - spheres.position @ up
                if np.any(depth <= 0):
                    j = int(np.flatnonzero(depth <= 0)[0])
                    problems.append((f"{spheres.labels[j]}.position", "the sphere is above the fluid: the "
                                     "hydrostatic reference force (h_f - z_s) g rho_f s^(d-1) would be <= 0"))
                    return None
                ref[:] = depth * g * fluid.rho0 * s ** (dim - 1)
            elif cs.reference_force == "dynamic":
                if cs.settling_speed is None:
                    problems.append(("coupling.settling_speed", "reference_force = \"dynamic\" needs the "
                                                                "expected settling speed w_s (m/s)"))
                    return None
                ref[:] = 0.5 * fluid.rho0 * cs.settling_speed ** 2 * s ** (dim - 1)
            else:
                ref[:] = float(cs.reference_force)
            delta_weq = cs.y_eq * (h if cs.y_eq_of == "h" else d0[0])
            if not delta_weq < d0.min():
                problems.append(("coupling.y_eq", f"delta_weq = y_eq h = {delta_weq:g} m must be below delta_w0 "
                                                  f"({d0.min():g} m): lower y_eq, or set coupling.y_eq_of = "
                                                  "\"delta_w0\" to scale it with the range"))
                return None
            k[:] = ref * ((d0 + r_s) / (d0 - delta_weq)) ** 4
    d_visc = np.full(n, (cs.friction_distance_h if cs.friction_distance_h is not None else cs.delta_w0_h) * h)
    mu_v = cs.friction_mu if cs.friction_mu is not None else 2.0 * WATER_VISCOSITY / s
    return Coupling(k=k, delta_w0=d0, d_visc=d_visc, reference_force=ref, mode=cs.mode, ghost_mode=cs.ghost_mode,
                    ghost_hydrostatic=cs.ghost_pressure == "hydrostatic", mu_s=mu_v * s ** (dim - 1),
                    friction_slope=cs.friction_slope, y_eq=cs.y_eq, ghost_no_slip=cs.ghost_slip == "no_slip",
                    boundary_no_slip=cs.boundary_slip == "no_slip")


def _default_coupling():
    from .schema import CouplingSpec
    return CouplingSpec()
