"""The DEM reference end to end: setup -> LIGGGHTS -> VTK, fields, discharge -> metadata.

``run_reference(setup, out_dir)`` works in ``out_dir.partial`` and renames it to ``out_dir``
only when everything succeeded, with ``run_metadata.json`` written last: a folder named
``out_dir`` is always a complete run. A failed or interrupted run leaves ``out_dir.partial``
with its restart files; ``resume=True`` continues it from the newest one.

Layout of a finished run::

    out_dir/dem_setup.json          the DemSetup (reload with load_setup)
    out_dir/liggghts/               input scripts, STL meshes, logs, screen output, dumps,
                                    restart files
    out_dir/particles/particles.pvd + particles_<k>.vtu   grains, solver convention
    out_dir/fields/fields.pvd + fields_<k>.vti            coarse-grained fields
    out_dir/discharge.csv           time_s, discharged_mass_kg, mass_in_silo_kg
    out_dir/run_metadata.json       version, wall time, counts, dt, packing, rate, ...

``reduce_to_reference(out_dir, reference_dir)`` keeps the small part (fields at chosen times,
discharge CSV, input, metadata) for ``validation/cases/<case>/reference/``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import shutil
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Callable, Sequence, TextIO

import numpy as np

from wcmps import logs
from wcmps.dem_options import DEM_OPTION_KEYS
from wcmps.errors import SceneError

from .coarse_grain import (Fields, Grid, coarse_grain_snapshot, packing_fraction_in_box,
                           read_fields, write_field_series, write_fields)
from .dem_setup import DemSetup
from .discharge import discharge_record, steady_discharge_rate, write_discharge_csv
from .dumps import discharge_snapshots, write_particle_series
from .liggghts_input import (DUMP_FOLDER, MAIN_SCRIPT, PERIODIC_RESTARTS,
                             RESUME_SETTLE_SCRIPT, RESUME_SCRIPT, SETTLE_RESTARTS,
                             SETTLED_RESTART, write_run_directory)
from .liggghts_log import LogState, read_logs
from .runner import LiggghtsError, run_liggghts
from wcmps.vtk_io import write_pvd

RUN_METADATA = "run_metadata.json"
SETUP_FILE = "dem_setup.json"
RUNS_FILE = "liggghts_runs.json"   # one entry per LIGGGHTS invocation (main run, resumptions)
LIGGGHTS_FOLDER = "liggghts"

log = logs.logger.getChild("dem")


def partial_folder(out_dir: str | Path) -> Path:
    out_dir = Path(out_dir)
    return out_dir.with_name(out_dir.name + ".partial")


def save_setup(path: Path, setup: DemSetup) -> None:
    path.write_text(json.dumps(asdict(setup), indent=2) + "\n")


def load_setup(path: str | Path) -> DemSetup:
    """The DemSetup saved next to a run (``dem_setup.json``)."""
    return DemSetup(**json.loads(Path(path).read_text()))


def newest_restart(run_dir: Path) -> Path | None:
    """The most recently written restart file of a run (settling or discharge), or None."""
    names = SETTLE_RESTARTS + (SETTLED_RESTART,) + PERIODIC_RESTARTS
    found = [run_dir / name for name in names if (run_dir / name).exists()]
    return max(found, key=lambda path: path.stat().st_mtime_ns) if found else None


def _log_files(run_dir: Path) -> list[Path]:
    """The main log and the resumption logs, in the order they were written."""
    resumed = sorted(run_dir.glob("log.resume.*.liggghts"),
                     key=lambda path: int(path.name.split(".")[2]))
    main = run_dir / "log.liggghts"
    return ([main] if main.exists() else []) + resumed


def _record_run(folder: Path, entry: dict) -> list[dict]:
    path = folder / RUNS_FILE
    runs = json.loads(path.read_text()) if path.exists() else []
    runs.append(entry)
    path.write_text(json.dumps(runs, indent=2) + "\n")
    return runs


def _launch(setup: DemSetup, folder: Path, ranks: int, resume: bool,
            progress: TextIO | None, wall_time_limit: float | None) -> None:
    """Write the run directory (fresh) or pick the newest restart (resume), then run."""
    run_dir = folder / LIGGGHTS_FOLDER
    if resume:
        restart = newest_restart(run_dir)
        if restart is None:
            # nothing to resume from: the settling never finished, so start again
            resume = False
    if not resume:
        write_run_directory(setup, run_dir)
        script, variables, log_name = MAIN_SCRIPT, None, "log.liggghts"
    else:
        count = len(list(run_dir.glob("log.resume.*.liggghts"))) + 1
        script = RESUME_SETTLE_SCRIPT if restart.name in SETTLE_RESTARTS else RESUME_SCRIPT
        variables = {"restart_file": restart.name}
        log_name = f"log.resume.{count}.liggghts"
    entry = {"script": script, "ranks": ranks, "log": log_name,
             "restart_file": variables["restart_file"] if variables else None,
             "started": datetime.datetime.now().isoformat(timespec="seconds")}
    log.debug("LIGGGHTS %s on %d rank(s) in %s (log %s)%s", script, ranks, run_dir, log_name,
              f", from {restart.name}" if resume else "")
    try:
        result = run_liggghts(run_dir, script, ranks=ranks, variables=variables,
                              log_name=log_name,
                              screen_name=log_name.replace("log.", "screen.", 1),
                              progress=progress, wall_time_limit=wall_time_limit)
    except LiggghtsError as error:
        _record_run(folder, {**entry, "failed": str(error)})
        raise
    _record_run(folder, {**entry, "wall_time_s": result.wall_time, "version": result.version,
                         "command": list(result.command)})


def run_reference(setup: DemSetup, out_dir: str | Path, ranks: int | None = None,
                  progress: TextIO | None = sys.stderr, resume: bool = False,
                  particle_vtk: bool = True, wall_time_limit: float | None = None) -> dict:
    """Run the DEM reference of ``setup`` into ``out_dir``; return the run metadata.

    ranks: MPI ranks (default setup.ranks). resume: continue ``out_dir.partial`` from its
    newest restart file instead of refusing to touch it. particle_vtk: also convert every dump
    to a ``.vtu`` (the fields are always written). Raises LiggghtsError (one line) if LIGGGHTS
    is missing or fails, FileExistsError if ``out_dir`` already holds a run.
    """
    out_dir = Path(out_dir)
    ranks = setup.ranks if ranks is None else ranks
    folder = partial_folder(out_dir)
    if out_dir.exists():
        raise FileExistsError(f"{out_dir} already exists; choose another --out or remove it")
    if folder.exists() and not resume:
        raise FileExistsError(f"{folder} holds an unfinished run: resume it (--resume) or "
                              "remove it")
    if resume and folder.exists():
        setup = load_setup(folder / SETUP_FILE)
    else:
        folder.mkdir(parents=True)
        save_setup(folder / SETUP_FILE, setup)
    _launch(setup, folder, ranks, resume, progress, wall_time_limit)
    metadata = postprocess(folder, setup, particle_vtk=particle_vtk)
    folder.rename(out_dir)
    return metadata


def field_grid(setup: DemSetup, top: float) -> Grid:
    """Grid over the silo width (cells tiling [0, W], so its x edges are the walls) from the
    counting plane up to ``top`` (m)."""
    return Grid.covering((0.0, setup.width), (-setup.counting_plane_drop, top),
                         setup.coarse_grain_spacing)


def interior_box(setup: DemSetup, surface: float) -> tuple[tuple[float, float], ...]:
    """Box (solver axes) for the packing fraction: 3 diameters from every wall, the bed and
    the free surface, where wall-induced layering has died out."""
    gap = 3.0 * setup.grain_diameter
    return ((gap, setup.width - gap), (gap, surface - gap), (gap, setup.depth - gap))


def fill_surface_height(fields: Fields, fraction: float) -> float:
    """Median over the columns at least 5 cells from the walls of the highest point where the
    solid fraction is at least ``fraction``, in m (the free surface of a settled fill)."""
    heights = []
    for column in range(5, fields.grid.nx - 5):
        filled = np.nonzero(fields.solid_fraction[:, column] >= fraction)[0]
        if filled.size:
            heights.append(fields.grid.y[filled[-1]])
    return float(np.median(heights)) if heights else float("nan")


def settled_measurements(setup: DemSetup, fields: Fields, snapshot) -> dict:
    """Packing fraction, bulk density and fill height of the settled fill (t = 0)."""
    # first guess of the surface from the nominal packing, then measure inside it
    first_surface = fill_surface_height(fields, 0.5 * setup.nominal_packing_fraction)
    box = interior_box(setup, first_surface)
    measurable = (math.isfinite(first_surface)
                  and all(high - low > 2.0 * setup.grain_diameter for low, high in box))
    packing, grains = (packing_fraction_in_box(snapshot.position, snapshot.radius, box)
                       if measurable else (float("nan"), 0))
    surface = fill_surface_height(fields, 0.5 * packing) if measurable else first_surface
    return {"packing_fraction": packing, "packing_box_m": [list(axis) for axis in box],
            "packing_grains": grains, "bulk_density_kg_m3": packing * setup.particle_density,
            "fill_height_m": surface, "particle_count": snapshot.count,
            "particle_mass_total_kg": float(snapshot.mass.sum())}


def postprocess(folder: Path, setup: DemSetup, particle_vtk: bool = True) -> dict:
    """Dumps -> VTK series and fields; thermo -> discharge CSV; everything -> metadata JSON."""
    run_dir = folder / LIGGGHTS_FOLDER
    state = read_logs(_log_files(run_dir))
    if state.done is None:
        raise LiggghtsError(f"the LIGGGHTS output in {run_dir} never reached the end of the "
                            "discharge")
    dumps = run_dir / DUMP_FOLDER
    if particle_vtk:
        write_particle_series(dumps, setup.timestep, folder / "particles")
    grid, fields_entries, settled = None, [], {}
    for snapshot in discharge_snapshots(dumps, setup.timestep):
        if grid is None:
            top = (float(snapshot.position[:, 1].max()) if snapshot.count else setup.fill_height)
            grid = field_grid(setup, top + 3.0 * setup.coarse_grain_width + setup.grain_diameter)
        fields = coarse_grain_snapshot(snapshot, grid, setup.coarse_grain_width, setup.depth)
        if not settled:
            settled = settled_measurements(setup, fields, snapshot)
        fields_entries.append(fields)
    write_field_series(fields_entries, folder / "fields")
    record = discharge_record(state, setup.timestep)
    write_discharge_csv(folder / "discharge.csv", record)
    try:
        rate = steady_discharge_rate(record)
        rate_entry = {"rate_kg_s": rate.rate, "window_s": list(rate.window),
                      "samples": rate.samples, "residual_kg": rate.residual}
    except ValueError as error:
        rate_entry = {"rate_kg_s": None, "reason": str(error)}
    metadata = _metadata(folder, setup, state, settled, rate_entry, grid)
    (folder / RUN_METADATA).write_text(json.dumps(_finite(metadata), indent=2) + "\n")
    return metadata


def _finite(value):
    """The metadata with NaN and infinities as null (strict JSON) and numpy scalars as floats."""
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def _metadata(folder: Path, setup: DemSetup, state: LogState, settled: dict, rate: dict,
              grid: Grid | None) -> dict:
    runs = json.loads((folder / RUNS_FILE).read_text())
    finished = [run for run in runs if "wall_time_s" in run]
    return {
        "liggghts_version": state.version or (finished[-1]["version"] if finished else None),
        "wall_time_s": sum(run["wall_time_s"] for run in finished),
        "ranks": [run["ranks"] for run in finished],
        "runs": runs,
        "timestep_s": setup.timestep,
        "rayleigh_time_s": setup.rayleigh_time,
        "particle_count_target": setup.particle_count,
        "particle_count_inserted": state.inserted,
        "particle_count_end": int(state.done.get("atoms", -1)) if state.done else None,
        "settling": state.settled,
        "settled": settled,
        "steady_discharge": rate,
        "coarse_graining": {
            "kernel": "cell-integrated Gaussian, truncated at 3 standard deviations, "
                      "renormalised per grain; x edges (side walls) fold",
            "width_m": setup.coarse_grain_width, "spacing_m": grid.spacing if grid else None,
            "grid": asdict(grid) if grid else None},
        "warnings": state.warnings[:20],
        "coordinates": "solver convention: x across the width, y vertical (bed at 0), z depth",
        "time_origin": "t = 0 when the orifice opens",
        "setup": setup.summary(),
        "numpy_version": np.__version__,
        "written": datetime.datetime.now().isoformat(timespec="seconds"),
    }


REFERENCE_README = """# DEM reference of this case

