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
