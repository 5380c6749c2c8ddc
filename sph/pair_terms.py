"""The SPH pair terms, written once: every pair loop calls these (compiled, inlined).

Callers: the fluid pair sums (:mod:`sph.kernels`: fluid-fluid and fluid-wall-ghost pairs)
and the fluid-sphere kernel of the coupler (``coupler.coupling.kernels``: fluid-ghost
pairs of ghost modes A and B), so a new pair term is added here and both see it
(``docs/architecture.md`` lists the steps).

For a pair a, b at ``r_ab = x_a - x_b`` (m), ``r2 = |r_ab|^2``, ``w = u_ab . r_ab`` (m^2/s),
with ``P_a = p_a / rho_a^2`` (the per-particle factor, m^5/(kg s^2)):

- kernel gradient (SPEC P1): ``grad_a W_ab = F r_ab``, ``F = (dW/dr)/r = cg exp(-q^2)``
  (1/m^(d+2)), exp(-q^2) read from the table of :mod:`sph.kernel`;
- Monaghan artificial viscosity (SPEC P3), for ``w < 0`` (approaching):
  ``Pi_ab = (-alpha c_s mu + beta mu^2) / rho_ab``, ``mu = h w / (r2 + 0.01 h^2)``, rho_ab the
  mean density; written as ``wn (av_b wn - av_a r2e) / (r2e^2 rho_ab)`` with
  ``wn = min(w, 0)``, ``r2e = r2 + eps``, ``av_a = alpha c_s h``, ``av_b = beta h^2``,
  ``eps = 0.01 h^2``: one division and no branch (measured 1.4x faster in the pair loop);
- momentum (SPEC P3): ``du_a/dt = -sum_b m_b C r_ab`` with ``C = F (P_a + P_b + Pi_ab)``;
- continuity (SPEC P2): ``drho_a/dt = rho_a sum_b (m_b / rho_b) V`` with ``V = w F``;
- laminar viscosity (SPEC section 6, ``laminar_viscosity``), Lo & Shao (2002), the Morris
  (1997) operator for a constant nu: ``du_a/dt += sum_b m_b K u_ab`` with
  ``K = 4 nu F r2 / ((rho_a + rho_b)(r2 + eps))`` (K < 0: it slows a relative to b; b gets
  ``-m_a K u_ab``, so momentum is conserved pair by pair). **[choice]** Lo & Shao's form:
  equal to Morris's ``(mu_a + mu_b)/(rho_a rho_b)`` with mu = rho nu up to
  ``(rho_a - rho_b)^2 / (rho_a + rho_b)^2`` (1e-4 at 1 % density variation), and its one
  division shares the mean density the AV already uses;
- density diffusion (SPEC section 6, ``density_diffusion``), delta-SPH: ``drho_a/dt +=
  sum_b (m_b / rho_b) D`` with ``D = dd (rt_a - rt_b) F r2 / (r2 + eps)``, ``dd = 2 delta h c_s``,
  rt the *dynamic* density (the density less its hydrostatic part, Fourtakas et al. 2019:
  see ``sph.kernels.dynamic_density``), so a fluid at rest under gravity does not diffuse; b
  gets ``(m_a / rho_a) (-D)``;
- the quartic MLJ law (SPEC section 3): ``k (gap / width)^4`` (N; N/m in 2D): the sphere
  law (gap = delta_w0 - delta_w, width = delta_w0 + r_s), the plane wall (r_s -> infinity:
  width = d0) and the near-coincident fluid pair repulsion (gap = d0 - r, width = d0).

Each function is ``inline="always"``: it is compiled inside its caller, with the caller's
floating-point flags (the fluid pair loop's contractions), so sharing it costs nothing
(measured: the dam break and the pair loop's timing bitwise and speed unchanged,
``docs/architecture.md``).
"""
from __future__ import annotations

from ._numba import jit_inline
from .kernel import TABLE_SCALE

#: the AV's softening of r^2 in mu, in units of h^2 (SPEC P3)
AV_EPS = 0.01


def table_scale(h: float) -> float:
    """Table entries per unit of r^2 (1/m^2): the ``scale`` argument of :func:`grad_factor`."""
    return TABLE_SCALE / (h * h)


def av_factors(alpha: float, beta: float, c_s: float, h: float, on: bool) -> tuple[float, float, float]:
    """(av_a, av_b, eps) of :func:`pair_coefficients` for the AV constants (SPEC P3);
    (0, 0, eps) when the effect is off, so Pi_ab = 0."""
    if not on:
        return 0.0, 0.0, AV_EPS * (h * h)
    return alpha * c_s * h, beta * (h * h), AV_EPS * (h * h)


@jit_inline
def grad_factor(r2, scale, cg, table):
    """F = (dW/dr)/r (1/m^(d+2)) at squared distance r2 < 4 h^2 (m^2): ``cg exp(-r2/h^2)``
    with exp read from ``table`` by linear interpolation (``scale`` = :func:`table_scale`)."""
    t = r2 * scale
    k = int(t)
    f = t - k
    return cg * (table[k] + f * (table[k + 1] - table[k]))


@jit_inline
def pair_coefficients(r2, w, gw, pr_a, pr_b, rho_a, rho_b, av_a, av_b, eps):
    """(C, V) of the module doc for a pair within 2h, given F = ``gw``: the momentum
    coefficient ``C = F (P_a + P_b + Pi_ab)`` (a's acceleration is ``-m_b C r_ab``, b's
    ``+m_a C r_ab``) and the continuity term ``V = w F`` (a's density rate gains
    ``rho_a (m_b / rho_b) V``, b's ``rho_b (m_a / rho_a) V``). ``pr_a, pr_b``: p / rho^2;
    ``av_a, av_b, eps``: :func:`av_factors`."""
    wn = min(w, 0.0)  # u_ab . r_ab < 0: approaching
    r2e = r2 + eps
    pi_ab = wn * (av_b * wn - av_a * r2e) / (r2e * r2e * (0.5 * (rho_a + rho_b)))
    return gw * (pr_a + pr_b + pi_ab), w * gw


def viscous_factor(nu: float, on: bool) -> float:
    """``nu4 = 4 nu`` (m^2/s) of :func:`viscous_coefficient`; 0 when the effect is off."""
    return 4.0 * nu if on else 0.0


def diffusion_factor(delta: float, h: float, c_s: float, on: bool) -> float:
    """``dd = 2 delta h c_s`` (m^2/s) of :func:`diffusion_term`; 0 when the effect is off."""
    return 2.0 * delta * h * c_s if on else 0.0


@jit_inline
def viscous_coefficient(r2, gw, rho_a, rho_b, nu4, eps):
    """K of the laminar viscosity (module doc), 1/(kg s) per unit m_b (times m_b u_ab: m/s^2)."""
    return nu4 * gw * r2 / ((rho_a + rho_b) * (r2 + eps))


@jit_inline
def diffusion_term(r2, gw, rt_a, rt_b, dd, eps):
    """D of the density diffusion (module doc): kg/m^3/s per unit of m_b / rho_b (m^d)."""
    return dd * (rt_a - rt_b) * gw * r2 / (r2 + eps)


@jit_inline
def mlj_law(k, gap, width):
    """The quartic repulsion ``k (gap / width)^4`` (N; N/m in 2D) for gap >= 0."""
    u = gap / width
    return k * u * u * u * u
