"""Coarse-graining: grains -> depth-averaged continuum fields on a regular (x, y) grid.

Each grain p spreads its mass m_p, volume V_p and momentum m_p v_p over the grid points with
weights w_pc that sum to one over the points (Weinhart et al. 2012, Granular Matter 14:289,
with a discrete kernel). The kernel is a Gaussian of standard deviation ``width``, integrated
over each point's h x h cell, kept only on cells whose centre lies within ``cutoff`` (3 widths
by default) of the grain along each axis, and renormalised over those cells; it is separable,
w_pc = wx_p(i) wy_p(j), each factor summing to one. Then, for a silo of depth D,

    bulk_density_c   = sum_p m_p w_pc / (h^2 D)             (kg/m^3)
    solid_fraction_c = sum_p V_p w_pc / (h^2 D)
    velocity_c       = sum_p m_p v_p w_pc / sum_p m_p w_pc  (m/s; 0 where no grain reaches,
                                                          NaN there in the files written)

so that sum_c bulk_density_c h^2 D = sum_p m_p exactly (to round-off) for every grain whose
kernel lies inside the grid. Kernel weight falling outside the grid is lost, except that with
``fold_x`` the grid's x edges are mirror planes (solid side walls): weight beyond them is folded
back onto the mirror cell, which conserves mass and keeps a uniform packing uniform up to the
wall instead of halving it there. The bed is not folded (the orifice is in it); the grid may
extend below it to hold the falling jet.

Arrays are (ny, nx) with y (vertical) the first index; flattened in C order they are in VTK
point order (x fastest).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np
from scipy.special import erf

from wcmps.vtk_io import read_pvd, write_pvd  # one .pvd implementation for both codes' series

from .dumps import ParticleSnapshot


@dataclass(frozen=True)
class Grid:
    """Regular grid in the solver plane (x across, y up), m.

    Point (i, j) sits at (x_low + (i + 1/2) h, y_low + (j + 1/2) h) and stands for the h x h
    cell around it; i < nx, j < ny.
    """

    x_low: float
    y_low: float
    spacing: float
    nx: int
    ny: int

    @classmethod
    def covering(cls, x_range: tuple[float, float], y_range: tuple[float, float],
                 spacing: float) -> "Grid":
        """Cells tiling x_range exactly (spacing shrunk to fit) and covering y_range."""
        (x0, x1), (y0, y1) = x_range, y_range
        nx = max(1, math.ceil((x1 - x0) / spacing - 1e-9))
        size = (x1 - x0) / nx
        ny = max(1, math.ceil((y1 - y0) / size - 1e-9))
        return cls(x_low=x0, y_low=y0, spacing=size, nx=nx, ny=ny)

    @property
    def cell_area(self) -> float:
        return self.spacing ** 2

    @property
    def x(self) -> np.ndarray:
        """(nx,) point x coordinates, m."""
        return self.x_low + (np.arange(self.nx) + 0.5) * self.spacing

    @property
    def y(self) -> np.ndarray:
        """(ny,) point y coordinates, m."""
        return self.y_low + (np.arange(self.ny) + 0.5) * self.spacing


@dataclass(frozen=True)
class Fields:
    """Depth-averaged fields at one time. solid_fraction, bulk_density (kg/m^3): (ny, nx);
    velocity (m/s): (ny, nx, 3) as (vx, vy_vertical, vz_depth); depth in m; time in s."""

    time: float
    grid: Grid
    depth: float
    solid_fraction: np.ndarray
    bulk_density: np.ndarray
    velocity: np.ndarray

    @property
    def total_mass(self) -> float:
        """sum_c bulk_density_c h^2 D, kg."""
        return float(self.bulk_density.sum() * self.grid.cell_area * self.depth)


def axis_weights(coordinate: np.ndarray, low: float, spacing: float, count: int,
                 width: float, cutoff: float, fold: bool) -> tuple[np.ndarray, np.ndarray]:
    """Kernel factors along one axis.

    coordinate: (N,) grain positions, m; the axis has ``count`` cells of ``spacing`` from
    ``low``. Returns (index, weight), both (N, S): cell indices and weights summing to one
    per grain over all S stencil cells; cells outside the axis get index -1 (dropped) unless
    ``fold``, which mirrors them at the axis ends.
    """
    reach = int(math.ceil(cutoff / spacing)) + 1
    offsets = np.arange(-reach, reach + 1)
    home = np.floor((coordinate - low) / spacing).astype(np.int64)
    index = home[:, None] + offsets[None, :]
    lower_face = low + index * spacing
    centre = lower_face + 0.5 * spacing
    scale = math.sqrt(2.0) * width
    weight = 0.5 * (erf((lower_face + spacing - coordinate[:, None]) / scale)
                    - erf((lower_face - coordinate[:, None]) / scale))
    # the home cell always stays, so a kernel narrower than a cell keeps a weight
    weight[(np.abs(centre - coordinate[:, None]) > cutoff) & (offsets[None, :] != 0)] = 0.0
    weight /= weight.sum(axis=1, keepdims=True)
    if fold:
        if reach >= count:
            raise ValueError("fold needs an axis longer than the kernel stencil")
        index = np.where(index < 0, -1 - index, index)
        index = np.where(index >= count, 2 * count - 1 - index, index)
    index = np.where((index >= 0) & (index < count), index, -1)
    return index, weight


def coarse_grain(position: np.ndarray, velocity: np.ndarray, mass: np.ndarray,
                 volume: np.ndarray, grid: Grid, width: float, depth: float,
                 time: float = 0.0, cutoff_widths: float = 3.0, fold_x: bool = False,
                 chunk: int = 20000) -> Fields:
    """Depth-averaged fields of N grains (see the module docstring for the equations).

    position: (N, 2 or 3) solver convention, m (only x and y are used: the depth is averaged
    over); velocity: (N, 3) m/s; mass: (N,) kg; volume: (N,) m^3; width: kernel standard
    deviation, m; depth: D, m.
    """
    cutoff = cutoff_widths * width
    size = grid.nx * grid.ny
    mass_sum = np.zeros(size)
    volume_sum = np.zeros(size)
    momentum_sum = np.zeros((3, size))
    for start in range(0, position.shape[0], chunk):
        part = slice(start, start + chunk)
        x_index, x_weight = axis_weights(position[part, 0], grid.x_low, grid.spacing, grid.nx,
                                         width, cutoff, fold_x)
        y_index, y_weight = axis_weights(position[part, 1], grid.y_low, grid.spacing, grid.ny,
                                         width, cutoff, False)
        weight = y_weight[:, :, None] * x_weight[:, None, :]          # (n, Sy, Sx)
        inside = (y_index[:, :, None] >= 0) & (x_index[:, None, :] >= 0) & (weight > 0.0)
        flat = (y_index[:, :, None] * grid.nx + x_index[:, None, :])[inside]
        owner = np.broadcast_to(np.arange(weight.shape[0])[:, None, None], weight.shape)[inside]
        kept = weight[inside]
        mass_sum += np.bincount(flat, kept * mass[part][owner], minlength=size)
        volume_sum += np.bincount(flat, kept * volume[part][owner], minlength=size)
        for axis in range(3):
            momentum_sum[axis] += np.bincount(
                flat, kept * (mass[part] * velocity[part, axis])[owner], minlength=size)
    cell_volume = grid.cell_area * depth
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_velocity = np.where(mass_sum > 0.0, momentum_sum / mass_sum, 0.0)
    shape = (grid.ny, grid.nx)
    return Fields(time=time, grid=grid, depth=depth,
                  solid_fraction=(volume_sum / cell_volume).reshape(shape),
                  bulk_density=(mass_sum / cell_volume).reshape(shape),
                  velocity=mean_velocity.T.reshape(grid.ny, grid.nx, 3))


def coarse_grain_snapshot(snapshot: ParticleSnapshot, grid: Grid, width: float, depth: float,
                          fold_x: bool = True, cutoff_widths: float = 3.0) -> Fields:
    """Fields of a particle snapshot (solver convention); fold_x for a grid spanning the walls."""
    volume = 4.0 / 3.0 * math.pi * snapshot.radius ** 3
    return coarse_grain(snapshot.position, snapshot.velocity, snapshot.mass, volume, grid,
                        width, depth, time=snapshot.time, cutoff_widths=cutoff_widths,
                        fold_x=fold_x)


def fields_to_image(fields: Fields, dtype=np.float32):
    """The fields as a ``pyvista.ImageData``: points at the grid points (z = 0), nx x ny x 1.

    Point arrays (VTK order, x fastest): solid_fraction, bulk_density (kg/m^3), both (n,), and
    velocity (n, 3) m/s, where n = nx ny. Velocity is NaN where the cell holds no grain
    (bulk_density == 0): ``coarse_grain`` gives those cells 0, which ParaView would colour as
    material at rest; NaN shows them as no data. Field data: TimeValue (s), depth (m) and the
    exact cell edges x_low, y_low (m), since origin - h/2 would not round-trip.
    """
    import pyvista

    grid = fields.grid
    image = pyvista.ImageData(dimensions=(grid.nx, grid.ny, 1), spacing=(grid.spacing,) * 3,
                              origin=(grid.x_low + 0.5 * grid.spacing, grid.y_low + 0.5 * grid.spacing, 0.0))
    velocity = fields.velocity.reshape(-1, 3).astype(dtype)
    velocity[fields.bulk_density.reshape(-1) == 0.0] = np.nan
    image.point_data["solid_fraction"] = fields.solid_fraction.reshape(-1).astype(dtype)
    image.point_data["bulk_density"] = fields.bulk_density.reshape(-1).astype(dtype)
    image.point_data["velocity"] = velocity
    for name, value in (("TimeValue", fields.time), ("depth", fields.depth),
                        ("x_low", grid.x_low), ("y_low", grid.y_low)):
        image.field_data[name] = np.array([value], dtype=np.float64)
    return image


def image_to_fields(image) -> Fields:
    """Fields from a ``pyvista.ImageData`` laid out as :func:`fields_to_image` writes it
    (arrays come back as float64, (ny, nx[, 3])).

    A NaN velocity in a cell without grains becomes 0 again, the in-memory convention of
    :func:`coarse_grain`; files written before the NaN marking (the stored references) hold 0
    there, so both read the same. Raises KeyError naming a missing point field.
    """
    nx, ny, _ = (int(n) for n in image.dimensions)
    spacing = float(image.spacing[0])
    field_data = {name: float(image.field_data[name][0]) for name in image.field_data.keys()}
    grid = Grid(x_low=field_data.get("x_low", float(image.origin[0]) - 0.5 * spacing),
                y_low=field_data.get("y_low", float(image.origin[1]) - 0.5 * spacing),
                spacing=spacing, nx=nx, ny=ny)
    for name in ("solid_fraction", "bulk_density", "velocity"):
        if name not in image.point_data:
            raise KeyError(name)
    bulk_density = np.asarray(image.point_data["bulk_density"], dtype=np.float64).reshape(ny, nx)
    velocity = np.asarray(image.point_data["velocity"], dtype=np.float64).reshape(ny, nx, 3)
    empty = np.isnan(velocity) & (bulk_density == 0.0)[:, :, None]
    velocity[empty] = 0.0
    return Fields(time=field_data.get("TimeValue", float("nan")), grid=grid,
                  depth=field_data.get("depth", float("nan")),
                  solid_fraction=np.asarray(image.point_data["solid_fraction"],
                                            dtype=np.float64).reshape(ny, nx),
                  bulk_density=bulk_density, velocity=velocity)


def write_fields(path: str | Path, fields: Fields, dtype=np.float32) -> None:
    """Write fields as a ``.vti`` with VTK's XML writer (binary, zlib-compressed), atomically;
    float32 by default, which keeps 7 digits, plenty for fields compared at the percent level.
    See :func:`fields_to_image` for the layout."""
    path = Path(path)
    # VTK picks its writer by the extension, so the temporary name keeps ".vti"
    temporary = path.with_name(f".{path.stem}.partial{path.suffix}")
    fields_to_image(fields, dtype).save(temporary, binary=True, compression="zlib")
    os.replace(temporary, path)


def read_fields(path: str | Path) -> Fields:
    """Read a ``.vti`` written by :func:`write_fields` (or by the hand-written writer of the
    stored references) with VTK's reader; see :func:`image_to_fields`."""
    import pyvista

    return image_to_fields(pyvista.read(Path(path)))


