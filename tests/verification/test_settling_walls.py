"""settling.wall_friction = "off": the fill settles on the bed, as a poured and relaxed one does.

With frictionless walls nothing but the bed can hold the fill up, so at rest its weight is on
the bed and the pressure is hydrostatic, p(y) = rho g (H - y) (momentum balance of a column at
rest; the DEM reference's settled fill is that, its walls carrying 0.25 % of the weight,
benchmarks/measured/session13_2026-12-19.md). With the scene's Coulomb side walls and the front and
back walls 40 mm apart, the settling grains slide on them and the fill hangs on its walls
(Janssen), so the bed carries less.

The shipped silo at l0 = 5 mm, settled 0.1 s (the scene's settling), then 1 ms of discharge
(the first output, at t = 0, is the settled state). Read: the mean pressure of the grains in a
band 10 mm high around y = 30 mm and y = 100 mm, against rho g (H - y), H the fill's top (the top
row's height + l0/2). Tolerance for "hydrostatic": 10 %. The weakly compressible fill is denser
than rho0 by g H / c0^2 = 1.3 % at the bed, and Tait's pressure of the band's number density
scatters by a few per cent from row to row; 10 % is those with room, and a tenth of the 50 %
that the walls take at 30 mm with their friction on (measured: 0.49 of hydrostatic at the
2 mm scene's bed, 0.51 at 5 mm).
"""

from pathlib import Path

import numpy as np
import pytest
import pyvista

from wcmps import scene as scene_module
from wcmps.particles import FLUID
from wcmps.simulate import run_scene

SCENE = Path(__file__).resolve().parents[2] / "validation" / "cases" / "silo" / "scene.toml"
L0 = 0.005
HEIGHTS = (0.03, 0.10)  # m


def settled_pressure_ratios(tmp_path: Path, wall_friction: str) -> dict:
    scene = scene_module.load(SCENE).with_overrides({"numerics.l0": L0, "settling.wall_friction": wall_friction,
                                                     "numerics.output_interval": 0.001})
    out = tmp_path / wall_friction
    result = run_scene(scene, out, show_progress=False, end_time=0.001)
    assert result.status == "complete", result
    mesh = pyvista.read(str(out / "vtk" / "particles_00000.vtu"))
    grains = np.asarray(mesh.point_data["kind"]) == FLUID
    height = np.asarray(mesh.points)[grains, 1]
    pressure = np.asarray(mesh.point_data["pressure"])[grains]
    top = np.sort(height)[-20:].mean() + 0.5 * L0
    rho_g = scene.material.density * 9.81
    return {y: float(pressure[np.abs(height - y) < 0.005].mean() / (rho_g * (top - y))) for y in HEIGHTS}


@pytest.fixture(scope="module")
def ratios(tmp_path_factory):
    folder = tmp_path_factory.mktemp("settling")
    return {mode: settled_pressure_ratios(folder, mode) for mode in ("off", "on")}


def test_without_wall_friction_the_settled_fill_is_hydrostatic(ratios):
    for y, ratio in ratios["off"].items():
        assert abs(ratio - 1.0) < 0.10, (y, ratio)


def test_with_the_scene_walls_the_settled_fill_hangs_on_them(ratios):
    near_bed = HEIGHTS[0]
    assert ratios["on"][near_bed] < ratios["off"][near_bed] - 0.2, ratios
