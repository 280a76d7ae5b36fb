"""Reading LIGGGHTS screen output and log files, line by line (live) or whole (afterwards).

What is picked up: the version banner, the ``WCMPS_*`` marker lines the generated script
prints (stage changes, inserted and settled counts), thermo rows (columns of
:data:`dem_reference.liggghts_input.THERMO_COLUMNS`, read by position), warnings, and the first
``ERROR`` line with the ``Last command`` LIGGGHTS prints after it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .liggghts_input import STAGE_MARKER, THERMO_COLUMNS

COLUMN_NAMES = tuple(name for _, name in THERMO_COLUMNS)


def _numbers(tokens: list[str]) -> list[float] | None:
    try:
        return [float(token) for token in tokens]
    except ValueError:
        return None


def _key_values(tokens: list[str]) -> dict[str, float | str]:
    """``key value key value ...`` -> dict, numbers converted where they parse."""
    values: dict[str, float | str] = {}
    for key, value in zip(tokens[::2], tokens[1::2]):
        number = _numbers([value])
        values[key] = number[0] if number else value
    return values


@dataclass
class LogState:
    """What a LIGGGHTS output stream has said so far; feed it lines with :meth:`feed`."""

    version: str | None = None
    stage: str = "start"
    rows: dict[str, dict[int, tuple[float, ...]]] = field(default_factory=dict)
    last_row: dict[str, float] | None = None
    inserted: int | None = None
    settled: dict[str, float | str] | None = None
    discharge_start: dict[str, float | str] | None = None
    done: dict[str, float | str] | None = None
    warnings: list[str] = field(default_factory=list)
    error: str | None = None
    last_command: str | None = None
    in_thermo: bool = False

    def feed(self, line: str) -> None:
        """Take one line of screen or log output."""
        text = line.strip()
        if not text:
            return
        if text.startswith("LIGGGHTS (") and self.version is None:
            self.version = text
        elif text.startswith(STAGE_MARKER):
            tokens = text.split()
            self.stage = tokens[1] if len(tokens) > 1 else self.stage
            if self.stage == "discharge":
                self.discharge_start = _key_values(tokens[2:])
            elif self.stage == "done":
                self.done = _key_values(tokens[2:])
        elif text.startswith("WCMPS_INSERTED"):
            self.inserted = int(_key_values(text.split()[1:])["atoms"])
        elif text.startswith("WCMPS_SETTLED"):
            self.settled = _key_values(text.split()[1:])
        elif text.startswith("ERROR"):
            if self.error is None:
                self.error = text
        elif text.startswith("Last command:"):
            if self.last_command is None:
                self.last_command = text[len("Last command:"):].strip()
        elif text.startswith("WARNING"):
            if len(self.warnings) < 100:
                self.warnings.append(text)
        elif text.split()[0] == "Step":
            self.in_thermo = True
        elif text.startswith("Loop time"):
            self.in_thermo = False
        elif self.in_thermo:
            self._thermo_row(text.split())

    def _thermo_row(self, tokens: list[str]) -> None:
        if len(tokens) != len(COLUMN_NAMES):
            return
        values = _numbers(tokens)
        if values is None:
            return
        # a later row for the same step (a run's first row repeats the last one; a resumed
        # run repeats steps) replaces the earlier one
        self.rows.setdefault(self.stage, {})[int(values[0])] = tuple(values)
        self.last_row = dict(zip(COLUMN_NAMES, values))

    def table(self, stage: str) -> dict[str, np.ndarray]:
        """Thermo columns of one stage, by step: name -> (rows,) array."""
        rows = self.rows.get(stage, {})
        ordered = np.array([rows[step] for step in sorted(rows)]).reshape(-1, len(COLUMN_NAMES))
        return {name: ordered[:, column] for column, name in enumerate(COLUMN_NAMES)}

    def error_line(self) -> str | None:
        """The error as one line, with the command that caused it, or None."""
        if self.error is None:
            return None
        command = f" (last command: {self.last_command})" if self.last_command else ""
        return f"LIGGGHTS {self.error}{command}"


def read_logs(paths: list[str | Path]) -> LogState:
    """One state from several log files read in order (a run and its resumptions)."""
    state = LogState()
    for path in paths:
        with open(path, errors="replace") as stream:
            for line in stream:
                state.feed(line)
        state.in_thermo = False
    return state
