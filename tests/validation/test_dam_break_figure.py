"""The dam-break comparison figure has a PDF (vector) beside its PNG, and a rerun into the same
folder accepts it as the validation's own file; the experiment's CSV reads as written and
front.csv is written in its fixed formats."""

import csv

import numpy as np

from validation import dam_break
from wcmps.output import KNOWN_ENTRIES


def test_the_front_figure_is_written_as_png_and_pdf(tmp_path):
    experiments = dam_break.read_martin_moyce()
    width, gravity = 0.057, 9.81
    times = np.linspace(0.0, 0.3, 31)
    fronts = width * (1.0 + 2.0 * times / 0.3)          # a front running from a to 3 a
    comparisons = [dam_break.compare(times, fronts, width, 0.4, gravity, e) for e in experiments.values()]
    dam_break.plot(comparisons, times, fronts, width, gravity, experiments, tmp_path / "front.png")
    assert (tmp_path / "front.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "front.pdf").read_bytes()[:5] == b"%PDF-"
    assert {"front.png", "front.pdf"} <= KNOWN_ENTRIES["run"]


def test_the_experiment_reads_bit_for_bit_as_written():
    """Every digitised point, in file order per case, as Python's float() reads its text."""
    with open(dam_break.DATA_FILE, newline="") as stream:
        rows = list(csv.DictReader(line for line in stream if not line.startswith("#")))
    experiments = dam_break.read_martin_moyce()
    assert list(experiments) == ["a_1.125in", "a_2.25in"]
    for case, experiment in experiments.items():
        mine = [row for row in rows if row["case"] == case]
        assert experiment.case == case
        assert np.array_equal(experiment.T, [float(row["T"]) for row in mine])
        assert np.array_equal(experiment.Z, [float(row["Z"]) for row in mine])


def test_front_csv_holds_time_front_and_their_dimensionless_values(tmp_path):
    width, gravity = 0.05, 9.81
    scale = np.sqrt(2 * gravity / width)
    dam_break.write_front_csv(tmp_path / "front.csv", np.array([0.0, 0.0125]), np.array([0.05, float("nan")]),
                              width, gravity)
    assert (tmp_path / "front.csv").read_bytes() == (
        "time_s,front_m,T,Z\r\n0.000000,0.050000,0.0000,1.0000\r\n"
        f"0.012500,nan,{0.0125 * scale:.4f},nan\r\n").encode()
