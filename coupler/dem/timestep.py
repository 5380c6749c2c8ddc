"""DEM step size: (P10) plus the contact-duration bound, and the guard against unresolved contacts.

(P10): ``dt = beta_s min(r_min / u_max, sqrt(r_min / a_max))``. For stiff contacts that is
not enough **[choice]**: the step must also resolve the shortest contact expected, the
undamped contact at the fastest expected closing speed v, with ``steps_per_contact``
steps (default 50; Hertz: ``t_c = 2.868 (m*^2/(R* E*^2 v))^(1/5)``, linear:
``pi sqrt(m*/c)``). A step that leaves fewer than ``min_steps_per_contact`` (default 20,
the SPEC's bound) is reduced, refused or (studies only) run with a warning, as the scene's
``numerics.unresolved`` says; never silently.

The expected closing speed is ``numerics.max_closing_speed`` if given, else
``2 max|v_0| + sqrt(2 |g| H)`` (H the domain's extent along g; the gravity term only with the
``gravity`` effect), at least 1 mm/s. The runner also checks the closing speeds actually
met in contacts (:func:`check_observed`).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..scene import Scene
from .contact_theory import hertz_contact_time, linear_contact_time
from .native.kernels import LAW_HERTZ, LAW_LINEAR, P_C, P_ESTAR

MIN_CLOSING_SPEED = 1e-3  # m/s


class UnresolvedContactError(ValueError):
    """The step cannot resolve a contact and the scene asked to refuse it."""


class UnresolvedContactWarning(UserWarning):
    """A step that under-resolves contacts runs because the scene asked for it."""


@dataclass(frozen=True)
class StepChoice:
    """The step (s) and why: the shortest contact duration t_contact (s) at closing speed
    v_close (m/s), the steps it spans, and a message when the step was reduced or warned."""

    dt: float
    t_contact: float
    v_close: float
    steps_per_contact: float
    source: str
    message: str = ""


def expected_closing_speed(scene: Scene) -> float:
    """Fastest closing speed to resolve (m/s); see module doc."""
    if scene.numerics.max_closing_speed is not None:
        return float(scene.numerics.max_closing_speed)
    v = scene.spheres.velocity
    vmax = float(np.sqrt((v ** 2).sum(axis=1)).max()) if len(v) else 0.0
    speed = 2.0 * vmax
    if scene.plan.has("gravity"):
        g = np.asarray(scene.gravity)
        gn = float(np.linalg.norm(g))
        if gn > 0:
            extent = float(np.abs((scene.hi - scene.lo) @ (g / gn)))
            speed += math.sqrt(2.0 * gn * extent)
    return max(speed, MIN_CLOSING_SPEED)


def shortest_contact_time(law: int, props: np.ndarray, mat: np.ndarray, radius: np.ndarray, mass: np.ndarray,
                          fixed: np.ndarray, wall_mat: np.ndarray, v: float) -> float:
    """Shortest undamped contact duration (s) over the sphere classes (material, radius, mass)
    meeting each other and the walls, at closing speed v. inf without a contact law."""
    if law not in (LAW_HERTZ, LAW_LINEAR) or len(radius) == 0:
        return math.inf
    classes = np.unique(np.stack([mat.astype(float), radius, mass, fixed.astype(float)], axis=1), axis=0)
    if len(classes) > 40:  # many radii: a bound from the extremes of each material
        rows = []
        for m in np.unique(mat):
            sel = mat == m
            rows.append([m, radius[sel].min(), mass[sel].min(), 0.0])
        classes = np.array(rows)
    t_min = math.inf

    def one(a, b, R_star, m_star):
        if law == LAW_HERTZ:
            return hertz_contact_time(m_star, R_star, props[a, b, P_ESTAR], v)
        return linear_contact_time(m_star, props[a, b, P_C])

    for p, (ma, ra, ka, fa) in enumerate(classes):
        a = int(ma)
        for q in range(p, len(classes)):
            mb, rb, kb, fb = classes[q]
            if fa and fb:
                continue
            m_star = kb if fa else ka if fb else ka * kb / (ka + kb)
            t_min = min(t_min, one(a, int(mb), ra * rb / (ra + rb), m_star))
        if not fa:
            for b in np.unique(wall_mat):
                t_min = min(t_min, one(a, int(b), ra, ka))
    return t_min


def p10_step(beta_s: float, r_min: float, u_max: float, a_max: float) -> float:
    """(P10) ``beta_s min(r_min/u_max, sqrt(r_min/a_max))``; inf where both speeds vanish."""
    a = r_min / u_max if u_max > 0 else math.inf
    b = math.sqrt(r_min / a_max) if a_max > 0 else math.inf
    return beta_s * min(a, b)


def resolve(dt: float, t_contact: float, v_close: float, scene: Scene, source: str) -> StepChoice:
    """Apply the scene's policy to a step dt against contacts of duration t_contact."""
    n = scene.numerics
    steps = t_contact / dt
    if steps >= n.min_steps_per_contact:
        return StepChoice(dt, t_contact, v_close, steps, source)
    what = (f"dt = {dt:.4g} s resolves a contact of {t_contact:.4g} s (closing speed {v_close:.3g} m/s) "
            f"with only {steps:.1f} steps; at least {n.min_steps_per_contact:g} are needed")
    if n.unresolved == "refuse":
        if source == "fixed":
            raise UnresolvedContactError("numerics.dt: " + what + ". Lower numerics.dt, leave it out for automatic "
                                         "control, or set numerics.unresolved = \"reduce\".")
        raise UnresolvedContactError("numerics.max_closing_speed: " + what + ". Set numerics.max_closing_speed to "
                                     "the fastest closing speed expected, or numerics.unresolved = \"reduce\".")
    if n.unresolved == "warn":
        msg = what + " (running anyway: numerics.unresolved = \"warn\")"
        warnings.warn(msg, UnresolvedContactWarning, stacklevel=2)
        return StepChoice(dt, t_contact, v_close, steps, source, msg)
    new = t_contact / n.steps_per_contact
    return StepChoice(new, t_contact, v_close, n.steps_per_contact, "reduced",
                      what + f"; reduced to {new:.4g} s")


