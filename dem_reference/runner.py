"""Running LIGGGHTS: the command line, live progress on stderr, and one-line errors.

``liggghts -in SCRIPT`` (one rank) or ``mpirun -np N liggghts -in SCRIPT`` runs in the run
directory under ``stdbuf -o0``: with its output piped, an MPI abort can otherwise leave screen
and log empty (LIGGGHTS_NOTES.md). The screen output is copied to ``screen.txt`` and parsed
as it arrives (:class:`dem_reference.liggghts_log.LogState`).
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from wcmps.logs import is_terminal
from wcmps.progress import open_line

from .liggghts_log import LogState, read_logs

INSTALL_HINT = "install it with: apt-get install -y --no-install-recommends liggghts"


class LiggghtsError(RuntimeError):
    """LIGGGHTS is missing or a run failed; the message is one line meant for the user."""


@dataclass(frozen=True)
class RunResult:
    """A finished LIGGGHTS run: version banner, wall time (s), the parsed output, command."""

    version: str | None
    wall_time: float
    state: LogState
    command: tuple[str, ...]
    log_path: Path


def find_program(name: str, hint: str) -> str:
    """Absolute path of ``name`` on PATH, or a LiggghtsError saying how to get it."""
    found = shutil.which(name)
    if found is None:
        raise LiggghtsError(f"'{name}' was not found on PATH; {hint}")
    return found


def build_command(script: str, ranks: int, log_name: str,
                  variables: dict[str, str] | None = None,
                  executable: str = "liggghts") -> list[str]:
    """The command line for ``ranks`` MPI ranks (plain ``liggghts`` for one rank)."""
    liggghts = find_program(executable, INSTALL_HINT)
    command = [liggghts, "-in", script, "-log", log_name]
    for name, value in (variables or {}).items():
        command += ["-var", name, str(value)]
    if ranks > 1:
        mpirun = find_program("mpirun", "install Open MPI with: apt-get install -y openmpi-bin")
        # no core binding and yielding when idle: the cores are shared with other jobs, and a
        # busy-polling rank that loses its core stalls the other (a 100x slowdown seen)
        launcher = [mpirun, "-np", str(ranks), "--bind-to", "none", "--mca",
                    "mpi_yield_when_idle", "1"]
        if ranks > (os.cpu_count() or 1):
            launcher.append("--oversubscribe")
        command = launcher + command
    stdbuf = shutil.which("stdbuf")
    return ([stdbuf, "-o0", "-e0"] if stdbuf else []) + command


def _environment(ranks: int) -> dict[str, str]:
    environment = dict(os.environ)
    if ranks > 1 and hasattr(os, "geteuid") and os.geteuid() == 0:
        # Open MPI refuses to start as root without these
        environment.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        environment.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return environment


class Progress:
    """The DEM run's progress line on a stream, drawn by tqdm (:func:`wcmps.progress.open_line`)::

        [dem] discharge t =   0.1234 s [01:02:03, 1520 steps/s, 249237 particles, KE/particle 3.10e-08 J]

    A line is drawn for a new thermo row: on a terminal the one line is redrawn in place at
    most every ``refresh`` s and cut to the terminal's width; anywhere else (a log file, a
    pipe) it is a line of its own at most every ``quiet_interval`` s, so that the log of an
    hours-long run stays short. When the run enters a new stage, the stage it leaves ends with
    its last row drawn and kept (a terminal keeps the line and draws the next stage's below).
    Log records go to a terminal through ``tqdm.write`` (``wcmps.logs``), which clears the
    line and draws it again below them."""

    BAR_FORMAT = "{desc} [{elapsed}{postfix}]"

    def __init__(self, stream: TextIO | None, label: str = "dem", quiet_interval: float = 10.0,
                 refresh: float = 0.5, started: float | None = None) -> None:
        """started: the wall time (the clock of ``update``'s ``now``) the run began, which the
        elapsed time counts from (default: the first row's)."""
        self.stream = stream
        self.started = started
        self.label = label
        self.interval = refresh if is_terminal(stream) else quiet_interval
        self.last_shown = -math.inf
        self.samples: list[tuple[float, float]] = []  # (wall time, step) of new thermo rows
        self.rate = 0.0
        self.bar = None
        self.row: dict[str, float] | None = None  # the last thermo row, drawn or not
        self.row_stage = ""  # the stage it belongs to
        self.pending = False  # True while that row is not drawn

    def steps_per_second(self, now: float, step: float) -> float:
        """Rate over the last ~10 s of thermo rows."""
        self.samples.append((now, step))
        while len(self.samples) > 2 and now - self.samples[0][0] > 10.0:
            self.samples.pop(0)
        (first_time, first_step), (last_time, last_step) = self.samples[0], self.samples[-1]
        if last_time <= first_time or last_step < first_step:
            self.samples = self.samples[-1:]
            return 0.0
        return (last_step - first_step) / (last_time - first_time)

    def text(self) -> tuple[str, str]:
        """(description, postfix) of the line for the last thermo row."""
        row = self.row
        description = f"[{self.label}] {self.row_stage:<9} t = {row['stage_time']:8.4f} s"
        postfix = (f"{self.rate:.0f} steps/s, {int(row['atoms'])} particles, "
                   f"KE/particle {row['kinetic_energy'] / max(row['atoms'], 1):.2e} J")
        return description, postfix

    def update(self, state: LogState, now: float) -> None:
        """Take the state after a line of output (``now``: wall s): draw a new row if it is the
        stage's first or the interval since the last draw has passed."""
        if self.stream is None or state.last_row is None:
            return
        if state.last_row is not self.row:
            self.row, self.row_stage, self.pending = state.last_row, state.stage, True
            if not self.samples or self.row["step"] != self.samples[-1][1]:
                self.rate = self.steps_per_second(now, self.row["step"])
        if state.stage != self.row_stage:  # the run left the stage of the last row
            self.end_stage(now)
        elif self.pending and (self.bar is None or now - self.last_shown >= self.interval):
            self.draw(now)  # a stage's first row at once, then one per interval

    def draw(self, now: float) -> None:
        description, postfix = self.text()
        if self.bar is None:
            if self.started is None:
                self.started = now
            self.bar = open_line(self.stream, self.BAR_FORMAT, elapsed=max(now - self.started, 0.0),
                                 desc=description, postfix=postfix)
        else:
            self.bar.set_description_str(description, refresh=False)
            self.bar.set_postfix_str(postfix, refresh=False)
            self.bar.refresh()
        self.last_shown, self.pending = now, False

    def end_stage(self, now: float) -> None:
        """Draw the last row if it was not, and end the line: the next row opens a new one."""
        if self.pending:
            self.draw(now)
        if self.bar is not None:
            self.bar.close()  # a terminal keeps the line (tqdm's leave), a log has it already
            self.bar = None

    def finish(self, now: float) -> None:
        """The run ended: its last row drawn and the line ended."""
        self.end_stage(now)


def _failure_line(state: LogState, log_path: Path, return_code: int,
                  last_line: str) -> str:
    """One line saying why a run failed, preferring the log's ERROR when the screen had none."""
    message = state.error_line()
    if message is None and log_path.exists():
        message = read_logs([log_path]).error_line()
    if message is None:
        message = (f"liggghts exited with code {return_code}; last output line: "
                   f"{last_line or '(none)'}")
    return f"{message} [log: {log_path}]"


def run_liggghts(run_dir: str | Path, script: str, ranks: int = 1,
                 variables: dict[str, str] | None = None, log_name: str = "log.liggghts",
                 screen_name: str = "screen.txt", progress: TextIO | None = sys.stderr,
                 label: str = "dem", wall_time_limit: float | None = None) -> RunResult:
    """Run ``script`` in ``run_dir`` and wait; raise LiggghtsError (one line) if it fails.

    progress: stream for the progress line (None = silent). wall_time_limit (s): stop the run
    and raise if it takes longer.
    """
    run_dir = Path(run_dir)
    command = build_command(script, ranks, log_name, variables)
    state = LogState()
    log_path = run_dir / log_name
    started = time.monotonic()
    meter = Progress(progress, label=label, started=started)
    last_line = ""
    with open(run_dir / screen_name, "w") as screen:
        process = subprocess.Popen(command, cwd=run_dir, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True, bufsize=1,
                                   errors="replace", env=_environment(ranks),
                                   start_new_session=True)
        try:
            for line in process.stdout:
                screen.write(line)
                state.feed(line)
                if line.strip():
                    last_line = line.strip()
                now = time.monotonic()
                meter.update(state, now)
                if wall_time_limit is not None and now - started > wall_time_limit:
                    raise LiggghtsError(f"LIGGGHTS run exceeded the wall-time limit of "
                                        f"{wall_time_limit:g} s [log: {log_path}]")
            return_code = process.wait()
        except BaseException:
            # our own child's process group: mpirun and its ranks go with it
            try:
                os.killpg(process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            process.wait()
            raise
        finally:
            meter.finish(time.monotonic())
    wall_time = time.monotonic() - started
    if return_code != 0 or state.error is not None:
        raise LiggghtsError(_failure_line(state, log_path, return_code, last_line))
    return RunResult(version=state.version, wall_time=wall_time, state=state,
                     command=tuple(command), log_path=log_path)
