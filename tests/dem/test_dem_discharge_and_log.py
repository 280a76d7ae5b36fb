"""Reading LIGGGHTS output (markers, thermo rows, errors) and the discharge rate fit."""

import csv
from pathlib import Path

import numpy as np
import pytest

from dem_reference.discharge import (DischargeRecord, default_window, discharge_record,
                                     read_discharge_csv, steady_discharge_rate,
                                     write_discharge_csv)
from dem_reference.liggghts_log import LogState

SCREEN = """LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26 by buildd)
WCMPS_STAGE insert
    Step    Atoms       stage_ti        kinetic       rotation       total_ma       silo_mas       discharg       discharg
       0        0              0              0              0              0              0              0              0
insertion: proc 0 at 50 %
     104      837          0.001  2.6455042e-07              0   0.0055511942   0.0055511942              0              0
Loop time of 0.039 on 1 procs for 104 steps with 837 atoms
WCMPS_INSERTED atoms 837
WCMPS_SETTLED time 0.141 ke_per_particle 9.0e-12 atoms 837 mass 0.0055511942
WCMPS_STAGE discharge mass 0.0055511942 atoms 837
    Step    Atoms       stage_ti        kinetic       rotation       total_ma       silo_mas       discharg       discharg
       0      837              0  7.5542202e-09  1.0253407e-08   0.0055511942   0.0055511942              0              0
     104      837          0.001  3.2650372e-07  4.8852962e-08   0.0055511942   0.0055511942              0              0
Loop time of 1.0 on 1 procs for 104 steps with 837 atoms
    Step    Atoms       stage_ti        kinetic       rotation       total_ma       silo_mas       discharg       discharg
     104      837          0.001  3.2650372e-07  4.8852962e-08   0.0055511942   0.0055511942              0              0
     208      830          0.002  3.2650372e-07  4.8852962e-08   0.0055047685   0.0054000000   4.6425757e-05              7
Loop time of 1.0 on 1 procs for 104 steps with 830 atoms
WCMPS_STAGE done atoms 830 mass 0.0055047685
"""


def _state(text):
    state = LogState()
    for line in text.splitlines():
        state.feed(line)
    return state


def test_markers_and_thermo_rows_are_read_by_stage():
    state = _state(SCREEN)
    assert state.version.startswith("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0")
    assert state.inserted == 837
    assert state.settled["ke_per_particle"] == 9.0e-12
    assert state.discharge_start["atoms"] == 837
    assert state.done["atoms"] == 830
    table = state.table("discharge")
    assert table["step"].tolist() == [0, 104, 208]  # the repeated first row is kept once
    assert table["counted_number"].tolist() == [0, 0, 7]
    assert state.table("insert")["atoms"].tolist() == [0, 837]
    assert state.error is None


def test_an_error_is_one_line_with_the_failing_command():
    state = _state("LIGGGHTS (Version x)\nERROR: Unknown command: bogus 1 (input.cpp:244)\n"
                   "Last command: bogus 1\n")
    line = state.error_line()
    assert line == ("LIGGGHTS ERROR: Unknown command: bogus 1 (input.cpp:244) "
                    "(last command: bogus 1)")


def test_discharge_record_from_thermo_and_csv_round_trip(tmp_path):
    record = discharge_record(_state(SCREEN), timestep=0.001 / 104)
    assert record.time == pytest.approx([0.0, 0.001, 0.002])
    assert record.discharged_mass.tolist() == [0, 0, 4.6425757e-05]
    write_discharge_csv(tmp_path / "discharge.csv", record)
    assert (tmp_path / "discharge.csv").read_text().splitlines()[0] == \
        "time_s,discharged_mass_kg,mass_in_silo_kg"
    back = read_discharge_csv(tmp_path / "discharge.csv")
    assert back.mass_in_silo == pytest.approx(record.mass_in_silo, rel=1e-9)


STORED_REFERENCES = Path(__file__).resolve().parents[2] / "validation" / "cases" / "silo"


def test_the_stored_references_read_bit_for_bit_and_rewrite_byte_for_byte(tmp_path):
    """Each stored reference's discharge.csv reads as Python's float() reads its cells, and
    writing what was read gives the very same file (ten significant digits, CRLF line ends)."""
    paths = sorted(STORED_REFERENCES.glob("reference*/discharge.csv"))
    assert len(paths) >= 2  # reference and reference_depth20 ship with the code
    for path in paths:
        with open(path, newline="") as stream:
            rows = list(csv.DictReader(stream))
        record = read_discharge_csv(path)
        for name, values in (("time_s", record.time), ("discharged_mass_kg", record.discharged_mass),
                             ("mass_in_silo_kg", record.mass_in_silo)):
            assert np.array_equal(values, [float(row[name]) for row in rows]), (path, name)
        write_discharge_csv(tmp_path / "discharge.csv", record)
        assert (tmp_path / "discharge.csv").read_bytes() == path.read_bytes(), path


def _synthetic(rate=0.8, delay=0.05, initial=1.6):
    time = np.arange(0.0, 1.0005, 0.001)
    mass = np.where(time > delay, rate * (time - delay) ** 2 / (2 * 0.05), 0.0)
    steady = time > delay + 0.05
    mass[steady] = rate * 0.05 / 2 + rate * (time[steady] - delay - 0.05)
    return DischargeRecord(time=time, discharged_mass=mass, mass_in_silo=initial - mass)


def test_steady_rate_is_the_slope_after_the_start_up():
    record = _synthetic()
    fit = steady_discharge_rate(record)
    assert fit.window == pytest.approx((0.2, 1.0))
    assert fit.rate == pytest.approx(0.8, rel=1e-9)
    assert fit.residual < 1e-9


def test_window_ends_when_the_silo_is_nearly_empty():
    record = _synthetic(rate=2.0, initial=1.6)
    start, end = default_window(record)
    assert end < 1.0
    assert record.mass_in_silo[record.time <= end][-1] <= 0.3 * 1.6 + 2.0 * 0.001
    assert steady_discharge_rate(record).rate == pytest.approx(2.0, rel=1e-9)
