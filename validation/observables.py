"""Observables of a silo discharge (METHOD.md section 8), one implementation for both codes.

Both codes are reduced to depth-averaged fields on the same regular grid, and every observable
is then read off those fields by the same functions:

- DEM: the stored reference's coarse-grained fields (``dem_reference.coarse_grain``, a
  cell-integrated Gaussian of width sigma = 3 mm on a 2 mm grid, side walls folded).
- WC-MPS: the granular ("fluid", ``kind == 0``) particles of each ``.vtu`` snapshot go through
  the very same :func:`dem_reference.coarse_grain.coarse_grain`, on the reference's grid with
  the reference's kernel width, each particle carrying the mass rho0 l0^2 of its lattice cell
  per metre of depth (depth D = 1 m), so that ``bulk_density`` (kg/m^3) means the same thing.

Definitions (SI units; x across the width, y vertical with the bed at y = 0):

- Settled bulk density rho_b of a series: the median of ``bulk_density`` over the grid points
  whose value is at least half the field's 99th percentile, in the earliest snapshot (the
  settled fill at t = 0). The median of the filled points is the interior value; the edge rows
  the kernel smears, a minority of the points, do not move it.
- Free surface h(x): in each grid column the highest height where ``bulk_density`` falls to
  ``SURFACE_FRACTION`` (one half) of rho_b, by linear interpolation between the last grid point
  at or above the threshold and the one above it; only points at or above the bed count, and a
  column with none at the threshold is empty (h = bed). Half the bulk value is where a
  kernel-smoothed step sits at the step itself, whatever the step's height, so the two codes'
  slightly different bulk densities (DEM packing vs rho0 with 1 % weak compression) do not
  shift h. Common x grid: the reference grid's column centres.
- Vertical-velocity profile v(x) at height z: the mass-weighted mean of the vertical velocity
  over the band [z - b, z + b] (b = ``DEFAULT_BAND`` = 5 mm, a parameter), i.e.
  integral(rho v dy) / integral(rho dy) with rho and rho v linear between grid points (exact
  for a linear profile in y); NaN where the band holds no mass. The paper's "v_z" is the
  vertical component, the solver's y.
- Time-mean vertical-velocity profile over a window of snapshots t_1..t_k: the band's momentum
  summed over the snapshots over its mass summed over them, sum_k integral(rho v_y dy) /
  sum_k integral(rho dy), so a snapshot holding more mass there weighs more, as in a time
  average of the mass flux. One snapshot of a surging discharge is a sample (two runs with the
  same rate gave 22-55 % at 20 mm at 0.5 s, session 12); the mean over the window is the
  steady flow's profile, which the paper's single time only estimates.
- Orifice section (issue 10: where a rate difference comes from): at ``ORIFICE_LEVEL`` above
  the bed, the mass flux q = -sum(rho v_y) h over every grid column (kg/s per m of depth, h the
  grid spacing, positive out of the silo), the mean bulk density rho_o over the grid cells wholly
  inside the orifice [c - W/2, c + W/2], and the outflow speed v_o = q / (rho_o W), so that
  q = rho_o v_o W by definition. The flux is taken over the whole plane because the kernel
  spreads the jet's momentum sideways beyond the orifice columns but keeps its sum (the DEM:
  20.8 kg/s/m over the plane, 19.6 over the orifice columns, rate 20.9). In a steady
  discharge q is the rate (mass conservation through any plane below the free surface), so the
  ratio of two codes' q splits into a density ratio and a speed ratio: how much of a rate
  difference is the packing that crosses the orifice, how much its speed.
- Orifice profile (issue 10: where across the orifice a rate difference comes from): the same
  plane across the whole width, averaged over the time-mean window's snapshots: bulk density
  rho(x) (the mean) and vertical velocity sum(rho v_y) / sum(rho) (mass-weighted), so that
  -sum(rho v_y) h is the mean plane flux. Its middle half, the grid cells wholly within W/4 of
  the orifice's centre, is where the grains fall freely in both codes; the rest of the
  flux passes the orifice's edges, where the DEM's grains dilate and slow most (the
  campaign's orifice_profile.csv splits each code's flux so).
- Wall-zone speed (issue 10: whether the grains beside the side walls keep moving): at a
  height z (``Plan.wall_zone_level``, the paper's upper 80 mm) and at each time of
  ``Plan.wall_zone_times``, the mass-weighted vertical velocity over the band [z - b, z + b]
  and over the grid columns lying wholly within ``WALL_ZONE_WIDTH`` (15 mm) of either side wall,
  sum(integral(rho v_y dy)) / sum(integral(rho dy)) over those columns, and the same over the
  columns wholly above the orifice (the channel). Their ratio is 1 for a plug that slides down
  its walls and 0 for a funnel whose sides stand. The DEM's wall zones at 80 mm slide at 0.6-0.9
  of its channel's speed until about 0.8 s; a continuum whose sides stop is a different flow even
  where its time-mean profile's NRMSE looks like a number.
- Discharge: mass inside the silo M(t) and discharged mass, kg per metre of depth (the DEM's
  full-depth masses divided by its depth); rate -dM/dt by central differences; steady rate
  -slope of a least-squares line through M(t) over the window [0.2 s, end of the common data]
  (``steady_window``: after the start-up transient, the first grains needing ~0.05 s to leave
  and the flow ~0.1 s to establish; a run shorter than 0.4 s uses its second half).

Each profile is written as CSV and as a VTK polyline (``.vtu`` of line segments, meshio),
with a ``.pvd`` collection for the surface series; the discharge, a time series, as CSV only (a
curve (t, M) stored as point coordinates is no geometry a VTK viewer can use);
:func:`write_observables`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from dem_reference.coarse_grain import Fields, Grid, coarse_grain, read_fields, write_fields
from wcmps.vtk_io import read_pvd, write_pvd

from . import ValidationError

SURFACE_FRACTION = 0.5      # the surface is where bulk density falls to this fraction of rho_b
DEFAULT_BAND = 0.005        # m, half-width of the band v(x) is averaged over
SURFACE_TIMES = (0.4, 0.5, 0.6, 0.7)   # s, the paper's surface-profile times
VELOCITY_TIME = 0.5         # s, the paper's velocity-profile time
VELOCITY_HEIGHTS = (0.02, 0.08)        # m above the bed
VELOCITY_WINDOW = (0.4, 0.7)           # s, the window of the time-mean profiles: the surfaces' span
STEADY_START = 0.2          # s, start of the steady-rate window
WALL_ZONE_WIDTH = 0.015     # m beside each side wall: 7.5 grains, half the width of the zones the
                            # model leaves standing at 80 mm (benchmarks/measured/session18_2026-12-23.md)
STALL_RATIO = 0.25          # the wall zones count as standing below this share of the channel's speed
# m above the bed: one grain diameter (2 mm), between the reference grid's first two rows above
# the bed; the 3 mm coarse-graining kernel reaches below the bed there, where both codes still
# hold the falling grains (WC-MPS removes them the larger radius + 2 l0 below, the DEM 20 mm below)
ORIFICE_LEVEL = 0.002
TIME_TOLERANCE = 1e-3       # s, how far a snapshot's time may be from the time asked for
WCMPS_FIELDS = ("kind", "velocity")    # point fields of a WC-MPS snapshot the observables need
DEM_FIELDS = ("solid_fraction", "bulk_density", "velocity")


# ------------------------------------------------------------------ data


@dataclass(frozen=True)
class SurfaceProfile:
    """h(x) at one time: x, height (nx,) m; threshold: the bulk density defining it, kg/m^3."""

    time: float
    x: np.ndarray
    height: np.ndarray
    threshold: float


@dataclass(frozen=True)
class VelocityProfile:
    """Vertical velocity (nx,) m/s (negative downwards) across x (nx,) m, averaged over the band
    [level - band, level + band] m, at one time (s)."""

    time: float
    level: float
    band: float
    x: np.ndarray
    vertical_velocity: np.ndarray


@dataclass(frozen=True)
class Discharge:
    """Mass inside the silo and discharged, kg per metre of depth, at times (n,) s."""

    time: np.ndarray
    mass_inside: np.ndarray
    discharged: np.ndarray

    @property
    def rate(self) -> np.ndarray:
        """-dM/dt (n,), kg/s per metre (central differences, one-sided at the ends)."""
        if self.time.size < 2:
            return np.zeros_like(self.time)
        return -np.gradient(self.mass_inside, self.time)


@dataclass(frozen=True)
class SteadyRate:
    """rate: kg/s per metre; window (start, end) s; samples in it; residual: rms misfit, kg/m;
    standard_error: of the rate, kg/s per metre, by batch means (``rate_standard_error``; nan
    where a batch holds fewer than 3 samples)."""

    rate: float
    window: tuple[float, float]
    samples: int
    residual: float
    standard_error: float = math.nan


RATE_BATCHES = 4


def mass_slope(time: np.ndarray, mass: np.ndarray) -> tuple[float, float]:
    """Least-squares slope dM/dt of mass (n,) against time (n,) and the rms misfit of the line."""
    slope, intercept = np.polyfit(time, mass, 1)
    return float(slope), float(np.sqrt(np.mean((mass - (slope * time + intercept)) ** 2)))


def rate_standard_error(time: np.ndarray, mass: np.ndarray, batches: int = RATE_BATCHES) -> float:
    """Standard error of the slope of mass(time) by batch means: the window cut into ``batches``
    equal spans of time, the slope fitted in each, s = std(slopes) / sqrt(batches) (kg/s per
    metre). The misfit of one line over correlated samples (the flow's surges last ~0.1 s) would
    understate the error; batches long against that correlation are nearly independent
    (Flyvbjerg & Petersen 1989, J. Chem. Phys. 91:461). nan where a batch holds < 3 samples."""
    edges = np.linspace(time[0], time[-1], batches + 1)
    slopes = []
    for low, high in zip(edges[:-1], edges[1:]):
        chosen = (time >= low - 1e-12) & (time <= high + 1e-12)
        if chosen.sum() < 3:
            return math.nan
        slopes.append(mass_slope(time[chosen], mass[chosen])[0])
    return float(np.std(slopes, ddof=1) / math.sqrt(batches))


@dataclass(frozen=True)
class MeanVelocityProfile:
    """Time-mean vertical velocity (nx,) m/s across x (nx,) m over the band [level - band,
    level + band] m and ``snapshots`` snapshots from ``start`` to ``end`` (s) (module docstring)."""

    start: float
    end: float
    snapshots: int
    level: float
    band: float
    x: np.ndarray
    vertical_velocity: np.ndarray


@dataclass(frozen=True)
class OrificeSection:
    """The flow through the orifice at one time (module docstring): level, orifice width and
    the span of the grid cells wholly inside the orifice (m), their mean bulk density
    (kg/m^3), the outflow speed (m/s, positive downward) and the mass flux through the plane
    (kg/s per m of depth, positive out)."""

    time: float
    level: float
    width: float
    span: tuple[float, float]
    bulk_density: float
    outflow_speed: float
    mass_flux: float


@dataclass(frozen=True)
class OrificeProfile:
    """The orifice plane across the width, averaged over a window (module docstring): at
    ``level`` (m), over ``snapshots`` snapshots from ``start`` to ``end`` (s), the time-mean bulk
    density (nx,) kg/m^3 and the mass-weighted time-mean vertical velocity (nx,) m/s (negative
    down) at the grid's column centres x (nx,) m; the orifice it belongs to, centre and width (m).
    The plane's mass flux is -sum(bulk_density * vertical_velocity) * h, h the column spacing."""

    start: float
    end: float
    snapshots: int
    level: float
    center: float
    width: float
    x: np.ndarray
    bulk_density: np.ndarray
    vertical_velocity: np.ndarray

    @property
    def spacing(self) -> float:
        """The column spacing h (m)."""
        return float(self.x[1] - self.x[0]) if self.x.size > 1 else math.nan

    def flux(self, columns: np.ndarray) -> float:
        """Mass flux (kg/s per m of depth, positive out) through the plane over the columns
        selected by the boolean mask ``columns`` (nx,)."""
        return float(-(self.bulk_density * self.vertical_velocity)[columns].sum() * self.spacing)

    def central_columns(self) -> np.ndarray:
        """The grid cells wholly inside the orifice's middle half, |x - centre| <= W/4 (as
        ``orifice_section`` takes the cells wholly inside the orifice): where both codes'
        grains fall freely."""
        h = self.spacing
        return np.abs(self.x - self.center) + 0.5 * h <= 0.25 * self.width + 1e-9 * h


@dataclass(frozen=True)
class WallZoneSpeed:
    """The wall-zone speed at one time (module docstring): level and band (m), the width beside
    each side wall (m), the mass-weighted vertical velocity (m/s, negative downward) over the
    grid columns within that width of either side wall and over those wholly above the orifice."""

    time: float
    level: float
    band: float
    width: float
    wall_speed: float
    channel_speed: float

    @property
    def ratio(self) -> float:
        """wall_speed / channel_speed: 1 a plug, 0 standing sides (NaN for a channel at rest)."""
        return self.wall_speed / self.channel_speed if self.channel_speed != 0.0 else math.nan


@dataclass(frozen=True)
class Plan:
    """What to observe: surface times and the velocity time (s), velocity levels and band (m),
    the steady-rate window start and end (s; end None = end of the data), the surface fraction
    and bed height (m), how far a snapshot's time may be from the time asked for (s), the
    snapshot times (s) of the time-mean velocity profiles (none: no mean profile), the
    orifice (centre, width) in m to read the orifice section at (None: no section), and the
    times (s), height and side-wall width (m) of the wall-zone speeds (no times, or no orifice
    to bound the channel: none)."""

    surface_times: tuple[float, ...] = SURFACE_TIMES
    velocity_time: float = VELOCITY_TIME
    velocity_levels: tuple[float, ...] = VELOCITY_HEIGHTS
    band: float = DEFAULT_BAND
    steady_start: float = STEADY_START
    steady_end: float | None = None
    surface_fraction: float = SURFACE_FRACTION
    bed: float = 0.0
    time_tolerance: float = TIME_TOLERANCE
    velocity_window_times: tuple[float, ...] = ()
    orifice: tuple[float, float] | None = None
    orifice_level: float = ORIFICE_LEVEL
    wall_zone_times: tuple[float, ...] = ()
    wall_zone_level: float = VELOCITY_HEIGHTS[-1]
    wall_zone_width: float = WALL_ZONE_WIDTH

    @property
    def times(self) -> tuple[float, ...]:
        """Every time a profile is read at and a snapshot kept for (sorted, without repeats)."""
        return tuple(sorted(set(self.surface_times) | {self.velocity_time} | set(self.velocity_window_times)))

    @property
    def field_times(self) -> tuple[float, ...]:
        """Every time a code's fields are needed at: ``times`` and the wall-zone series."""
        return tuple(sorted(set(self.times) | set(self.wall_zone_times)))


@dataclass
class Observables:
    """Everything one code's run gives: profiles, discharge, steady rate, the settled bulk
    density (kg/m^3) the surface was defined with, and the fields at the plan's times."""

    surfaces: list[SurfaceProfile]
    velocities: list[VelocityProfile]
    discharge: Discharge
    steady: SteadyRate
    settled_density: float
    snapshots: list[Fields]
    orifice_sections: list[OrificeSection] = field(default_factory=list)
    mean_velocities: list[MeanVelocityProfile] = field(default_factory=list)
    wall_zones: list[WallZoneSpeed] = field(default_factory=list)
    orifice_profile: OrificeProfile | None = None


# ------------------------------------------------------------------ observables of fields


def settled_bulk_density(fields: Fields) -> float:
    """rho_b, kg/m^3: median bulk density over the points at least half the field's 99th
    percentile (module docstring). Raises ValidationError for a field without material."""
    density = fields.bulk_density
    top = float(np.percentile(density, 99.0))
    if not top > 0.0:
        raise ValidationError(f"the fields at t = {fields.time:g} s hold no material (bulk density is "
                              "zero almost everywhere), so there is no settled fill to measure")
    return float(np.median(density[density >= 0.5 * top]))


def free_surface(fields: Fields, threshold: float, bed: float = 0.0) -> SurfaceProfile:
    """h(x), m, per grid column: the highest height at or above ``bed`` where bulk_density
    (ny, nx) crosses ``threshold`` (kg/m^3) from above, linear between grid points; ``bed``
    for a column with no point at the threshold; the top grid point if the column is full."""
    y = fields.grid.y
    rows = np.flatnonzero(y >= bed - 1e-12)
    density, heights = fields.bulk_density[rows], y[rows]
    dense = density >= threshold                                   # (m, nx)
    count = dense.shape[0]
    top = count - 1 - np.argmax(dense[::-1], axis=0)               # highest dense row per column
    height = np.full(fields.grid.nx, float(bed))
    filled = dense.any(axis=0)
    interior = filled & (top < count - 1)
    columns = np.flatnonzero(interior)
    below, above = density[top[columns], columns], density[top[columns] + 1, columns]
    # below >= threshold > above, so the fraction lies in [0, 1)
    height[columns] = heights[top[columns]] + (below - threshold) / (below - above) * fields.grid.spacing
    height[filled & (top == count - 1)] = heights[-1]
    return SurfaceProfile(time=fields.time, x=fields.grid.x, height=height, threshold=float(threshold))


def _linear_in_y(values: np.ndarray, y: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """values (ny, nx) on grid heights y (ny,), linearly interpolated to nodes (k,): (k, nx)."""
    low = np.clip(np.searchsorted(y, nodes, side="right") - 1, 0, y.size - 2)
    fraction = ((nodes - y[low]) / (y[low + 1] - y[low]))[:, None]
    return (1.0 - fraction) * values[low] + fraction * values[low + 1]


def _trapezoid(values: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Trapezoid rule along axis 0: values (k, nx) at nodes (k,) -> (nx,)."""
    return (0.5 * (values[1:] + values[:-1]) * np.diff(nodes)[:, None]).sum(axis=0)


def _band_integrals(fields: Fields, level: float, band: float) -> tuple[np.ndarray, np.ndarray]:
    """integral(rho dy) and integral(rho v_y dy) (nx,) over [level - band, level + band] (m),
    rho and rho v_y linear between grid points: exact trapezoids on the band's ends and the
    grid heights inside it."""
    y = fields.grid.y
    low, high = level - band, level + band
    if band <= 0.0 or low < y[0] - 1e-12 or high > y[-1] + 1e-12:
        raise ValidationError(f"the velocity band {low * 1000:.4g} to {high * 1000:.4g} mm lies outside the "
                              f"fields' grid ({y[0] * 1000:.4g} to {y[-1] * 1000:.4g} mm) or is empty")
    nodes = np.concatenate(([low], y[(y > low) & (y < high)], [high]))
    density = _linear_in_y(fields.bulk_density, y, nodes)
    momentum = _linear_in_y(fields.bulk_density * fields.velocity[:, :, 1], y, nodes)
    return _trapezoid(density, nodes), _trapezoid(momentum, nodes)


def _ratio(momentum: np.ndarray, mass: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mass > 0.0, momentum / mass, np.nan)


def vertical_velocity_profile(fields: Fields, level: float, band: float = DEFAULT_BAND) -> VelocityProfile:
    """Mass-weighted vertical velocity (nx,) m/s over [level - band, level + band] (m):
    integral(rho v_y dy) / integral(rho dy) (``_band_integrals``); NaN where the band is empty."""
    mass, momentum = _band_integrals(fields, level, band)
    return VelocityProfile(time=fields.time, level=float(level), band=float(band), x=fields.grid.x,
                           vertical_velocity=_ratio(momentum, mass))


def mean_velocity_profile(series: Sequence[Fields], level: float, band: float = DEFAULT_BAND) -> MeanVelocityProfile:
    """Time-mean vertical velocity (nx,) m/s over the band and the snapshots of ``series``:
    sum of the band momenta over the sum of the band masses (module docstring)."""
    if not series:
        raise ValidationError("a time-mean velocity profile needs at least one snapshot")
    integrals = [_band_integrals(fields, level, band) for fields in series]
    mass = np.sum([m for m, _ in integrals], axis=0)
    momentum = np.sum([q for _, q in integrals], axis=0)
    times = [float(fields.time) for fields in series]
    return MeanVelocityProfile(start=min(times), end=max(times), snapshots=len(times), level=float(level),
                               band=float(band), x=series[0].grid.x, vertical_velocity=_ratio(momentum, mass))


def _plane(fields: Fields, level: float, what: str) -> tuple[np.ndarray, np.ndarray]:
    """bulk_density and rho v_y (nx,) at height ``level`` (m), linear in y between grid rows;
    a one-line ValidationError naming ``what`` when the level is outside the grid."""
    y = fields.grid.y
    if not y[0] <= level <= y[-1]:
        raise ValidationError(f"the {what} at {level * 1000:g} mm lies outside the fields' grid "
                              f"({y[0] * 1000:.4g} to {y[-1] * 1000:.4g} mm)")
    node = np.array([level])
    return (_linear_in_y(fields.bulk_density, y, node)[0],
            _linear_in_y(fields.bulk_density * fields.velocity[:, :, 1], y, node)[0])


def orifice_section(fields: Fields, center: float, width: float, level: float) -> OrificeSection:
    """The orifice section of ``fields`` at ``level`` (m) for the orifice [center - width/2,
    center + width/2] (m): mean bulk density over the grid cells wholly inside it, the mass
    flux over all columns, and the outflow speed flux / (density width) (module docstring).
    bulk_density and rho v_y are taken linear in y between grid rows."""
    x, h = fields.grid.x, fields.grid.spacing
    plane_density, plane_momentum = _plane(fields, level, "orifice section")
    columns = np.abs(x - center) + 0.5 * h <= 0.5 * width + 1e-9 * h
    if not columns.any():
        raise ValidationError(f"no grid cell lies wholly inside the orifice {center * 1000:g} +- {width * 500:g} mm "
                              f"(grid spacing {h * 1000:g} mm)")
    density = float(plane_density[columns].mean())
    flux = float(-plane_momentum.sum() * h)
    span = (float(x[columns][0] - 0.5 * h), float(x[columns][-1] + 0.5 * h))
    speed = flux / (density * width) if density > 0.0 else math.nan
    return OrificeSection(time=fields.time, level=float(level), width=float(width), span=span, bulk_density=density,
                          outflow_speed=speed, mass_flux=flux)


def orifice_profile(series: Sequence[Fields], center: float, width: float, level: float) -> OrificeProfile:
    """The orifice plane of ``series`` at ``level`` (m) across the width: bulk density and
    rho v_y taken linear in y between grid rows (as ``orifice_section``), the density averaged
    over the snapshots, the velocity sum(rho v_y) / sum(rho) over them (a mass-weighted time
    mean, NaN where no mass passed); the orifice [center - width/2, center + width/2] (m) is
    kept with it."""
    if not series:
        raise ValidationError("an orifice profile needs at least one snapshot")
    planes = [_plane(fields, level, "orifice profile") for fields in series]
    density = np.sum([rho for rho, _ in planes], axis=0)
    momentum = np.sum([q for _, q in planes], axis=0)
    times = [float(f.time) for f in series]
    return OrificeProfile(start=min(times), end=max(times), snapshots=len(times), level=float(level),
                          center=float(center), width=float(width), x=series[0].grid.x,
                          bulk_density=density / len(series), vertical_velocity=_ratio(momentum, density))


def wall_zone_speed(fields: Fields, level: float, band: float, width: float,
                    orifice: tuple[float, float]) -> WallZoneSpeed:
    """The wall-zone and channel speeds of ``fields`` over [level - band, level + band] (m):
    the columns wholly within ``width`` (m) of either side of the grid (its side walls) and
    those wholly inside ``orifice`` = (centre, width) (m) (module docstring)."""
    grid = fields.grid
    x, h = grid.x, grid.spacing
    left, right = grid.x_low, grid.x_low + grid.nx * h
    slack = 1e-9 * h
    walls = (x + 0.5 * h <= left + width + slack) | (x - 0.5 * h >= right - width - slack)
    channel = np.abs(x - orifice[0]) + 0.5 * h <= 0.5 * orifice[1] + slack
    if not walls.any() or not channel.any():
        raise ValidationError(f"no grid column lies wholly within {width * 1000:g} mm of a side wall or inside the "
                              f"orifice {orifice[0] * 1000:g} +- {orifice[1] * 500:g} mm (grid spacing {h * 1000:g} mm)")
    mass, momentum = _band_integrals(fields, level, band)

    def speed(columns: np.ndarray) -> float:
        total = float(mass[columns].sum())
        return float(momentum[columns].sum()) / total if total > 0.0 else math.nan

    return WallZoneSpeed(time=fields.time, level=float(level), band=float(band), width=float(width),
                         wall_speed=speed(walls), channel_speed=speed(channel))


def within(speeds: Sequence[WallZoneSpeed], window: tuple[float, float]) -> list[WallZoneSpeed]:
    """The entries of ``speeds`` whose time lies in ``window`` (s, to ``TIME_TOLERANCE``)."""
    return [s for s in speeds if window[0] - TIME_TOLERANCE <= s.time <= window[1] + TIME_TOLERANCE]


def mean_wall_zone(speeds: Sequence[WallZoneSpeed]) -> tuple[float, float]:
    """(wall-zone, channel) speed (m/s) averaged over the entries of ``speeds`` (non-empty)."""
    return (float(np.mean([s.wall_speed for s in speeds])), float(np.mean([s.channel_speed for s in speeds])))


def stall_time(speeds: Sequence[WallZoneSpeed], ratio: float) -> float:
    """The first time (s) from which on the wall zones move at under ``ratio`` of the channel's
    speed at every later time of ``speeds``; NaN if they never stay below it (the last time
    alone below it counts: a run that ends stalled has stalled)."""
    stalled = math.nan
    for entry in sorted(speeds, key=lambda s: s.time):
        if entry.ratio < ratio:
            stalled = entry.time if math.isnan(stalled) else stalled
        else:
            stalled = math.nan
    return stalled


def steady_window(last_time: float, start: float = STEADY_START, end: float | None = None) -> tuple[float, float]:
    """(start, end) s of the steady-rate fit: [start, end or last_time]; a run ending before
    2 x start (0.4 s by default) uses its second half instead."""
    end = last_time if end is None else min(end, last_time)
    if end < 2.0 * start:
        start = 0.5 * end
    return float(start), float(end)


def steady_rate(discharge: Discharge, window: tuple[float, float]) -> SteadyRate:
    """-slope of the least-squares line through M(t) in ``window`` (s): kg/s per metre."""
    chosen = (discharge.time >= window[0] - 1e-9) & (discharge.time <= window[1] + 1e-9)
    if chosen.sum() < 3:
        raise ValidationError(f"the steady-rate window {window[0]:g} to {window[1]:g} s holds "
                              f"{int(chosen.sum())} discharge samples; it needs at least 3")
    time, mass = discharge.time[chosen], discharge.mass_inside[chosen]
    slope, residual = mass_slope(time, mass)
    return SteadyRate(rate=-slope, window=(float(window[0]), float(window[1])), samples=int(chosen.sum()),
                      residual=residual, standard_error=rate_standard_error(time, mass))


def pick(series: Sequence[Fields], time: float, tolerance: float, source: str) -> Fields:
    """The fields of ``series`` at ``time`` (s, within ``tolerance``), or a ValidationError."""
    if not series:
        raise ValidationError(f"{source} holds no snapshots")
    times = np.array([fields.time for fields in series])
    nearest = int(np.argmin(np.abs(times - time)))
    if abs(times[nearest] - time) > tolerance:
        raise ValidationError(f"{source} has no snapshot at t = {time:g} s (its snapshots span "
                              f"{times.min():g} to {times.max():g} s)")
    return series[nearest]


def observe(series: Sequence[Fields], discharge: Discharge, plan: Plan, source: str,
            window: tuple[float, float] | None = None) -> Observables:
    """Every observable of one code: ``series`` holds the earliest (settled) snapshot and one
    at each of the plan's times; window (s) overrides the plan's steady-rate window (the
    campaign passes the one common to both codes)."""
    ordered = sorted(series, key=lambda fields: fields.time)
    settled = settled_bulk_density(ordered[0])
    threshold = plan.surface_fraction * settled
    surfaces = [free_surface(pick(ordered, t, plan.time_tolerance, source), threshold, plan.bed)
                for t in plan.surface_times]
    at_velocity_time = pick(ordered, plan.velocity_time, plan.time_tolerance, source)
    velocities = [vertical_velocity_profile(at_velocity_time, level + plan.bed, plan.band)
                  for level in plan.velocity_levels]
    if discharge.time.size == 0:
        raise ValidationError(f"the discharge record of {source} is empty")
    window = window or steady_window(float(discharge.time[-1]), plan.steady_start, plan.steady_end)
    snapshots = [pick(ordered, t, plan.time_tolerance, source) for t in plan.times]
    over_window = [pick(ordered, t, plan.time_tolerance, source) for t in plan.velocity_window_times]
    means = [mean_velocity_profile(over_window, level + plan.bed, plan.band)
             for level in plan.velocity_levels] if over_window else []
    sections = [] if plan.orifice is None else [
        orifice_section(snapshot, plan.orifice[0], plan.orifice[1], plan.bed + plan.orifice_level)
        for snapshot in snapshots]
    walls = [] if plan.orifice is None else [
        wall_zone_speed(pick(ordered, t, plan.time_tolerance, source), plan.bed + plan.wall_zone_level, plan.band,
                        plan.wall_zone_width, plan.orifice) for t in plan.wall_zone_times]
    across = None if plan.orifice is None or not over_window else orifice_profile(
        over_window, plan.orifice[0], plan.orifice[1], plan.bed + plan.orifice_level)
    return Observables(surfaces=surfaces, velocities=velocities, discharge=discharge,
                       steady=steady_rate(discharge, window), settled_density=settled,
                       snapshots=snapshots, orifice_sections=sections, mean_velocities=means, wall_zones=walls,
                       orifice_profile=across)


# ------------------------------------------------------------------ particles -> fields


def particles_to_fields(position: np.ndarray, velocity: np.ndarray, particle_mass: float, density: float,
                        grid: Grid, width: float, time: float) -> Fields:
    """Depth-averaged fields of WC-MPS particles on ``grid`` (the same coarse-graining as the
    DEM, side walls folded). position (N, 2 or 3) m; velocity (N, 2 or 3) m/s; particle_mass:
    rho0 l0^2, kg per metre of depth; density: rho0, kg/m^3, which makes ``solid_fraction`` the
    fill fraction (1 in the bulk); width: kernel sigma, m; depth D = 1 m."""
    count = position.shape[0]
    velocity3 = np.zeros((count, 3))
    velocity3[:, :velocity.shape[1]] = velocity[:, :3]
    mass = np.full(count, float(particle_mass))
    return coarse_grain(position[:, :2], velocity3, mass, mass / density, grid, width, depth=1.0,
                        time=time, fold_x=True)


# ------------------------------------------------------------------ reading both codes' output


@dataclass(frozen=True)
class ParticleRun:
    """A ``wcmps run`` folder: snapshot (time s, path) entries, l0 (m), rho0 (kg/m^3),
    and its run.json."""

    folder: Path
    entries: list[tuple[float, Path]]
    l0: float
    density: float
    metadata: dict

    @property
    def particle_mass(self) -> float:
        """rho0 l0^2, kg per metre of depth (the mass of one lattice cell)."""
        return self.density * self.l0 ** 2


def open_particle_run(folder: str | Path) -> ParticleRun:
    """Check and open a ``wcmps run`` folder (run.json, vtk/particles.pvd)."""
    folder = Path(folder)
    run_json, pvd = folder / "run.json", folder / "vtk" / "particles.pvd"
    for path in (run_json, pvd):
        if not path.is_file():
            raise ValidationError(f"{folder} is not a complete wcmps run: {path.name} is missing")
    metadata = json.loads(run_json.read_text())
    try:
        l0, density = float(metadata["lattice"]["l0_m"]), float(metadata["material"]["density"])
    except (KeyError, TypeError):
        raise ValidationError(f"{run_json} lacks lattice.l0_m or material.density") from None
    entries = read_pvd(pvd)
    if not entries:
        raise ValidationError(f"{pvd} lists no snapshots")
    return ParticleRun(folder=folder, entries=entries, l0=l0, density=density, metadata=metadata)


def read_particle_snapshot(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions (M, 2) m and velocities (M, 3) m/s of the granular particles of a snapshot."""
    import meshio

    if not path.is_file():
        raise ValidationError(f"snapshot {path} is listed in the .pvd but missing")
    mesh = meshio.read(path)
    missing = [name for name in WCMPS_FIELDS if name not in mesh.point_data]
    if missing:
        raise ValidationError(f"{path} has no point field {missing[0]!r} (the observables need "
                              f"{', '.join(WCMPS_FIELDS)})")
    from wcmps.particles import FLUID

    granular = np.asarray(mesh.point_data["kind"]).reshape(-1) == FLUID
    return mesh.points[granular, :2], np.asarray(mesh.point_data["velocity"])[granular]


def particle_fields(run: ParticleRun, times: Iterable[float], grid: Grid, width: float,
                    tolerance: float = TIME_TOLERANCE) -> list[Fields]:
    """Coarse-grained fields of a run's earliest snapshot (the settled fill) and of those at
    ``times`` (s), on ``grid`` with kernel sigma ``width`` (m)."""
    available = np.array([t for t, _ in run.entries])
    wanted = [0] + [int(np.argmin(np.abs(available - t))) for t in times]
    for t, index in zip(times, wanted[1:]):
        if abs(available[index] - t) > tolerance:
            raise ValidationError(f"the WC-MPS run {run.folder} has no snapshot at t = {t:g} s (its snapshots "
                                  f"span {available.min():g} to {available.max():g} s)")
    fields = []
    for index in sorted(set(wanted)):
        time, path = run.entries[index]
        position, velocity = read_particle_snapshot(path)
        fields.append(particles_to_fields(position, velocity, run.particle_mass, run.density, grid, width, time))
    return fields


def _columns(path: Path, needed: Sequence[str]) -> pd.DataFrame:
    """The named columns of a CSV as floats (rows in file order); ValidationError if the file is
    missing, has no rows or lacks a column."""
    if not path.is_file():
        raise ValidationError(f"{path} is missing")
    try:
        frame = pd.read_csv(path)
    except pd.errors.EmptyDataError:  # not even a header
        frame = pd.DataFrame()
    missing = [name for name in needed if name not in frame.columns]
    if missing or frame.empty:
        raise ValidationError(f"{path} has no rows or no column {(missing or needed)[0]!r} (needs "
                              f"{', '.join(needed)})")
    return frame[list(needed)].astype(float)


def _arrays(frame: pd.DataFrame, *names: str) -> list[np.ndarray]:
    """The named columns of ``frame`` as float arrays (n,), copied: pandas' own are read-only views
    (copy-on-write), and a reader's caller may change its arrays in place."""
    return [frame[name].to_numpy(dtype=float, copy=True) for name in names]


def _increasing(discharge: Discharge) -> Discharge:
    """Drop repeated log times (the solver's final log may repeat the last one), keeping the last."""
    time = discharge.time
    keep = np.append(time[1:] > time[:-1], True)
    return Discharge(time[keep], discharge.mass_inside[keep], discharge.discharged[keep])


def read_particle_discharge(path: str | Path) -> Discharge:
    """A WC-MPS ``discharge.csv`` (already per metre of depth)."""
    data = _columns(Path(path), ("time_s", "mass_inside_kg_per_m", "discharged_mass_kg_per_m"))
    return _increasing(Discharge(*_arrays(data, "time_s", "mass_inside_kg_per_m", "discharged_mass_kg_per_m")))


def read_dem_discharge(path: str | Path, depth: float) -> Discharge:
    """A DEM ``discharge.csv`` (full-depth kg) divided by the depth (m): kg per metre."""
    data = _columns(Path(path), ("time_s", "discharged_mass_kg", "mass_in_silo_kg"))
    time, inside, discharged = _arrays(data, "time_s", "mass_in_silo_kg", "discharged_mass_kg")
    return _increasing(Discharge(time, inside / depth, discharged / depth))


@dataclass(frozen=True)
class Reference:
    """A stored DEM reference: fields at every stored time, discharge per metre, depth (m),
    coarse-graining kernel width (m), and its setup and run metadata."""

    folder: Path
    fields: list[Fields]
    discharge: Discharge
    depth: float
    kernel_width: float
    setup: dict
    metadata: dict

    @property
    def grid(self) -> Grid:
        return self.fields[0].grid

    @property
    def times(self) -> list[float]:
        return [fields.time for fields in self.fields]


def read_field_file(path: Path) -> Fields:
    """One reference ``.vti``, with a one-line error for a missing file or field."""
    if not path.is_file():
        raise ValidationError(f"reference field file {path} is listed in fields.pvd but missing")
    try:
        return read_fields(path)
    except KeyError as missing:
        raise ValidationError(f"{path} has no point field {missing} (the observables need "
                              f"{', '.join(DEM_FIELDS)})") from None


def load_reference(folder: str | Path) -> Reference:
    """Read a reference folder made by ``dem_reference.pipeline.reduce_to_reference``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValidationError(f"DEM reference {folder} does not exist (make it with `wcmps dem SCENE.toml "
                              "--out RUN` and `python3 -m dem_reference --reduce RUN --reference DIR`, or "
                              "point --reference at one)")
    setup_path, pvd = folder / "dem_setup.json", folder / "fields" / "fields.pvd"
    for path in (setup_path, pvd):
        if not path.is_file():
            raise ValidationError(f"DEM reference {folder} is incomplete: {path.relative_to(folder)} is missing")
    setup = json.loads(setup_path.read_text())
    try:
        depth, width = float(setup["depth"]), float(setup["coarse_grain_width"])
    except KeyError as missing:
        raise ValidationError(f"{setup_path} lacks {missing}") from None
    entries = read_pvd(pvd)
    if not entries:
        raise ValidationError(f"{pvd} lists no field files")
    fields = [read_field_file(path) for _, path in entries]
    # the .pvd's times are the series' times (a .vti's own TimeValue is a copy of them)
    fields = [Fields(time=t, grid=f.grid, depth=f.depth, solid_fraction=f.solid_fraction,
                     bulk_density=f.bulk_density, velocity=f.velocity) for (t, _), f in zip(entries, fields)]
    metadata_path = folder / "run_metadata.json"
    metadata = json.loads(metadata_path.read_text()) if metadata_path.is_file() else {}
    return Reference(folder=folder, fields=fields, discharge=read_dem_discharge(folder / "discharge.csv", depth),
                     depth=depth, kernel_width=width, setup=setup, metadata=metadata)


def observe_reference(reference: Reference, plan: Plan, window: tuple[float, float] | None = None) -> Observables:
    return observe(reference.fields, reference.discharge, plan, f"the DEM reference {reference.folder}", window)


def observe_particle_run(folder: str | Path, grid: Grid, width: float, plan: Plan,
                         window: tuple[float, float] | None = None) -> Observables:
    """The observables of a ``wcmps run`` folder on the reference's ``grid`` and kernel ``width``."""
    run = open_particle_run(folder)
    fields = particle_fields(run, plan.field_times, grid, width, plan.time_tolerance)
    discharge = read_particle_discharge(Path(folder) / "discharge.csv")
    return observe(fields, discharge, plan, f"the WC-MPS run {folder}", window)


# ------------------------------------------------------------------ writing and reading back

SURFACE_CSV, VELOCITY_CSV, DISCHARGE_CSV, STEADY_CSV = "surface.csv", "vertical_velocity.csv", "discharge.csv", "steady_rate.csv"
ORIFICE_CSV, MEAN_VELOCITY_CSV, WALL_ZONE_CSV = "orifice_section.csv", "vertical_velocity_mean.csv", "wall_zone.csv"
ORIFICE_PROFILE_CSV = "orifice_profile.csv"
ORIFICE_PROFILE_COLUMNS = ("window_start_s", "window_end_s", "snapshots", "level_m", "orifice_center_m",
                           "orifice_width_m", "x_m", "bulk_density_kg_per_m3", "vertical_velocity_m_per_s")
WALL_ZONE_COLUMNS = ("time_s", "level_m", "band_m", "width_m", "wall_speed_m_per_s", "channel_speed_m_per_s")
MEAN_VELOCITY_COLUMNS = ("window_start_s", "window_end_s", "snapshots", "level_m", "band_m", "x_m",
                         "vertical_velocity_m_per_s")
ORIFICE_COLUMNS = ("time_s", "level_m", "width_m", "span_low_m", "span_high_m", "bulk_density_kg_per_m3",
                   "outflow_speed_m_per_s", "mass_flux_kg_per_s_per_m")
SURFACE_COLUMNS = ("time_s", "x_m", "height_m", "threshold_kg_per_m3")
VELOCITY_COLUMNS = ("time_s", "level_m", "band_m", "x_m", "vertical_velocity_m_per_s")
DISCHARGE_COLUMNS = ("time_s", "mass_inside_kg_per_m", "discharged_mass_kg_per_m", "discharge_rate_kg_per_s_per_m")
STEADY_COLUMNS = ("rate_kg_per_s_per_m", "window_start_s", "window_end_s", "samples", "residual_kg_per_m",
                  "settled_bulk_density_kg_per_m3", "rate_standard_error_kg_per_s_per_m")


def _number(value: float) -> str:
    """Nine significant digits: read back, a value differs from the one written by < 1e-8."""
    return "nan" if not math.isfinite(value) else f"{value:.9g}"


def _write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[float]]) -> None:
    """rows as a CSV under ``header``, every value in :func:`_number`'s format."""
    frame = pd.DataFrame([[float(value) for value in row] for row in rows], columns=list(header), dtype=float)
    # "\r\n": the csv module's line end, so that a rewritten file is byte for byte the earlier one
    frame.to_csv(path, index=False, float_format=_number, na_rep="nan", lineterminator="\r\n")


def _write_polyline(path: Path, points: np.ndarray, point_data: dict[str, np.ndarray]) -> None:
    """A polyline through points (n, 3) as a ``.vtu`` of n - 1 line segments (ParaView shows it
    as one line), with point data."""
    import meshio

    segments = np.column_stack([np.arange(len(points) - 1), np.arange(1, len(points))]).astype(np.int64)
    meshio.write(path, meshio.Mesh(points, [("line", segments)], point_data=point_data),
                 file_format="vtu", compression=None)


def write_observables(folder: str | Path, observables: Observables, snapshots: bool = False) -> Path:
    """CSV and VTK of every observable into ``folder`` (created): surface.csv +
    surface_<k>.vtu + surface.pvd, vertical_velocity.csv + vertical_velocity_z<mm>mm.vtu,
    discharge.csv (the time series), steady_rate.csv, vertical_velocity_mean.csv (when the
    plan has a window), orifice_section.csv (when it named an orifice), orifice_profile.csv
    (when it named an orifice and has a window) and wall_zone.csv (when it has wall-zone times
    too); with
    ``snapshots`` also the fields at the plan's times (fields_<k>.vti + fields.pvd)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    _write_csv(folder / SURFACE_CSV, SURFACE_COLUMNS,
               ((s.time, x, h, s.threshold) for s in observables.surfaces for x, h in zip(s.x, s.height)))
    entries = []
    for index, surface in enumerate(observables.surfaces):
        name = f"surface_{index:05d}.vtu"
        points = np.column_stack([surface.x, surface.height, np.zeros_like(surface.x)])
        _write_polyline(folder / name, points, {"height": surface.height})
        entries.append((surface.time, name))
    write_pvd(folder / "surface.pvd", entries)
    _write_csv(folder / VELOCITY_CSV, VELOCITY_COLUMNS,
               ((v.time, v.level, v.band, x, w) for v in observables.velocities
                for x, w in zip(v.x, v.vertical_velocity)))
    for profile in observables.velocities:
        points = np.column_stack([profile.x, np.full_like(profile.x, profile.level), np.zeros_like(profile.x)])
        vectors = np.zeros_like(points)
        vectors[:, 1] = profile.vertical_velocity
        _write_polyline(folder / f"vertical_velocity_z{profile.level * 1000:.0f}mm.vtu", points,
                        {"vertical_velocity": profile.vertical_velocity, "velocity": vectors})
    d = observables.discharge
    _write_csv(folder / DISCHARGE_CSV, DISCHARGE_COLUMNS, zip(d.time, d.mass_inside, d.discharged, d.rate))
    s = observables.steady
    _write_csv(folder / STEADY_CSV, STEADY_COLUMNS,
               [(s.rate, s.window[0], s.window[1], s.samples, s.residual, observables.settled_density,
                 s.standard_error)])
    if observables.mean_velocities:
        _write_csv(folder / MEAN_VELOCITY_CSV, MEAN_VELOCITY_COLUMNS,
                   ((m.start, m.end, m.snapshots, m.level, m.band, x, w) for m in observables.mean_velocities
                    for x, w in zip(m.x, m.vertical_velocity)))
    if observables.orifice_sections:
        _write_csv(folder / ORIFICE_CSV, ORIFICE_COLUMNS,
                   ((o.time, o.level, o.width, o.span[0], o.span[1], o.bulk_density, o.outflow_speed, o.mass_flux)
                    for o in observables.orifice_sections))
    if observables.orifice_profile is not None:
        o = observables.orifice_profile
        _write_csv(folder / ORIFICE_PROFILE_CSV, ORIFICE_PROFILE_COLUMNS,
                   ((o.start, o.end, o.snapshots, o.level, o.center, o.width, x, rho, v)
                    for x, rho, v in zip(o.x, o.bulk_density, o.vertical_velocity)))
    if observables.wall_zones:
        _write_csv(folder / WALL_ZONE_CSV, WALL_ZONE_COLUMNS,
                   ((w.time, w.level, w.band, w.width, w.wall_speed, w.channel_speed) for w in observables.wall_zones))
    if snapshots:
        from dem_reference.coarse_grain import write_field_series

        write_field_series(observables.snapshots, folder, name="fields")
    return folder


def _groups(frame: pd.DataFrame, keys: Sequence[str]) -> Iterable[tuple[tuple[float, ...], pd.DataFrame]]:
    """(values of ``keys``, rows holding them) per distinct key, in order of first appearance."""
    return frame.groupby(list(keys), sort=False)


def _surface(time: float, rows: pd.DataFrame) -> SurfaceProfile:
    """One profile from its rows of surface.csv."""
    x, height = _arrays(rows, "x_m", "height_m")
    return SurfaceProfile(time=float(time), x=x, height=height, threshold=float(rows["threshold_kg_per_m3"].iloc[0]))


def read_surfaces(folder: str | Path) -> list[SurfaceProfile]:
    """The surface profiles of ``folder/surface.csv``."""
    data = _columns(Path(folder) / SURFACE_CSV, SURFACE_COLUMNS)
    return [_surface(time, rows) for (time,), rows in _groups(data, ("time_s",))]


def _velocity(time: float, level: float, rows: pd.DataFrame) -> VelocityProfile:
    """One profile from its rows of vertical_velocity.csv."""
    x, velocity = _arrays(rows, "x_m", "vertical_velocity_m_per_s")
    return VelocityProfile(time=float(time), level=float(level), band=float(rows["band_m"].iloc[0]), x=x,
                           vertical_velocity=velocity)


def read_velocities(folder: str | Path) -> list[VelocityProfile]:
    """The velocity profiles of ``folder/vertical_velocity.csv``."""
    data = _columns(Path(folder) / VELOCITY_CSV, VELOCITY_COLUMNS)
    return [_velocity(time, level, rows) for (time, level), rows in _groups(data, ("time_s", "level_m"))]


def read_discharge(folder: str | Path) -> Discharge:
    """The discharge of ``folder/discharge.csv`` as written by :func:`write_observables`."""
    data = _columns(Path(folder) / DISCHARGE_CSV, DISCHARGE_COLUMNS)
    return Discharge(*_arrays(data, "time_s", "mass_inside_kg_per_m", "discharged_mass_kg_per_m"))


def read_steady(folder: str | Path) -> tuple[SteadyRate, float]:
    """The steady rate and the settled bulk density (kg/m^3) of ``folder/steady_rate.csv``."""
    row = _columns(Path(folder) / STEADY_CSV, STEADY_COLUMNS).iloc[0]
    rate = SteadyRate(rate=float(row["rate_kg_per_s_per_m"]),
                      window=(float(row["window_start_s"]), float(row["window_end_s"])),
                      samples=int(row["samples"]), residual=float(row["residual_kg_per_m"]),
                      standard_error=float(row["rate_standard_error_kg_per_s_per_m"]))
    return rate, float(row["settled_bulk_density_kg_per_m3"])


def read_orifice_sections(folder: str | Path) -> list[OrificeSection]:
    """The orifice sections of ``folder/orifice_section.csv``; an empty list when the folder
    has none (observed without an orifice, or written before sections existed)."""
    path = Path(folder) / ORIFICE_CSV
    if not path.is_file():
        return []
    data = _columns(path, ORIFICE_COLUMNS)
    return [OrificeSection(time=float(r.time_s), level=float(r.level_m), width=float(r.width_m),
                           span=(float(r.span_low_m), float(r.span_high_m)),
                           bulk_density=float(r.bulk_density_kg_per_m3), outflow_speed=float(r.outflow_speed_m_per_s),
                           mass_flux=float(r.mass_flux_kg_per_s_per_m)) for r in data.itertuples()]


def read_orifice_profile(folder: str | Path) -> OrificeProfile | None:
    """The orifice profile of ``folder/orifice_profile.csv``; None when the folder has none
    (observed without an orifice or a time-mean window, or written before profiles existed)."""
    path = Path(folder) / ORIFICE_PROFILE_CSV
    if not path.is_file():
        return None
    data = _columns(path, ORIFICE_PROFILE_COLUMNS)
    x, density, velocity = _arrays(data, "x_m", "bulk_density_kg_per_m3", "vertical_velocity_m_per_s")
    first = data.iloc[0]
    return OrificeProfile(start=float(first["window_start_s"]), end=float(first["window_end_s"]),
                          snapshots=int(first["snapshots"]), level=float(first["level_m"]),
                          center=float(first["orifice_center_m"]), width=float(first["orifice_width_m"]),
                          x=x, bulk_density=density, vertical_velocity=velocity)


def read_wall_zones(folder: str | Path) -> list[WallZoneSpeed]:
    """The wall-zone speeds of ``folder/wall_zone.csv``; an empty list when the folder has none."""
    path = Path(folder) / WALL_ZONE_CSV
    if not path.is_file():
        return []
    data = _columns(path, WALL_ZONE_COLUMNS)
    return [WallZoneSpeed(time=float(r.time_s), level=float(r.level_m), band=float(r.band_m), width=float(r.width_m),
                          wall_speed=float(r.wall_speed_m_per_s), channel_speed=float(r.channel_speed_m_per_s))
            for r in data.itertuples()]


def read_mean_velocities(folder: str | Path) -> list[MeanVelocityProfile]:
    """The time-mean velocity profiles of ``folder/vertical_velocity_mean.csv``; an empty list
    when the folder has none."""
    path = Path(folder) / MEAN_VELOCITY_CSV
    if not path.is_file():
        return []
    data = _columns(path, MEAN_VELOCITY_COLUMNS)
    profiles = []
    for (level,), rows in _groups(data, ("level_m",)):
        x, velocity = _arrays(rows, "x_m", "vertical_velocity_m_per_s")
        first = rows.iloc[0]
        profiles.append(MeanVelocityProfile(start=float(first["window_start_s"]), end=float(first["window_end_s"]),
                                            snapshots=int(first["snapshots"]), level=float(level),
                                            band=float(first["band_m"]), x=x, vertical_velocity=velocity))
    return profiles
