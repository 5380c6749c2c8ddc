"""Scene validation: every problem is reported with its key path and reason."""
import numpy as np
import pytest

from coupler.scene import SceneError, apply_overrides, build_scene, builtin_scenes, load_scene
from helpers import scene_dict, sphere


def problems(raw) -> list[tuple[str, str]]:
    with pytest.raises(SceneError) as exc:
        build_scene(raw, source="t")
    return exc.value.problems


def only(raw) -> tuple[str, str]:
    found = problems(raw)
    assert len(found) == 1, found
    return found[0]


TWO = [sphere([-0.02, 0, 0]), sphere([0.02, 0, 0])]


@pytest.mark.parametrize("mutate, path, words", [
    (lambda r: r["spheres"][0].update(colour="red"), "spheres[0].colour", "unknown key"),
    (lambda r: r.update(numerics={"t_end": "soon"}), "numerics.t_end", "valid number"),
    (lambda r: r["spheres"][1].update(radius=-0.01), "spheres[1].radius", "greater than or equal to"),
    (lambda r: r["spheres"][1].update(radius=0.0), "spheres[1].radius", "greater than or equal to"),
    (lambda r: r["materials"]["granite"].update(E=0.0), "materials.granite.E", "greater than or equal to"),
    (lambda r: r["materials"]["granite"].update(E=-5.0), "materials.granite.E", "greater than or equal to"),
    (lambda r: r["materials"]["granite"].update(nu=0.5), "materials.granite.nu", "less than 0.5"),
    (lambda r: r["materials"]["granite"].update(nu=-1.0), "materials.granite.nu", "greater than -1"),
    (lambda r: r["materials"]["granite"].pop("E"), "materials.granite.E", "effect 'hertz' needs E"),
    (lambda r: r["spheres"][0].update(position=[0.99, 0, 0]), "spheres[0]", "not inside the domain"),
    (lambda r: r["spheres"][0].update(position=[0.0, 0, 0]), "spheres[0]", "overlaps spheres[1]"),
    (lambda r: r["spheres"][0].update(material="basalt"), "spheres[0].material", "unknown material 'basalt'"),
    (lambda r: r["spheres"][0].update(position=[0.0, 0.0]), "spheres[0].position", "expected 3 components"),
    (lambda r: r.update(effects=["hertz", "hurtz"]), "effects[1]", "unknown effect 'hurtz'"),
    (lambda r: r.update(effects=["hertz", "linear"]), "effects[0]", "conflicts with 'linear'"),
    (lambda r: r.update(effects=["damping"]), "effects[0]", "needs one of hertz, linear"),
    (lambda r: r.update(effects=["hertz", "walls"]), "walls", "needs plane walls"),
    (lambda r: r.update(walls=[{"point": [0, -0.5, 0], "normal": [0, 1, 0]}]), "walls", "no listed effect uses them"),
    (lambda r: r.update(dimension=4), "dimension", "input should be 2 or 3"),
    (lambda r: r["domain"].update(hi=[-2.0, 1.0, 1.0]), "domain.hi", "must exceed domain.lo"),
    (lambda r: r.update(numerics={"t_end": 1e-3, "beta_s": 0.9}), "numerics.beta_s", "less than or equal to 0.5"),
    (lambda r: r.update(numerics={"t_end": 1e-3, "dt": 1.0}), "numerics.dt", "exceeds t_end"),
    (lambda r: r.pop("numerics"), "numerics", "missing required key"),
    (lambda r: r["spheres"][0].update(omega=[0, 0, 5.0]), "spheres[0].omega", "needs the \"rotation\" effect"),
    (lambda r: r.update(effects=["hertz", "walls"], walls=[{"point": [0.0, 0, 0], "normal": [1, 0, 0]}]),
     "spheres[0]", "is behind wall 0"),
    (lambda r: r.update(effects=["hertz", "walls"], walls=[{"point": [0.02, 0, 0], "normal": [-1, 0, 0]}]),
     "spheres[1]", "is overlapping wall 0"),
    (lambda r: (r.update(effects=["hertz", "walls"], walls=[{"point": [-1.0, 0, 0], "normal": [1, 0, 0]}]),
                r["domain"].update(walls=True)), "walls", "are the same plane"),
])
def test_bad_scene_names_the_key(mutate, path, words):
    raw = scene_dict(spheres=TWO)
    mutate(raw)
    got_path, reason = only(raw)
    assert got_path == path
    assert words in reason


