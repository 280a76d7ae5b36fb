"""The implicit viscous solve (Eq. 18) against a dense direct solve of the same system."""

import numpy as np
import pytest

from wcmps import neighbours, viscous
from wcmps.kernel import lattice_constants
from tests.helpers import lattice

L0 = 0.002
RE = 3.1 * L0
BETA_MAX = 1.5  # with the no-slip extrapolation of Morris et al. (1997)


def system(seed=3):
    position = lattice(14, 14, L0, jitter=0.1, seed=seed)
    n = position.shape[0]
    is_fluid = np.ones(n, bool)
    is_fluid[:28] = False  # the two bottom rows are wall: u = 0 there
    order = np.argsort(is_fluid, kind="stable")  # boundary first, as in the solver
    position, is_fluid = position[order], is_fluid[order]
    rng = np.random.default_rng(seed)
    mu = np.where(is_fluid, 10.0 ** rng.uniform(-1, 4, n), 0.0)  # 0.1 .. 1e4 Pa s
    nl = neighbours.build(position, RE * 1.05)
    constants = lattice_constants(L0, RE)
    scale = 8.0 / (constants.laplacian_lambda * constants.n0)
    frame = np.zeros((n, 3))
    frame[~is_fluid] = (1.0, 1.5 * L0, -1.0)  # the wall face between the second and third rows
    return position, is_fluid, mu, nl, scale, frame


def dense_matrix(position, is_fluid, mu, nl, scale, frame, factor):
    n = position.shape[0]
    coefficient = np.zeros(nl.neighbours.size)
    diagonal = np.zeros(n)
    start = int((~is_fluid).sum())
    viscous.pair_coefficients(position, mu, is_fluid, frame, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                              start, n, coefficient, diagonal)
    a = np.eye(n)
    for i in range(start, n):
        a[i, i] += factor * diagonal[i]
        for k in range(nl.offsets[i], nl.offsets[i + 1]):
            a[i, nl.neighbours[k]] -= factor * coefficient[k]
    return a[start:, start:], start


def test_system_is_symmetric_positive_definite():
    position, is_fluid, mu, nl, scale, frame = system()
    a, _ = dense_matrix(position, is_fluid, mu, nl, scale, frame, factor=1e-5 / 950)
    assert np.allclose(a, a.T, rtol=1e-12, atol=0)
    assert np.linalg.eigvalsh(a).min() > 0.99  # I + positive semi-definite


@pytest.mark.parametrize("dt", [1e-5, 1e-3])
def test_cg_matches_direct_solve(dt):
    position, is_fluid, mu, nl, scale, frame = system()
    factor = dt / 950.0
    a, start = dense_matrix(position, is_fluid, mu, nl, scale, frame, factor)
    rng = np.random.default_rng(7)
    rhs = np.zeros((position.shape[0], 2))
    rhs[start:] = rng.normal(size=(position.shape[0] - start, 2))
    u, iterations = viscous.solve(rhs, rhs, position, mu, is_fluid, frame, BETA_MAX, nl.offsets, nl.neighbours,
                                  RE, scale, factor, start, 1e-10, 2000)
    expected = np.linalg.solve(a, rhs[start:])
    assert iterations > 0
    assert np.allclose(u[start:], expected, rtol=0, atol=1e-8 * np.abs(expected).max())
    assert np.all(u[:start] == 0.0)
