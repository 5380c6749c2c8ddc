"""The (P6) step of the fluid, in one place (the serial and the distributed solver call it).

``dt = beta_s min(h / u_max, sqrt(h / a_max))`` with ``u_max = max(max|u|, c_s)`` (the
paper's form), a_max the largest acceleration of the step's first evaluation (wall
repulsion included); without an acceleration the first bound alone.
"""
from __future__ import annotations

import math


def p6_step(h: float, c_s: float, beta_s: float, u: float, a_max: float) -> float:
    """(P6) step (s) for smoothing length h (m), sound speed c_s and largest particle speed
    u (m/s), largest acceleration a_max (m/s^2) and step factor beta_s."""
    dt = h / max(u, c_s)
    if a_max > 0.0:
        dt = min(dt, math.sqrt(h / a_max))
    return beta_s * dt
