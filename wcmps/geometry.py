"""Initial particles of a scene: material on the l0 lattice, wall and ghost rows around it.

Convention (stated because METHOD.md leaves it open): every particle sits at the centre of an
l0 x l0 cell of one global lattice whose cell faces include the container's faces x = 0,
x = width, y = 0, y = height. Material particles fill the cells of each block, so each owns
exactly l0^2 of it; the first boundary row (the *wall* particles) lies half a spacing outside
each solid face, and further rows (*ghost* particles) follow until the boundary is at least re
thick (Koshizuka et al. 1995). The spacing is therefore l0 across the wall too, and an interior
particle next to a wall sees the same number density n0 as one in the bulk.

An orifice removes whole boundary columns (``orifice_gap``: those whose centres lie strictly
inside the gap, or, with ``lattice_cut = "width"``, the run of round(width / l0) columns nearest
its centre); the effective width (a whole number of spacings) and centre are reported in
:class:`GeometryInfo`. If the
orifice opens later than t = 0 the columns are kept as a *plug* that the solver deletes then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .boundaries import CONDITION_CODES
from .particles import FLUID, GHOST, WALL, Particles, make
from .scene import Scene


@dataclass(frozen=True)
class GeometryInfo:
    """What was built. Counts are particle numbers; lengths in m."""

    fluid: int
    wall: int
    ghost: int
    plug: int
    boundary_rows: int
    orifice_effective_width: float | None
    orifice_effective_center: float | None = None

    @property
    def total(self) -> int:
        return self.fluid + self.wall + self.ghost


def boundary_rows(l0: float, re: float) -> int:
    """Rows of boundary particles (1 wall + ghosts) so the layer is at least re thick."""
    return int(math.ceil(re / l0 - 1e-9))


def _lattice(low: float, high: float, l0: float) -> np.ndarray:
    """Cell centres (k + 1/2) l0 strictly between low and high (both on cell faces or not)."""
    first = math.ceil(low / l0 - 0.5 - 1e-9)
    last = math.floor(high / l0 - 0.5 + 1e-9)
    centres = (np.arange(first, last + 1) + 0.5) * l0
    return centres[(centres > low) & (centres < high)]


def material_positions(scene: Scene) -> np.ndarray:
    """Lattice points inside any block, each once. Shape (n_fluid, 2), m."""
    l0 = scene.numerics.l0
    keys = set()
    for block in scene.blocks:
        xs = _lattice(*block.x, l0)
        ys = _lattice(*block.y, l0)
        for ix in np.rint(xs / l0 - 0.5).astype(np.int64):
            for iy in np.rint(ys / l0 - 0.5).astype(np.int64):
                keys.add((int(ix), int(iy)))
    if not keys:
        return np.zeros((0, 2))
    cells = np.array(sorted(keys, key=lambda k: (k[1], k[0])), dtype=np.float64)
    return (cells + 0.5) * l0


def _boundary_candidates(scene: Scene, rows: int) -> np.ndarray:
    """Lattice points of the band ``rows`` spacings thick around the container. (M, 2), m."""
    g = scene.geometry
    l0 = scene.numerics.l0
    thick = rows * l0
    top = g.height + (thick if "top" in g.walls else 0.0)
    # A periodic scene's bed and lid span exactly one period: no corner columns, and the rows
    # continue across the seam through the nearest-image pairs.
    xs = _lattice(0.0, g.width, l0) if g.periodic else _lattice(-thick, g.width + thick, l0)
    ys = _lattice(-thick, top, l0)
    grid_x, grid_y = np.meshgrid(xs, ys)
    return np.column_stack([grid_x.ravel(), grid_y.ravel()])


def _solid(points: np.ndarray, scene: Scene) -> np.ndarray:
    """True for band points that belong to a solid side: every side a point lies beyond must be
    a wall (so a corner is solid only between two walls)."""
    g = scene.geometry
    x, y = points[:, 0], points[:, 1]
    beyond = {"left": x < 0, "right": x > g.width, "bottom": y < 0, "top": y > g.height}
    outside = beyond["left"] | beyond["right"] | beyond["bottom"] | beyond["top"]
    solid = outside.copy()
    for side, mask in beyond.items():
        if side not in g.walls:
            solid &= ~mask
    return solid


def orifice_gap(scene: Scene) -> tuple[float, float] | None:
    """(low, high), m along the orifice's wall: the span of the lattice columns the gap removes,
    or None without an orifice. Boundary columns sit at (k + 1/2) l0 along every wall.
    - lattice_cut = "symmetric": the columns whose centres lie strictly inside
      [center - width/2, center + width/2]; centred, and up to 2 l0 narrower than asked (a 40 mm
      gap centred on a 75-column, 2 mm lattice cuts 19 columns, 38 mm).
    - lattice_cut = "width": n = round(width / l0) columns, starting at the column k that puts
      their middle (k + n/2) l0 nearest center; the width as asked (to l0/2), the centre off by at
      most l0 / 2. By Beverloo's Q ~ W^(3/2) the width matters more to a discharge than the
      centre: 38 against 40 mm is 8 % of the rate, a 1 mm shift of a 40 mm gap in a 150 mm silo
      nothing the observables resolve (their kernel has sigma = 3 mm)."""
    orifice = scene.geometry.orifice
    if orifice is None:
        return None
    l0 = scene.numerics.l0
    if orifice.lattice_cut == "width":
        columns = max(1, math.floor(orifice.width / l0 + 0.5))
        first = math.floor(orifice.center / l0 - columns / 2 + 0.5)
        return first * l0, (first + columns) * l0
    tol = 1e-9 * l0
    centres = _lattice(orifice.center - orifice.width / 2, orifice.center + orifice.width / 2, l0)
    inside = centres[np.abs(centres - orifice.center) < orifice.width / 2 - tol]  # >= 1: the scene asks width >= 2 l0
    return float(inside[0] - l0 / 2), float(inside[-1] + l0 / 2)


def _in_orifice(points: np.ndarray, scene: Scene) -> np.ndarray:
    """True for boundary points beyond the orifice's wall whose column is cut (``orifice_gap``)."""
    gap = orifice_gap(scene)
    if gap is None:
        return np.zeros(points.shape[0], dtype=bool)
    orifice = scene.geometry.orifice
    g = scene.geometry
    x, y = points[:, 0], points[:, 1]
    tol = 1e-6 * scene.numerics.l0
    if orifice.wall == "bottom":
        along, beyond = x, y < 0
    elif orifice.wall == "left":
        along, beyond = y, x < 0
    else:
        along, beyond = y, x > g.width
    return beyond & (along > gap[0] + tol) & (along < gap[1] - tol)


