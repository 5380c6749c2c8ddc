"""Closed forms of normal contact (SPEC section 2), in plain Python/NumPy.

Effective quantities of a pair i, j (a wall is a sphere of infinite radius and mass):
``m* = m_i m_j / (m_i + m_j)``, ``R* = r_i r_j / (r_i + r_j)``,
``E* = 1 / (sigma_i + sigma_j)`` with ``sigma_k = (1 - nu_k^2) / E_k`` (sigma = 0: rigid).

Hertz (P12-P14): ``F = K delta^1.5``, ``K = 4/3 E* sqrt(R*)``. Undamped impact at closing
speed v: ``delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)``,
``t_contact = 2.868266 (m*^2 / (R* E*^2 v))^(1/5)``, ``F_max = K delta_max^1.5``.

Linear (P11): ``F = c delta``; undamped contact lasts ``pi sqrt(m*/c)``,
``delta_max = v sqrt(m*/c)``.

Damping from restitution e: linear ``d_v = 2 zeta sqrt(m* c)``,
``zeta = -ln e / sqrt(pi^2 + ln^2 e)`` (exact for the unclamped linear law); Hertz, the
LIGGGHTS/Tsuji form ``d_v = 2 sqrt(5/6) beta sqrt(S_n m*)``, ``S_n = 2 E* sqrt(R* delta)``,
``beta = -ln e / sqrt(ln^2 e + pi^2)``.
"""
from __future__ import annotations

import math

HERTZ_TIME_CONSTANT = 2.868266


def sigma(E: float | None, nu: float | None) -> float:
    """Compliance (1 - nu^2)/E (1/Pa); 0 for a rigid body (E None)."""
    if E is None:
        return 0.0
    return (1.0 - nu * nu) / E


def effective_modulus(E_i: float, nu_i: float, E_j: float | None = None, nu_j: float | None = None) -> float:
    """E* = 1/(sigma_i + sigma_j) (Pa); E_j None means a rigid partner."""
    return 1.0 / (sigma(E_i, nu_i) + sigma(E_j, nu_j))


def effective_shear_modulus(E_i: float, nu_i: float, E_j: float | None = None, nu_j: float | None = None) -> float:
    """G* = 1/(2(2-nu_i)(1+nu_i)/E_i + 2(2-nu_j)(1+nu_j)/E_j) (Pa), as in Mindlin and LIGGGHTS."""
    s = 2.0 * (2.0 - nu_i) * (1.0 + nu_i) / E_i
    if E_j is not None:
        s += 2.0 * (2.0 - nu_j) * (1.0 + nu_j) / E_j
    return 1.0 / s


def reduced(a: float, b: float | None) -> float:
    """a b / (a + b); b None (infinite) gives a."""
    if b is None or math.isinf(b):
        return a
    return a * b / (a + b)


def hertz_K(E_star: float, R_star: float) -> float:
    """Hertz stiffness K = 4/3 E* sqrt(R*) (N/m^1.5)."""
    return 4.0 / 3.0 * E_star * math.sqrt(R_star)


def hertz_delta_max(m_star: float, R_star: float, E_star: float, v: float) -> float:
    """Largest overlap (m) of an undamped Hertz impact at closing speed v (m/s)."""
    return (15.0 * m_star * v * v / (16.0 * E_star * math.sqrt(R_star))) ** 0.4


def hertz_contact_time(m_star: float, R_star: float, E_star: float, v: float) -> float:
    """Duration (s) of an undamped Hertz impact at closing speed v (m/s)."""
    return HERTZ_TIME_CONSTANT * (m_star * m_star / (R_star * E_star * E_star * v)) ** 0.2


def hertz_force_max(m_star: float, R_star: float, E_star: float, v: float) -> float:
    """Peak force (N) of an undamped Hertz impact."""
    return hertz_K(E_star, R_star) * hertz_delta_max(m_star, R_star, E_star, v) ** 1.5


def linear_contact_time(m_star: float, c: float) -> float:
    """Duration (s) of an undamped linear contact, pi sqrt(m*/c)."""
    return math.pi * math.sqrt(m_star / c)


def beta_from_restitution(e: float) -> float:
    """beta = -ln e / sqrt(ln^2 e + pi^2) (>= 0): the damping ratio zeta of the linear law
    that gives restitution e, and the Tsuji/LIGGGHTS Hertz damping factor."""
    if e >= 1.0:
        return 0.0
    le = math.log(e)
    return -le / math.sqrt(le * le + math.pi * math.pi)
