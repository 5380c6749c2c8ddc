"""The LIGGGHTS input deck of a scene, rendered from the templates in ``templates/`` beside this module.

Every value is checked here, in Python, before it becomes a command (LIGGGHTS ends the
process on its own errors): :func:`problems` lists what the scene asks that LIGGGHTS cannot
do, with the scene key. Each rendered command carries the scene key it came from, for the
report when LIGGGHTS fails anyway.

Mapping of the project's physics onto LIGGGHTS 3.8:

- atom types = the scene's materials (1-based), plus one type for rigid walls (Young's
  modulus 1e30 Pa: compliance 1e-30, i.e. rigid to round-off);
- damping: LIGGGHTS' damper is ``2 sqrt(5/6) beta sqrt(S_n m*)`` with
  ``beta = -ln e'/sqrt(ln^2 e' + pi^2)``; the restitution e' handed to it is the one whose
  beta reproduces the native coefficient (``coef = 2 sqrt(5/6) beta``), so both backends
  run the same damper whatever ``dem.damping_model`` says; e' must lie in (0.05, 1];
- the clamp F_n >= 0 is ``limitForce on``; no ``tangential_friction`` effect is
  ``coefficientFriction 0`` with ``tangential_damping off``;
- the linear law is ``hooke/stiffness`` with k_t = 2/7 k_n and gamma per unit effective
  mass, which needs one effective mass per type pair (one radius per material, no walls);
- walls must be axis-aligned planes (LIGGGHTS ``primitive`` walls);
- 2D: ``dimension 2``, periodic thin z, ``fix enforce2d``; LIGGGHTS 3.8's ``fix
  nve/sphere`` gives disks 1/2 m r^2 (measured by spin-up, and so in its source; the
  project's notes had guessed 2/5), the native default;
- the box is shrink-wrapped with the domain as its minimum (``boundary m``), so no sphere
  is ever lost (a lost atom would break the id order); a periodic axis (``domain.periodic``)
  is ``boundary p`` with the domain's own faces: LIGGGHTS wraps a sphere that crosses one at
  its next re-neighbouring (``Domain::pbc``, its image flag counting the wraps), so between
  re-neighbourings a centre may lie up to skin/2 beyond a face; the backend wraps what it
  reads (:meth:`~coupler.dem.liggghts.backend.LiggghtsDEM.state`);
- the spheres (ids 1..N in scene order, type, diameter, density, position, velocity, spin)
  come from one data file read by ``read_data`` (:func:`write_data`): O(N) where one
  ``create_atoms`` plus one ``set atom`` per sphere was O(N^2) (``set atom i`` scans every
  atom). LIGGGHTS 3.8 computes the mass there as ``set density`` does (4/3 pi r^3 rho, in 2D
  pi r^2 rho per unit depth).
"""
from __future__ import annotations

import math
from pathlib import Path
from string import Template

import numpy as np

from ...scene import Scene
from ..native.kernels import P_C, P_DAMP, P_MU
from ..properties import law_code, pair_table, scene_masses
from ..restitution import LAW_HERTZ, LAW_LINEAR

TEMPLATES = Path(__file__).resolve().parent / "templates"  # package data (pyproject.toml: templates/*.in)
RIGID_E = 1.0e30
SQRT_5_6 = math.sqrt(5.0 / 6.0)


def template(name: str) -> Template:
    """A template of ``templates/`` (shipped in the package)."""
    return Template((TEMPLATES / name).read_text())


def _fmt(x: float) -> str:
    return repr(float(x))


def liggghts_restitution(coef: float) -> float:
    """The coefficientRestitution whose Tsuji beta gives the damper ``coef``; 1 for none."""
    if coef <= 0.0:
        return 1.0
    beta = coef / (2.0 * SQRT_5_6)
    if beta >= 1.0:
        return 0.0
    return math.exp(-math.pi * beta / math.sqrt(1.0 - beta * beta))


def _axis(normal: np.ndarray) -> int | None:
    nz = np.flatnonzero(np.abs(normal) > 1e-12)
    return int(nz[0]) if len(nz) == 1 else None


