"""``wcmps run``: a scene in, a directory of results out.

OUT/scene.toml          copy of the scene as given
OUT/vtk/particles.pvd   ParaView collection (+ one .vtu per output time)
OUT/discharge.csv       time, particles and mass inside, discharged mass and rate (per m depth)
OUT/run.json            version, settings, lattice constants, wall time, steps, dt bounds, status
OUT/checkpoint.pkl      (a stopped run only) what ``wcmps run --resume OUT`` continues from
OUT/wcmps.log           the log of the run (``wcmps.logs``): its debug lines, then the command's

The run is written in OUT.partial and moved into OUT when it ends (``wcmps.output``): OUT is
new, or an earlier run replaced (``overwrite``) only by a complete one. run.json is written
last with ``"status": "complete"``; a run stopped by a SimulationError writes it with
``"status": "failed"`` and the message, keeping the snapshots written before; a run stopped by
SIGINT/SIGTERM writes a checkpoint and ``"status": "interrupted"`` with the time reached.
A checkpoint is also written every ``checkpoint_interval`` s of wall time, so that even a run
killed outright can be resumed; the resumed run is bit for bit the uninterrupted one (same code,
scene and thread count).
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numba
import numpy as np

from . import __version__, checkpoint, geometry, logs, resources, solver
from . import scene as scene_module
from .checkpoint import RunInterrupted, code_version, scene_fingerprint
from .errors import SimulationError
from .output import OutputError, OutputFolder
from .progress import Progress
from .scene import Scene
from .threads import ThreadGovernor
from .vtk_io import SeriesWriter, write_pvd

log = logs.logger
DEFAULT_CHECKPOINT_INTERVAL = 300.0  # s of wall time: a run killed outright loses at most this much
# Weakly compressible range. The density error of WC-MPS/SPH scales as Ma^2 (Monaghan 1994),
# Ma = |u| / c0. The design rule c0 = 10 x the expected speed (sound_speed_factor) aims at 1 %;
# the peak speed is reached in the free jet under an orifice, where it exceeds the free-fall
# estimate (c0 / peak = 8.7 in a sound draining tank, measured). Warn beyond Ma = 0.2, a density
# error Ma^2 of 4 %, and likewise when n/n0 itself exceeded 1.05 (a resting column at c0 = 10
# sqrt(2 g H) is compressed by ~0.5 %, a draining tank reaches 1.5 %); a run at sound_speed = 3
# (c0 / peak = 2, 19 % compression) is far outside.
MIN_SOUND_SPEED_RATIO = 5.0
MAX_WEAK_COMPRESSION = 1.05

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
    The rate is the finite difference of the discharged mass between log times. ``rows`` given:
    a resumed run's log, rewritten as it was at the checkpoint. Each row goes out as it is logged,
    through the csv module, and is flushed, so that a run killed outright leaves its log up to the
    last row (pandas writes a whole table at once; the readers of this file use pandas)."""

    def __init__(self, path: Path, rows: list[tuple] | None = None):
        self.path = path
        self.rows: list[tuple] = []
        self._file = open(path, "w", newline="")
        self._writer = csv.writer(self._file)
        self._writer.writerow(DISCHARGE_COLUMNS)
        for row in rows or ():
            self._write(row)
        self._file.flush()

    def __call__(self, state: solver.State, c: solver.Constants) -> None:
        inside = state.particles.fluid_count
        discharged = state.removed_count * c.particle_mass
        rate = 0.0
        if self.rows and state.time > self.rows[-1][0]:
            rate = (discharged - self.rows[-1][3]) / (state.time - self.rows[-1][0])
        self._write((state.time, inside, inside * c.particle_mass, discharged, rate))
        self._file.flush()

    def _write(self, row: tuple) -> None:
        self.rows.append(row)
        # 9 significant digits: the masses are whole multiples of rho0 l0^2, and inside + discharged
        # must add up to the fill to the last particle whatever the rounding
        self._writer.writerow([f"{row[0]:.6f}", row[1], f"{row[2]:.9g}", f"{row[3]:.9g}", f"{row[4]:.9g}"])

    def close(self) -> None:
        self._file.close()