def _distance_to_box(points: np.ndarray, width: float, height: float) -> np.ndarray:
    dx = np.maximum(np.maximum(-points[:, 0], points[:, 0] - width), 0.0)
    dy = np.maximum(np.maximum(-points[:, 1], points[:, 1] - height), 0.0)
    return np.hypot(dx, dy)


def wall_frames(points: np.ndarray, scene: Scene) -> np.ndarray:
    """For boundary points (M, 2): the solid face each lies deepest behind and that wall's
    condition, as rows (axis, face coordinate, outward sign, condition code, tan(delta_w));
    see Particles.wall_frame and wcmps.boundaries.CONDITION_CODES."""

    g = scene.geometry
    x, y = points[:, 0], points[:, 1]
    candidates = {"left": (0, 0.0, -1.0, -x), "right": (0, g.width, 1.0, x - g.width),
                  "bottom": (1, 0.0, -1.0, -y), "top": (1, g.height, 1.0, y - g.height)}
    frames = np.zeros((points.shape[0], 5))
    best = np.full(points.shape[0], -np.inf)
    for side in g.walls:
        axis, face, outward, depth = candidates[side]
        condition = g.condition(side)
        deeper = depth > best
        frames[deeper] = (axis, face, outward, CONDITION_CODES[condition.condition],
                          np.tan(condition.friction_angle))
        best = np.where(deeper, depth, best)
    return frames


