"""The campaign report: ``report.md`` and a self-contained ``report.html`` (PNG plots inline as
base64), built only from the files of a report folder (``validation.campaign``):
campaign.json, cases.csv, metrics.csv, convergence.csv and the observables under data/. Every
number and curve shown is read back from those CSVs, so the report and its data cannot
disagree. The one input from outside the folder, the WC-MPS particle snapshots that the
snapshot figure shows, is first copied into data/<case>/ (:func:`stage_particle_snapshots`).
The report is a list of blocks (heading, paragraph, table, figure) rendered twice, as
Markdown and as HTML; tables are pandas DataFrames, rendered by pandas.

Figures are meant for a paper's supplement as they are: every PNG has a PDF (vector) beside
it (the snapshots are VTK renders: raster panels inside vector axes); WC-MPS and DEM differ in
colour and in line style (solid colour-blind-safe colours against black dashed); the surface
panels share one height range; the text names no machine path (the reference by its path in
the repository) and gives the versions of wcmps and of the LIGGGHTS that made the reference.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from wcmps.particles import FLUID
from wcmps.vtk_io import read_pvd, write_pvd

from . import observables as obs

PERCENT = "{:.2f} %"
# black dashed against solid colours: told apart in greyscale and by colour-blind readers
# (drawn above the WC-MPS lines, so its dashes stay visible where the two coincide)
DEM_STYLE = {"color": "k", "ls": "--", "lw": 1.8, "zorder": 3, "label": "DEM (LIGGGHTS)"}
# Okabe & Ito's colour-blind-safe palette, tab:blue first (the single-case colour)
WCMPS_COLOURS = ("tab:blue", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9", "#F0E442")
WCMPS_LINE = {"ls": "-", "lw": 1.5}
TICK_SIZE = 8  # pt: readable at a panel's printed size
REPOSITORY = Path(__file__).resolve().parents[1]
NOT_RECORDED = "not recorded"
PARTICLES_PVD = "particles.pvd"
SNAPSHOT_COLOURS = "magma"
SNAPSHOT_PIXELS = 480  # rendered pixels across the domain: a 1.9 inch panel at 250 dpi
WALL_GREY = "#9a9a9a"


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    text: str


@dataclass(frozen=True)
class Table:
    """A table of display strings (one column per header)."""

    frame: pd.DataFrame

    @classmethod
    def of(cls, header: tuple[str, ...], rows: list[tuple]) -> "Table":
        return cls(pd.DataFrame([[str(cell) for cell in row] for row in rows], columns=list(header)))


@dataclass(frozen=True)
class Figure:
    file: str
    caption: str


# ------------------------------------------------------------------ reading the folder


def read_table(path: Path) -> list[dict[str, str]]:
    """Rows of a CSV as dicts of strings, cells as written (an empty cell is ""); an empty list
    when the file is absent or empty."""
    if not path.is_file():
        return []
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except pd.errors.EmptyDataError:  # not even a header
        return []
    return frame.to_dict("records")


def number(text: str) -> float:
    """A CSV cell as a float; empty cells are NaN."""
    return float(text) if text not in ("", None) else math.nan


def percent(text: str) -> str:
    value = number(text)
    return "n/a" if not math.isfinite(value) else PERCENT.format(100.0 * value)


def _with_reading(text: str) -> str:
    """A mean NRMSE with the paper's reading, e.g. ``8.31 % (accurate)``."""
    from .metrics import reading

    value = number(text)
    return percent(text) if not math.isfinite(value) else f"{percent(text)} ({reading(value)})"


def _figure_number(text: str, digits: str = "{:.3g}") -> str:
    value = number(text)
    return "" if not math.isfinite(value) else digits.format(value)


def _complete_cases(cases: list[dict]) -> list[dict]:
    return [case for case in cases if case["status"] == "complete"]


def _primary_case(cases: list[dict]) -> dict | None:
    """The case the snapshots show: the finest complete one."""
    complete = _complete_cases(cases)
    return min(complete, key=lambda case: number(case["l0_m"])) if complete else None


# ------------------------------------------------------------------ plots


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colours(count: int) -> list[str]:
    """``count`` colours of the colour-blind-safe cycle (repeating beyond its seven)."""
    return [WCMPS_COLOURS[index % len(WCMPS_COLOURS)] for index in range(max(count, 1))]


def _save(figure, path: Path):
    """Write ``path`` (PNG, for the HTML) and the same figure as PDF beside it (vector, for
    print); close the figure and return it (its axes stay readable, e.g. their limits)."""
    plt = _pyplot()
    figure.savefig(path, dpi=150, bbox_inches="tight")
    figure.savefig(path.with_suffix(".pdf"), bbox_inches="tight")
    plt.close(figure)
    return figure


def _finish(figure, axis, xlabel: str, ylabel: str, path: Path):
    """Label a one-axis figure, give it the report's tick size and legend, and save it
    (``_save``: PNG and PDF)."""
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    axis.tick_params(labelsize=TICK_SIZE)
    axis.legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, path)


def shared_limits(curves: list[np.ndarray], margin: float = 0.05) -> tuple[float, float]:
    """One axis range (low, high) holding every finite value of ``curves`` (arrays in the
    plotted unit), widened by ``margin`` of the span on each side; (0, 1) if none is finite."""
    finite = [values[np.isfinite(values)] for values in curves]
    finite = [values for values in finite if values.size]
    if not finite:
        return 0.0, 1.0
    low, high = min(float(v.min()) for v in finite), max(float(v.max()) for v in finite)
    pad = margin * (high - low) if high > low else max(abs(high), 1.0) * margin
    return low - pad, high + pad


