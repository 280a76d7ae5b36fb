"""The order in l0 of every MPS operator's error on disordered particle sets (issue 11).

``validation.operator_orders`` applies each operator to a plane wave of wavelength lambda_w and
measures its relative RMS error; lengthening lambda_w at a fixed arrangement is refining l0 at
a fixed disorder, so the slope over lambda_w = 64 -> 128 l0 is the observed order p (the
errors are taken over eight waves of each wavelength: four directions, two phases). Its module
docstring derives, by Taylor expansion, the order each operator must have:
- 2 for every operator on the square lattice (odd moments vanish);
- on a disordered set: 0 for Eq. 5, the p_min pressure gradient (plain or corrected), Eq. 6 and
  Eq. 15; 1 for the corrected strain rate; -1 for Eq. 7, Eq. 18 and the stress form with its
  hourglass term.

Tolerance. An error e = A (l0/lambda_w)^p (1 + c l0/lambda_w) has the observed slope
p + log2((1 + c x) / (1 + c x / 2)) at x = l0/lambda_w = 1/64; a next term up to 19 % of the
leading one there shifts it by at most 0.25, so |p_observed - p| <= 0.25 is asserted. For the
corrected strain rate, whose leading odd-moment term is first order but whose lattice-like
second-order part is larger at short wavelengths, p is asserted in [0.75, 2.25]. An order-0
error is also asserted not to vanish (above 1 %): the disorder is really seen.

The disordered sets: the square lattice jittered uniformly by +-0.1 l0 and +-0.2 l0 (seeded),
and two windows of the 2 mm silo at 0.5 s of discharge (tests/data/silo_2mm_snapshot_0.5s.csv,
its provenance in tests/data/README.md): one in the flowing channel above the orifice, one in a
stagnant zone beside a side wall.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers import lattice
from validation import operator_orders

L0 = 0.002
RE_OVER_L0 = 3.1
TOLERANCE = 0.25
ORDER_ZERO = ("gradient", "pressure_gradient", "corrected_pressure_gradient", "divergence", "strain_rate")
ORDER_MINUS_ONE = ("laplacian", "viscous_laplacian", "viscous_stress", "viscous_stress_corrected")
SNAPSHOT = Path(__file__).resolve().parents[1] / "data" / "silo_2mm_snapshot_0.5s.csv"


def finest_orders(position, rows=None):
    errors = operator_orders.error_table(position, L0, RE_OVER_L0, (32, 64, 128), rows)
    return errors.loc[128], operator_orders.observed_orders(errors).loc[128]


def test_every_operator_is_second_order_on_the_lattice():
    errors, orders = finest_orders(lattice(100, 100, L0))
    assert np.all(np.abs(orders - 2.0) <= TOLERANCE), orders.to_dict()
    assert np.all(errors < 0.01), errors.to_dict()  # about 0.1 % at lambda_w = 128 l0


def assert_disordered_orders(errors, orders):
    for name in ORDER_ZERO:
        assert abs(orders[name]) <= TOLERANCE, (name, orders[name])
        assert errors[name] > 0.01, (name, errors[name])
    assert 1.0 - TOLERANCE <= orders["corrected_strain_rate"] <= 2.0 + TOLERANCE, orders["corrected_strain_rate"]
    assert errors["corrected_strain_rate"] < errors["strain_rate"]
    for name in ORDER_MINUS_ONE:
        assert abs(orders[name] + 1.0) <= TOLERANCE, (name, orders[name])


@pytest.mark.parametrize("jitter", [0.1, 0.2])
def test_orders_on_a_jittered_lattice(jitter):
    assert_disordered_orders(*finest_orders(lattice(100, 100, L0, jitter, seed=7)))


def snapshot_window(name: str):
    """The fluid particles of a stored silo window and the rows evaluated (2 re + l0 inside)."""
    table = pd.read_csv(SNAPSHOT)
    window = table[table["window"] == name]
    position = np.ascontiguousarray(window[["x_m", "y_m"]].to_numpy(dtype=float))
    return position, operator_orders.evaluated_rows(position, L0, RE_OVER_L0)


@pytest.mark.parametrize("window", ["flowing", "stagnant"])
def test_orders_on_a_silo_snapshot(window):
    position, rows = snapshot_window(window)
    assert rows.size >= 300, rows.size  # enough particles for a stable RMS
    assert_disordered_orders(*finest_orders(position, rows))


def test_shear_transmission_is_exact_on_the_lattice():
    position = lattice(60, 60, L0)
    rows = operator_orders.evaluated_rows(position, L0, RE_OVER_L0)
    for planes in ("vertical", "horizontal"):
        measured = operator_orders.shear_transmission(position, L0, RE_OVER_L0, rows, planes)
        assert measured == pytest.approx({"strain_rate": 1.0, "corrected_strain_rate": 1.0,
                                          "laplacian_stress": 1.0, "delivered": 1.0}, rel=1e-9), measured


def test_eq15_shear_rate_on_a_snapshot_is_the_moment_matrix():
    """For u = (0, x) Eq. 15 gives E_xy = (d/n0) M_xx / 2 and E_yy = (d/n0) M_xy, so its 2||E||
    is sqrt(M'_xx^2 + 2 M'_xy^2), M' = (d/n0) M: the shear-rate bias of a stored flow is its
    moment matrix, the same sums computed two ways (round-off)."""
    position, rows = snapshot_window("flowing")
    measured = operator_orders.shear_transmission(position, L0, RE_OVER_L0, rows, "vertical")
    factor = operator_orders.moment_factors(position, L0, RE_OVER_L0)[rows]
    expected = np.mean(np.sqrt((1.0 + factor[:, 0]) ** 2 + 2.0 * factor[:, 2] ** 2))
    assert measured["strain_rate"] == pytest.approx(expected, rel=1e-9)
    assert measured["corrected_strain_rate"] == pytest.approx(1.0, rel=1e-9)
