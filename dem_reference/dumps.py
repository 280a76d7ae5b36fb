"""LIGGGHTS text dumps -> particle snapshots in the solver's convention -> a VTK series.

A ``dump custom`` file holds one or more frames::

    ITEM: TIMESTEP / step
    ITEM: NUMBER OF ATOMS / N
    ITEM: BOX BOUNDS ff ff ff / three lines "lo hi" (a fourth number, the tilt, is ignored)
    ITEM: ATOMS id type radius ... / N rows in the order of the header

Columns are found by name, so their order does not matter. LIGGGHTS axes (x width, y depth,
z up) become the solver's (x width, y up, z depth): ``(x, y, z)_solver = (x, z, y)_LIGGGHTS``,
for positions and velocities alike.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np

from wcmps.vtk_io import write_pvd

INTEGER_COLUMNS = ("id", "type")
SOLVER_AXES = (0, 2, 1)  # solver axis k is LIGGGHTS axis SOLVER_AXES[k]


@dataclass(frozen=True)
class DumpFrame:
    """One frame of a dump. box: (3, 2) [lo, hi] per LIGGGHTS axis, m; columns: name -> (N,)."""

    timestep: int
    box: np.ndarray
    columns: dict[str, np.ndarray]

    @property
    def count(self) -> int:
        return int(next(iter(self.columns.values())).shape[0]) if self.columns else 0


@dataclass(frozen=True)
class ParticleSnapshot:
    """Grains at one time, solver convention, SI units.

    time: discharge time, s (0 when the orifice opens); position, velocity: (N, 3) as
    (x, y_vertical, z_depth) in m and m/s; id: (N,) int64; radius, mass: (N,) m and kg.
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    id: np.ndarray
    radius: np.ndarray
    mass: np.ndarray

    @property
    def count(self) -> int:
        return int(self.id.shape[0])


class DumpFormatError(ValueError):
    """A dump file does not follow the ITEM layout; the message names the file and line."""


def _expect(lines: list[str], index: int, prefix: str, source: str) -> None:
    if index >= len(lines) or not lines[index].startswith(prefix):
        found = lines[index].strip() if index < len(lines) else "end of file"
        raise DumpFormatError(f"{source}: line {index + 1}: expected '{prefix}', found '{found}'")


def parse_dump_text(text: str, source: str = "<text>") -> list[DumpFrame]:
    """All frames of a dump file's text, in file order."""
    lines = text.splitlines()
    frames, index = [], 0
    while index < len(lines):
        if not lines[index].strip():
            index += 1
            continue
        _expect(lines, index, "ITEM: TIMESTEP", source)
        timestep = int(lines[index + 1].split()[0])
        _expect(lines, index + 2, "ITEM: NUMBER OF ATOMS", source)
        count = int(lines[index + 3].split()[0])
        _expect(lines, index + 4, "ITEM: BOX BOUNDS", source)
        box = np.array([[float(v) for v in lines[index + 5 + axis].split()[:2]]
                        for axis in range(3)])
        _expect(lines, index + 8, "ITEM: ATOMS", source)
        names = lines[index + 8].split()[2:]
        start = index + 9
        rows = lines[start:start + count]
        if len(rows) != count:
            raise DumpFormatError(f"{source}: frame at step {timestep} has {len(rows)} of "
                                  f"{count} atom rows")
        values = np.array(" ".join(rows).split(), dtype=np.float64)
        if values.size != count * len(names):
            raise DumpFormatError(f"{source}: frame at step {timestep}: rows do not have "
                                  f"{len(names)} columns ({' '.join(names)})")
        table = values.reshape(count, len(names))
        columns = {}
        for position, name in enumerate(names):
            column = table[:, position]
            columns[name] = column.astype(np.int64) if name in INTEGER_COLUMNS else column
        frames.append(DumpFrame(timestep=timestep, box=box, columns=columns))
        index = start + count
    return frames


def read_dump(path: str | Path) -> list[DumpFrame]:
    """All frames of a dump file."""
    path = Path(path)
    return parse_dump_text(path.read_text(), source=str(path))