@dataclass
class Watch:
    """The largest fluid number density over the run, n/n0 (how far from incompressible)."""

    peak_compression: float = 0.0

    def __call__(self, state: solver.State, c: solver.Constants) -> None:
        p = state.particles
        start = p.first_fluid
        if p.count > start:
            self.peak_compression = max(self.peak_compression, float(p.number_density[start:].max()) / c.n0_density)


@dataclass
class Driver:
    """One run: its stages (settling, discharge), writers, checkpoints and interruption.

    Everything a resumed run needs besides the state lives here and goes into the checkpoint
    (``payload``/``restore``), so that the resumed run calls the solver exactly as the
    uninterrupted one would have."""

    scene: Scene
    work: Path
    end_time: float
    info: geometry.GeometryInfo
    state: solver.State
    show_progress: bool = True
    write_vtk: bool = True
    wall_time_limit: float | None = None
    checkpoint_interval: float | None = DEFAULT_CHECKPOINT_INTERVAL
    stage: str = "discharge"
    watch: Watch = field(default_factory=Watch)
    settling_history: list = field(default_factory=list)
    settling: dict | None = None
    discharge_rows: list = field(default_factory=list)
    schedule_times: list | None = None  # next_time of the stage's schedules, from a checkpoint
    wall_before: float = 0.0  # wall seconds of the sessions before this one (a resumed run)
    sessions: list = field(default_factory=list)  # one entry per resumption
    adaptive_threads: bool = False  # the thread count follows the free cores (wcmps.threads)

    def __post_init__(self):
        self.constants = solver.Constants.from_scene(self.scene)
        self.governor = ThreadGovernor(numba.get_num_threads()) if self.adaptive_threads else None
        self.writer = SeriesWriter(self.work / "vtk", "particles")
        self.interrupts = checkpoint.Interrupts()
        self.started = time.perf_counter()
        self.last_checkpoint = self.started
        self.schedules: list[solver.Schedule] = []
        self.log: DischargeLog | None = None

    # -------------------------------------------------------------- checkpoints

    def payload(self) -> dict:
        """Everything the run needs to continue (module docstring of wcmps.checkpoint)."""
        return {"code_version": code_version(), "wcmps_version": __version__,
                "scene_raw": checkpoint.plain(self.scene.raw), "scene_source": self.scene.source,
                "end_time": self.end_time, "stage": self.stage, "state": self.state,
                "schedule_times": [s.next_time for s in self.schedules],
                "vtk_entries": list(self.writer.entries),
                "discharge_rows": list(self.log.rows) if self.log else [],
                "settling_history": list(self.settling_history), "settling": self.settling,
                "watch": asdict(self.watch), "info": self.info, "threads": numba.get_num_threads(),
                "wall_seconds": self.wall_seconds(), "sessions": list(self.sessions),
                "write_vtk": self.write_vtk}

    def restore(self, payload: dict) -> None:
        """Take up a checkpoint: writers as they were, the stage and its schedule times."""
        self.stage = payload["stage"]
        self.schedule_times = payload["schedule_times"]
        self.settling_history = payload["settling_history"]
        self.settling = payload["settling"]
        self.discharge_rows = payload["discharge_rows"]
        self.watch = Watch(**payload["watch"])
        self.wall_before = payload["wall_seconds"]
        self.write_vtk = payload["write_vtk"]
        self.sessions = payload["sessions"] + [{"resumed_at_time_s": self.state.time, "stage": self.stage,
                                                 "step": self.state.step, "threads": numba.get_num_threads(),
                                                 "threads_before": payload["threads"]}]
        entries = [tuple(entry) for entry in payload["vtk_entries"]]
        self.writer.entries = entries
        # snapshots written after the checkpoint are written again by the resumed run
        keep = {name for _, name in entries}
        for stale in self.writer.directory.glob(f"{self.writer.name}_*.vtu"):
            if stale.name not in keep:
                stale.unlink()
        if entries:
            write_pvd(self.writer.directory / f"{self.writer.name}.pvd", entries)

    def save_checkpoint(self) -> None:
        checkpoint.save(self.work, self.payload())
        self.last_checkpoint = time.perf_counter()
        log.debug("checkpoint at step %d, t = %.6g s (%s)", self.state.step, self.state.time, self.stage)

    def guard(self, state: solver.State, c: solver.Constants) -> None:
        """After each step (the last callback): stop on SIGINT/SIGTERM with a checkpoint, and
        write one every checkpoint_interval s. Not at a step that ends its stage (a settled
        fill): the next stage's first step does it. With adaptive threads, between two steps
        is where the thread count may change (``wcmps.threads``)."""
        if self.governor is not None:
            self.governor.poll()
        if state.stop_requested:
            return
        if self.interrupts.requested:
            self.save_checkpoint()
            raise RunInterrupted(f"interrupted by {self.interrupts.requested}")
        if (self.checkpoint_interval is not None
                and time.perf_counter() - self.last_checkpoint >= self.checkpoint_interval):
            self.save_checkpoint()

    def wall_seconds(self) -> float:
        return self.wall_before + time.perf_counter() - self.started

    def _use(self, schedules: list[solver.Schedule]) -> bool:
        """Make these the stage's schedules; True if the stage starts fresh (not restored)."""
        self.schedules = schedules
        if self.schedule_times is None:
            return True
        for schedule, next_time in zip(schedules, self.schedule_times):
            schedule.next_time = next_time
        self.schedule_times = None
        return False

    def _show(self, progress: Progress):
        def show(state, c):
            progress.update(state.time, state.step, state.particles.count, state.last_dt, state.last_bound)
        return show

    # -------------------------------------------------------------- stages

    def settle(self) -> None:
        """The settling stage: run with the orifice closed until the mean kinetic energy per
        unit mass is below the threshold (checked every check_interval) or max_time has passed;
        then reset the clock so that the discharge starts at t = 0."""
        settling, state, c = self.scene.settling, self.state, self.constants
        if settling.wall_friction == "off":
            c = c.without_wall_friction()
        progress = Progress(settling.max_time, label=f"{self.scene.name} settling ", enabled=self.show_progress)
        history = self.settling_history

        def check(state, c):
            energy = solver.kinetic_energy_per_mass(state)
            history.append((state.time, energy))
            if state.time >= settling.min_time * (1 - 1e-9) and energy < settling.kinetic_energy:
                state.stop_requested = True

        fresh = self._use([solver.Schedule(check, interval=settling.check_interval),
                           solver.Schedule(self._show(progress), every=1), solver.Schedule(self.watch, every=1),
                           solver.Schedule(self.guard, every=1)])
        try:
            solver.run(state, c, settling.max_time, self.schedules, orifice_may_open=False,
                       wall_time_limit=self.wall_time_limit, fresh=fresh)
        finally:
            progress.close()
        self.settling = {"settled": bool(history) and history[-1][1] < settling.kinetic_energy
                         and state.time >= settling.min_time * (1 - 1e-9),
                         "time_s": state.time, "steps": state.step,
                         "kinetic_energy_per_mass_J_per_kg": history[-1][1],
                         "threshold_J_per_kg": settling.kinetic_energy,
                         "history": [[round(t, 6), e] for t, e in history]}
        log.debug("settling ended at t = %.6g s, step %d: %s (kinetic energy %.3g J/kg, threshold %.3g)",
                  state.time, state.step, "settled" if self.settling["settled"] else "not settled",
                  history[-1][1], settling.kinetic_energy)
        state.time = 0.0
        state.stop_requested = False
        self.stage = "discharge"

    def discharge(self) -> None:
        """The run proper, to end_time: snapshots, the discharge log, progress."""
        state, c, numerics = self.state, self.constants, self.scene.numerics
        self.log = DischargeLog(self.work / "discharge.csv", self.discharge_rows)
        progress = Progress(self.end_time, label=f"{self.scene.name} ", enabled=self.show_progress)
        fresh = self._use([solver.Schedule(self.write_snapshot, interval=numerics.output_interval),
                           solver.Schedule(self.log, interval=numerics.output_interval / 5),
                           solver.Schedule(self._show(progress), every=1), solver.Schedule(self.watch, every=1),
                           solver.Schedule(self.guard, every=1)])
        try:
            solver.run(state, c, self.end_time, self.schedules, final_callbacks=[lambda s, c: self.log.close()],
                       wall_time_limit=self.wall_time_limit, fresh=fresh)
        finally:
            progress.update(state.time, state.step, state.particles.count, state.last_dt, state.last_bound,
                            force=True)
            progress.close()

    def write_snapshot(self, state, c) -> None:
        if self.write_vtk:
            self.writer.write(state.time, state.particles)

    def execute(self, folder: OutputFolder) -> "RunResult":
        """Run the remaining stages, write run.json, move the output into place. The run's log
        is written in the work folder (it moves with the output) until the move."""
        with logs.log_to_file(self.work):
            try:
                status, message, metadata = self._execute(folder)
            finally:
                if self.governor is not None:  # the process's next run starts from the count it was given
                    numba.set_num_threads(self.governor.max_threads)
        where = folder.commit(status == "complete")
        return RunResult(where, status, message, self.state.step, self.state.time, metadata["wall_seconds"], metadata)

    def _execute(self, folder: OutputFolder) -> tuple[str, str, dict]:
        status, message = "complete", ""
        state, info = self.state, self.info
        log.debug("%s (%s): %d particles (%d fluid, %d wall, %d ghost), l0 = %g m, %s stage from t = %.6g s "
                  "to %g s, %d thread(s), writing %s", self.scene.name, self.scene.source, info.total, info.fluid,
                  info.wall, info.ghost, self.constants.l0, self.stage, state.time, self.end_time,
                  numba.get_num_threads(), self.work)
        try:
            with self.interrupts:
                if self.stage == "settling":
                    self.settle()
                self.discharge()
        except SimulationError as exc:
            status, message = "failed", str(exc)
            self.write_snapshot(state, self.constants)  # the state that failed, for inspection in ParaView
        except MemoryError:
            status, message = "failed", (f"at step {state.step}, t = {state.time:.6g} s: out of memory "
                                         f"({state.particles.count} particles); raise numerics.l0")
        except RunInterrupted as exc:
            status = "interrupted"
            message = (f"{exc} at t = {state.time:.6g} s ({self.stage}, step {state.step}); continue with "
                       f"wcmps run --resume {folder.target}")
        wall = self.wall_seconds()
        metadata = _metadata(self.scene, self.info, self.constants, state, wall, status, message, self.end_time)
        metadata.update(self.extra_metadata(status))
        write_json(self.work / "run.json", metadata)
        if status == "complete":
            (self.work / checkpoint.CHECKPOINT_FILE).unlink(missing_ok=True)
        log.debug("run %s at step %d, t = %.6g s, %.1f s of wall time%s", status, state.step, state.time, wall,
                  f": {message}" if message else "")
        return status, message, metadata

    def extra_metadata(self, status: str) -> dict:
        """What run.json says beyond the run's statistics: settling, fingerprints, resumptions,
        the fill and the warnings about the weakly-compressible range."""
        c, state = self.constants, self.state
        fill = fill_error(self.scene, self.info)
        warnings = []
        if fill["relative_mass_error"] is not None and abs(fill["relative_mass_error"]) > 1e-9:
            warnings.append(f"the blocks are not whole numbers of spacings l0 = {c.l0:g} m: the particles "
                            f"carry {100 * fill['relative_mass_error']:+.2f} % of the blocks' mass")
        ratio = c.c0 / state.peak_speed if state.peak_speed > 0 else math.inf
        if ratio < MIN_SOUND_SPEED_RATIO:
            warnings.append(f"c0 / peak speed = {ratio:.3g} < {MIN_SOUND_SPEED_RATIO:g} (Mach {1 / ratio:.2g}): "
                            "outside the weakly-compressible range; raise numerics.sound_speed")
        if self.watch.peak_compression > MAX_WEAK_COMPRESSION:
            warnings.append(f"the number density reached {self.watch.peak_compression:.3f} n0 > "
                            f"{MAX_WEAK_COMPRESSION:g} n0: outside the weakly-compressible range; raise "
                            "numerics.sound_speed")
        changed = [s for s in self.sessions if s["threads"] != s["threads_before"]]
        if changed:
            warnings.append(f"resumed on {changed[0]['threads']} thread(s) after {changed[0]['threads_before']}: "
                            "bit-for-bit equality with an uninterrupted run holds only at one thread count")
        stored = self.work / checkpoint.CHECKPOINT_FILE
        return {"settling": self.settling, "stage": self.stage, "peak_compression_n_over_n0": self.watch.peak_compression,
                "fill": fill, "warnings": warnings, "code_version": code_version(),
                "scene_fingerprint": scene_fingerprint(self.scene.raw, self.end_time),
                "resumed": self.sessions,
                "thread_governor": self.governor.summary() if self.governor is not None else None,
                "checkpoint": checkpoint.CHECKPOINT_FILE if status != "complete" and stored.exists() else None}