def plot_surfaces(folder: Path, cases: list[dict], path: Path):
    """h(x) of the reference and every complete case, one panel per time, all panels on one
    height range (each on its own would magnify a shallow crater into a deep V). Writes
    ``path`` and its PDF; returns the (closed) matplotlib Figure."""
    plt = _pyplot()
    reference = obs.read_surfaces(folder / "data" / "reference")
    complete = _complete_cases(cases)
    columns = min(2, len(reference))
    rows = math.ceil(len(reference) / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(5.0 * columns, 3.4 * rows), squeeze=False)
    runs = {case["case"]: {round(s.time, 9): s for s in obs.read_surfaces(folder / "data" / case["case"])}
            for case in complete}
    heights = []
    for axis, surface in zip(axes.flat, reference):
        axis.plot(surface.x * 1000, surface.height * 1000, **DEM_STYLE)
        heights.append(surface.height * 1000)
        for colour, case in zip(_colours(len(complete)), complete):
            other = runs[case["case"]][round(surface.time, 9)]
            axis.plot(other.x * 1000, other.height * 1000, color=colour, **WCMPS_LINE,
                      label=f"WC-MPS {case['setting']}")
            heights.append(other.height * 1000)
        axis.set_title(f"t = {surface.time:g} s", fontsize=9)
        axis.set_xlabel("x (mm)")
        axis.set_ylabel("free surface h (mm)")
        axis.tick_params(labelsize=TICK_SIZE)
    limits = shared_limits(heights)
    for axis in list(axes.flat)[:len(reference)]:
        axis.set_ylim(*limits)
    for axis in list(axes.flat)[len(reference):]:
        axis.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, path)


def plot_velocities(folder: Path, cases: list[dict], path: Path):
    """v(x) of the reference and every complete case, one panel per level (each its own
    range: the speed differs several-fold between levels). Writes ``path`` and its PDF;
    returns the Figure."""
    plt = _pyplot()
    reference = obs.read_velocities(folder / "data" / "reference")
    complete = _complete_cases(cases)
    figure, axes = plt.subplots(1, len(reference), figsize=(5.0 * len(reference), 3.6), squeeze=False)
    runs = {case["case"]: {(round(v.time, 9), round(v.level, 9)): v
                           for v in obs.read_velocities(folder / "data" / case["case"])} for case in complete}
    # the time-mean profiles, where the campaign had a window: dotted, beside the snapshot's
    reference_means = {round(m.level, 9): m for m in obs.read_mean_velocities(folder / "data" / "reference")}
    run_means = {case["case"]: {round(m.level, 9): m for m in obs.read_mean_velocities(folder / "data" / case["case"])}
                 for case in complete}
    for axis, profile in zip(axes.flat, reference):
        axis.plot(profile.x * 1000, profile.vertical_velocity, **DEM_STYLE)
        mean = reference_means.get(round(profile.level, 9))
        if mean is not None:
            axis.plot(mean.x * 1000, mean.vertical_velocity, color="black", ls=":", lw=1.4,
                      label=f"DEM, mean {mean.start:g}-{mean.end:g} s")
        for colour, case in zip(_colours(len(complete)), complete):
            other = runs[case["case"]][(round(profile.time, 9), round(profile.level, 9))]
            axis.plot(other.x * 1000, other.vertical_velocity, color=colour, **WCMPS_LINE,
                      label=f"WC-MPS {case['setting']}")
            other_mean = run_means[case["case"]].get(round(profile.level, 9))
            if other_mean is not None:
                axis.plot(other_mean.x * 1000, other_mean.vertical_velocity, color=colour, ls=":", lw=1.4,
                          label=f"WC-MPS {case['setting']}, mean")
        title = f"z = {profile.level * 1000:g} mm (band +-{profile.band * 1000:g} mm), t = {profile.time:g} s"
        if mean is not None:
            title += f"\ndotted: mean over {mean.snapshots} snapshots"
        axis.set_title(title, fontsize=9)
        axis.set_xlabel("x (mm)")
        axis.set_ylabel("vertical velocity (m/s)")
        axis.tick_params(labelsize=TICK_SIZE)
    axes.flat[0].legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, path)


def plot_discharge(folder: Path, cases: list[dict], path: Path):
    """Mass out of the silo, M(0) - M(t), against time. Writes ``path`` and its PDF; returns
    the Figure."""
    plt = _pyplot()
    figure, axis = plt.subplots(figsize=(6.0, 4.0))
    reference = obs.read_discharge(folder / "data" / "reference")
    axis.plot(reference.time, reference.mass_inside[0] - reference.mass_inside, **DEM_STYLE)
    complete = _complete_cases(cases)
    for colour, case in zip(_colours(len(complete)), complete):
        run = obs.read_discharge(folder / "data" / case["case"])
        axis.plot(run.time, run.mass_inside[0] - run.mass_inside, color=colour, **WCMPS_LINE,
                  label=f"WC-MPS {case['setting']}")
    return _finish(figure, axis, "t (s) after opening", "discharged mass M(0) - M(t) (kg/m)", path)


def plot_wall_zones(folder: Path, cases: list[dict], path: Path):
    """The wall-zone speed (left) and its ratio to the channel's (right) against time, at the
    plan's wall-zone height, the DEM and each complete case. Writes ``path`` and its PDF."""
    plt = _pyplot()
    figure, (speed_axis, ratio_axis) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    reference = obs.read_wall_zones(folder / "data" / "reference")
    series = [(DEM_STYLE["label"], DEM_STYLE, reference)]
    complete = _complete_cases(cases)
    for colour, case in zip(_colours(len(complete)), complete):
        series.append((f"WC-MPS {case['setting']}", {"color": colour, **WCMPS_LINE},
                       obs.read_wall_zones(folder / "data" / case["case"])))
    for label, style, speeds in series:
        if not speeds:
            continue
        times = [s.time for s in speeds]
        speed_axis.plot(times, [-s.wall_speed for s in speeds], **{**style, "label": label})
        ratio_axis.plot(times, [s.ratio for s in speeds], **{**style, "label": label})
    where = (f" at {reference[0].level * 1000:g} mm, within {reference[0].width * 1000:g} mm of the side walls"
             if reference else "")
    speed_axis.set_ylabel("downward speed beside the walls (m/s)")
    ratio_axis.set_ylabel("wall zones / channel")
    ratio_axis.axhline(obs.STALL_RATIO, color="0.6", linewidth=0.8, linestyle=":")
    for axis in (speed_axis, ratio_axis):
        axis.set_xlabel("t (s) after opening")
        axis.tick_params(labelsize=TICK_SIZE)
    speed_axis.set_title("wall zones" + where, fontsize=8)
    ratio_axis.legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, path)


