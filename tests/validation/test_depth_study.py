"""``wcmps campaign --study depth``: one case per stored DEM reference, each at its reference's
depth (issue 10: the depth term must predict the change of rate between two DEM cells).

Known answer: each reference here is made from a WC-MPS run of the tiny silo with its front and
back walls at that depth, so the study's case for it must reproduce that run (the same rate,
surface NRMSE ~ 0); had a case been run at the other reference's depth, its rate would differ
by the front/back friction's effect, which the last assertion shows is large here."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from tests.validation.conftest import END_TIME, TINY_SILO, reference_from_run
from validation import ValidationError, campaign

WALLS = "\n[geometry.front_back_walls]\ndepth = 0.04\nfriction_angle = 0.17\n"
DEPTHS = (0.04, 0.02)  # m


def _run_at_depth(scene_path, depth, out):
    from wcmps import scene as scene_module
    from wcmps.simulate import run_scene

    scene = scene_module.load(scene_path).with_overrides(
        {"geometry.front_back_walls": {"depth": depth, "friction_angle": 0.17}})
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        result = run_scene(scene, out, show_progress=False, end_time=END_TIME)
    finally:
        numba.set_num_threads(threads)
    assert result.status == "complete", result.message
    return out


@pytest.fixture(scope="module")
def depth_study(tmp_path_factory):
    root = tmp_path_factory.mktemp("depth")
    scene = root / "tiny_silo_walls.toml"
    scene.write_text(TINY_SILO + WALLS)
    references = []
    for depth, name in zip(DEPTHS, ("reference", "reference_depth20")):
        run = _run_at_depth(scene, depth, root / f"run_{name}")
        references.append(reference_from_run(run, root / name, depth=depth))
    study = campaign.run_depth_study(references, scene, root / "out", workers=1, threads=1, progress=False)
    return study, root


def test_each_reference_gets_a_case_at_its_own_depth(depth_study):
    study, root = depth_study
    table = study.summary
    assert list(table["reference"]) == ["reference", "reference_depth20"]
    assert list(table["depth_m"]) == list(DEPTHS)
    assert (table["status"] == "complete").all()
    # every case reproduces the run its reference was made from (same code, scene, one thread)
    np.testing.assert_allclose(table["wcmps_rate_kg_per_s_per_m"], table["dem_rate_kg_per_s_per_m"], rtol=1e-9)
    assert table["nrmse_surface_mean"].max() < 1e-6
    np.testing.assert_allclose(table["wcmps_rate_ratio_to_first"], table["dem_rate_ratio_to_first"], rtol=1e-9)
    # and the depth matters: halving it changes the rate by more than 1 % in this silo
    assert abs(table["dem_rate_ratio_to_first"].iloc[1] - 1.0) > 0.01
    for reference in table["reference"]:
        assert (root / "out" / reference / "report" / "report.md").is_file()


def test_the_common_window_rates_are_fits_over_one_window(depth_study):
    """Every row's *_common rate is the least-squares slope of that code's M(t) over the one
    window all runs span (here the tiny runs' second half, 0.05-0.1 s, as observables.steady_window
    takes for a run shorter than 0.4 s), refitted here with numpy; the two codes agree (each
    reference is a run of the same code), and so do their ratios."""
    from validation import observables as obs

    import json

    study, root = depth_study
    table = study.summary
    assert (table["common_window_start_s"] == 0.05).all() and (table["common_window_end_s"] == END_TIME).all()
    # the span every campaign's own steady window covers (each campaign.json's plan)
    windows = [json.loads((root / "out" / name / "report" / "campaign.json").read_text())["plan"]["steady_window"]
               for name in table["reference"]]
    assert campaign.common_steady_window(windows) == (0.05, END_TIME)
    for _, row in table.iterrows():
        discharge = obs.read_discharge(root / "out" / row["reference"] / "cases" / f"depth_{row['depth_m'] * 1000:g}mm"
                                       / "observables")
        chosen = (discharge.time >= 0.05 - 1e-9) & (discharge.time <= END_TIME + 1e-9)
        slope = np.polyfit(discharge.time[chosen], discharge.mass_inside[chosen], 1)[0]
        assert row["wcmps_rate_common"] == pytest.approx(-slope, rel=1e-12)
    np.testing.assert_allclose(table["wcmps_rate_common"], table["dem_rate_common"], rtol=1e-6)
    np.testing.assert_allclose(table["wcmps_ratio_common"], table["dem_ratio_common"], rtol=1e-6)


def _linear_discharge(rate, end, noise, seed, late_rate=None):
    """M(t) = 40 - rate t kg/m sampled every 5 ms to ``end`` s, draining at ``late_rate`` instead
    after 0.7 s (a silo slowing as it empties), with Gaussian noise (kg/m)."""
    from validation import observables as obs

    time = np.arange(0.0, end + 1e-9, 0.005)
    late = rate if late_rate is None else late_rate
    mass = 40.0 - rate * np.minimum(time, 0.7) - late * np.maximum(time - 0.7, 0.0)
    mass += np.random.default_rng(seed).normal(0.0, noise, time.size)
    return obs.Discharge(time, mass, 40.0 - mass)


def test_a_shorter_reference_sets_the_window_of_every_ratio():
    """A 1 s record and a 0.7 s one (the stored 40 and 20 mm references' lengths), whose
    campaigns fit 0.2-1 s and 0.2-0.7 s: every rate is fitted over the span both cover, 0.2-0.7
    s, so the ratio is that of the rates in that window. Known answer: the
    records drain at 21 and 20 kg/s/m (a DEM pair) and 29 and 27 (a model pair) with a small
    noise, the 1 s records slowing to 15 and 20 after 0.7 s (over their own 0.2-1 s they would
    read 19.1 and 26.1, and the ratios would move by 10-11 %); the ratios come out within 0.5 % of
    20/21 and 27/29, each with a standard error that is its rates' relative errors in quadrature."""
    deep = (_linear_discharge(21.0, 1.0, 0.01, 1, late_rate=15.0),
            _linear_discharge(29.0, 1.0, 0.01, 2, late_rate=20.0))
    shallow = (_linear_discharge(20.0, 0.7, 0.01, 3), _linear_discharge(27.0, 0.7, 0.01, 4))
    window = campaign.common_steady_window([(0.2, 1.0), (0.2, 0.7)])
    assert window == (0.2, 0.7)
    first, second = campaign.common_window_rates([deep, shallow], window)
    for row in (first, second):
        assert (row["common_window_start_s"], row["common_window_end_s"]) == pytest.approx((0.2, 0.7), abs=1e-12)
    assert second["dem_ratio_common"] == pytest.approx(20.0 / 21.0, rel=5e-3)
    assert second["wcmps_ratio_common"] == pytest.approx(27.0 / 29.0, rel=5e-3)
    assert first["wcmps_ratio_common"] == 1.0 and first["wcmps_ratio_common_se"] == 0.0
    for code in ("dem", "wcmps"):
        expected = second[f"{code}_ratio_common"] * np.hypot(
            second[f"{code}_rate_common_se"] / second[f"{code}_rate_common"],
            first[f"{code}_rate_common_se"] / first[f"{code}_rate_common"])
        assert np.isfinite(expected) and expected > 0.0
        assert second[f"{code}_ratio_common_se"] == pytest.approx(expected, rel=1e-12)


def test_the_summary_files_are_the_table(depth_study):
    import pandas as pd

    study, root = depth_study
    written = pd.read_csv(root / "out" / "depth_summary.csv")
    pd.testing.assert_frame_equal(written, study.summary, check_dtype=False)
    text = (root / "out" / "depth_summary.md").read_text()
    assert "reference_depth20" in text and "dem_rate_ratio_to_first" in text


def test_a_scene_without_front_and_back_walls_is_refused(tmp_path, self_reference, tiny_scene):
    with pytest.raises(ValidationError, match=r"--study depth needs front and back walls"):
        campaign.run_depth_study([self_reference], tiny_scene, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_the_stored_references_are_found_by_name(tmp_path):
    for name in ("reference_depth20", "reference", "notes"):
        (tmp_path / name).mkdir()
    for name in ("reference_depth20", "reference"):
        (tmp_path / name / "dem_setup.json").write_text("{}")
    assert [p.name for p in campaign.stored_references(tmp_path)] == ["reference", "reference_depth20"]


def test_the_command_line_runs_the_study_for_a_given_reference(depth_study, tmp_path, capsys):
    from wcmps import cli

    _, root = depth_study
    code = cli.main(["campaign", "--study", "depth", "--scene", str(root / "tiny_silo_walls.toml"),
                     "--reference", str(root / "reference_depth20"), "--out", str(tmp_path / "out"),
                     "--threads", "1", "--workers", "1", "--quiet"])
    assert code == 0
    out = capsys.readouterr().out
    assert "reference_depth20" in out and "summary:" in out
    assert (tmp_path / "out" / "reference_depth20" / "report" / "report.md").is_file()
    assert (tmp_path / "out" / "depth_summary.md").is_file()


def test_a_case_without_a_record_leaves_its_row_blank():
    """A failed or refused case writes no observables: its row's common-window columns are NaN
    but for the window, and without the first pair no ratio exists."""
    deep = (_linear_discharge(21.0, 1.0, 0.01, 1), _linear_discharge(29.0, 1.0, 0.01, 2))
    shallow = (_linear_discharge(20.0, 0.7, 0.01, 3), _linear_discharge(27.0, 0.7, 0.01, 4))
    first, missing = campaign.common_window_rates([deep, None], (0.2, 1.0))
    assert first["common_window_end_s"] == 1.0 and first["wcmps_ratio_common"] == 1.0
    assert np.isnan(missing["wcmps_rate_common"]) and np.isnan(missing["dem_ratio_common"])
    missing, second = campaign.common_window_rates([None, shallow], (0.2, 0.7))
    assert second["wcmps_rate_common"] == pytest.approx(27.0, rel=5e-3)
    assert np.isnan(second["wcmps_ratio_common"]) and np.isnan(missing["dem_rate_common"])
    (blank,) = campaign.common_window_rates([None], (0.2, 0.7))
    assert all(np.isnan(value) for key, value in blank.items() if not key.startswith("common_window"))
