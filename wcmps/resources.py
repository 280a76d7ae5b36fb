"""What a run will need, estimated from the scene before anything is allocated.

A scene whose particles would not fit in memory is refused with one line naming the estimate
and the limit (instead of a MemoryError, or a run that dies in its first viscous solve with
nothing written).
"""

from __future__ import annotations

import math
import os

from .errors import SceneError
from .geometry import boundary_rows
from .scene import Scene

# Resident memory per particle during a run. Measured (peak RSS of a tank run on one thread,
# numba 0.68, slope between 32,400 and 124,800 particles): 0.55 kB per particle with the explicit
# viscous term (the particle arrays ~110 B, the Verlet list ~36 neighbours x 4 B plus its build
# buffers, the step's (N, 2) temporaries), 1.1 kB with the implicit one (its CG vectors and
# matrix coefficients). 1.5 kB covers both with a margin.
BYTES_PER_PARTICLE = 1536
BASE_BYTES = 300 * 2**20  # the interpreter, numpy, numba and the compiled kernels
MEMORY_SHARE = 0.8  # of the memory available now: leave room for the rest of the machine


def estimated_particles(scene: Scene) -> int:
    """An upper bound of the particle count (material + boundary rows), from the scene alone."""
    l0 = scene.numerics.l0
    fluid = sum((math.ceil((b.x[1] - b.x[0]) / l0) + 1) * (math.ceil((b.y[1] - b.y[0]) / l0) + 1)
                for b in scene.blocks)
    rows = boundary_rows(l0, scene.numerics.support_radius)
    across = math.ceil(scene.geometry.width / l0) + 1
    up = math.ceil(scene.geometry.height / l0) + 1
    top = rows if "top" in scene.geometry.walls else 0
    boundary = (across + 2 * rows) * (up + rows + top) - across * up
    return fluid + boundary


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation now (Linux MemAvailable), or None."""
    try:
        with open("/proc/meminfo") as stream:
            for line in stream:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def estimated_memory(particles: int) -> int:
    return BASE_BYTES + BYTES_PER_PARTICLE * particles


def check_memory(scene: Scene, available: int | None = None) -> None:
    """SceneError (one line: the estimate, the limit, the key to change) when the run's particles
    would not fit in MEMORY_SHARE of the available memory."""
    available = available_memory() if available is None else available
    if available is None:
        return
    particles = estimated_particles(scene)
    need = estimated_memory(particles)
    limit = MEMORY_SHARE * available
    if need > limit:
        raise SceneError(f"numerics.l0 = {scene.numerics.l0:g} m gives about {particles:.3g} particles, "
                         f"which need about {need / 2**30:.3g} GiB; the limit is {limit / 2**30:.3g} GiB "
                         f"({100 * MEMORY_SHARE:.0f} % of the memory available): raise numerics.l0 or "
                         "shrink the scene")