def fill_error(scene: Scene, info: geometry.GeometryInfo) -> dict:
    """The area of the blocks (their union, m^2) against the area the fluid particles carry,
    n l0^2: they differ when a block is not a whole number of spacings."""
    xs = sorted({v for b in scene.blocks for v in b.x})
    ys = sorted({v for b in scene.blocks for v in b.y})
    area = 0.0
    for x0, x1 in zip(xs, xs[1:]):
        for y0, y1 in zip(ys, ys[1:]):
            middle = (0.5 * (x0 + x1), 0.5 * (y0 + y1))
            if any(b.x[0] <= middle[0] <= b.x[1] and b.y[0] <= middle[1] <= b.y[1] for b in scene.blocks):
                area += (x1 - x0) * (y1 - y0)
    carried = info.fluid * scene.numerics.l0 ** 2
    return {"block_area_m2": area, "particle_area_m2": carried,
            "relative_mass_error": (carried - area) / area if area > 0 else None}


def write_json(path: Path, data: dict) -> None:
    """Strict JSON (NaN and infinities as null), written atomically."""
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False))
    os.replace(temporary, path)


def json_safe(value):
    """``value`` with NaN and infinities replaced by None (null), through dicts, lists and tuples:
    strict JSON for run.json and the campaign's campaign.json."""
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _scene_text(scene: Scene) -> bytes | None:
    """The scene file's bytes, read before anything is written (the file may lie in OUT)."""
    if scene.source not in ("<string>", "<dict>") and Path(scene.source).is_file():
        return Path(scene.source).read_bytes()
    return None


