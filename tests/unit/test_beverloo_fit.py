"""benchmarks/beverloo.py's fits: they recover the constants of a rate made by Beverloo's law, and
the exponent of a power law, exactly (the data are noiseless, so round-off is the tolerance)."""

import math

import numpy as np
import pytest

from tests.helpers import load_benchmark

RHO_B = 950.0  # kg/m^3
GRAIN = 0.002  # m


@pytest.fixture(scope="module")
def beverloo():
    return load_benchmark("beverloo")


def test_beverloo_fit_recovers_c_and_k(beverloo):
    width = np.array([0.02, 0.03, 0.04, 0.05])
    rate = 0.58 * RHO_B * math.sqrt(9.81) * (width - 1.5 * GRAIN) ** 1.5  # C = 0.58, k = 1.5
    fit = beverloo.beverloo_fit(width, rate, RHO_B, GRAIN)
    assert fit["C"] == pytest.approx(0.58, rel=1e-9)
    assert fit["k"] == pytest.approx(1.5, rel=1e-9)
    assert fit["rms_relative_misfit"] < 1e-9


def test_beverloo_fit_reports_the_misfit_of_another_law(beverloo):
    """A rate linear in W is not Beverloo's: the 3/2 line misses it by a measurable amount."""
    width = np.array([0.02, 0.03, 0.04, 0.05])
    fit = beverloo.beverloo_fit(width, 500.0 * width, RHO_B, GRAIN)
    assert fit["rms_relative_misfit"] > 0.01


def test_power_law_fit_recovers_the_exponent(beverloo):
    width = np.array([0.02, 0.03, 0.04, 0.05])
    fit = beverloo.power_law_fit(width, 3.0e3 * width ** 1.5)
    assert fit["exponent"] == pytest.approx(1.5, rel=1e-12)
    assert fit["prefactor"] == pytest.approx(3.0e3, rel=1e-9)
