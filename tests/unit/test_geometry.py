"""Initial particles: lattice, wall and ghost rows, orifice gap and plug."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from wcmps import geometry
from wcmps.particles import FLUID, GHOST, WALL, remove
from tests.helpers import tank_scene

ORIFICE = """[geometry.orifice]
center = 0.05
width = 0.02
open_time = {open_time}
"""


def test_tank_counts_spacing_and_thickness():
    scene = tank_scene(width=0.1, height=0.15, depth=0.1, l0=0.005)
    particles, info = geometry.build(scene)
    particles.check_order()
    assert info.fluid == 20 * 20
    rows = geometry.boundary_rows(0.005, scene.numerics.re)
    assert rows * 0.005 >= scene.numerics.re
    # no two particles closer than l0: one lattice everywhere
    distances, _ = cKDTree(particles.position).query(particles.position, k=2)
    assert distances[:, 1].min() == pytest.approx(0.005)
    # wall rows half a spacing outside the faces, ghosts beyond
    wall = particles.position[particles.kind == WALL]
    assert np.isclose(wall[:, 1], -0.0025).sum() == 20  # the bed row under the material
    ghost = particles.position[particles.kind == GHOST]
    assert ghost[:, 1].min() == pytest.approx(-0.0025 - (rows - 1) * 0.005)
    # every fluid particle has a full neighbourhood of boundary/fluid particles within re
    # except at the free surface: check the lowest row sees as many neighbours as the bulk
    tree = cKDTree(particles.position)
    fluid = particles.position[particles.kind == FLUID]
    counts = np.array([len(tree.query_ball_point(p, scene.numerics.re * 0.999)) - 1 for p in fluid])
    bottom_left = (fluid[:, 0] < 0.003) & (fluid[:, 1] < 0.003)
    bulk = (np.abs(fluid[:, 0] - 0.05) < 0.01) & (np.abs(fluid[:, 1] - 0.05) < 0.01)
    assert counts[bottom_left].min() == counts[bulk].max()


def test_ghosts_refer_to_nearest_wall():
    particles, _ = geometry.build(tank_scene())
    ghosts = np.flatnonzero(particles.kind == GHOST)
    assert np.all(particles.kind[particles.ghost_wall[ghosts]] == WALL)
    walls = particles.position[particles.kind == WALL]
    nearest = cKDTree(walls).query(particles.position[ghosts])[0]
    used = np.linalg.norm(particles.position[particles.ghost_wall[ghosts]] - particles.position[ghosts], axis=1)
    assert np.allclose(used, nearest)


def test_open_orifice_is_a_gap_of_whole_columns():
    scene = tank_scene(orifice=ORIFICE.format(open_time=0.0))
    particles, info = geometry.build(scene)
    # gap centre 0.05, width 0.02 -> columns with centres strictly inside (0.04, 0.06): 0.0425 .. 0.0575
    assert info.orifice_effective_width == pytest.approx(0.02)
    boundary = particles.position[particles.kind != FLUID]
    below = boundary[boundary[:, 1] < 0]
    assert not np.any(np.abs(below[:, 0] - 0.05) < 0.01 - 1e-12)
    assert info.plug == 0


def test_closed_orifice_keeps_a_plug_that_can_be_removed():
    scene = tank_scene(orifice=ORIFICE.format(open_time=0.1))
    particles, info = geometry.build(scene)
    rows = geometry.boundary_rows(0.005, scene.numerics.re)
    assert info.plug == 4 * rows  # 4 columns in the gap, all boundary rows
    opened = remove(particles, particles.plug)
    opened.check_order()
    ghosts = np.flatnonzero(opened.kind == GHOST)
    assert np.all(opened.kind[opened.ghost_wall[ghosts]] == WALL)
    # without the plug the result equals an orifice open from the start
    open_from_start, _ = geometry.build(tank_scene(orifice=ORIFICE.format(open_time=0.0)))
    assert sorted(map(tuple, opened.position.round(9))) == sorted(map(tuple, open_from_start.position.round(9)))


def test_remove_renumbers_ghost_references():
    particles, _ = geometry.build(tank_scene())
    drop = np.zeros(particles.count, bool)
    drop[particles.first_fluid::3] = True
    after = remove(particles, drop)
    ghosts = np.flatnonzero(after.kind == GHOST)
    before_ids = particles.id[particles.ghost_wall[particles.kind == GHOST]]
    assert np.array_equal(after.id[after.ghost_wall[ghosts]], before_ids)


def _silo_cut(l0: float, cut: str, width: float = 0.04) -> tuple:
    from wcmps import scene as scene_module
    raw = scene_module._thaw(scene_module.load("validation/cases/silo/scene.toml").raw)
    raw["numerics"]["l0"] = l0
    raw["geometry"]["orifice"].update(lattice_cut=cut, width=width)
    scene = scene_module.from_dict(raw, source="silo")
    particles, info = geometry.build(scene)
    gap = particles.position[particles.plug & (particles.kind == WALL)]  # the wall row of the cut columns
    return info, np.sort(gap[:, 0])


@pytest.mark.parametrize("l0", [0.005, 0.0025, 0.00125])
def test_both_cuts_agree_where_the_lattice_allows_a_centred_exact_gap(l0):
    """150 mm silo, 40 mm gap centred at 75 mm: at these spacings 40 mm is an even number of
    columns about a column face, so both rules remove the same columns, 55-95 mm."""
    for cut in ("symmetric", "width"):
        info, columns = _silo_cut(l0, cut)
        assert info.orifice_effective_width == pytest.approx(0.04)
        assert info.orifice_effective_center == pytest.approx(0.075)
        assert columns[0] == pytest.approx(0.055 + l0 / 2) and columns[-1] == pytest.approx(0.095 - l0 / 2)


def test_width_cut_keeps_the_width_and_moves_the_centre_by_half_a_spacing():
    """At 2 mm the 150 mm silo has 75 columns, so a centred gap has an odd number of them: the
    symmetric rule cuts 19 (38 mm), the width rule 20 (40 mm) with its middle at 76 mm."""
    info, columns = _silo_cut(0.002, "symmetric")
    assert info.orifice_effective_width == pytest.approx(0.038) and columns.size == 19
    assert info.orifice_effective_center == pytest.approx(0.075)
    info, columns = _silo_cut(0.002, "width")
    assert info.orifice_effective_width == pytest.approx(0.04) and columns.size == 20
    assert info.orifice_effective_center == pytest.approx(0.076)
    assert np.allclose(np.diff(columns), 0.002)  # one run of adjacent columns
    assert columns.mean() == pytest.approx(0.076)


def test_width_cut_rounds_a_width_that_is_not_whole_columns():
    info, columns = _silo_cut(0.002, "width", width=0.0409)  # 20.45 columns -> 20
    assert columns.size == 20 and info.orifice_effective_width == pytest.approx(0.04)
    info, columns = _silo_cut(0.002, "width", width=0.0411)  # 20.55 columns -> 21, centred exactly
    assert columns.size == 21 and info.orifice_effective_center == pytest.approx(0.075)


def test_shipped_silo_scene_has_the_papers_particle_count():
    from wcmps import scene as scene_module
    scene = scene_module.load("validation/cases/silo/scene.toml")
    particles, info = geometry.build(scene)
    assert info.fluid == 75 * 145  # 150 mm x 290 mm at l0 = 2 mm
    assert info.total == 12511  # the paper: 12,510 grain, wall and ghost particles
    assert info.plug > 0  # the orifice is closed while the fill settles
    assert info.orifice_effective_width == pytest.approx(0.04)  # 20 columns (lattice_cut = "width")
    assert info.orifice_effective_center == pytest.approx(0.076)


def test_boundary_particles_carry_their_walls_condition():
    """wall_frame columns 3-4: the condition code and tan(delta) of the face each boundary
    particle lies behind (a corner takes the deeper face, as for the frame's axis)."""
    import math

    from wcmps import boundaries, geometry as geometry_module, scene as scene_module

    scene = scene_module.loads("""
[scene]
name = "t"
[geometry]
width = 0.03
height = 0.03
[geometry.wall_conditions]
all = { condition = "coulomb", friction_angle = 0.3 }
bottom = "free_slip"
[[block]]
x = [0.0, 0.03]
y = [0.0, 0.01]
[material]
density = 1000.0
rheology = "newtonian"
viscosity = 1.0
[numerics]
l0 = 0.002
end_time = 0.1
output_interval = 0.1
""")
    particles, _ = geometry_module.build(scene)
    boundary = particles.kind != 0
    frame, position = particles.wall_frame[boundary], particles.position[boundary]
    under_bed = (position[:, 1] < 0) & (position[:, 0] > 0.005) & (position[:, 0] < 0.025)
    beside_left = (position[:, 0] < 0) & (position[:, 1] > 0.005)
    assert np.all(frame[under_bed, 3] == boundaries.FREE_SLIP) and np.all(frame[under_bed, 4] == 0.0)
    assert np.all(frame[beside_left, 3] == boundaries.COULOMB)
    assert np.allclose(frame[beside_left, 4], math.tan(0.3))