def run_scene(scene: Scene, out_dir: str | Path, show_progress: bool = True, end_time: float | None = None,
              write_vtk: bool = True, wall_time_limit: float | None = None, overwrite: bool = False,
              checkpoint_interval: float | None = DEFAULT_CHECKPOINT_INTERVAL,
              adaptive_threads: bool = False) -> RunResult:
    """Build the particles of ``scene``, run it to ``end_time`` (default: the scene's) and write
    the results to ``out_dir``. A run its time-step bounds make too long, or whose particles
    would not fit in memory, is refused with a SceneError before anything is written, as is an
    ``out_dir`` that holds an earlier run (unless ``overwrite``) or anything else
    (``wcmps.output``). A blow-up raises nothing: the result says ``failed``; SIGINT/SIGTERM:
    ``interrupted``. ``wall_time_limit`` (s) stops each stage that runs longer (as a failure,
    with a message); ``checkpoint_interval`` (s of wall time, None: only when interrupted);
    ``adaptive_threads``: Numba's thread count, at most the current one, follows the cores other
    processes leave free (``wcmps.threads``), re-checked every 2 s."""
    end_time = scene.numerics.end_time if end_time is None else end_time
    resources.check_memory(scene)
    constants = solver.Constants.from_scene(scene)
    settle_time = scene.settling.max_time if scene.settling is not None else 0.0
    solver.check_feasible(constants, end_time + settle_time)
    text = _scene_text(scene)
    folder = OutputFolder(out_dir, "run", overwrite=overwrite)
    work = folder.open()
    try:
        particles, info = geometry.build(scene)
        if text is not None:
            (work / "scene.toml").write_bytes(text)
        driver = Driver(scene, work, end_time, info, solver.new_state(particles), show_progress, write_vtk,
                        wall_time_limit, checkpoint_interval,
                        stage="settling" if scene.settling is not None else "discharge",
                        adaptive_threads=adaptive_threads)
        return driver.execute(folder)
    finally:
        folder.release()