def plot_orifice_profiles(folder: Path, cases: list[dict], path: Path):
    """The orifice plane across the width, time-mean over the window: bulk density over each
    code's settled density (left) and downward speed (right) against x, the DEM and each
    complete case, the orifice's edges and its middle half marked. Writes ``path`` and its PDF."""
    plt = _pyplot()
    figure, (density_axis, speed_axis) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    reference = obs.read_orifice_profile(folder / "data" / "reference")
    series = [(DEM_STYLE["label"], DEM_STYLE, folder / "data" / "reference")]
    complete = _complete_cases(cases)
    for colour, case in zip(_colours(len(complete)), complete):
        series.append((f"WC-MPS {case['setting']}", {"color": colour, **WCMPS_LINE}, folder / "data" / case["case"]))
    for label, style, data in series:
        profile = obs.read_orifice_profile(data)
        if profile is None:
            continue
        settled = obs.read_steady(data)[1]
        density_axis.plot(profile.x * 1000, profile.bulk_density / settled, **{**style, "label": label})
        speed_axis.plot(profile.x * 1000, -profile.vertical_velocity, **{**style, "label": label})
    for axis in (density_axis, speed_axis):
        for edge in (-0.5, 0.5):
            axis.axvline((reference.center + edge * reference.width) * 1000, color="0.5", lw=0.8)
        for edge in (-0.25, 0.25):
            axis.axvline((reference.center + edge * reference.width) * 1000, color="0.7", lw=0.8, ls=":")
        axis.set_xlim((reference.center - reference.width) * 1000, (reference.center + reference.width) * 1000)
        axis.set_xlabel("x (mm)")
        axis.tick_params(labelsize=TICK_SIZE)
    density_axis.set_ylabel("bulk density / settled")
    speed_axis.set_ylabel("downward speed (m/s)")
    density_axis.set_title(f"orifice plane, {reference.level * 1000:g} mm above the bed, mean over "
                           f"{reference.start:g}-{reference.end:g} s", fontsize=8)
    speed_axis.set_title("solid: the orifice's edges; dotted: its middle half", fontsize=8)
    speed_axis.legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, path)


def _snapshot_times(folder: Path) -> list[float]:
    """The times (s) the snapshot figure shows: those of the reference's surface profiles."""
    return sorted({round(s.time, 9) for s in obs.read_surfaces(folder / "data" / "reference")})


def particle_snapshots(folder: Path, case: dict) -> Path:
    """``data/<case>/particles.pvd``: the WC-MPS particle snapshots the snapshot figure shows."""
    return folder / "data" / case["case"] / PARTICLES_PVD


def stage_particle_snapshots(folder: Path, case: dict) -> bool:
    """Copy into ``data/<case>/`` the case's particle snapshots nearest to the figure's times
    (``particles_<k>.vtp`` + ``particles.pvd``) from its run folder ``OUT/cases/<case>/vtk``
    beside the report folder, so that the report folder re-renders on its own like the rest of
    its data. A copy keeps the points with their ``velocity`` and ``kind`` only, in single
    precision (about a third of the run's file). True when the figure has particle snapshots
    (copied now or before), False when neither place has any."""
    target = particle_snapshots(folder, case)
    if target.is_file():
        return True
    source = folder.parent / "cases" / case["case"] / "vtk" / PARTICLES_PVD
    entries = read_pvd(source) if source.is_file() else []
    if not entries:
        return False
    import pyvista

    available = np.array([t for t, _ in entries])
    nearest = sorted({int(np.argmin(np.abs(available - t))) for t in _snapshot_times(folder)})
    staged = []
    for count, index in enumerate(nearest):
        time, path = entries[index]
        run_snapshot = pyvista.read(path)
        snapshot = pyvista.PolyData(np.asarray(run_snapshot.points, dtype=np.float32))
        snapshot.point_data["velocity"] = np.asarray(run_snapshot.point_data["velocity"], dtype=np.float32)
        snapshot.point_data["kind"] = np.asarray(run_snapshot.point_data["kind"], dtype=np.int8)
        name = f"particles_{count:05d}.vtp"
        snapshot.save(target.parent / name)
        staged.append((time, name))
    write_pvd(target, staged)
    return True


@dataclass
class _Panel:
    """One snapshot panel: what VTK draws ((mesh, add_mesh options) pairs in the z = 0 plane),
    the speeds (m/s) it shows inside the silo (y >= 0; the colour range is taken from them),
    and the x-y bounds (m) it needs beyond the grid (the wall particles), if any."""

    title: str
    surface: obs.SurfaceProfile
    meshes: list
    speeds: np.ndarray
    bounds: tuple[float, float, float, float] | None = None


def _particle_panel(title: str, surface, snapshot_path: Path, point_size: float) -> _Panel:
    """A particle snapshot as points: granular particles coloured by speed, wall and ghost
    particles grey, each a square of ``point_size`` pixels (1.5 spacings, so that the
    squares tile the material as ParaView's Points representation does: discs leave gaps that
    the panel's downsampling turns into stripes), unlit so that a colour is a speed."""
    import pyvista

    snapshot = pyvista.read(snapshot_path)
    points = np.asarray(snapshot.points, dtype=float)
    granular = np.asarray(snapshot.point_data["kind"]) == FLUID
    speed = np.linalg.norm(np.asarray(snapshot.point_data["velocity"], dtype=float)[:, :2], axis=1)
    grains, walls = pyvista.PolyData(points[granular]), pyvista.PolyData(points[~granular])
    grains.point_data["speed"] = speed[granular]
    look = {"render_points_as_spheres": False, "point_size": point_size, "lighting": False}
    meshes = [(walls, {**look, "color": WALL_GREY}), (grains, {**look, "scalars": "speed", "cmap": SNAPSHOT_COLOURS})]
    bounds = tuple(walls.bounds[:4]) if walls.n_points else None
    inside = speed[granular][points[granular, 1] >= 0.0]
    return _Panel(title, surface, [(mesh, options) for mesh, options in meshes if mesh.n_points], inside, bounds)