def test_all_problems_reported_at_once():
    raw = scene_dict(spheres=TWO, effects=["hertz", "nope"])
    raw["spheres"][0]["radius"] = -1.0
    raw["spheres"][1]["spin"] = 3
    paths = {p for p, _ in problems(raw)}
    assert {"spheres[0].radius", "spheres[1].spin", "effects[1]"} <= paths


def test_damping_needs_restitution_and_friction_needs_coefficient():
    raw = scene_dict(spheres=TWO, effects=["hertz", "damping", "tangential_friction"])
    found = dict(problems(raw))
    assert "effect 'damping' needs restitution" in found["materials.granite.restitution"]
    assert "effect 'tangential_friction' needs friction" in found["materials.granite.friction"]


def test_small_overlap_within_tolerance_is_accepted():
    r = 0.015
    raw = scene_dict(spheres=[sphere([-r + 1e-7, 0, 0]), sphere([r - 1e-7, 0, 0])])
    assert build_scene(raw).spheres.count == 2


def test_overrides_set_nested_keys_and_list_items():
    raw = scene_dict(spheres=TWO)
    out = apply_overrides(raw, ["numerics.t_end=0.5", "spheres.1.radius=0.01", "dem.integrator=predictor_corrector"])
    scene = build_scene(out)
    assert scene.numerics.t_end == 0.5
    assert scene.spheres.radius[1] == 0.01
    assert scene.dem.integrator == "predictor_corrector"
    assert raw["numerics"]["t_end"] == 1e-3  # the original is untouched


def test_override_errors_name_the_key():
    raw = scene_dict(spheres=TWO)
    with pytest.raises(SceneError) as exc:
        apply_overrides(raw, ["spheres.7.radius=1"])
    assert exc.value.problems[0][0] == "spheres.7"
    with pytest.raises(SceneError):
        apply_overrides(raw, ["no_equals_sign"])


def test_shipped_scenes_validate():
    names = builtin_scenes()
    assert {"collision", "pile", "pile_2d"} <= set(names)
    for name in names:
        load_scene(name)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(SceneError) as exc:
        load_scene(str(tmp_path / "missing.toml"))
    assert "no scene file" in str(exc.value)
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(SceneError) as exc:
        load_scene(str(bad))
    assert "not valid TOML" in str(exc.value)


def test_packs_lattice_and_random_are_non_overlapping_and_seeded():
    packs = [{"kind": "lattice", "material": "granite", "radius": 0.01, "lo": [-0.2, -0.2, -0.2], "hi": [0.0, 0.0, 0.0]},
             {"kind": "random", "material": "granite", "radius": 0.01, "radius_max": 0.02, "count": 200,
              "lo": [0.05, 0.05, 0.05], "hi": [0.6, 0.6, 0.6], "seed": 7}]
    s1 = build_scene(scene_dict(packs=packs)).spheres
    s2 = build_scene(scene_dict(packs=packs)).spheres
    assert s1.count == 1000 + 200  # 10 x 10 x 10 lattice sites of spacing 2 r in 0.2 m
    np.testing.assert_array_equal(s1.position, s2.position)
    d = np.linalg.norm(s1.position[:, None] - s1.position[None], axis=2) + np.eye(s1.count)
    assert (d >= (s1.radius[:, None] + s1.radius[None]) * (1 - 1e-9)).all()


