"""The glue between the solver's scene file and the DEM reference: Scene -> DemSetup.

The DEM silo is the scene's container (width, wall height, orifice in the bed) extruded to the
experiment's depth (``dem.depth``), filled to the top of the scene's material blocks, with the
grain properties of ``[dem]`` and the internal friction angle of the continuum's rheology.
"""

from __future__ import annotations

from pathlib import Path

from wcmps.errors import SceneError
from wcmps.scene import Scene, load

from .dem_setup import DemSetup

# A slot narrower than a few grains arches and jams for good: the Beverloo law (the rate the
# reference is compared on) holds from about 5 d, and 2-D hoppers jam with certainty below
# about 3 d (To, Lai & Pak 2001). A scene's reference is refused below 3 d, where it would
# measure a jam, not a discharge (a DemSetup built directly may keep a silo shut on purpose).
MIN_ORIFICE_GRAINS = 3.0


def setup_from_scene(scene: Scene) -> DemSetup:
    """The DemSetup of a silo scene; SceneError if the scene cannot be a DEM silo."""
    orifice = scene.geometry.orifice
    if orifice is None or orifice.wall != "bottom":
        raise SceneError("a DEM reference needs [geometry.orifice] with wall = \"bottom\" (a silo bed)")
    missing = [side for side in ("left", "right") if side not in scene.geometry.walls]
    if missing:
        raise SceneError(f"a DEM reference needs the silo's side walls; geometry.walls lacks {missing}"
                         + (" (a geometry.periodic scene has none)" if scene.geometry.periodic else ""))
    if "friction_angle" not in scene.material.parameters:
        raise SceneError(f"a DEM reference needs material.friction_angle; rheology "
                         f"{scene.material.rheology!r} has none")
    dem = _with_scene_walls(scene)
    if orifice.width < MIN_ORIFICE_GRAINS * dem.grain_diameter:
        raise SceneError(f"geometry.orifice.width = {orifice.width:g} m must be at least {MIN_ORIFICE_GRAINS:g} "
                         f"grain diameters ({MIN_ORIFICE_GRAINS * dem.grain_diameter:g} m for dem.grain_diameter = "
                         f"{dem.grain_diameter:g} m): a narrower slot jams")
    return DemSetup.from_options(
        dem,
        width=scene.geometry.width,
        fill_height=max(block.y[1] for block in scene.blocks),
        orifice_center=orifice.center,
        orifice_width=orifice.width,
        wall_height=scene.geometry.height,
        end_time=scene.numerics.end_time,
        output_interval=scene.numerics.output_interval,
        grain_diameter=dem.grain_diameter,
        bulk_density=scene.material.density,
        internal_friction_angle=float(scene.material.parameters["friction_angle"]),
        wall_friction_angle=dem.wall_friction_angle,
        bed_friction_angle=dem.bed_friction_angle,
    )


def _with_scene_walls(scene: Scene):
    """The [dem] options with the walls the scene states: the cell depth from
    [geometry.front_back_walls] and the wall and bed friction angles of Coulomb walls, where
    [dem] does not give them; SceneError where both give different values (one silo, one set of
    walls)."""
    from dataclasses import replace

    dem = scene.dem
    given = set(scene.raw.get("dem", {}))
    stated = {}
    if scene.geometry.front_back is not None:
        stated["depth"] = scene.geometry.front_back.depth
    for key, sides in (("wall_friction_angle", ("left", "right")), ("bed_friction_angle", ("bottom",))):
        angles = {scene.geometry.condition(side).friction_angle for side in sides if side in scene.geometry.walls
                  and scene.geometry.condition(side).condition == "coulomb"}
        if len(angles) == 1:
            stated[key] = angles.pop()
    for key, value in stated.items():
        if key in given and abs(getattr(dem, key) - value) > 1e-12:
            raise SceneError(f"dem.{key} = {getattr(dem, key):g} contradicts the scene's walls ({value:g}); "
                             "give it in one place")
    return replace(dem, **{k: v for k, v in stated.items() if k not in given})


def setup_from_scene_file(path: Path) -> DemSetup:
    return setup_from_scene(load(path))
