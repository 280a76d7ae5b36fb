"""NRMSE (METHOD.md Eq. 22), its reading and the convergence order, on hand-computed values."""

import math

import numpy as np
import pytest

from validation import metrics


def test_nrmse_is_rmse_over_the_reference_mean():
    # differences 0, 0, 0, 2: RMSE = sqrt(4 / 4) = 1; mean of the reference 2.5 -> 0.4
    reference, candidate = np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.0, 2.0, 3.0, 6.0])
    assert metrics.rmse(reference, candidate) == pytest.approx(1.0, rel=1e-15)
    assert metrics.nrmse(reference, candidate) == pytest.approx(0.4, rel=1e-15)


def test_nrmse_normalises_by_the_reference_not_the_candidate():
    # swapping the roles changes the mean: 1 / 3 instead of 1 / 2.5
    assert metrics.nrmse(np.array([1.0, 2.0, 3.0, 6.0]), np.array([1.0, 2.0, 3.0, 4.0])) == pytest.approx(1.0 / 3.0)


def test_nrmse_of_a_downward_velocity_is_positive():
    # differences 1, 0: RMSE = sqrt(1/2); |mean| of (-1, -3) = 2
    assert metrics.nrmse(np.array([-1.0, -3.0]), np.array([-2.0, -3.0])) == pytest.approx(math.sqrt(0.5) / 2.0)


def test_nrmse_leaves_out_undefined_points():
    # the NaN pair is dropped: differences 0 and 1 on (2, 4): sqrt(1/2) / 3
    value = metrics.nrmse(np.array([2.0, np.nan, 4.0]), np.array([2.0, 1.0, 5.0]))
    assert value == pytest.approx(math.sqrt(0.5) / 3.0)


def test_nrmse_refuses_what_eq_22_cannot_define():
    with pytest.raises(ValueError, match="mean is zero"):
        metrics.nrmse(np.array([-1.0, 1.0]), np.array([0.0, 0.0]))
    with pytest.raises(ValueError, match="no point"):
        metrics.nrmse(np.array([np.nan]), np.array([1.0]))
    with pytest.raises(ValueError, match="shape"):
        metrics.nrmse(np.ones(3), np.ones(4))


@pytest.mark.parametrize("value, expected", [(0.0, "accurate"), (0.0999, "accurate"), (0.10, "good"),
                                             (0.1999, "good"), (0.20, "fair"), (0.2999, "fair"),
                                             (0.30, "poor"), (2.0, "poor"), (math.nan, "n/a")])
def test_reading_follows_the_paper(value, expected):
    assert metrics.reading(value) == expected


def test_score_interpolates_a_candidate_on_other_points():
    # the candidate is the line 2 x on its own points; on the reference's x = 0.5, 1.5 it is 1, 3
    score = metrics.score("surface", 0.4, math.nan, np.array([0.5, 1.5]), np.array([1.0, 2.0]),
                          np.array([0.0, 1.0, 2.0]), np.array([0.0, 2.0, 4.0]))
    assert score.nrmse == pytest.approx(math.sqrt(0.5) / 1.5)
    assert score.points == 2 and score.reading == "poor"


def test_mean_nrmse_is_not_blind_to_a_missing_time():
    assert metrics.mean_nrmse([0.1, 0.2, 0.3]) == pytest.approx(0.2)
    assert math.isnan(metrics.mean_nrmse([0.1, math.nan]))


def test_convergence_order_of_a_power_law():
    spacing = np.array([0.004, 0.003, 0.002])
    assert metrics.convergence_order(spacing, 7.0 * spacing ** 2) == pytest.approx(2.0, rel=1e-12)
    assert metrics.convergence_order(spacing, 0.5 * spacing ** 0.7) == pytest.approx(0.7, rel=1e-12)
    assert math.isnan(metrics.convergence_order([0.004], [0.1]))


def test_observed_order_recovers_the_exponent_of_a_known_error_series():
    """Q(h) = Q0 + C h^p sampled at three spacings gives back p, for a constant ratio (closed
    form log((Q1-Q2)/(Q2-Q3))/log 2) and for unequal ratios (the root of the general equation)."""
    from validation.metrics import observed_order

    def q(h, p):
        return 20.0 + 4.0e3 * h ** p

    assert observed_order([0.005, 0.0025, 0.00125], [q(h, 1.5) for h in (0.005, 0.0025, 0.00125)]) == \
        pytest.approx(1.5, abs=1e-9)
    assert observed_order([0.005, 0.003, 0.002], [q(h, 0.8) for h in (0.005, 0.003, 0.002)]) == \
        pytest.approx(0.8, abs=1e-9)
    # order of the arguments does not matter
    assert observed_order([0.002, 0.005, 0.003], [q(h, 0.8) for h in (0.002, 0.005, 0.003)]) == \
        pytest.approx(0.8, abs=1e-9)


def test_observed_order_is_nan_outside_the_asymptotic_range():
    """Differences that change sign (oscillating results) have no order."""
    from validation.metrics import observed_order

    assert np.isnan(observed_order([0.005, 0.0025, 0.00125], [30.0, 25.0, 27.0]))
    assert np.isnan(observed_order([0.005, 0.0025], [30.0, 25.0]))
