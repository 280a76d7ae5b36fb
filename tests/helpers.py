"""Small scenes and lattices shared by the solver tests, and terminals for the progress tests."""

from __future__ import annotations

import io
import os
import select
import struct
from pathlib import Path

import numpy as np
import pytest

from wcmps import scene as scene_module


def load_benchmark(name: str):
    """The script benchmarks/<name>.py as a module (benchmarks/ is not a package), to test its
    functions without running it."""
    import importlib.util

    script = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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


class Terminal(io.StringIO):
    """A stream that says it is a terminal (and has no size: tqdm falls back to 80 columns)."""

    def isatty(self):
        return True


def sized_terminal(columns: int, rows: int):
    """A pseudo-terminal of that size: (the stream to write to, a function that reads what came)."""
    fcntl = pytest.importorskip("fcntl")
    termios = pytest.importorskip("termios")
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
    stream = os.fdopen(slave, "w", encoding="utf-8")

    def read() -> str:
        stream.flush()
        chunks = []
        while select.select([master], [], [], 0.2)[0]:
            chunks.append(os.read(master, 65536))
        return b"".join(chunks).decode("utf-8")

    return stream, read
