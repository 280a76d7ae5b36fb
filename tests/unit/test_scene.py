"""Scene checking: every key typed and ranged, one-line errors naming the key."""

import math

import pytest

from wcmps import scene as scene_module
from wcmps.errors import SceneError
from validation.dam_break import SCENE_FILE

BASE = {
    "scene": {"name": "t"},
    "geometry": {"width": 0.15, "height": 0.3},
    "block": [{"x": [0.0, 0.15], "y": [0.0, 0.1]}],
    "material": {"density": 950.0, "rheology": "newtonian", "viscosity": 0.1},
    "numerics": {"l0": 0.002, "end_time": 1.0, "output_interval": 0.05},
}


def with_changes(path, value):
    import copy
    raw = copy.deepcopy(BASE)
    target = raw
    *parents, last = path
    for key in parents:
        target = target.setdefault(key, {}) if not isinstance(key, int) else target[key]
    if value is None:
        del target[last]
    else:
        target[last] = value
    return raw


def error_of(raw):
    with pytest.raises(SceneError) as info:
        scene_module.from_dict(raw)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_base_scene_loads_with_defaults():
    scene = scene_module.from_dict(BASE)
    assert scene.numerics.re_over_l0 == 3.1
    assert scene.numerics.re == pytest.approx(0.0062)
    assert scene.geometry.walls == ("left", "right", "bottom")
    assert scene.numerics.sound_speed == pytest.approx(10 * (2 * 9.81 * 0.1) ** 0.5)


def test_shipped_dam_break_scene_loads():
    scene = scene_module.load(SCENE_FILE)
    assert scene.name == "dam_break"


@pytest.mark.parametrize("path, value, words", [
    (("numerics", "l00"), 1.0, ["numerics.l00", "valid keys", "l0"]),
    (("numerics", "l0"), -0.002, ["numerics.l0", "(0, inf)"]),
    (("numerics", "l0"), None, ["numerics.l0 is missing"]),
    (("numerics", "beta"), 1.2, ["numerics.beta", "[0.8, 0.99]"]),
    (("numerics", "cfl"), 0.0, ["numerics.cfl", "(0, 1]"]),
    (("numerics", "sound_speed"), "fast", ["numerics.sound_speed", "auto"]),
    (("numerics", "end_time"), "1", ["numerics.end_time", "number"]),
    (("material", "rheology"), "honey", ["material.rheology", "'newtonian'"]),
    (("material", "viscosity"), None, ["material.viscosity is missing"]),
    (("material", "viscosityy"), 1.0, ["material.viscosityy", "valid keys"]),
    (("geometry", "walls"), ["left", "roof"], ["geometry.walls", "'roof'"]),
    (("geometry", "orifice"), {"center": 0.075, "width": 0.2}, ["geometry.orifice.width", "0.146"]),
    (("geometry", "orifice"), {"center": 0.14, "width": 0.04}, ["geometry.orifice", "center must be in [0.02, 0.13]"]),
    (("geometry", "orifice"), {"center": 0.075, "width": 0.04, "wall": "top"}, ["geometry.orifice.wall"]),
    (("block", 0, "x"), [0.0, 0.2], ["block[0].x", "leaves the container"]),
    (("block", 0, "y"), [0.1, 0.0], ["block[0].y", "increasing"]),
    (("surprise",), {}, ["[surprise]", "valid tables"]),
    (("numerics", "front_back_friction"), "implicit_drag",
     ["numerics.front_back_friction", "viscosity_treatment = \"implicit\"", "split_step"]),
    (("numerics", "front_back_drag_cap"), 0.5, ["numerics.front_back_drag_cap", "[1, 1e+08]"]),
])
def test_errors_name_the_key_and_range(path, value, words):
    message = error_of(with_changes(path, value))
    for word in words:
        assert word in message, message


def test_implicit_front_back_drag_needs_the_eq18_solve():
    """The drag sits on the diagonal of the implicit Eq. 18 solve: the stress form has none."""
    raw = with_changes(("numerics", "front_back_friction"), "implicit_drag")
    raw["numerics"].update(viscosity_treatment="implicit", viscous_form="stress")
    assert "viscous_form = \"laplacian\"" in error_of(raw)
    raw["numerics"]["viscous_form"] = "laplacian"
    assert scene_module.from_dict(raw).numerics.front_back_friction == "implicit_drag"


def test_viscous_substeps_need_the_implicit_solve_and_the_front_back_drag():
    """numerics.viscous_substeps > 1 holds the implicit solve's acceleration between solves: an
    explicit viscous step has nothing to hold, and the front/back split step would need p_mech
    on the steps between solves; a plain 2-D scene has no front/back friction to mind."""
    raw = with_changes(("numerics", "viscous_substeps"), 4)
    assert "viscosity_treatment = \"implicit\"" in error_of(raw)
    raw["numerics"]["viscosity_treatment"] = "implicit"
    assert scene_module.from_dict(raw).numerics.viscous_substeps == 4
    raw["geometry"]["front_back_walls"] = {"depth": 0.04, "friction_angle": 0.17}
    message = error_of(raw)
    assert "front_back_friction = \"implicit_drag\"" in message and "set it to 1" in message
    raw["numerics"]["front_back_friction"] = "implicit_drag"
    assert scene_module.from_dict(raw).numerics.viscous_substeps == 4
    assert "numerics.viscous_substeps" in error_of(with_changes(("numerics", "viscous_substeps"), 0))


def test_output_interval_longer_than_run_is_refused():
    message = error_of(with_changes(("numerics", "output_interval"), 2.0))
    assert "numerics.output_interval" in message


def test_spacing_too_coarse_for_the_container_is_refused():
    message = error_of(with_changes(("numerics", "l0"), 0.05))
    assert "4 l0" in message


def test_invalid_toml_is_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[scene\nname = 1")
    with pytest.raises(SceneError) as info:
        scene_module.load(path)
    assert "not valid TOML" in str(info.value)


def test_with_numerics_rechecks():
    scene = scene_module.from_dict(BASE)
    assert scene.with_numerics(cfl=0.5).numerics.cfl == 0.5
    with pytest.raises(SceneError):
        scene.with_numerics(cfl=5.0)


# ------------------------------------------------------------------ wall conditions, front/back walls

def test_walls_default_to_no_slip_and_a_plain_slice():
    geometry = scene_module.from_dict(BASE).geometry
    assert {side: geometry.condition(side).condition for side in geometry.walls} == \
        {"left": "no_slip", "right": "no_slip", "bottom": "no_slip"}
    assert geometry.front_back is None


def test_a_sides_own_condition_overrides_all():
    raw = with_changes(("geometry", "wall_conditions"),
                       {"all": {"condition": "coulomb", "friction_angle": 0.17}, "bottom": "free_slip"})
    raw["geometry"]["front_back_walls"] = {"depth": 0.04, "friction_angle": 0.2}
    geometry = scene_module.from_dict(raw).geometry
    assert geometry.condition("left") == scene_module.WallCondition("coulomb", 0.17)
    assert geometry.condition("bottom") == scene_module.WallCondition("free_slip", 0.0)
    assert geometry.front_back == scene_module.FrontBackWalls(depth=0.04, friction_angle=0.2)


def test_the_front_back_normal_stress_ratio_scales_their_friction():
    """sigma_n = K p_mech: the friction coefficient 2 tan(delta) K / (rho0 T) is linear in K,
    and K = 1 (the pressure) unless the scene states another."""
    from wcmps.solver import Constants
    raw = with_changes(("geometry", "front_back_walls"), {"depth": 0.04, "friction_angle": 0.17})
    plain = Constants.from_scene(scene_module.from_dict(raw))
    raw["geometry"]["front_back_walls"]["normal_stress_ratio"] = 0.5
    halved = Constants.from_scene(scene_module.from_dict(raw))
    density = BASE["material"]["density"]
    assert plain.front_back_coefficient == pytest.approx(2 * math.tan(0.17) / (density * 0.04), rel=1e-12)
    assert halved.front_back_coefficient == pytest.approx(0.5 * plain.front_back_coefficient, rel=1e-12)


@pytest.mark.parametrize("conditions, front_back, words", [
    ({"top": "no_slip"}, None, "geometry.wall_conditions.top is not a solid wall"),
    ({"all": "sticky"}, None, "geometry.wall_conditions.all.condition = 'sticky' must be one of"),
    ({"left": "coulomb"}, None, "geometry.wall_conditions.left.friction_angle is missing"),
    ({"left": {"condition": "free_slip", "friction_angle": 0.1}}, None, "has no friction"),
    ({"left": {"condition": "coulomb", "friction_angle": -0.1}}, None, "friction_angle = -0.1 is out of range"),
    ({"left": 3}, None, "geometry.wall_conditions.left = 3 must be one of"),
    ({}, {"depth": 0.0, "friction_angle": 0.17}, "geometry.front_back_walls.depth = 0.0 is out of range"),
    ({}, {"depth": 0.04}, "geometry.front_back_walls.friction_angle is missing"),
    ({}, {"depth": 0.04, "friction_angle": 0.17, "gap": 1}, "geometry.front_back_walls.gap is not a known key"),
    ({}, {"depth": 0.04, "friction_angle": 0.17, "normal_stress_ratio": 0.0},
     "geometry.front_back_walls.normal_stress_ratio = 0.0 is out of range"),
])
def test_bad_walls_are_one_line_naming_the_key(conditions, front_back, words):
    raw = with_changes(("geometry", "wall_conditions"), conditions)
    if front_back is not None:
        raw["geometry"]["front_back_walls"] = front_back
    assert words in error_of(raw)


def test_with_overrides_changes_and_removes_tables():
    raw = with_changes(("geometry", "front_back_walls"), {"depth": 0.04, "friction_angle": 0.17})
    scene = scene_module.from_dict(raw)
    changed = scene.with_overrides({"geometry.front_back_walls": None, "numerics.l0": 0.005,
                                    "geometry.wall_conditions": {"all": "free_slip"}})
    assert changed.geometry.front_back is None and changed.numerics.l0 == 0.005
    assert changed.geometry.condition("bottom").condition == "free_slip"
    assert scene.geometry.front_back is not None  # the original is untouched


@pytest.mark.parametrize("geometry, words", [
    ({"walls": ["left", "bottom"]}, ["geometry.periodic", "geometry.walls", "left"]),
    ({"walls": ["bottom"], "width": 0.018}, ["geometry.width = 0.018", "3 (radius + skin) = 0.0204"]),
    ({"walls": ["bottom"], "width": 0.0241}, ["geometry.width = 0.0241", "whole number"]),
])
def test_periodic_scenes_are_refused_without_a_valid_period(geometry, words):
    raw = with_changes(("geometry", "periodic"), True)
    raw["geometry"].update(geometry)
    raw["block"][0]["x"] = [0.0, raw["geometry"]["width"]]
    message = error_of(raw)
    for word in words:
        assert word in message, message


def test_a_periodic_scene_has_a_bed_of_exactly_one_period():
    from wcmps import geometry
    raw = with_changes(("geometry", "periodic"), True)
    raw["geometry"].update({"walls": ["bottom"], "width": 0.024})
    raw["block"][0]["x"] = [0.0, 0.024]
    particles, info = geometry.build(scene_module.from_dict(raw))
    boundary = particles.position[:particles.first_fluid]
    # 12 columns of the lattice between x = 0 and the width, no corner columns beyond them
    assert sorted(set(boundary[:, 0].round(9))) == pytest.approx([(k + 0.5) * 0.002 for k in range(12)])
    assert info.fluid == 12 * 50
