"""``wcmps run``: a scene in, a directory of results out.

OUT/scene.toml          copy of the scene as given
OUT/vtk/particles.pvd   ParaView collection (+ one .vtu per output time)
OUT/discharge.csv       time, particles and mass inside, discharged mass and rate (per m depth)
OUT/run.json            version, settings, lattice constants, wall time, steps, dt bounds, status

run.json is written last with ``"status": "complete"``; a run stopped by a SimulationError writes
it with ``"status": "failed"`` and the message, keeping the snapshots written before.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numba
import numpy as np

from . import __version__, geometry, solver
from .errors import SimulationError
from .progress import Progress
from .scene import Scene
from .vtk_io import SeriesWriter

DISCHARGE_COLUMNS = ("time_s", "fluid_particles", "mass_inside_kg_per_m", "discharged_mass_kg_per_m",
                     "discharge_rate_kg_per_s_per_m")


@dataclass
class RunResult:
    out_dir: Path
    status: str
    message: str
    steps: int
    time: float
    wall_seconds: float
    metadata: dict


class DischargeLog:
    """Mass inside the container and discharged through the orifice, per metre of depth.
    The rate is the finite difference of the discharged mass between log times."""

    def __init__(self, path: Path):
        self.path = path
        self.rows: list[tuple] = []
        self._file = open(path, "w", newline="")
        self._writer = csv.writer(self._file)
        self._writer.writerow(DISCHARGE_COLUMNS)

    def __call__(self, state: solver.State, c: solver.Constants) -> None:
        inside = state.particles.fluid_count
        discharged = state.removed_count * c.particle_mass
        rate = 0.0
        if self.rows and state.time > self.rows[-1][0]:
            rate = (discharged - self.rows[-1][3]) / (state.time - self.rows[-1][0])
        row = (state.time, inside, inside * c.particle_mass, discharged, rate)
        self.rows.append(row)
        self._writer.writerow([f"{row[0]:.6f}", row[1], f"{row[2]:.6g}", f"{row[3]:.6g}", f"{row[4]:.6g}"])
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def prepare_output(out_dir: Path) -> None:
    """Create OUT, removing the files of an earlier run there (never anything else)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in ("run.json", "discharge.csv", "scene.toml"):
        (out_dir / name).unlink(missing_ok=True)
    shutil.rmtree(out_dir / "vtk", ignore_errors=True)


def settle(state: solver.State, c: solver.Constants, settling, show_progress: bool, name: str,
           wall_time_limit: float | None = None) -> dict:
    """The settling stage: run with the orifice closed until the mean kinetic energy per unit mass
    is below the threshold (checked every check_interval) or max_time has passed; then reset the
    clock so that the discharge starts at t = 0. Returns what happened, for run.json."""
    progress = Progress(settling.max_time, label=f"{name} settling ", enabled=show_progress)
    history = []

    def check(state, c):
        energy = solver.kinetic_energy_per_mass(state)
        history.append((state.time, energy))
        if state.time >= settling.min_time * (1 - 1e-9) and energy < settling.kinetic_energy:
            state.stop_requested = True

    def show(state, c):
        progress.update(state.time, state.step, state.particles.count, state.last_dt, state.last_bound)

    solver.run(state, c, settling.max_time, [solver.Schedule(check, interval=settling.check_interval),
                                             solver.Schedule(show, every=1)], orifice_may_open=False,
               wall_time_limit=wall_time_limit)
    progress.close()
    result = {"settled": bool(history) and history[-1][1] < settling.kinetic_energy
              and state.time >= settling.min_time * (1 - 1e-9),
              "time_s": state.time, "steps": state.step, "kinetic_energy_per_mass_J_per_kg": history[-1][1],
              "threshold_J_per_kg": settling.kinetic_energy,
              "history": [[round(t, 6), e] for t, e in history]}
    state.time = 0.0
    state.stop_requested = False
    return result