def _field_panel(title: str, surface, fields) -> _Panel:
    """A coarse-grained field as one flat cell per grid point (the h x h cell it stands for)
    coloured by speed; the cells whose bulk density is below the surface threshold are left
    out, so they stay blank."""
    import pyvista

    grid = fields.grid
    speed = np.linalg.norm(fields.velocity[:, :, :2], axis=2)
    speed = np.where(fields.bulk_density >= surface.threshold, speed, np.nan)
    image = pyvista.ImageData(dimensions=(grid.nx + 1, grid.ny + 1, 1), spacing=(grid.spacing, grid.spacing, 1.0),
                              origin=(grid.x_low, grid.y_low, 0.0))
    image.cell_data["speed"] = speed.ravel()  # (ny, nx) in C order: x runs fastest, as in VTK
    shown = image.extract_cells(np.flatnonzero(np.isfinite(speed.ravel())))
    inside = speed[grid.y >= 0.0]
    meshes = [(shown, {"scalars": "speed", "cmap": SNAPSHOT_COLOURS, "lighting": False})] if shown.n_cells else []
    return _Panel(title, surface, meshes, inside[np.isfinite(inside)])


def _use_offscreen_rendering() -> None:
    """Render without a window. With no X display VTK would first try X, log a warning and
    then fall back to EGL: ask for EGL directly (a variable set by the user is kept)."""
    import os

    import pyvista

    pyvista.OFF_SCREEN = True
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def render_view(meshes: list, domain: tuple[float, float, float, float],
                pixels_per_metre: float) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """Render ``meshes`` ((mesh, add_mesh options) pairs in the z = 0 plane) off-screen on
    white, the camera looking along -z with a parallel projection centred on ``domain``
    (x0, x1, y0, y1, m) at ``pixels_per_metre``. Returns the (H, W, 3) uint8 RGB image (first
    row at the top) and the extent (x0, x1, y0, y1, m) it covers, the domain rounded out to
    whole pixels: for imshow."""
    import pyvista

    x0, x1, y0, y1 = domain
    width = max(2, math.ceil((x1 - x0) * pixels_per_metre))
    height = max(2, math.ceil((y1 - y0) * pixels_per_metre))
    centre_x, centre_y = (x0 + x1) / 2, (y0 + y1) / 2
    half_width, half_height = width / (2 * pixels_per_metre), height / (2 * pixels_per_metre)
    plotter = pyvista.Plotter(off_screen=True, window_size=(width, height))
    try:
        plotter.set_background("white")
        for mesh, options in meshes:
            plotter.add_mesh(mesh, show_scalar_bar=False, **options)
        plotter.camera_position = [(centre_x, centre_y, 1.0), (centre_x, centre_y, 0.0), (0.0, 1.0, 0.0)]
        plotter.enable_parallel_projection()
        plotter.camera.parallel_scale = half_height  # half the view's height; its width follows the window's
        plotter.camera.clipping_range = (0.5, 1.5)  # everything lies in z = 0, 1 m from the camera
        image = plotter.screenshot(return_img=True)
    finally:
        plotter.close()
    return image, (centre_x - half_width, centre_x + half_width, centre_y - half_height, centre_y + half_height)


def _snapshot_panels(folder: Path, case: dict, point_size_per_metre: float) -> list[_Panel]:
    """Per surface time a WC-MPS panel (its particles, or its field without snapshots) and a
    DEM panel (its field)."""
    from dem_reference.coarse_grain import read_field_series

    reference, run = folder / "data" / "reference", folder / "data" / case["case"]
    fields = {"DEM": read_field_series(reference / "fields.pvd"), "WC-MPS": read_field_series(run / "fields.pvd")}
    surfaces = {label: {round(s.time, 9): s for s in obs.read_surfaces(side)}
                for label, side in (("DEM", reference), ("WC-MPS", run))}
    snapshots = read_pvd(particle_snapshots(folder, case)) if particle_snapshots(folder, case).is_file() else []
    # a particle stands for the l0 x l0 cell around it
    point_size = max(1.0, math.ceil(1.5 * number(case["l0_m"]) * point_size_per_metre))
    panels = []
    for t in _snapshot_times(folder):
        if snapshots:
            _, snapshot = min(snapshots, key=lambda entry: abs(entry[0] - t))
            panels.append(_particle_panel(f"WC-MPS, t = {t:g} s", surfaces["WC-MPS"][t], snapshot, point_size))
        else:
            field = min(fields["WC-MPS"], key=lambda f: abs(f.time - t))
            panels.append(_field_panel(f"WC-MPS field, t = {t:g} s", surfaces["WC-MPS"][t], field))
        field = min(fields["DEM"], key=lambda f: abs(f.time - t))
        panels.append(_field_panel(f"DEM, t = {t:g} s", surfaces["DEM"][t], field))
    return panels


