"""Discharged mass against time, and the steady discharge rate.

Source: the thermo rows of the discharge stage, one per thermo interval. ``discharged_mass``
is the mass counted by ``fix massflow/mesh`` on the plane below the bed (grains are deleted as
they cross it, and the fix keeps its count across restarts); ``mass_in_silo`` is the mass of
the grains above the bed (z >= 0). Grains falling between bed and plane are in neither.
Time is discharge time: the step counter is reset when the orifice opens.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .liggghts_log import LogState

CSV_COLUMNS = ("time_s", "discharged_mass_kg", "mass_in_silo_kg")


@dataclass(frozen=True)
class DischargeRecord:
    """Samples of the discharge: time (s), discharged_mass and mass_in_silo (kg), all (n,)."""

    time: np.ndarray
    discharged_mass: np.ndarray
    mass_in_silo: np.ndarray


@dataclass(frozen=True)
class SteadyRate:
    """A straight-line fit of discharged mass over a time window.

    rate: kg/s; window: (start, end) in s; samples: rows used; residual: rms misfit, kg.
    """

    rate: float
    window: tuple[float, float]
    samples: int
    residual: float


def discharge_record(state: LogState, timestep: float) -> DischargeRecord:
    """The discharge stage's thermo rows as a record; timestep (s) converts steps to time."""
    table = state.table("discharge")
    if table["step"].size == 0:
        raise ValueError("the LIGGGHTS output has no thermo rows in the discharge stage")
    return DischargeRecord(time=table["step"] * timestep,
                           discharged_mass=table["counted_mass"],
                           mass_in_silo=table["silo_mass"])


def write_discharge_csv(path: str | Path, record: DischargeRecord) -> None:
    """CSV with the header time_s, discharged_mass_kg, mass_in_silo_kg; ten significant digits."""
    columns = (record.time, record.discharged_mass, record.mass_in_silo)
    frame = pd.DataFrame({name: np.asarray(values, dtype=float) for name, values in zip(CSV_COLUMNS, columns)})
    # "\r\n": the csv module's line end, which the stored references have (a rewrite is byte-identical)
    frame.to_csv(path, index=False, float_format="%.10g", na_rep="nan", lineterminator="\r\n")


def read_discharge_csv(path: str | Path) -> DischargeRecord:
    """Inverse of :func:`write_discharge_csv`."""
    frame = pd.read_csv(path)
    time, discharged, inside = (frame[name].to_numpy(dtype=float, copy=True) for name in CSV_COLUMNS)
    return DischargeRecord(time=time, discharged_mass=discharged, mass_in_silo=inside)


def default_window(record: DischargeRecord, start_fraction: float = 0.2,
                   emptied_fraction: float = 0.3) -> tuple[float, float]:
    """The steady part of a discharge, (start, end) in s.

    Start at ``start_fraction`` of the run (the first grains reach the plane ~0.05 s after
    opening and the flow is established well before 0.2 s of a 1 s run); end at the last
    sample, or earlier when the fill left in the silo drops below ``emptied_fraction`` of its
    initial mass (a shallow fill no longer discharges at the steady, height-independent rate).
    """
    end_time = float(record.time[-1])
    start = float(record.time[0]) + start_fraction * (end_time - float(record.time[0]))
    shallow = np.nonzero(record.mass_in_silo < emptied_fraction * record.mass_in_silo[0])[0]
    end = float(record.time[shallow[0]]) if shallow.size else end_time
    return start, max(start, end)


def steady_discharge_rate(record: DischargeRecord,
                          window: tuple[float, float] | None = None) -> SteadyRate:
    """Least-squares slope of discharged mass against time over ``window`` (default:
    :func:`default_window`); needs at least three samples in it."""
    window = default_window(record) if window is None else window
    chosen = (record.time >= window[0]) & (record.time <= window[1])
    if chosen.sum() < 3:
        raise ValueError(f"the window {window} s holds fewer than 3 discharge samples")
    time, mass = record.time[chosen], record.discharged_mass[chosen]
    slope, intercept = np.polyfit(time, mass, 1)
    residual = float(np.sqrt(np.mean((mass - (slope * time + intercept)) ** 2)))
    return SteadyRate(rate=float(slope), window=(float(window[0]), float(window[1])),
                      samples=int(chosen.sum()), residual=residual)