def run_scene(scene: Scene, out_dir: str | Path, show_progress: bool = True, end_time: float | None = None,
              write_vtk: bool = True, wall_time_limit: float | None = None) -> RunResult:
    """Build the particles of ``scene``, run it to ``end_time`` (default: the scene's) and write
    the results to ``out_dir``. A run its time-step bounds make too long is refused with a
    SceneError before anything is written; a blow-up raises nothing: the result says ``failed``.
    ``wall_time_limit`` (s) stops each stage that runs longer (as a failure, with a message)."""
    out_dir = Path(out_dir)
    end_time = scene.numerics.end_time if end_time is None else end_time
    constants = solver.Constants.from_scene(scene)
    settle_time = scene.settling.max_time if scene.settling is not None else 0.0
    solver.check_feasible(constants, end_time + settle_time)
    particles, info = geometry.build(scene)
    state = solver.new_state(particles)

    prepare_output(out_dir)
    if scene.source not in ("<string>", "<dict>") and Path(scene.source).is_file():
        shutil.copyfile(scene.source, out_dir / "scene.toml")
    writer = SeriesWriter(out_dir / "vtk", "particles")
    log = DischargeLog(out_dir / "discharge.csv")
    progress = Progress(end_time, label=f"{scene.name} ", enabled=show_progress)
    started = time.perf_counter()

    def write_snapshot(state, c):
        if write_vtk:
            writer.write(state.time, state.particles)

    def show(state, c):
        progress.update(state.time, state.step, state.particles.count, state.last_dt, state.last_bound)

    schedules = [
        solver.Schedule(write_snapshot, interval=scene.numerics.output_interval),
        solver.Schedule(log, interval=scene.numerics.output_interval / 5),
        solver.Schedule(show, every=1),
    ]
    status, message = "complete", ""
    settling = None
    try:
        if scene.settling is not None:
            settling = settle(state, constants, scene.settling, show_progress, scene.name, wall_time_limit)
        solver.run(state, constants, end_time, schedules, final_callbacks=[lambda s, c: log.close()],
                   wall_time_limit=wall_time_limit)
    except SimulationError as exc:
        status, message = "failed", str(exc)
        write_snapshot(state, constants)  # the state that failed, for inspection in ParaView
    finally:
        progress.update(state.time, state.step, state.particles.count, state.last_dt, state.last_bound, force=True)
        progress.close()
    wall = time.perf_counter() - started
    metadata = _metadata(scene, info, constants, state, wall, status, message, end_time)
    metadata["settling"] = settling
    temporary = out_dir / "run.json.tmp"
    temporary.write_text(json.dumps(metadata, indent=2))
    os.replace(temporary, out_dir / "run.json")
    return RunResult(out_dir, status, message, state.step, state.time, wall, metadata)


def _metadata(scene, info, c, state, wall, status, message, end_time) -> dict:
    first_step = state.first_step_seconds or 0.0
    loop_seconds = wall - first_step  # includes output writing and callbacks
    return {
        "status": status,
        "message": message,
        "wcmps_version": __version__,
        "scene": scene.name,
        "scene_source": scene.source,
        "end_time_s": end_time,
        "time_reached_s": state.time,
        "steps": state.step,
        "wall_seconds": wall,
        "first_step_seconds_including_jit": first_step,
        "particle_steps_per_second_after_first": (
            state.particle_steps / loop_seconds if loop_seconds > 0 and state.step > 1 else None),
        "dt_bound_counts": state.bound_counts,
        "neighbour_builds": state.neighbour_builds,
        "neighbour_list_overruns": state.neighbour_list_overruns,
        "wall_collisions": state.wall_collisions,
        "implicit_viscous_solves": state.implicit_solves.as_dict() if c.implicit_viscosity else None,
        # averaged over every build: the list itself is dropped when particles leave, so the
        # last one may be gone at the end of a run
        "mean_neighbours_in_list": (state.neighbour_entries_built / state.neighbour_rows_built
                                    if state.neighbour_rows_built else None),
        "particles": asdict(info) | {"total": info.total},
        "particles_now": state.particles.count,
        "removed_through_orifice": state.removed_count,
        "lattice": {"n0": c.n0, "lambda_m2": c.laplacian_lambda, "re_m": c.re, "l0_m": c.l0},
        "sound_speed_m_per_s": c.c0,
        "peak_speed_m_per_s": state.peak_speed,
        "sound_speed_over_peak_speed": c.c0 / state.peak_speed if state.peak_speed > 0 else None,
        "numerics": {k: v for k, v in asdict(scene.numerics).items()},
        "walls": {side: asdict(scene.geometry.condition(side)) for side in scene.geometry.walls},
        "front_back_walls": asdict(scene.geometry.front_back) if scene.geometry.front_back else None,
        "material": {"density": scene.material.density, "rheology": scene.material.rheology,
                     **dict(scene.material.parameters)},
        "threads": numba.get_num_threads(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }
