"""The scene file -> DEM setup glue, and the [dem] table checked with the rest of the scene."""

import math
from dataclasses import asdict

import pytest

from dem_reference.dem_setup import DemSetup
from dem_reference.from_scene import setup_from_scene
from wcmps import cli, scene as scene_module
from wcmps.errors import SceneError

SILO = "validation/cases/silo/scene.toml"


def test_silo_scene_gives_the_validation_silo():
    scene = scene_module.load(SILO)
    setup = setup_from_scene(scene)
    assert setup.width == 0.15 and setup.fill_height == 0.29 and setup.orifice_width == 0.04
    assert setup.particle_friction == pytest.approx(math.tan(0.35))
    assert setup.wall_friction == pytest.approx(math.tan(0.17))
    # the DEM bulk density equals the continuum's (density matching)
    assert setup.particle_density * setup.nominal_packing_fraction == pytest.approx(950.0)
    differences = {k for k, v in asdict(setup).items() if asdict(DemSetup())[k] != v}
    assert differences <= {"wall_height"}  # the defaults are this scene, walls above the fill aside


def test_dem_table_is_checked_when_the_scene_loads(tmp_path):
    text = open(SILO).read() + "\n[dem]\nrestitution = 1.5\n"
    with pytest.raises(SceneError, match=r"dem.restitution"):
        scene_module.loads(text)
    text = open(SILO).read() + "\n[dem]\nrestitutio = 0.5\n"
    with pytest.raises(SceneError, match=r"dem.restitutio is not a known key"):
        scene_module.loads(text)


def test_scene_without_orifice_cannot_be_a_dem_silo(capsys):
    from validation.dam_break import SCENE_FILE
    code = cli.main(["dem", str(SCENE_FILE), "--out", "/tmp/never-written-dem", "--dry-run"])
    assert code == 2
    assert "orifice" in capsys.readouterr().err


def test_the_dem_takes_the_scenes_walls():
    """One silo, one set of walls: the cell depth and the wall and bed friction angles come from
    the scene's [geometry.front_back_walls] and Coulomb walls; [dem] may repeat them, not contradict."""
    text = open(SILO).read()
    shallow = text.replace("depth = 0.04            # m", "depth = 0.02            # m")
    shallow = shallow.replace('all = { condition = "coulomb", friction_angle = 0.17 }',
                              'all = { condition = "coulomb", friction_angle = 0.2 }\n'
                              'bottom = { condition = "coulomb", friction_angle = 0.3 }')
    assert shallow != text
    setup = setup_from_scene(scene_module.loads(shallow))
    assert setup.depth == 0.02
    assert setup.wall_friction == pytest.approx(math.tan(0.2))
    assert setup.bed_friction == pytest.approx(math.tan(0.3))
    assert setup_from_scene(scene_module.loads(text + "\n[dem]\ndepth = 0.04\n")).depth == 0.04
    with pytest.raises(SceneError, match=r"dem.depth = 0.03 contradicts the scene's walls \(0.04\)"):
        setup_from_scene(scene_module.loads(text + "\n[dem]\ndepth = 0.03\n"))


def test_a_periodic_scene_cannot_be_a_dem_silo():
    text = open(SILO).read().replace('walls = ["left", "right", "bottom"]', 'walls = ["bottom"]\nperiodic = true')
    with pytest.raises(SceneError, match=r"side walls; geometry.walls lacks \['left', 'right'\] \(a geometry.periodic"):
        setup_from_scene(scene_module.loads(text))