def plot_snapshots(folder: Path, case: dict, path: Path):
    """Speed |v| (m/s) of both codes at the surface times, rendered off-screen by VTK (pyvista)
    as ParaView shows the data, looking along z: WC-MPS as its particles (granular ones
    coloured by speed, wall and ghost particles grey; from ``data/<case>/particles.pvd``, see
    :func:`stage_particle_snapshots`), DEM as its coarse-grained field, one flat cell per grid
    point, blank where the bulk density is below the surface threshold. Without particle
    snapshots the WC-MPS panels show its coarse-grained field the same way, titled so. One
    colour range and colour bar for all panels; the free surface h(x) in cyan.

    The renders are composed into a matplotlib figure, each an image whose extent is the
    domain in mm: the axes, ticks and colour bar are then those of the report's other figures
    (x and z labelled in mm, 8 pt ticks, a colour bar in m/s shared by all panels), and the
    PDF keeps them as vector text around the raster; a VTK cube-axes actor would draw them
    into the raster, in VTK's own fonts, once per panel. Writes ``path`` and its PDF; returns
    the Figure."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.ticker import MaxNLocator

    plt = _pyplot()
    _use_offscreen_rendering()
    from dem_reference.coarse_grain import read_fields

    (_, first), *_ = read_pvd(folder / "data" / "reference" / "fields.pvd")
    grid = read_fields(first).grid  # the reference's grid: the domain every panel shows, at least
    domain = [grid.x_low, grid.x_low + grid.nx * grid.spacing, grid.y_low, grid.y_low + grid.ny * grid.spacing]
    pixels_per_metre = SNAPSHOT_PIXELS / (domain[1] - domain[0])
    panels = _snapshot_panels(folder, case, pixels_per_metre)
    for panel in panels:  # widen the view to the wall particles, which lie outside the grid
        if panel.bounds is not None:
            domain = [min(domain[0], panel.bounds[0]), max(domain[1], panel.bounds[1]),
                      min(domain[2], panel.bounds[2]), max(domain[3], panel.bounds[3])]
    # one colour range for all panels: the 99th percentile of the speed shown inside the silo
    top = max((float(np.percentile(panel.speeds, 99)) for panel in panels if panel.speeds.size), default=0.0) or 1.0
    aspect = (domain[3] - domain[2]) / (domain[1] - domain[0])
    figure, axes = plt.subplots(1, len(panels), figsize=(1.9 * len(panels) + 1.4, 1.9 * aspect + 1.1), squeeze=False)
    for axis, panel in zip(axes.flat, panels):
        meshes = [(mesh, {**options, "clim": (0.0, top)} if "scalars" in options else options)
                  for mesh, options in panel.meshes]
        image, extent = render_view(meshes, domain, pixels_per_metre)
        axis.imshow(image, extent=[1000 * e for e in extent])
        axis.set_xlim(1000 * domain[0], 1000 * domain[1])
        axis.set_ylim(1000 * domain[2], 1000 * domain[3])
        axis.plot(panel.surface.x * 1000, panel.surface.height * 1000, "c-", lw=0.8)
        axis.set_title(panel.title, fontsize=TICK_SIZE)
        axis.set_xlabel("x (mm)", fontsize=TICK_SIZE)
        # three ticks on a panel under 2 inches wide, so the labels do not run together
        axis.xaxis.set_major_locator(MaxNLocator(3))
        axis.tick_params(labelsize=TICK_SIZE)
        if axis is not axes.flat[0]:
            axis.set_yticklabels([])
    axes.flat[0].set_ylabel("z (mm), above the bed", fontsize=TICK_SIZE)
    bar = figure.colorbar(ScalarMappable(Normalize(0.0, top), SNAPSHOT_COLOURS), ax=axes.ravel().tolist(),
                          shrink=0.8)
    bar.set_label("speed (m/s)", fontsize=TICK_SIZE)
    bar.ax.tick_params(labelsize=TICK_SIZE)
    return _save(figure, path)


def plot_error_against_time(cases: list[dict], columns: list[str], path: Path):
    """Mean NRMSE of each observable against wall time, one point per complete case. Writes
    ``path`` and its PDF; returns the Figure."""
    plt = _pyplot()
    figure, axis = plt.subplots(figsize=(6.0, 4.2))
    complete = sorted(_complete_cases(cases), key=lambda case: number(case["wall_seconds"]))
    for colour, column in zip(_colours(len(columns)), columns):
        wall = [number(case["wall_seconds"]) for case in complete]
        error = [100.0 * number(case[column]) for case in complete]
        axis.plot(wall, error, "o-", color=colour, label=column.removeprefix("nrmse_"))
    for case in complete:
        axis.annotate(case["setting"], (number(case["wall_seconds"]), 100.0 * number(case[columns[0]])),
                      fontsize=6, textcoords="offset points", xytext=(3, 3))
    axis.set_xscale("log")
    return _finish(figure, axis, "wall time (s)", "NRMSE against DEM (%)", path)


def plot_radius_matrix(cells: list[dict], reference_rate: float, path: Path):
    """The steady rate against re / l0, one line per spacing l0 (error bars: the rate's standard
    error), the DEM's rate as a dashed line: issue 11's criterion is that the lines are flat and
    lie on one another. ``cells``: radius_matrix.csv's rows. Writes ``path`` and its PDF."""
    plt = _pyplot()
    figure, axis = plt.subplots(figsize=(6.0, 4.0))
    spacings = sorted({number(cell["l0_m"]) for cell in cells}, reverse=True)
    for colour, spacing in zip(_colours(len(spacings)), spacings):
        line = sorted((cell for cell in cells if number(cell["l0_m"]) == spacing), key=lambda c: number(c["re_over_l0"]))
        axis.errorbar([number(c["re_over_l0"]) for c in line], [number(c["steady_rate_kg_per_s_per_m"]) for c in line],
                      yerr=[number(c["steady_rate_standard_error_kg_per_s_per_m"]) for c in line], color=colour,
                      marker="o", capsize=3, **WCMPS_LINE, label=f"WC-MPS, l0 = {spacing * 1000:g} mm")
    if math.isfinite(reference_rate):
        axis.axhline(reference_rate, **DEM_STYLE)
    return _finish(figure, axis, "kernel radius re / l0", "steady discharge rate (kg/s per m of depth)", path)


def _radius_lines_table(lines: list[dict]) -> Table:
    rows = [(row["fixed"], row["along"].replace("re_over_l0", "re / l0").replace("l0_m", "l0 (m)"), row["values"],
             row["rates_kg_per_s_per_m"], f"{100 * number(row['spread']):.1f} %",
             "-" if row["along"] == "re_over_l0" else (_figure_number(row["order"], "{:.2f}") or "n/a")
             + (f" ({row['order_values']} m)" if row["order_values"] else ""))
            for row in lines]
    return Table.of(("held fixed", "varied", "values", "steady rate (kg/s/m)", "spread (max - min) / mean",
                     "order in l0 (spacings)"), rows)


# ------------------------------------------------------------------ blocks


def repository_path(path: str | Path) -> str:
    """``path`` as the report names it: relative to the repository (or to the installed
    packages' folder) when inside it, e.g. ``validation/cases/silo/reference``; otherwise
    only its folder name, since a machine's absolute path means nothing to a reader."""
    path = Path(path)
    if not path.is_absolute():  # campaign.json already records it relative to the packages' folder
        return path.as_posix()
    try:
        return path.resolve().relative_to(REPOSITORY).as_posix()
    except ValueError:
        return f"{path.name} (a folder outside the repository)"


