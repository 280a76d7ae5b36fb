"""Issue 13's acceptance for speed work: for the same scene and model, the steady rate within 1 %
and the free-surface NRMSE within 0.5 points of the code before it.

The code before is not kept runnable; its answer is: tests/data/silo_5mm_before_issue13.csv,
the default campaign case at l0 = 5 mm (the shipped silo, settle + 1 s, one thread) run by commit
4e07bc6 (tests/data/README.md). The current code runs the same case through the same campaign
scoring, with the same model: the scene without the Xu shifting it gained in session 19
(`--study operators` variant "unshifted") and with its number density on re (variant
"single_radius"; on 4 l0 since session 25). Why these tolerances mean something here: at 5 mm
the silo's rate is robust to round-off (two preconditioners, and 4e07bc6 against its
removal-handling change 1cd6979, gave rates 0.3 % apart), whereas a change of scheme moves it by
more (one viscous solve per 2 or 4 steps: +10.8 % and +3.6 %). At the default 2 mm the round-off
scatter alone is 1.7 % (four perturbed runs, session 15), which no 1 % test could resolve.
"""

import dataclasses
from pathlib import Path

import pandas as pd
import pytest

from validation import campaign

BEFORE = Path(__file__).resolve().parents[1] / "data" / "silo_5mm_before_issue13.csv"


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    out = tmp_path_factory.mktemp("same_answers")
    # the model of 4e07bc6: the scene without the particle shifting it gained in session 19, and
    # with the number density on re (the silo's is on 4 l0 since session 25)
    unshifted, = campaign.study_cases("operators", l0=[0.005], values=["unshifted"])
    cases = [dataclasses.replace(unshifted, changes=unshifted.changes + (("numerics.density_radius_over_l0", "same"),))]
    result = campaign.run_campaign(cases, campaign.DEFAULT_REFERENCE, out, workers=1, threads=1, progress=False)
    now = pd.read_csv(result.report_dir / "cases.csv").iloc[0]
    before = pd.read_csv(BEFORE).iloc[0]
    return before, now


@pytest.mark.slow
def test_the_5mm_silo_drains_at_the_rate_of_the_code_before_within_one_percent(both):
    before, now = both
    assert now["status"] == "complete"
    rate, reference = now["steady_rate_kg_per_s_per_m"], before["steady_rate_kg_per_s_per_m"]
    assert abs(rate - reference) <= 0.01 * reference, (reference, rate)


@pytest.mark.slow
def test_the_5mm_silo_surface_error_is_that_of_the_code_before_within_half_a_point(both):
    before, now = both
    assert abs(now["nrmse_surface_mean"] - before["nrmse_surface_mean"]) <= 0.005, \
        (before["nrmse_surface_mean"], now["nrmse_surface_mean"])