def problems(scene: Scene) -> list[tuple[str, str]]:
    """What in the scene LIGGGHTS 3.8 cannot run, as (key path, reason)."""
    out: list[tuple[str, str]] = []
    if scene.dem.integrator != "verlet":
        out.append(("dem.integrator", "LIGGGHTS integrates with velocity Verlet only (set \"verlet\")"))
    if scene.dimension == 2 and scene.dem.inertia_2d != "disk":
        out.append(("dem.inertia_2d", "LIGGGHTS 3.8 gives disks 1/2 m r^2 (fix nve/sphere in 2D): set \"disk\""))
    if scene.spheres.fixed.any():
        k = int(np.flatnonzero(scene.spheres.fixed)[0])
        out.append((f"{scene.spheres.labels[k]}.fixed", "fixed spheres are not supported on the liggghts backend"))
    if scene.plan.contact_law is None:
        out.append(("effects", "the liggghts backend needs a contact law (hertz or linear)"))
        return out
    if law_code(scene) == LAW_HERTZ:
        for mat in scene.materials:  # every material is an atom type with a poissonsRatio
            if mat.nu is not None and mat.nu < 0.0:
                out.append((f"materials.{mat.name}.nu", f"LIGGGHTS 3.8 needs 0 <= nu <= 0.5 (its poissonsRatio "
                                                        f"check; found {mat.nu:g}): use the native backend"))
    for k in range(scene.walls.count):
        if _axis(scene.walls.normal[k]) is None:
            out.append((f"walls[{k}].normal", "LIGGGHTS primitive walls must be axis-aligned planes"))
    out += sphere_problems(scene)
    props = pair_table(scene)
    m = len(scene.materials)
    for a in range(m):
        for b in range(m + 1):
            coef = props[a, b, P_DAMP]
            if coef > 0 and not 0.05 < liggghts_restitution(coef) <= 1.0:
                name = scene.materials[a].name
                out.append((f"materials.{name}.restitution",
                            f"this damping (coefficient {coef:.3g}) needs a LIGGGHTS restitution below 0.05; raise "
                            "restitution, or use dem.damping_model = \"tsuji\" / clamp_normal_force = false"))
                break
    if law_code(scene) == LAW_LINEAR:
        if scene.plan.has("damping") or scene.plan.has("tangential_friction"):
            mats = scene.spheres.material
            for a in np.unique(mats):
                if np.unique(scene.spheres.radius[mats == a]).size > 1:
                    out.append((f"materials.{scene.materials[a].name}",
                                "the linear law with damping on liggghts needs one radius per material"))
            if scene.walls.count and scene.plan.has("damping"):
                out.append(("walls", "the linear law with damping and walls is not representable on liggghts "
                                     "(one gamma per type pair cannot serve both pair and wall masses)"))
    return out