def _versions(context: dict) -> str:
    """The code versions behind the numbers (campaign.json's, "not recorded" if absent)."""
    return (f"Versions: wcmps {context.get('wcmps_version') or NOT_RECORDED}; the reference's LIGGGHTS: "
            f"{context.get('liggghts_version') or NOT_RECORDED}.")


def _definitions(context: dict) -> str:
    plan = context["plan"]
    window = plan["steady_window"]
    return (f"Both codes are coarse-grained on the reference grid ({context['grid_spacing_m'] * 1000:g} mm spacing, "
            f"Gaussian kernel sigma = {context['kernel_width_m'] * 1000:g} mm, side walls folded; each WC-MPS "
            "particle carries rho0 l0^2 per metre of depth) and every observable is read off those fields by "
            "the same functions (`validation/observables.py`). Free surface h(x): in each column the highest "
            f"height where the bulk density falls to {plan['surface_fraction']:g} of the series' settled bulk "
            "density (the t = 0 median of the filled points), linear between grid points. Vertical velocity "
            f"v(x): mass-weighted mean over +-{plan['band'] * 1000:g} mm around each height{_window_text(plan)}. "
            "Discharged mass: "
            "M(0) - M(t), M the mass inside the silo per metre of depth (the DEM's divided by its "
            f"{context['reference_depth_m'] * 1000:g} mm depth); steady rate: -slope of a least-squares line "
            f"through M(t) for {window[0]:g} <= t <= {window[1]:g} s. NRMSE (METHOD.md Eq. 22): RMSE over the "
            "common points divided by |mean| of the reference (a single value: the relative error); reading "
            "< 10 % accurate, 10-20 % good, 20-30 % fair, > 30 % poor.")


def _window_text(plan: dict) -> str:
    """How the time-mean velocity profiles were taken, for the definitions ("" if none)."""
    times = plan.get("velocity_window_times") or ()
    if not times:
        return ""
    return (f"; its time mean (vertical_velocity_mean) sums the band's momentum and mass over the {len(times)} "
            f"snapshots from {min(times):g} to {max(times):g} s before dividing: one snapshot of a surging discharge "
            "is a sample, the mean is the steady flow's profile")


def _snapshot_caption(case: dict, particles: bool) -> str:
    """What the snapshot figure shows, and why the WC-MPS panels show a field if they do."""
    if particles:
        wcmps_side = f"WC-MPS ({case['setting']}) as its particles (walls grey)"
    else:
        wcmps_side = (f"WC-MPS ({case['setting']}) as its coarse-grained field: no particle snapshots were found "
                      f"(OUT/cases/{case['case']}/vtk/{PARTICLES_PVD})")
    return (f"Speed, rendered by VTK: {wcmps_side}, and DEM as its coarse-grained field where the bulk density "
            "exceeds the surface threshold, side by side on one colour scale; cyan: h(x).")


def _metrics_table(rows: list[dict]) -> Table:
    body = []
    for row in rows:
        time_s, level = number(row["time_s"]), number(row["level_m"])
        body.append((row["case"], row["observable"], "" if math.isnan(time_s) else f"{time_s:g}",
                     "" if math.isnan(level) else f"{level * 1000:g}", percent(row["nrmse"]), row["reading"],
                     row["points"]))
    return Table.of(("case", "observable", "t (s)", "z (mm)", "NRMSE", "reading", "points"), body)


def _cases_table(cases: list[dict], columns: list[str], context: dict) -> Table:
    header = ("case", "setting", "status", "wall time (s)", "steps", "particles", "particle-steps/s",
              "mean neighbours", "threads", "steady rate ± s.e. (kg/s/m)") + tuple(
        f"NRMSE {c.removeprefix('nrmse_')}" for c in columns)
    body = [(case["case"], case["setting"], case["status"], _figure_number(case["wall_seconds"], "{:.1f}"),
             case["steps"], case["particles"], _figure_number(case["particle_steps_per_second"], "{:.3g}"),
             _figure_number(case["mean_neighbours"], "{:.1f}"), case["threads"],
             _rate_cell(case["steady_rate_kg_per_s_per_m"], case.get("steady_rate_standard_error_kg_per_s_per_m")))
            + tuple(_with_reading(case.get(c, "")) for c in columns) for case in cases]
    wall = context.get("reference_wall_seconds")
    body.append(("DEM reference", f"LIGGGHTS, ranks {context.get('reference_ranks')}", "stored",
                 "" if wall is None else f"{wall:.1f}", "", "", "", "", "",
                 _rate_cell(context["reference_steady_rate_kg_per_s_per_m"],
                            context.get("reference_steady_rate_standard_error_kg_per_s_per_m")))
            + ("",) * len(columns))
    return Table.of(header, body)


def _orifice_caption(row: dict) -> str:
    return ("Where a rate difference comes from: at "
            f"{number(row['level_m']) * 1000:g} mm above the bed, the mass flux through the plane "
            "(kg/s per m of depth; in a steady discharge it is the rate), the mean bulk density over "
            "the grid cells wholly inside the DEM's orifice, and the outflow speed = flux / (density x "
            f"orifice width), averaged over t = {row['times_s'].replace(' ', ', ')} s; each ratio is the "
            "case's over the DEM's, and flux ratio = density ratio x speed ratio. density / settled: "
            "the bulk density there over that code's own settled fill (below 1: the grains dilate as "
            "they leave).")


def _formatted_table(rows: list[dict], spec: tuple[tuple[str, str, str], ...]) -> Table:
    """A table of ``rows`` with the case and setting first, then one column per (header, key,
    format) of ``spec``, each value through ``_figure_number``."""
    body = [(row["case"], row["setting"]) + tuple(_figure_number(row[key], form) for _, key, form in spec)
            for row in rows]
    return Table.of(("case", "setting") + tuple(header for header, _, _ in spec), body)