def _nearest(source: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index into ``targets`` of the nearest target point to each ``source`` point."""
    if source.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    _, index = cKDTree(targets).query(source)
    return np.asarray(index, dtype=np.int64)


def build(scene: Scene) -> tuple[Particles, GeometryInfo]:
    """Initial particles (boundary first, then material) and a summary of what was built."""
    l0 = scene.numerics.l0
    rows = boundary_rows(l0, scene.numerics.support_radius)
    band = _boundary_candidates(scene, rows)
    band = band[_solid(band, scene)]
    in_gap = _in_orifice(band, scene)
    opens_later = scene.geometry.orifice is not None and (scene.geometry.orifice.open_time > 0
                                                          or scene.settling is not None)
    if not opens_later:
        band, in_gap = band[~in_gap], np.zeros(int((~in_gap).sum()), dtype=bool)
    is_wall = _distance_to_box(band, scene.geometry.width, scene.geometry.height) < 0.6 * l0

    # Order: fixed walls, fixed ghosts, plug walls, plug ghosts, material.
    groups = [(~in_gap) & is_wall, (~in_gap) & ~is_wall, in_gap & is_wall, in_gap & ~is_wall]
    boundary = np.concatenate([band[m] for m in groups])
    kind = np.concatenate([np.full(int(m.sum()), WALL if i % 2 == 0 else GHOST, np.int8)
                           for i, m in enumerate(groups)])
    plug = np.concatenate([np.full(int(m.sum()), i >= 2) for i, m in enumerate(groups)])

    # A fixed ghost takes its pressure from the nearest fixed wall, so that it stays valid when
    # the plug is removed; a plug ghost may use any wall.
    ghost_wall = np.full(boundary.shape[0], -1, dtype=np.int64)
    fixed_walls = np.flatnonzero((kind == WALL) & ~plug)
    all_walls = np.flatnonzero(kind == WALL)
    fixed_ghosts = np.flatnonzero((kind == GHOST) & ~plug)
    plug_ghosts = np.flatnonzero((kind == GHOST) & plug)
    ghost_wall[fixed_ghosts] = fixed_walls[_nearest(boundary[fixed_ghosts], boundary[fixed_walls])]
    ghost_wall[plug_ghosts] = all_walls[_nearest(boundary[plug_ghosts], boundary[all_walls])]

    material = material_positions(scene)
    position = np.concatenate([boundary, material])
    kind = np.concatenate([kind, np.full(material.shape[0], FLUID, np.int8)])
    ghost_wall = np.concatenate([ghost_wall, np.full(material.shape[0], -1, np.int64)])
    plug = np.concatenate([plug, np.zeros(material.shape[0], dtype=bool)])
    frames = np.concatenate([wall_frames(boundary, scene), np.zeros((material.shape[0], 5))])
    particles = make(position, kind, ghost_wall, plug, frames)

    info = GeometryInfo(
        fluid=int(material.shape[0]),
        wall=int(np.count_nonzero(kind == WALL)),
        ghost=int(np.count_nonzero(kind == GHOST)),
        plug=int(plug.sum()),
        boundary_rows=rows,
        orifice_effective_width=_effective_width(scene),
        orifice_effective_center=_effective_center(scene),
    )
    return particles, info


def _effective_width(scene: Scene) -> float | None:
    """Width of the gap actually cut (m): whole lattice columns (``orifice_gap``)."""
    gap = orifice_gap(scene)
    return None if gap is None else round((gap[1] - gap[0]) / scene.numerics.l0) * scene.numerics.l0


def _effective_center(scene: Scene) -> float | None:
    """Centre of the gap actually cut (m along its wall)."""
    gap = orifice_gap(scene)
    return None if gap is None else 0.5 * (gap[0] + gap[1])