def _contact_time(scene: Scene, v: float) -> float:
    from .properties import law_code, pair_table, scene_masses, wall_material_index
    s = scene.spheres
    return shortest_contact_time(law_code(scene), pair_table(scene), s.material, s.radius, scene_masses(scene),
                                 s.fixed, wall_material_index(scene), v)


def choose_step(scene: Scene) -> StepChoice:
    """The DEM step for a scene (see module doc)."""
    s = scene.spheres
    v_close = expected_closing_speed(scene)
    t_c = _contact_time(scene, v_close)
    if scene.numerics.dt is not None:
        return resolve(float(scene.numerics.dt), t_c, v_close, scene, "fixed")
    r_min = float(s.radius.min()) if s.count else 1.0
    u_max = float(np.sqrt((s.velocity ** 2).sum(axis=1)).max()) if s.count else 0.0
    a_max = float(np.linalg.norm(scene.gravity)) if scene.plan.has("gravity") else 0.0
    dt = min(p10_step(scene.numerics.beta_s, r_min, u_max, a_max), t_c / scene.numerics.steps_per_contact,
             scene.numerics.t_end / 10.0)
    return StepChoice(dt, t_c, v_close, t_c / dt, "auto")


def check_observed(choice: StepChoice, observed_speed: float, scene: Scene) -> StepChoice:
    """Re-check the step against the fastest closing speed met so far; may reduce or refuse."""
    if observed_speed <= choice.v_close:
        return choice
    v = observed_speed * 1.2
    new = resolve(choice.dt, _contact_time(scene, v), v, scene, choice.source)
    if new is not choice and new.message:
        new = StepChoice(new.dt, new.t_contact, new.v_close, new.steps_per_contact, new.source,
                         f"a contact closed at {observed_speed:.3g} m/s, faster than the {choice.v_close:.3g} m/s "
                         f"the step was chosen for; the output interval just run was under-resolved. " + new.message)
    return new