ORIFICE_TABLE = (("bulk density (kg/m^3)", "bulk_density_kg_per_m3", "{:.0f}"),
                 ("density / settled", "density_over_settled", "{:.3f}"),
                 ("outflow speed (m/s)", "outflow_speed_m_per_s", "{:.3f}"),
                 ("mass flux (kg/s/m)", "mass_flux_kg_per_s_per_m", "{:.2f}"),
                 ("density ratio", "density_ratio", "{:.3f}"), ("speed ratio", "speed_ratio", "{:.3f}"),
                 ("flux ratio", "flux_ratio", "{:.3f}"))
ORIFICE_PROFILE_TABLE = (("middle: density / settled", "central_density_over_settled", "{:.3f}"),
                         ("middle: speed (m/s)", "central_speed_m_per_s", "{:.3f}"),
                         ("middle flux (kg/s/m)", "central_flux_kg_per_s_per_m", "{:.2f}"),
                         ("edge flux (kg/s/m)", "edge_flux_kg_per_s_per_m", "{:.2f}"),
                         ("middle density ratio", "central_density_ratio", "{:.3f}"),
                         ("middle speed ratio", "central_speed_ratio", "{:.3f}"),
                         ("middle flux ratio", "central_flux_ratio", "{:.3f}"),
                         ("edge flux ratio", "edge_flux_ratio", "{:.3f}"))


def _orifice_profile_caption(row: dict) -> str:
    return ("Where across the orifice: the same plane, time-mean over "
            f"t = {number(row['window_start_s']):g}-{number(row['window_end_s']):g} s, split into the "
            f"orifice's middle half (the {number(row['central_span_m']) * 1000:g} mm of grid cells wholly within a "
            "quarter of its width of its centre, where the grains fall freely) and the rest of the plane "
            "(the edges, where the kernel also spreads the jet sideways). density / settled and the "
            "downward speed are the middle half's; each ratio is the case's over the DEM's; the two fluxes "
            "add up to the plane's.")


def _wall_zone_caption(row: dict) -> str:
    return ("Do the grains beside the side walls keep moving? The mass-weighted downward speed over "
            "the grid columns within the wall-zone width of either side wall, at the wall-zone height "
            "(the figure's title), over the channel's (the columns above the DEM's orifice), averaged over "
            f"t = {number(row['window_start_s']):g}-{number(row['window_end_s']):g} s; a plug sliding down "
            "its walls has a ratio near 1, a funnel whose sides stand 0. Stall time: from when on the ratio "
            f"stays under {obs.STALL_RATIO:g} (empty: not within the run).")


def _wall_zone_table(rows: list[dict]) -> Table:
    body = [(row["case"], row["setting"], _figure_number(-number(row["wall_speed_m_per_s"]), "{:.3f}"),
             _figure_number(-number(row["channel_speed_m_per_s"]), "{:.3f}"), _figure_number(row["ratio"], "{:.2f}"),
             _figure_number(row["wall_speed_over_dem"], "{:.2f}"), _stall_cell(row["stall_time_s"]))
            for row in rows]
    return Table.of(("case", "setting", "wall zones, down (m/s)", "channel, down (m/s)", "wall / channel",
                     "wall zones / DEM's", "stall time (s)"), body)


def _stall_cell(text: str) -> str:
    value = number(text) if text not in (None, "") else math.nan
    return "" if math.isnan(value) else f"{value:g}"


def _rate_cell(rate, standard_error) -> str:
    """"25.39 ± 0.61": the steady rate and its batch-means standard error (kg/s/m), the rate
    alone where the error is missing (an older table) or undefined."""
    error = number(standard_error) if standard_error not in (None, "") else math.nan
    if math.isnan(error):
        return _figure_number(rate, "{:.4g}")
    return f"{_figure_number(rate, '{:.4g}')} ± {error:.2g}"


