"""A grain that crosses a wall is put back onto the face, never onto the line of the wall particles
(issue 9: grains put back at depth l0/2, where the wall particles sit, were trapped there, one of
them at 1.3 n0 next to a ghost, and wall_collisions counted the same few grains every step)."""

import numpy as np

from wcmps import boundaries, geometry, scene as scene_module
from wcmps.particles import FLUID

L0 = 0.004


def box(side: float = 0.08, fill: float = 0.02, l0: float = L0, orifice: str = ""):
    """A square container of side ``side`` (m) with walls left, right and bottom, filled to
    ``fill`` with a Newtonian material on the l0 lattice; ``orifice``: an optional
    [geometry.orifice] table."""
    return scene_module.loads(f"""
[scene]
name = "crossing"
[geometry]
width = {side}
height = {side}
walls = ["left", "right", "bottom"]
{orifice}
[[block]]
x = [0.0, {side}]
y = [0.0, {fill}]
[material]
density = 950.0
rheology = "newtonian"
viscosity = 1.0
[numerics]
l0 = {l0}
end_time = 0.1
output_interval = 0.1
""")


def test_crossing_grains_land_on_the_face_clear_of_wall_particles():
    scene = box()
    particles, info = geometry.build(scene)
    boundary = particles.position[particles.kind != FLUID]
    thickness = info.boundary_rows * L0
    rng = np.random.default_rng(4)
    # grains just in front of the bed and of the left wall that move 0.75-0.95 l0 toward it, ending more than l0/2 behind its face in one step
    count = 50
    before = np.column_stack([rng.uniform(0.01, 0.07, count), rng.uniform(0.0, 0.2 * L0, count)])
    after = before - np.column_stack([np.zeros(count), rng.uniform(0.75, 0.95, count) * L0])
    side_before = np.column_stack([rng.uniform(0.0, 0.2 * L0, count), rng.uniform(0.01, 0.07, count)])
    side_after = side_before - np.column_stack([rng.uniform(0.75, 0.95, count) * L0, np.zeros(count)])
    before = np.vstack([before, side_before])
    position = np.vstack([after, side_after])
    velocity = (position - before) / 1e-4
    corrections, through = boundaries.cross_walls(before, position, velocity, (0.08, 0.08),
                                                  ("left", "right", "bottom"), thickness, None, False, 0.5 * L0)
    assert corrections == 2 * count and not through.any()
    assert np.allclose(position[:count, 1], 0.0) and np.allclose(position[count:, 0], 0.0)
    nearest = np.min(np.hypot(*(position[:, None, :] - boundary[None, :, :]).transpose(2, 0, 1)), axis=1)
    assert nearest.min() >= 0.5 * L0 * (1 - 1e-9), nearest.min()  # the lattice gives l0/2 exactly
    assert np.all(velocity[:count, 1] == 0.0) and np.all(velocity[count:, 0] == 0.0)  # inelastic


def test_the_orifice_gap_that_lets_grains_through_is_the_cut_not_the_width_asked():
    """An 8 mm gap centred at 15 mm in a 30 mm bed on the 2 mm lattice: 15 columns, so the width
    cut is the 4 columns from 12 to 20 mm (its middle at 16 mm), not the asked 11-19 mm. A grain
    falling past x = 19.5 mm is inside the cut and leaves; one at 11.5 mm is over the wall's last
    column and is put back onto the bed's face. With the asked span the two were swapped (the
    first put back into the gap's corner, where the 2 mm silo blew up; the second let into the
    wall)."""
    l0 = 0.002
    scene = box(side=0.03, fill=0.01, l0=l0, orifice="""[geometry.orifice]
center = 0.015
width = 0.008
lattice_cut = "width"
""")
    particles, info = geometry.build(scene)
    gap = geometry.orifice_gap(scene)
    assert gap == (0.012, 0.02) and info.orifice_effective_width == 0.008
    before = np.array([[0.0195, 0.0002], [0.0115, 0.0002]])
    position = before - np.array([[0.0, 0.0016], [0.0, 0.0016]])  # 1.4 mm behind the face: past l0/2
    velocity = (position - before) / 1e-4
    thickness = info.boundary_rows * l0
    corrections, through = boundaries.cross_walls(before, position, velocity, (0.03, 0.03),
                                                  ("left", "right", "bottom"), thickness,
                                                  ("bottom", *gap), True, 0.5 * l0)
    assert corrections == 1 and not through.any()
    assert position[0, 1] == before[0, 1] - 0.0016  # in the cut: left alone
    assert position[1, 1] == 0.0 and velocity[1, 1] == 0.0  # over the wall: onto the face, stopped