def _axis_column(frame: DumpFrame, axis: int) -> np.ndarray:
    """Unscaled coordinate along LIGGGHTS axis 0/1/2 from x, xu or scaled xs columns."""
    letter = "xyz"[axis]
    for name in (letter, letter + "u"):
        if name in frame.columns:
            return frame.columns[name]
    if letter + "s" in frame.columns:
        low, high = frame.box[axis]
        return low + frame.columns[letter + "s"] * (high - low)
    raise DumpFormatError(f"dump at step {frame.timestep} has no {letter} coordinate column")


def liggghts_to_solver(vectors: np.ndarray) -> np.ndarray:
    """(N, 3) LIGGGHTS (x, y_depth, z_up) -> solver (x, y_up, z_depth)."""
    return np.ascontiguousarray(vectors[:, SOLVER_AXES])


def snapshot_from_frame(frame: DumpFrame, time: float) -> ParticleSnapshot:
    """A frame in the solver's convention; needs id, radius, mass, positions and velocities."""
    for name in ("id", "radius", "mass", "vx", "vy", "vz"):
        if name not in frame.columns:
            raise DumpFormatError(f"dump at step {frame.timestep} has no '{name}' column")
    position = np.column_stack([_axis_column(frame, axis) for axis in range(3)])
    velocity = np.column_stack([frame.columns[name] for name in ("vx", "vy", "vz")])
    return ParticleSnapshot(time=time, position=liggghts_to_solver(position),
                            velocity=liggghts_to_solver(velocity), id=frame.columns["id"],
                            radius=frame.columns["radius"], mass=frame.columns["mass"])


def dump_files(folder: str | Path) -> list[tuple[int, Path]]:
    """(timestep, path) of the dump files in ``folder`` (named ``*_<step>.txt``), by step."""
    found = []
    for path in Path(folder).glob("*.txt"):
        match = re.search(r"(\d+)\.txt$", path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found)


def snapshot_to_mesh(snapshot: ParticleSnapshot) -> meshio.Mesh:
    """A meshio point cloud with vertex cells and fields velocity, id, radius, mass."""
    cells = [("vertex", np.arange(snapshot.count, dtype=np.int64).reshape(-1, 1))]
    point_data = {"velocity": snapshot.velocity, "id": snapshot.id.astype(np.int64),
                  "radius": snapshot.radius, "mass": snapshot.mass}
    return meshio.Mesh(snapshot.position, cells, point_data=point_data)


def read_particle_vtu(path: str | Path, time: float = float("nan")) -> ParticleSnapshot:
    """Read back a ``.vtu`` written by :func:`write_particle_series`."""
    mesh = meshio.read(path)
    data = mesh.point_data
    return ParticleSnapshot(time=time, position=np.asarray(mesh.points, dtype=np.float64),
                            velocity=np.asarray(data["velocity"], dtype=np.float64),
                            id=np.asarray(data["id"]).astype(np.int64).reshape(-1),
                            radius=np.asarray(data["radius"], dtype=np.float64).reshape(-1),
                            mass=np.asarray(data["mass"], dtype=np.float64).reshape(-1))


def discharge_snapshots(dump_folder: str | Path, timestep: float):
    """Yield a ParticleSnapshot per dump of the discharge, time = step * timestep (s).

    The step counter is reset when the orifice opens, so step 0 is discharge time 0.
    """
    for step, path in dump_files(dump_folder):
        for frame in read_dump(path):
            yield snapshot_from_frame(frame, time=frame.timestep * timestep)


def write_particle_series(dump_folder: str | Path, timestep: float, out_folder: str | Path,
                          name: str = "particles") -> Path:
    """Convert every dump of the discharge to ``<name>_<k>.vtu`` plus ``<name>.pvd``.

    timestep: dt in s. Returns the path of the ``.pvd``. Each file is written under a
    temporary name and renamed, so a crash leaves no truncated ``.vtu``.
    """
    out_folder = Path(out_folder)
    out_folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for snapshot in discharge_snapshots(dump_folder, timestep):
        file_name = f"{name}_{len(entries):05d}.vtu"
        temporary = out_folder / (file_name + ".tmp")
        meshio.write(temporary, snapshot_to_mesh(snapshot), file_format="vtu")
        os.replace(temporary, out_folder / file_name)
        entries.append((snapshot.time, file_name))
    pvd = out_folder / f"{name}.pvd"
    write_pvd(pvd, entries)
    return pvd
