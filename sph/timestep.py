"""The (P6) step of the fluid, in one place (the serial and the distributed solver call it).

``dt = beta_s min(h / u_max, sqrt(h / a_max))`` with ``u_max = max(max|u|, c_s)`` (the
paper's form), a_max the largest acceleration of the step's first evaluation (wall
repulsion included); without an acceleration the first bound alone.

With a laminar viscosity nu the viscous bound joins: ``dt <= beta_v h^2 / nu``.
**[choice]** ``beta_v = min(beta_s, 0.125)``: Morris et al. (1997)'s 0.125 for the explicit
SPH viscous operator, never looser whatever beta_s a scene sets (SPEC's beta_s h^2/nu
with beta_s up to 0.5 would be 4x past it); ``tests/sph/test_viscous_flows.py`` runs the
Poiseuille and Couette flows at this bound.
"""
from __future__ import annotations

import math


#: Morris et al. (1997)'s factor of the viscous bound h^2 / nu
VISCOUS_BETA = 0.125


def p6_step(h: float, c_s: float, beta_s: float, u: float, a_max: float, nu: float = 0.0) -> float:
    """(P6) step (s) for smoothing length h (m), sound speed c_s and largest particle speed
    u (m/s), largest acceleration a_max (m/s^2), step factor beta_s and kinematic viscosity
    nu (m^2/s; 0 without laminar viscosity)."""
    dt = h / max(u, c_s)
    if a_max > 0.0:
        dt = min(dt, math.sqrt(h / a_max))
    dt *= beta_s
    if nu > 0.0:
        dt = min(dt, min(beta_s, VISCOUS_BETA) * h * h / nu)
    return dt
