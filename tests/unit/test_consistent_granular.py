"""Operator variants of issue 9 (deviatoric shear rate, arithmetic pair viscosity) against their
definitions, and against the paper's forms where the two must agree."""

import numpy as np
import pytest

from wcmps import neighbours, operators, viscous
from wcmps.kernel import lattice_constants
from tests.helpers import lattice
from tests.unit.test_viscous import BETA_MAX, RE, system


def test_deviatoric_magnitude_drops_only_the_volumetric_part():
    # rows: simple shear (E_xy = 1/2), isotropic compression, pure (traceless) extension, a mix
    tensor = np.array([[0.0, 0.0, 0.5], [-2.0, -2.0, 0.0], [1.0, -1.0, 0.0], [1.0, -3.0, 0.5]])
    out = np.zeros(4)
    operators.deviatoric_magnitude(tensor, 0, 4, out)
    full = np.sqrt(0.5 * (tensor[:, 0] ** 2 + tensor[:, 1] ** 2 + 2 * tensor[:, 2] ** 2))
    assert out[0] == pytest.approx(full[0], rel=1e-15)  # 2||E|| = gamma_dot in simple shear, unchanged
    assert out[1] == 0.0  # compression is not shear
    assert out[2] == pytest.approx(full[2], rel=1e-15)  # traceless: unchanged
    trace = tensor[3, 0] + tensor[3, 1]
    dev = tensor[3, :2] - trace / 2
    assert out[3] == pytest.approx(np.sqrt(0.5 * (dev @ dev + 2 * tensor[3, 2] ** 2)), rel=1e-14)


def test_arithmetic_pair_viscosity_equals_harmonic_for_uniform_viscosity():
    position, is_fluid, mu, nl, scale, frame = system()
    n = position.shape[0]
    start = int((~is_fluid).sum())
    uniform = np.where(is_fluid, 37.0, 0.0)
    stick = np.ones((n, 2))
    harmonic = (np.zeros(nl.neighbours.size), np.zeros((n, 2)))
    arithmetic = (np.zeros(nl.neighbours.size), np.zeros((n, 2)))
    viscous.pair_coefficients(position, uniform, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE,
                              scale, start, n, False, *harmonic)
    viscous.pair_coefficients(position, uniform, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE,
                              scale, start, n, True, *arithmetic)
    assert np.allclose(harmonic[0], arithmetic[0], rtol=1e-13, atol=0)
    assert np.allclose(harmonic[1], arithmetic[1], rtol=1e-13, atol=0)
    # and with varying viscosity every pair gets (mu_i + mu_j)/2 >= the harmonic mean
    viscous.pair_coefficients(position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                              start, n, False, *harmonic)
    viscous.pair_coefficients(position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                              start, n, True, *arithmetic)
    assert np.all(arithmetic[0] >= harmonic[0] * (1 - 1e-13))
    i = start + 5
    k = next(k for k in range(nl.offsets[i], nl.offsets[i + 1]) if arithmetic[0][k] > 0)
    j = nl.neighbours[k]
    assert arithmetic[0][k] / harmonic[0][k] == pytest.approx((mu[i] + mu[j]) ** 2 / (4 * mu[i] * mu[j]), rel=1e-12)


def test_explicit_arithmetic_force_matches_the_implicit_coefficients():
    position, is_fluid, mu, nl, scale, frame = system()
    n = position.shape[0]
    start = int((~is_fluid).sum())
    velocity = np.where(is_fluid[:, None], np.random.default_rng(2).normal(size=(n, 2)), 0.0)
    constants = lattice_constants(0.002, RE)
    stick = np.ones((n, 2))
    force = np.zeros((n, 2))
    operators.viscous_force(position, velocity, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours,
                            RE, constants.n0, constants.laplacian_lambda, 2, start, n, True, force)
    coefficient, diagonal = np.zeros(nl.neighbours.size), np.zeros((n, 2))
    viscous.pair_coefficients(position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE,
                              scale, start, n, True, coefficient, diagonal)
    expected = np.zeros((n, 2))
    for i in range(start, n):
        row = slice(nl.offsets[i], nl.offsets[i + 1])
        expected[i] = coefficient[row] @ velocity[nl.neighbours[row]] - diagonal[i] * velocity[i]
    assert np.allclose(force[start:], expected[start:], rtol=1e-10, atol=1e-10 * np.abs(expected).max())
