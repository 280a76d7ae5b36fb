"""How close the grains above a silo's orifice are to being held by the front and back walls
alone: per snapshot of a finished run, the mean pressure and vertical velocity of the grains
within a half-width of the orifice's axis, in height bands, with the pressure as a fraction of
p_hold = rho0 g T / (2 tan delta), at which the front/back friction b = 2 tan(delta) p / (rho0 T)
equals g (boundaries.front_back_friction). Prints JSON.

    python benchmarks/orifice_arch.py RUN_DIR [RUN_DIR ...] [--every 0.1]

RUN_DIR is a `wcmps run` output folder (scene.toml, vtk/particles.pvd), e.g. a campaign case.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import meshio
import numpy as np

from wcmps import scene as scene_module
from wcmps.vtk_io import read_pvd

BANDS_M = ((0.0, 0.02), (0.02, 0.05), (0.05, 0.1), (0.1, 0.2))  # heights above the bed


def hold_pressure(scene) -> float:
    """rho0 g T / (2 tan delta), Pa: the pressure at which the front/back walls carry a grain's weight."""
    walls = scene.geometry.front_back
    gravity = math.hypot(*scene.numerics.gravity)
    return scene.material.density * gravity * walls.depth / (2.0 * math.tan(walls.friction_angle))


def snapshot_bands(path: Path, center: float, half_width: float, hold: float) -> list[dict]:
    """Mean p / p_hold and v_y (m/s) of the grains (kind 0) with |x - center| < half_width, per band."""
    mesh = meshio.read(path)
    x, y = mesh.points[:, 0], mesh.points[:, 1]
    grains = mesh.point_data["kind"] == 0
    near_axis = grains & (np.abs(x - center) < half_width)
    rows = []
    for low, high in BANDS_M:
        chosen = near_axis & (y >= low) & (y < high)
        count = int(chosen.sum())
        rows.append({"band_m": [low, high], "grains": count,
                     "pressure_over_hold": float(mesh.point_data["pressure"][chosen].mean() / hold) if count else None,
                     "vertical_velocity_m_s": float(mesh.point_data["velocity"][chosen, 1].mean()) if count else None})
    return rows


def measure(run_dir: Path, every: float) -> dict:
    scene = scene_module.load(run_dir / "scene.toml")
    if scene.geometry.front_back is None or scene.geometry.orifice is None:
        raise SystemExit(f"{run_dir}: the scene has no front/back walls or no orifice")
    orifice = scene.geometry.orifice
    hold = hold_pressure(scene)
    snapshots = []
    for time, path in read_pvd(run_dir / "vtk" / "particles.pvd"):
        if time < every - 1e-9 or abs(time / every - round(time / every)) > 1e-6:
            continue
        snapshots.append({"time_s": time, "bands": snapshot_bands(path, orifice.center, 0.5 * orifice.width, hold)})
    return {"run": str(run_dir), "hold_pressure_Pa": hold, "snapshots": snapshots}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="wcmps run folders")
    parser.add_argument("--every", type=float, default=0.1, help="snapshot spacing to report, s (default 0.1)")
    args = parser.parse_args()
    print(json.dumps([measure(run, args.every) for run in args.runs], indent=1))


if __name__ == "__main__":
    main()