def blocks(folder: Path) -> list:
    """The report's content, read from the folder's files."""
    context = json.loads((folder / "campaign.json").read_text())
    cases, rows = read_table(folder / "cases.csv"), read_table(folder / "metrics.csv")
    columns = context["summary_columns"]
    complete = _complete_cases(cases)
    title = f"study: {context['study']} ({context['study_label']})" if context["study"] else "default case"
    content = [Heading(f"Silo discharge: WC-MPS against DEM, {title}", 1),
               Paragraph(f"Reference: `{repository_path(context['reference'])}`. Executor: {context['executor']}; "
                         f"campaign wall time {context['campaign_wall_seconds']:.1f} s."),
               Paragraph(_versions(context)),
               Heading("Definitions"), Paragraph(_definitions(context))]
    if context.get("note"):
        content.append(Paragraph(context["note"]))
    content += [Heading("Runs and mean errors"), _cases_table(cases, columns, context)]
    failures = [case for case in cases if case["status"] != "complete"]
    for case in failures:
        content.append(Paragraph(f"Case {case['case']} ({case['setting']}) {case['status']}: {case['message']}"))
    for case in cases:
        if case.get("warnings"):
            content.append(Paragraph(f"Case {case['case']} ({case['setting']}): {case['warnings']}."))
    if not complete:
        content.append(Paragraph("No case completed, so nothing was compared with the reference."))
        return content
    content += [Heading("NRMSE per observable and time"), _metrics_table(rows)]
    orifice = read_table(folder / "orifice.csv")
    if orifice:
        content += [Heading("Through the orifice"), Paragraph(_orifice_caption(orifice[0])),
                    _formatted_table(orifice, ORIFICE_TABLE)]
    across = read_table(folder / "orifice_profile.csv")
    if across:
        plot_orifice_profiles(folder, cases, folder / "orifice_profile.png")
        content += [Paragraph(_orifice_profile_caption(across[0])), _formatted_table(across, ORIFICE_PROFILE_TABLE),
                    Figure("orifice_profile.png", "The orifice plane across the width: bulk density and downward "
                                                  "speed, time-mean, DEM against WC-MPS.")]
    wall_zone = read_table(folder / "wall_zone.csv")
    if wall_zone:
        plot_wall_zones(folder, cases, folder / "wall_zone.png")
        content += [Heading("Beside the side walls"), Paragraph(_wall_zone_caption(wall_zone[0])),
                    _wall_zone_table(wall_zone),
                    Figure("wall_zone.png", "Wall-zone speed and its ratio to the channel's against time.")]
    figures = [("surfaces.png", "Free-surface profiles, WC-MPS against DEM.", plot_surfaces),
               ("velocity.png", "Vertical-velocity profiles across the width.", plot_velocities),
               ("discharge.png", "Discharged mass against time.", plot_discharge)]
    content.append(Heading("Profiles and discharge"))
    for name, caption, plot in figures:
        plot(folder, cases, folder / name)
        content.append(Figure(name, caption))
    primary = _primary_case(cases)
    particles = stage_particle_snapshots(folder, primary)
    plot_snapshots(folder, primary, folder / "snapshots.png")
    content += [Heading("Snapshots"), Figure("snapshots.png", _snapshot_caption(primary, particles))]
    if context["study"]:
        plot_error_against_time(cases, columns, folder / "error_vs_time.png")
        content += [Heading("Speed and accuracy"),
                    Figure("error_vs_time.png", "Mean NRMSE against DEM of each observable against wall time.")]
    radius_cells = read_table(folder / "radius_matrix.csv")
    if radius_cells:
        reference_rate = context.get("reference_steady_rate_kg_per_s_per_m")
        plot_radius_matrix(radius_cells, math.nan if reference_rate is None else float(reference_rate),
                           folder / "radius_matrix.png")
        content += [Heading("Kernel radius and spacing"),
                    Paragraph("The steady rate of each spacing l0 along the kernel radius re / l0, and of each "
                              "radius along l0. A converged method gives flat lines that lie on one another: a "
                              "small spread along re / l0 at a fixed l0, and along l0 a rate that settles "
                              "(observed order p of Richardson's Q(l0) = Q0 + C l0^p over the three finest "
                              "spacings that cut the orifice equally wide; n/a when fewer, or when the "
                              "differences are not monotone, e.g. within the runs' scatter)."),
                    _radius_lines_table(read_table(folder / "radius_lines.csv")),
                    Figure("radius_matrix.png", "Steady discharge rate against re / l0 for each spacing; the "
                                                "dashed line is the DEM's.")]
    convergence = read_table(folder / "convergence.csv")
    if convergence:
        content += [Heading("Convergence in l0"),
                    Paragraph("Apparent order p of NRMSE ~ l0^p from a least-squares fit in log-log over the finest "
                              f"spacings ({convergence[0]['l0_values_m']} m). The error against DEM includes the "
                              "model's own difference from DEM, which does not shrink with l0, so p tends to 0 as "
                              "that difference dominates. The row steady_rate_self_convergence is instead the "
                              "observed order of the WC-MPS steady rate itself (Richardson, three spacings that "
                              "cut the orifice equally wide): how fast the solution settles as l0 shrinks."),
                    Table.of(("observable", "order p"), [(row["observable"].removeprefix("nrmse_"),
                                                      _figure_number(row["order"], "{:.2f}")) for row in convergence])]
    return content


# ------------------------------------------------------------------ rendering


def _markdown(block) -> str:
    if isinstance(block, Heading):
        return "#" * block.level + " " + block.text
    if isinstance(block, Paragraph):
        return block.text
    if isinstance(block, Table):
        # the cells are display strings already: no re-parsing of "0.10" as a number
        return block.frame.to_markdown(index=False, tablefmt="github", disable_numparse=True)
    vector = Path(block.file).with_suffix(".pdf").name
    return f"![{block.caption}]({block.file})\n\n*{block.caption}* (vector: [{vector}]({vector}))"


def _html(block, folder: Path) -> str:
    if isinstance(block, Heading):
        return f"<h{block.level}>{html.escape(block.text)}</h{block.level}>"
    if isinstance(block, Paragraph):
        return "<p>" + re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(block.text)) + "</p>"
    if isinstance(block, Table):
        return block.frame.to_html(index=False, border=0, escape=True)
    encoded = base64.b64encode((folder / block.file).read_bytes()).decode("ascii")
    return (f'<figure><img alt="{html.escape(block.caption)}" src="data:image/png;base64,{encoded}">'
            f"<figcaption>{html.escape(block.caption)}</figcaption></figure>")


# a wide table scrolls inside its own box instead of widening the page past a 1280 px window
STYLE = ("body{font-family:sans-serif;font-size:15px;max-width:1100px;margin:2em auto;padding:0 1em;"
         "line-height:1.4}"
         "table{display:block;max-width:100%;overflow-x:auto;border-collapse:collapse;font-size:13px}"
         "td,th{border:1px solid #bbb;padding:2px 6px;vertical-align:top}th{text-align:left}"
         "img{max-width:100%;height:auto}")


def without_machine_paths(text: str, out: Path) -> str:
    """``text`` with the repository's and the campaign folder's absolute paths made relative
    (``validation/...``, ``OUT/cases/...``): a case's message may name its run folder."""
    for prefix, short in ((out.resolve(), "OUT/"), (REPOSITORY, "")):
        text = text.replace(f"{prefix}/", short)
    return text


def _portable(block, out: Path):
    """A paragraph or table with :func:`without_machine_paths` applied to its text."""
    if isinstance(block, Paragraph):
        return Paragraph(without_machine_paths(block.text, out))
    if isinstance(block, Table):
        return Table(block.frame.map(lambda cell: without_machine_paths(cell, out)))
    return block


def render(folder: str | Path) -> None:
    """Write the plots (PNG and PDF), report.html and, last, report.md into ``folder``
    (a campaign's OUT/report.partial, renamed OUT/report once complete)."""
    folder = Path(folder)
    content = [_portable(block, folder.parent) for block in blocks(folder)]
    body = "\n".join(_html(block, folder) for block in content)
    (folder / "report.html").write_text(f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>wcmps campaign"
                                        f"</title><style>{STYLE}</style></head><body>\n{body}\n</body></html>\n")
    (folder / "report.md").write_text("\n\n".join(_markdown(block) for block in content) + "\n")