def test_random_pack_that_cannot_fit_is_an_error():
    packs = [{"kind": "random", "material": "granite", "radius": 0.1, "count": 500, "lo": [0, 0, 0], "hi": [0.5, 0.5, 0.5]}]
    path, reason = only(scene_dict(packs=packs))
    assert path == "packs[0]" and "could place only" in reason


def test_2d_scene_vectors_and_omega():
    raw = scene_dict(dim=2, effects=["hertz", "rotation"], spheres=[sphere([0.0, 0.0], omega=3.0)])
    scene = build_scene(raw)
    assert scene.spheres.omega[0].tolist() == [0.0, 0.0, 3.0]
    assert scene.gravity.tolist() == [0.0, -9.81, 0.0]
    raw["spheres"][0]["omega"] = [1.0, 2.0]
    assert only(raw)[0] == "spheres[0].omega"


def test_fluid_lattice_is_packed_to_its_hydrostatic_density():
    """[choice] in coupler.scene.load: along gravity each layer is as thick as its density
    says (s rho0 / rho), the bottom face stays, and the start is then in SPH balance."""
    from sph.solver import FluidSolver
    scene = load_scene("hydrostatic_tank")
    fl = scene.fluid
    y = np.unique(np.round(fl.position[:, 1], 12))
    rho = np.array([fl.density[np.isclose(fl.position[:, 1], yy)].mean() for yy in y])
    gaps = np.diff(y)  # centre-to-centre: the mean of two layers' thicknesses
    thick = fl.spacing * fl.rho0 / rho
    np.testing.assert_allclose(gaps, 0.5 * (thick[1:] + thick[:-1]), rtol=1e-6)
    assert y[0] == pytest.approx(0.5 * thick[0], rel=2e-4)  # the bottom face at y = 0 (to 2nd order)
    assert gaps.min() < fl.spacing * (1 - 4e-3)  # packed at depth (0.5 % denser at 0.2 m)
    # in balance: the mean vertical acceleration in the bulk is below 0.75 % of g at every
    # depth (measured 0.11, 0.35, 0.58 %; a uniform lattice at the same densities falls
    # short by 0.9, 1.8, 2.7 % of g at 0.05, 0.10, 0.15 m)
    f = FluidSolver(scene)
    a = f.rates(f.x, f.v, f.rho).acc
    for d in (0.05, 0.10, 0.15):
        sel = (np.abs(f.x[:, 1] - (0.2 - d)) < 0.006) & (f.x[:, 0] > 0.05) & (f.x[:, 0] < 0.35)
        assert abs(a[sel, 1].mean()) < 0.0075 * 9.81


def test_packing_under_tilted_gravity_stays_inside_the_block():
    """Each column is packed toward where the line along gravity leaves the block."""
    for tilt, c_s in ((0.5, 14.0), (0.3, 3.0)):
        g = [float(9.81 * np.sin(tilt)), float(-9.81 * np.cos(tilt))]
        raw = scene_dict(dim=2, effects=["gravity", "sph", "wall_ghosts"], materials={},
                         domain={"lo": [0.0, 0.0], "hi": [0.4, 0.3], "walls": True},
                         fluid=[{"lo": [0.0, 0.0], "hi": [0.2, 0.2]}], sph={"spacing": 0.01, "c_s": c_s},
                         gravity={"vector": g})
        p = build_scene(raw).fluid.position
        assert p[:, 0].min() > 0.004 and p[:, 1].min() > 0.004 and p[:, 0].max() < 0.196, (tilt, c_s)


def test_pair_repulsion_distance_must_stay_below_2h():
    raw = scene_dict(dim=2, effects=["sph"], materials={}, domain={"lo": [-1.0, -1.0], "hi": [1.0, 1.0]},
                     fluid=[{"lo": [0.0, 0.0], "hi": [0.1, 0.1]}],
                     sph={"spacing": 0.01, "u_ref": 1.0, "pair_repulsion_distance": 0.05})
    key, why = only(raw)
    assert key == "sph.pair_repulsion_distance" and "2h = 0.03 m" in why