def box(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """LIGGGHTS' box (m): the domain grown by the largest radius (3D) on the axes that are
    not periodic (the periodic ones keep the domain's faces); in 2D the thin periodic z slab
    [-2 r_max, 2 r_max]. Shrink-wrapped, it never gets smaller."""
    dim = scene.dimension
    rmax = float(scene.spheres.radius.max())
    lo, hi = scene.lo.astype(float).copy(), scene.hi.astype(float).copy()
    grow = np.where(np.asarray(scene.periodic[:dim], dtype=bool), 0.0, rmax)  # a periodic axis: the domain itself
    lo[:dim] -= grow
    hi[:dim] += grow
    if dim == 2:
        lo[2], hi[2] = -2 * rmax, 2 * rmax
    return lo, hi


def boundary_style(scene: Scene) -> str:
    """LIGGGHTS' ``boundary`` per axis: ``p`` on the periodic axes (and z in 2D, the thin
    slab), ``m`` (shrink-wrapped with a minimum) elsewhere."""
    return " ".join("p" if (scene.periodic[k] or (k == 2 and scene.dimension == 2)) else "m" for k in range(3))


def _ntypes(scene: Scene) -> int:
    """Atom types: one per material, one more for rigid walls if any."""
    return len(scene.materials) + (1 if bool((scene.walls.material < 0).any()) else 0)


def sphere_problems(scene: Scene) -> list[tuple[str, str]]:
    """What in the spheres ``read_data`` would refuse or silently lose (it ends the process,
    or drops atoms outside the box): a non-finite position, velocity or spin, a radius or
    density that is not positive and finite, a centre outside :func:`box`. Vectorised: O(N)."""
    s = scene.spheres
    out: list[tuple[str, str]] = []
    if s.count == 0:
        out.append(("spheres", "the liggghts backend needs at least one sphere"))
        return out
    lo, hi = box(scene)
    periodic = np.array(scene.periodic, dtype=bool)  # [lo, hi) along a periodic axis
    dens = np.array([scene.materials[a].density for a in s.material], dtype=float)
    checks = [
        (~np.isfinite(s.position).all(axis=1) | ~np.isfinite(s.velocity).all(axis=1)
         | ~np.isfinite(s.omega).all(axis=1), "position, velocity and spin must be finite"),
        (~(np.isfinite(s.radius) & (s.radius > 0)), "the radius must be positive and finite"),
        (~(np.isfinite(dens) & (dens > 0)), "the density of its material must be positive and finite"),
        (~(((s.position > lo) | (periodic & (s.position >= lo))) & (s.position < hi)).all(axis=1),
         f"the centre must lie inside LIGGGHTS' box [{lo.tolist()}, {hi.tolist()}] (m)"),
    ]
    for bad, why in checks:
        idx = np.flatnonzero(bad)
        if len(idx):
            more = f" ({len(idx) - 1} more spheres alike)" if len(idx) > 1 else ""
            out.append((s.labels[int(idx[0])], why + more))
    return out


def data_path_for(log_path: Path) -> Path:
    """Where the data file goes: beside the LIGGGHTS log (``run.liggghts.log`` ->
    ``run.liggghts.data``), or in a new temporary directory when that path cannot be quoted
    in a LIGGGHTS command (it holds both quote characters or a control character)."""
    log_path = Path(log_path)
    path = log_path.with_suffix(".data") if log_path.suffix != ".data" else log_path.with_name(log_path.name + ".data")
    text = str(path)
    if ('"' in text and "'" in text) or any(ord(c) < 32 for c in text):
        import tempfile
        path = Path(tempfile.mkdtemp(prefix="liggghts-data-")) / "spheres.data"
    return path


def _quoted(path: Path) -> str:
    """A path as one LIGGGHTS argument (quoted: spaces, ``#`` and ``$`` are then literal)."""
    text = str(path)
    return f"'{text}'" if '"' in text else f'"{text}"'


def data_text(scene: Scene) -> str:
    """The data file of the scene's spheres (LIGGGHTS 3.8, ``atom_style granular``): the
    header (templates/data_header.in: counts and :func:`box`, m), then ``Atoms`` (id type
    diameter/m density/(kg/m^3) x y z /m) and ``Velocities`` (id vx vy vz /(m/s) omegax
    omegay omegaz /(rad/s)), ids 1..N in scene order, types = material + 1. Numbers are
    written as Python's repr (shortest text that reads back to the same double). O(N)."""
    s = scene.spheres
    lo, hi = box(scene)
    head = template("data_header.in").substitute(
        scene=scene.name, natoms=s.count, ntypes=_ntypes(scene), xlo=_fmt(lo[0]), xhi=_fmt(hi[0]),
        ylo=_fmt(lo[1]), yhi=_fmt(hi[1]), zlo=_fmt(lo[2]), zhi=_fmt(hi[2]))
    dens = [float(scene.materials[a].density) for a in s.material]
    types = (np.asarray(s.material, dtype=np.int64) + 1).tolist()
    diam = (2.0 * np.asarray(s.radius, dtype=float)).tolist()
    x = np.asarray(s.position, dtype=float).tolist()
    v = np.asarray(s.velocity, dtype=float).tolist()
    w = np.asarray(s.omega, dtype=float).tolist()
    atoms = "".join(f"{i + 1} {types[i]} {diam[i]!r} {dens[i]!r} {x[i][0]!r} {x[i][1]!r} {x[i][2]!r}\n"
                    for i in range(s.count))
    vels = "".join(f"{i + 1} {v[i][0]!r} {v[i][1]!r} {v[i][2]!r} {w[i][0]!r} {w[i][1]!r} {w[i][2]!r}\n"
                   for i in range(s.count))
    return f"{head.rstrip()}\n\nAtoms\n\n{atoms}\nVelocities\n\n{vels}"


def write_data(scene: Scene, path: Path) -> None:
    """Write :func:`data_text` to ``path`` (its directory created); call :func:`problems`
    first (the values are validated there, before LIGGGHTS reads them)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(data_text(scene))


def _matrix(values: np.ndarray) -> str:
    return " ".join(_fmt(v) for v in values.ravel())


def commands(scene: Scene, dt: float, data_path: Path) -> list[tuple[str, str]]:
    """The deck as (command, scene key) pairs, reading the spheres from ``data_path`` (see
    :func:`write_data`, which must have written it before the deck is sent); call
    :func:`problems` first."""
    dim = scene.dimension
    s = scene.spheres
    mats = scene.materials
    m = len(mats)
    rigid = bool((scene.walls.material < 0).any())
    ntypes = _ntypes(scene)
    skin = scene.dem.skin if scene.dem.skin is not None else 0.3 * float(s.radius.mean())
    cmds: list[tuple[str, str]] = []

    def add(block: str, key: str) -> None:
        for line in block.splitlines():
            line = line.strip()
            if line and not line.startswith("#"):
                cmds.append((line, key))

    add(template("box.in").substitute(dimension=dim, boundary=boundary_style(scene),
                                      data=_quoted(data_path), skin=_fmt(skin)), "domain")
    cmds = [(c, "spheres" if c.startswith("read_data") else k) for c, k in cmds]  # the data file holds them
    E = [mat.E for mat in mats if mat.E is not None]
    flags = []
    if law_code(scene) == LAW_HERTZ:
        if max(E) > 1e9 or rigid:
            flags.append("hard_particles yes")
        if min(E) < 5e6:
            flags.append("soft_particles yes")
    add("\n".join(flags), "materials")

    props = pair_table(scene)
    idx = list(range(m)) + ([m] if rigid else [])  # type t+1 -> table index
    pair = np.array([[props[a, b] if a < m else props[b, a] for b in idx] for a in idx])
    friction = pair[:, :, P_MU] if scene.plan.has("tangential_friction") else np.zeros((ntypes, ntypes))
    tdamp = "on" if scene.plan.has("damping") and scene.plan.has("tangential_friction") else "off"
    limit = "on" if scene.dem.clamp_normal_force else "off"
    if law_code(scene) == LAW_HERTZ:
        model = "hertz"
        youngs = [mat.E for mat in mats] + ([RIGID_E] if rigid else [])
        poisson = [mat.nu for mat in mats] + ([0.25] if rigid else [])
        rest = np.vectorize(liggghts_restitution)(pair[:, :, P_DAMP]) if scene.plan.has("damping") \
            else np.ones((ntypes, ntypes))
        add(template("pair_hertz.in").substitute(
            youngs=" ".join(_fmt(e) for e in youngs), poisson=" ".join(_fmt(v) for v in poisson), ntypes=ntypes,
            restitution=_matrix(rest), friction=_matrix(friction), tangential_damping=tdamp, limit_force=limit),
            "materials")
    else:
        model = "hooke/stiffness"
        kn = pair[:, :, P_C]
        mass = scene_masses(scene)
        mstar = np.ones((ntypes, ntypes))
        for a in range(m):
            for b in range(m):
                ma = mass[s.material == a]
                mb = mass[s.material == b]
                if len(ma) and len(mb):
                    mstar[a, b] = ma[0] * mb[0] / (ma[0] + mb[0])
        coef = pair[:, :, P_DAMP] if scene.plan.has("damping") else np.zeros((ntypes, ntypes))
        gamman = coef * np.sqrt(kn / mstar)
        gammat = coef * np.sqrt(2.0 / 7.0 * kn / mstar)
        add(template("pair_hooke.in").substitute(
            ntypes=ntypes, kn=_matrix(kn), kt=_matrix(2.0 / 7.0 * kn), gamman=_matrix(gamman), gammat=_matrix(gammat),
            friction=_matrix(friction), tangential_damping=tdamp, limit_force=limit), "materials")

    wall_t = template("wall.in")
    for k in range(scene.walls.count):
        axis = _axis(scene.walls.normal[k])
        wtype = (m + 1) if scene.walls.material[k] < 0 else int(scene.walls.material[k]) + 1
        add(wall_t.substitute(index=k, model=model, tangential_damping=tdamp, limit_force=limit, type=wtype,
                              plane="xyz"[axis] + "plane", position=_fmt(scene.walls.point[k, axis])), f"walls[{k}]")

    g = scene.gravity
    gn = float(np.linalg.norm(g))
    gravity = ""
    if scene.plan.has("gravity") and gn > 0:
        gravity = f"fix gravity all gravity {_fmt(gn)} vector {_fmt(g[0] / gn)} {_fmt(g[1] / gn)} {_fmt(g[2] / gn)}"
    integrator = "nve/sphere" if scene.plan.has("rotation") else "nve"
    add(template("run.in").substitute(gravity=gravity, integrator=integrator,
                                      enforce2d="fix planar all enforce2d" if dim == 2 else "", dt=_fmt(dt)),
        "numerics")
    return cmds