def write_field_series(fields_series: Iterable[Fields], out_folder: str | Path,
                       name: str = "fields", dtype=np.float32) -> Path:
    """Write ``<name>_<k>.vti`` per time and ``<name>.pvd``; returns the .pvd path."""
    out_folder = Path(out_folder)
    out_folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for fields in fields_series:
        file_name = f"{name}_{len(entries):05d}.vti"
        write_fields(out_folder / file_name, fields, dtype=dtype)
        entries.append((fields.time, file_name))
    pvd = out_folder / f"{name}.pvd"
    write_pvd(pvd, entries)
    return pvd


def read_field_series(pvd: str | Path) -> list[Fields]:
    """Every time of a field series, sorted by time."""
    return [read_fields(path) for _, path in read_pvd(pvd)]


def packing_fraction_in_box(position: np.ndarray, radius: np.ndarray,
                            box: tuple[tuple[float, float], ...]) -> tuple[float, int]:
    """Solid fraction of a box from the grains whose centres lie in it, and their number.

    position: (N, 3) m; box: three (low, high) ranges, m, same axes. Counting whole grains by
    their centres is unbiased for a statistically uniform packing (each grain's volume is
    counted once, in the box holding its centre); the box must stay a few diameters from walls
    and free surfaces, whose layering it would otherwise sample.
    """
    inside = np.ones(position.shape[0], dtype=bool)
    volume = 1.0
    for axis, (low, high) in enumerate(box):
        inside &= (position[:, axis] >= low) & (position[:, axis] < high)
        volume *= high - low
    grains = 4.0 / 3.0 * math.pi * radius[inside] ** 3
    return float(grains.sum() / volume), int(inside.sum())