def resume_run(out_dir: str | Path, scene: Scene | None = None, show_progress: bool = True,
               end_time: float | None = None, wall_time_limit: float | None = None,
               checkpoint_interval: float | None = DEFAULT_CHECKPOINT_INTERVAL,
               adaptive_threads: bool = False) -> RunResult:
    """Continue the stopped run of ``out_dir`` (in OUT.partial or OUT) from its checkpoint.
    ``scene``, if given, must be the scene the run was started with; the code must be the same
    (OutputError, one line, otherwise). ``end_time``: a later end than the run's."""
    folder = OutputFolder(out_dir, "run", resume=True)
    work = folder.open()
    try:
        if not (work / checkpoint.CHECKPOINT_FILE).is_file():
            status = _status(work)
            raise OutputError(f"{work} has no {checkpoint.CHECKPOINT_FILE} to resume from"
                              + (f" (run.json: status {status})" if status else ""))
        payload = checkpoint.load(work)
        checkpoint.check_same_code(payload, work)
        if scene is not None and checkpoint.plain(scene.raw) != payload["scene_raw"]:
            key = checkpoint.first_difference(checkpoint.plain(scene.raw), payload["scene_raw"])
            raise OutputError(f"{scene.source} differs from the scene the run in {work} was started with "
                              f"(at {key}); resume without a scene, or start a new run")
        ran = scene_module.from_dict(payload["scene_raw"], source=payload["scene_source"])
        end_time = payload["end_time"] if end_time is None else end_time
        if end_time < payload["state"].time and payload["stage"] == "discharge":
            raise OutputError(f"--end-time = {end_time:g} s lies before the checkpoint's t = "
                              f"{payload['state'].time:g} s")
        driver = Driver(ran, work, end_time, payload["info"], payload["state"], show_progress,
                        wall_time_limit=wall_time_limit, checkpoint_interval=checkpoint_interval,
                        adaptive_threads=adaptive_threads)
        driver.restore(payload)
        return driver.execute(folder)
    finally:
        folder.release()


def _status(folder: Path) -> str | None:
    try:
        return json.loads((folder / "run.json").read_text()).get("status")
    except (OSError, ValueError):
        return None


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
        # the operators on re walk a sub-list when the number density's radius is the larger
        "mean_neighbours_in_operator_list": (state.operator_entries_built / state.neighbour_rows_built
                                             if state.neighbour_rows_built else None),
        "particles": asdict(info) | {"total": info.total},
        "particles_now": state.particles.count,
        "removed_through_orifice": state.removed_count,
        "lattice": {"n0": c.n0, "lambda_m2": c.laplacian_lambda, "re_m": c.re, "l0_m": c.l0,
                    "density_re_m": c.re_density, "density_n0": c.n0_density},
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
