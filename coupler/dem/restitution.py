"""Damping coefficient from a coefficient of restitution.

The damper of every contact is ``d_v = coef * sqrt(S_n m*)`` with ``S_n`` the contact's
secant-free stiffness (Hertz: ``2 E* sqrt(R* delta)``; linear: ``c``). Both laws with this
damper are self-similar: in units where m* = K = v = 1 the restitution depends on ``coef``
alone, not on the materials or the impact speed.

Two ways to set ``coef`` from a requested restitution e (scene key ``dem.damping_model``):

- ``"tsuji"``: the closed forms, ``coef = 2 sqrt(5/6) beta`` (Hertz, as LIGGGHTS) and
  ``coef = 2 beta`` (linear), ``beta = -ln e / sqrt(ln^2 e + pi^2)``. Exact only for the
  linear law without the force clamp; off by several per cent elsewhere (measured by
  ``restitution_of``: see the table in ``tests/coupler/dem/test_restitution.py``).
- ``"calibrated"`` (default) **[choice]**: ``coef`` is solved (bisection on the
  dimensionless impact, integrated with RK4 at 40 000 steps per contact) so that the law as
  run, with or without the clamp F_n >= 0, returns e to better than 1e-4.
"""
from __future__ import annotations

import math
from functools import lru_cache

from .._numba import jit
from .contact_theory import beta_from_restitution

LAW_HERTZ = 1
LAW_LINEAR = 2


@jit
def _accel(law, coef, clamp, x, u):
    if law == 1:
        sn = 1.5 * math.sqrt(x) if x > 0.0 else 0.0
        f = x ** 1.5 if x > 0.0 else 0.0
    else:
        sn = 1.0
        f = x
    f += coef * math.sqrt(sn) * u
    if clamp and f < 0.0:
        f = 0.0
    return -f


@jit
def restitution_of(law: int, coef: float, clamp: bool) -> float:
    """Restitution of one dimensionless impact (m* = K = 1, closing speed 1) for a damping
    ``coef``: integrate the overlap x(t) with RK4 until it returns to zero."""
    t_c = 3.2172 if law == 1 else math.pi
    h = t_c / 40000.0
    x, u = 0.0, 1.0
    for _ in range(4000000):
        k1x, k1u = u, _accel(law, coef, clamp, x, u)
        k2x, k2u = u + 0.5 * h * k1u, _accel(law, coef, clamp, x + 0.5 * h * k1x, u + 0.5 * h * k1u)
        k3x, k3u = u + 0.5 * h * k2u, _accel(law, coef, clamp, x + 0.5 * h * k2x, u + 0.5 * h * k2u)
        k4x, k4u = u + h * k3u, _accel(law, coef, clamp, x + h * k3x, u + h * k3u)
        xn = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        un = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u)
        if xn <= 0.0 and un < 0.0:
            return -un
        if un >= 0.0 and u < 0.0 and clamp and _accel(law, coef, clamp, xn, un) == 0.0:
            return 0.0  # came to rest inside the contact (overdamped)
        x, u = xn, un
    return 0.0


def tsuji_coefficient(law: int, e: float) -> float:
    """Closed-form damping coefficient (see module doc)."""
    beta = beta_from_restitution(e)
    return 2.0 * math.sqrt(5.0 / 6.0) * beta if law == LAW_HERTZ else 2.0 * beta


@lru_cache(maxsize=256)
def calibrated_coefficient(law: int, e: float, clamp: bool) -> float:
    """Damping coefficient for which ``restitution_of(law, coef, clamp) == e`` (to 1e-5)."""
    if e >= 1.0:
        return 0.0
    lo, hi = 0.0, max(1.0, 2.0 * tsuji_coefficient(law, e))
    while restitution_of(law, hi, clamp) > e:
        hi *= 2.0
        if hi > 1e6:
            raise ValueError(f"no damping gives restitution {e}")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if restitution_of(law, mid, clamp) > e:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-7 * hi:
            break
    return 0.5 * (lo + hi)


def damping_coefficient(law: int, e: float | None, model: str, clamp: bool) -> float:
    """``coef`` for restitution e under ``model`` ("calibrated" or "tsuji"); 0 for e None."""
    if e is None or e >= 1.0:
        return 0.0
    if model == "tsuji":
        return tsuji_coefficient(law, e)
    return calibrated_coefficient(law, round(float(e), 12), bool(clamp))