Reduced from a LIGGGHTS run made by `dem_reference` (the `wcmps` repository). Files:

- `fields/fields.pvd` + `fields_<k>.vti`: depth-averaged coarse-grained fields (solid_fraction,
  bulk_density in kg/m^3, velocity in m/s as (vx, vy_vertical, vz_depth); NaN in cells
  holding no grain) on a regular grid, solver coordinates (x across, y up, bed at y = 0), times
  in s from the orifice opening. Read them with `dem_reference.coarse_grain.read_field_series`
  (empty cells' velocity back to 0) or with any VTK reader (ParaView, pyvista).
- `discharge.csv`: time_s, discharged_mass_kg (crossed the counting plane), mass_in_silo_kg.
- `liggghts/`: the generated input scripts and STL meshes; `dem_setup.json`: the setup.
- `run_metadata.json`: LIGGGHTS version, wall time, dt, particle counts, measured packing,
  steady discharge rate and its fit window.

Regenerate (hours on 2 cores; see run_metadata.json for the last wall time):

    wcmps dem {scene} --out RUN_DIR --ranks {ranks}
    # or, for the default validation silo without the scene glue:
    python3 -m dem_reference --default-silo --out RUN_DIR --ranks {ranks}
    python3 -m dem_reference --reduce RUN_DIR --reference {reference}

An interrupted run leaves RUN_DIR.partial; add --resume to the first command to continue it.
"""


def reduce_to_reference(run_folder: str | Path, reference_dir: str | Path,
                        times: Sequence[float] | None = None, scene: str = "SCENE.toml",
                        size_limit: int = 8 * 2**20) -> Path:
    """Copy the small part of a finished run into ``reference_dir`` (created, must not exist).

    times: field output times to keep, s (default: all); each must match an output time to
    within half a thermo interval. Raises ValueError if the result exceeds ``size_limit`` bytes.
    """
    from wcmps.vtk_io import read_pvd

    run_folder, reference_dir = Path(run_folder), Path(reference_dir)
    setup = load_setup(run_folder / SETUP_FILE)
    entries = read_pvd(run_folder / "fields" / "fields.pvd")
    if times is not None:
        tolerance = 0.5 * setup.thermo_interval
        chosen = []
        for wanted in times:
            matches = [entry for entry in entries if abs(entry[0] - wanted) <= tolerance]
            if not matches:
                raise ValueError(f"no field output at t = {wanted:g} s in {run_folder}")
            chosen.append(matches[0])
        entries = chosen
    (reference_dir / "fields").mkdir(parents=True)
    (reference_dir / LIGGGHTS_FOLDER).mkdir()
    pvd_entries = []
    for index, (time, path) in enumerate(entries):
        name = f"fields_{index:05d}.vti"
        write_fields(reference_dir / "fields" / name, read_fields(path))
        pvd_entries.append((time, name))
    write_pvd(reference_dir / "fields" / "fields.pvd", pvd_entries)
    for name in ("discharge.csv", RUN_METADATA, SETUP_FILE):
        shutil.copy2(run_folder / name, reference_dir / name)
    for pattern in ("in.*", "*.stl"):
        for path in (run_folder / LIGGGHTS_FOLDER).glob(pattern):
            shutil.copy2(path, reference_dir / LIGGGHTS_FOLDER / path.name)
    (reference_dir / "README.md").write_text(REFERENCE_README.format(
        scene=scene, ranks=setup.ranks, reference=reference_dir))
    size = sum(path.stat().st_size for path in reference_dir.rglob("*") if path.is_file())
    if size > size_limit:
        raise ValueError(f"the reference in {reference_dir} is {size / 2**20:.1f} MiB, over "
                         f"the {size_limit / 2**20:.1f} MiB limit: keep fewer times")
    return reference_dir


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wcmps dem",
        description="Run the LIGGGHTS DEM reference of a silo scene: insert and settle the "
                    "grains, open the orifice, discharge; write particle VTK, coarse-grained "
                    "fields (.vti), discharged mass (CSV) and run metadata.")
    parser.add_argument("scene", nargs="?", help="scene TOML file (needs a scene loader)")
    parser.add_argument("--out", help="output folder (written as OUT.partial until complete)")
    parser.add_argument("--ranks", type=int, help="MPI ranks (default: [dem] ranks, 2)")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="the same as --ranks, under the name the other subcommands use: the DEM's "
                             "parallel workers are its MPI ranks, one per core")
    parser.add_argument("--resume", action="store_true",
                        help="continue OUT.partial from its newest restart file")
    parser.add_argument("--default-silo", action="store_true",
                        help="run the default validation silo (no scene file needed)")
    parser.add_argument("--no-particle-vtk", action="store_true",
                        help="skip the per-dump particle .vtu files (fields are still written)")
    parser.add_argument("--reduce", metavar="RUN_DIR",
                        help="reduce a finished run to a small reference (with --reference)")
    parser.add_argument("--reference", metavar="DIR", help="where --reduce writes")
    parser.add_argument("--times", type=float, nargs="*",
                        help="field times to keep with --reduce (s; default: all)")
    parser.add_argument("--dry-run", action="store_true",
                        help="write the LIGGGHTS input into OUT (new or empty) and print the derived "
                             "numbers, without running")
    parser.add_argument("--overwrite", action="store_true",
                        help="with --dry-run: replace an earlier dry run in OUT (never a finished run)")
    parser.add_argument("--log-level", choices=logs.LEVELS, default="info", metavar="LEVEL",
                        help="what stderr shows: debug (also each LIGGGHTS launch), info (default: and the "
                             "live LIGGGHTS progress line), warning or error (no progress line; one-line "
                             "errors show at every level)")
    return parser


RANKS_RANGE = (DEM_OPTION_KEYS["ranks"].low, DEM_OPTION_KEYS["ranks"].high)  # the [dem] ranks key's range


def check_ranks(ranks: int | None, flag: str = "--ranks") -> None:
    """SceneError (one line) for a rank count LIGGGHTS cannot start with."""
    low, high = RANKS_RANGE
    if ranks is not None and not low <= ranks <= high:
        raise SceneError(f"{flag} = {ranks} must be an integer in [{low}, {high}]")


def ranks_from(arguments: argparse.Namespace) -> int | None:
    """The rank count of --ranks or --threads (its alias); SceneError if both are given and differ."""
    check_ranks(arguments.ranks)
    check_ranks(arguments.threads, "--threads")
    if arguments.threads is not None and arguments.ranks is not None and arguments.threads != arguments.ranks:
        raise SceneError(f"--threads = {arguments.threads} and --ranks = {arguments.ranks} differ; "
                         "give one (they are the same setting)")
    return arguments.ranks if arguments.ranks is not None else arguments.threads


def prepare_dry_run(out: Path, overwrite: bool) -> None:
    """A dry run writes a new folder: refuse (SceneError, one line) an OUT that holds anything,
    except, with ``overwrite``, an earlier dry run (its input files and dem_setup.json only: a
    folder with run_metadata.json, fields or particles is a finished reference, never replaced)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise SceneError(f"--out {out} is a file, not a folder")
    if not out.exists() or not any(out.iterdir()):
        return
    finished = [name for name in (RUN_METADATA, "fields", "particles", "discharge.csv", LIGGGHTS_FOLDER)
                if (out / name).exists()]
    if finished:
        raise SceneError(f"--out {out} holds a DEM run ({finished[0]}); a dry run writes a new or empty folder")
    if not (out / SETUP_FILE).is_file():
        raise SceneError(f"--out {out} holds files that are not a dry run; a dry run writes a new or empty folder")
    if not overwrite:
        raise SceneError(f"--out {out} holds an earlier dry run; pass --overwrite to replace it")


def main(argv: Sequence[str] | None = None,
         setup_loader: Callable[[Path], DemSetup] | None = None, error_prefix: str = "error: ") -> int:
    """``wcmps dem SCENE.toml --out DIR [--ranks N]``; returns the exit status.

    setup_loader turns a scene path into a DemSetup (the CLI passes the scene glue). Errors
    are printed as one line on stderr, starting with ``error_prefix``, at every --log-level.
    """
    arguments = _parser().parse_args(argv)
    logs.configure(arguments.log_level)
    live = arguments.log_level in ("debug", "info")
    try:
        arguments.ranks = ranks_from(arguments)
        if arguments.reduce:
            if not arguments.reference:
                raise SceneError("--reduce needs --reference DIR")
            reduce_to_reference(arguments.reduce, arguments.reference, arguments.times,
                                scene=arguments.scene or "SCENE.toml")
            print(f"reference written to {arguments.reference}")
            return 0
        if not arguments.out:
            raise SceneError("--out DIR is required")
        if arguments.resume and partial_folder(arguments.out).exists():
            setup = load_setup(partial_folder(arguments.out) / SETUP_FILE)
        elif arguments.default_silo:
            setup = DemSetup()
        elif arguments.scene and setup_loader is not None:
            setup = setup_loader(Path(arguments.scene))
        elif arguments.scene:
            raise SceneError("no scene loader: call dem_reference.pipeline.main(argv, "
                             "setup_loader=...) or use --default-silo")
        else:
            raise SceneError("give a scene file or --default-silo")
        if arguments.dry_run:
            prepare_dry_run(Path(arguments.out), arguments.overwrite)
            write_run_directory(setup, arguments.out)
            save_setup(Path(arguments.out) / SETUP_FILE, setup)
            print(json.dumps(setup.summary()["derived"], indent=2))
            return 0
        metadata = run_reference(setup, arguments.out, ranks=arguments.ranks,
                                 resume=arguments.resume, progress=sys.stderr if live else None,
                                 particle_vtk=not arguments.no_particle_vtk)
    except (SceneError, LiggghtsError, FileExistsError, ValueError) as error:
        print(f"{error_prefix}{error}", file=sys.stderr)
        return 2 if isinstance(error, SceneError) else 1
    rate = metadata["steady_discharge"].get("rate_kg_s")
    print(f"DEM reference written to {arguments.out}: {metadata['particle_count_inserted']} "
          f"grains, packing {metadata['settled'].get('packing_fraction', math.nan):.3f}, "
          f"steady rate {rate if rate is None else f'{rate:.4f} kg/s'}, "
          f"wall time {metadata['wall_time_s']:.0f} s")
    return 0
