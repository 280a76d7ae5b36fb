"""benchmarks/stability.py's output: the Markdown table of the sweep and the rate read from a
run's discharge.csv."""

import pytest

from tests.helpers import load_benchmark


@pytest.fixture(scope="module")
def stability():
    return load_benchmark("stability")


def result(**changes):
    base = {"sweep": "cfl", "value": 1.0, "outcome": "complete", "message": "", "discharge_rate_kg_per_s_per_m": 1.23456,
            "time_reached_s": 0.012345, "wall_seconds": 12.6, "steps": 1234, "mean_cg_iterations": None}
    return base | changes


def test_the_table_has_one_row_per_case_with_the_cells_formatted(stability):
    lines = stability.table([result(), result(sweep="m", value="50 (default)", outcome="failed", steps=None,
                                            mean_cg_iterations=12.34, message="wcmps: run stopped")]).splitlines()
    cells = [[cell.strip() for cell in line.strip("|").split("|")] for line in lines]
    assert cells[0] == ["sweep", "value", "outcome", "rate (kg/s/m)", "t reached (s)", "wall (s)", "steps",
                        "CG its/step", "message"]
    assert set("".join(cells[1])) <= set("-:")                     # the Markdown separator row
    # "1.0" stays as written (not read back as the number 1), None is an empty cell
    assert cells[2] == ["cfl", "1.0", "complete", "1.23", "0.0123", "13", "1234", "", ""]
    assert cells[3] == ["m", "50 (default)", "failed", "1.23", "0.0123", "13", "", "12.3", "wcmps: run stopped"]
    assert len(lines) == 4


def test_the_rate_is_the_mean_over_the_second_half(stability, tmp_path):
    csv = tmp_path / "discharge.csv"
    rows = [f"{t / 10:.6f},100,{1.0 - 0.3 * t / 10:.9g},{0.3 * t / 10:.9g},0.3" for t in range(11)]
    csv.write_text("time_s,fluid_particles,mass_inside_kg_per_m,discharged_mass_kg_per_m,"
                   "discharge_rate_kg_per_s_per_m\r\n" + "\r\n".join(rows) + "\r\n")
    assert stability.steady_rate(csv) == pytest.approx(0.3, rel=1e-9)
    csv.write_text("time_s,discharged_mass_kg_per_m\r\n0,0\r\n0.1,0.03\r\n0.2,0.06\r\n")
    assert stability.steady_rate(csv) is None                     # fewer than 4 rows
    assert stability.steady_rate(tmp_path / "absent.csv") is None
