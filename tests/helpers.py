"""Small scenes and lattices shared by the solver tests."""

from __future__ import annotations

import numpy as np

from wcmps import scene as scene_module


def lattice(count_x: int, count_y: int, l0: float, jitter: float = 0.0, seed: int = 1) -> np.ndarray:
    """Points of a square lattice (count_x * count_y, 2), optionally displaced at random by up to
    ``jitter`` * l0 in each coordinate."""
    xs, ys = np.meshgrid(np.arange(count_x) * l0, np.arange(count_y) * l0)
    points = np.column_stack([xs.ravel(), ys.ravel()])
    if jitter:
        points += np.random.default_rng(seed).uniform(-jitter * l0, jitter * l0, points.shape)
    return points


def tank_scene(width=0.1, height=0.15, depth=0.1, l0=0.005, viscosity=0.5, end_time=1.0,
               output_interval=0.1, extra_numerics: str = "", orifice: str = "") -> scene_module.Scene:
    """A closed-bottom tank of water-like material filled to ``depth`` (m)."""
    return scene_module.loads(tank_scene_text(width, height, depth, l0, viscosity, end_time, output_interval,
                                              extra_numerics, orifice))


def tank_scene_text(width=0.1, height=0.15, depth=0.1, l0=0.005, viscosity=0.5, end_time=1.0,
                    output_interval=0.1, extra_numerics: str = "", orifice: str = "") -> str:
    """The TOML of ``tank_scene`` (for the command line, which reads a file)."""
    return f"""
[scene]
name = "tank"
[geometry]
width = {width}
height = {height}
walls = ["left", "right", "bottom"]
{orifice}
[[block]]
x = [0.0, {width}]
y = [0.0, {depth}]
[material]
density = 1000.0
rheology = "newtonian"
viscosity = {viscosity}
[numerics]
l0 = {l0}
end_time = {end_time}
output_interval = {output_interval}
{extra_numerics}
"""
