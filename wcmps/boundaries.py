"""Where the solid walls are, for the corrections and checks made on fluid particles.

The walls of the container ``[0, width] x [0, height]`` are slabs ``thickness`` deep (the wall and
ghost rows) behind each solid face. The pressure of the wall and ghost particles keeps the bulk
out of them (METHOD.md section 6); ``cross_walls`` handles the particles that still get through
a face within a step:

* a particle that went deeper than an allowance behind a solid face (l0/2, the line of the wall
  particles; closer to the face, the wall pressure pushes back on its own) is put back onto the
  face, l0/2 clear of the wall particles, and loses its velocity into the wall (put back at the
  allowance itself it sat on the wall particles' line, was trapped there and was counted again
  every step: 29,000 corrections in a 1.5 s column collapse, 53 with the face): a perfectly
  inelastic particle-wall collision, the wall counterpart of the collision model of Koshizuka &
  Oka (1996). It catches isolated spray
  particles: with no neighbours they have p = 0 (Eq. 19), so no pressure can stop them. Every
  correction is counted and reported (run.json ``wall_collisions``).
* a particle that crossed the whole slab within one step moved several l0 in one step: the run
  is unstable, and the solver stops.

Only crossings count (in front of the face before the step, behind it after), so material that
flies over the top of a wall and falls outside the container is left alone, and so is material
passing through an open orifice gap.
"""

from __future__ import annotations

import numpy as np

AXIS = {"left": 0, "right": 0, "bottom": 1, "top": 1}
OUTWARD = {"left": -1.0, "right": 1.0, "bottom": -1.0, "top": 1.0}


def depth_behind(position: np.ndarray, side: str, width: float, height: float) -> np.ndarray:
    """Distance (m) behind the face of ``side`` (positive on the wall side); position (M, 2)."""
    face = {"left": 0.0, "right": width, "bottom": 0.0, "top": height}[side]
    return OUTWARD[side] * (position[:, AXIS[side]] - face)


def along_wall(position: np.ndarray, side: str, width: float, height: float, thickness: float,
               orifice, orifice_open: bool) -> np.ndarray:
    """True where a point lies within the extent of ``side``'s wall, outside an open gap.
    Side walls span the container height (plus the corner below); bed and lid span the width
    plus both corners."""
    x, y = position[:, 0], position[:, 1]
    if side in ("left", "right"):
        inside = (y > -thickness) & (y < height)
    else:
        inside = (x > -thickness) & (x < width + thickness)
    if orifice is not None and orifice_open and orifice.wall == side:
        along = x if side == "bottom" else y
        inside &= np.abs(along - orifice.center) >= orifice.width / 2
    return inside


def cross_walls(before: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                container: tuple[float, float], walls: tuple[str, ...], thickness: float,
                orifice, orifice_open: bool, allowance: float) -> tuple[int, np.ndarray]:
    """Correct the particles that crossed a solid face this step (see the module docstring).

    before, position, velocity: (M, 2), positions before and after the step and the velocity;
    position and velocity are modified in place. ``allowance`` (m): how far behind the face a
    particle may go before it is corrected (to that depth). Returns (number of corrections, boolean mask
    (M,) of particles that crossed a whole wall slab).
    """
    width, height = container
    corrections = 0
    through = np.zeros(position.shape[0], dtype=bool)
    for side in walls:
        depth = depth_behind(position, side, width, height)
        crossed = (depth > allowance) & (depth_behind(before, side, width, height) <= allowance)
        if not crossed.any():
            continue
        crossed &= along_wall(position, side, width, height, thickness, orifice, orifice_open)
        through |= crossed & (depth >= thickness)
        hit = np.flatnonzero(crossed & (depth < thickness))
        if hit.size == 0:
            continue
        k = AXIS[side]
        position[hit, k] -= OUTWARD[side] * depth[hit]  # onto the face, l0/2 clear of the wall row
        into_wall = hit[velocity[hit, k] * OUTWARD[side] > 0]
        velocity[into_wall, k] = 0.0
        corrections += int(hit.size)
    return corrections, through
