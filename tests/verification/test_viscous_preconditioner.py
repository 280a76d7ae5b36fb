"""On the silo, the two-level preconditioner of the implicit viscous solve (an option) changes the
cost, not the answer.

Both preconditioners solve Eq. 18 to the same relative residual (numerics.implicit_tolerance,
1e-6), so the runs differ by what that residual lets through, amplified by the particles' own
chaotic motion. (Not everywhere: the drained heap of test_granular_heap.py comes to rest 1.3 deg
lower with two-level at 1e-6, which is why Jacobi stays the default; session 10 measurements,
section 5.) Issue 13's acceptance: for the same scene and model, the steady rate within 1 %
and the free-surface NRMSE (against the stored DEM reference) within 0.5 points. Checked on the
shipped silo at l0 = 5 mm (whole lattice columns in the 150 mm silo and its 40 mm orifice), the
full settle + 1 s, through the campaign (`wcmps campaign --study preconditioner --l0 0.005`) so
that the numbers are scored exactly as the report scores them.
"""

import pandas as pd
import pytest

from validation import campaign


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("preconditioner")
    cases = campaign.study_cases("preconditioner", l0=[0.005])
    result = campaign.run_campaign(cases, campaign.DEFAULT_REFERENCE, out, study="preconditioner", workers=2,
                                   threads=1, progress=False)
    table = pd.read_csv(result.report_dir / "cases.csv").set_index("setting")
    return table


@pytest.mark.slow
def test_both_preconditioners_complete_the_run(study):
    assert list(study["status"]) == ["complete", "complete"], study["message"].tolist()


@pytest.mark.slow
def test_two_level_gives_the_jacobi_rate_within_one_percent(study):
    jacobi = study.loc["viscous_preconditioner = jacobi", "steady_rate_kg_per_s_per_m"]
    two_level = study.loc["viscous_preconditioner = two_level", "steady_rate_kg_per_s_per_m"]
    assert abs(two_level - jacobi) <= 0.01 * jacobi, (jacobi, two_level)


@pytest.mark.slow
def test_two_level_gives_the_jacobi_surface_error_within_half_a_point(study):
    jacobi = study.loc["viscous_preconditioner = jacobi", "nrmse_surface_mean"]
    two_level = study.loc["viscous_preconditioner = two_level", "nrmse_surface_mean"]
    assert abs(two_level - jacobi) <= 0.005, (jacobi, two_level)
