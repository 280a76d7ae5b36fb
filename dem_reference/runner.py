"""Running LIGGGHTS: the command line, live progress on stderr, and one-line errors.

``liggghts -in SCRIPT`` (one rank) or ``mpirun -np N liggghts -in SCRIPT`` runs in the run
directory under ``stdbuf -o0``: with its output piped, an MPI abort can otherwise leave screen
and log empty (LIGGGHTS_NOTES.md). The screen output is copied to ``screen.txt`` and parsed
as it arrives (:class:`dem_reference.liggghts_log.LogState`).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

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
    """A progress line on a stream: rewritten in place on a terminal, a line every
    ``quiet_interval`` seconds otherwise (a log file should not fill with updates)."""

    def __init__(self, stream: TextIO | None, label: str = "dem",
                 quiet_interval: float = 30.0) -> None:
        self.stream = stream
        self.label = label
        self.interactive = bool(stream is not None and hasattr(stream, "isatty")
                                and stream.isatty())
        self.interval = 0.5 if self.interactive else quiet_interval
        self.last_shown = 0.0
        self.samples: list[tuple[float, float]] = []  # (wall time, step) of new thermo rows
        self.rate = 0.0
        self.width = 0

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

    def update(self, state: LogState, now: float, force: bool = False) -> None:
        if self.stream is None or state.last_row is None:
            return
        row = state.last_row
        if not self.samples or row["step"] != self.samples[-1][1]:
            self.rate = self.steps_per_second(now, row["step"])
        if not force and now - self.last_shown < self.interval:
            return
        rate = self.rate
        self.last_shown = now
        text = (f"[{self.label}] {state.stage:<9} t = {row['stage_time']:8.4f} s  "
                f"{rate:8.0f} steps/s  {int(row['atoms']):>8d} particles  "
                f"KE/particle {row['kinetic_energy'] / max(row['atoms'], 1):.2e} J")
        if self.interactive:
            self.stream.write("\r" + text.ljust(self.width))
            self.width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def finish(self) -> None:
        if self.stream is not None and self.interactive and self.width:
            self.stream.write("\n")
            self.stream.flush()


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
    meter = Progress(progress, label=label)
    log_path = run_dir / log_name
    started = time.monotonic()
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
            meter.update(state, time.monotonic(), force=True)
            meter.finish()
    wall_time = time.monotonic() - started
    if return_code != 0 or state.error is not None:
        raise LiggghtsError(_failure_line(state, log_path, return_code, last_line))
    return RunResult(version=state.version, wall_time=wall_time, state=state,
                     command=tuple(command), log_path=log_path)
