"""The two-level preconditioner of the implicit viscous solve (wcmps.coarse_grid, Eq. 1 there):
its coarse matrix is the Galerkin product P^T A P of the dense matrix, its banded Cholesky factor
reproduces that matrix, and CG preconditioned by it still solves Eq. 18 to the direct answer."""

import numpy as np
import pytest

from wcmps import coarse_grid, neighbours, viscous
from tests.unit.test_viscous import BETA_MAX, RE, dense_matrix, system, with_condition

FACTOR = 1e-3 / 950.0  # dt / rho0 with dt = 1 ms: mu_max = 1e4 Pa s gives couplings ~1e3 times I


def compact_system(condition="coulomb", flung=None):
    """The pair coefficients of the test system of test_viscous, compacted as the solve does;
    ``flung``: (x, y) (m) to move its last particle to, far from the rest."""
    position, is_fluid, mu, nl, scale, frame = system()
    if flung is not None:
        position = position.copy()
        position[-1] = flung
        nl = neighbours.build(position, RE * 1.05)
    frame, stick = with_condition(frame, is_fluid, condition)
    n = position.shape[0]
    start = int((~is_fluid).sum())
    coefficient = np.zeros(nl.neighbours.size)
    diagonal = np.zeros((n, 2))
    viscous.pair_coefficients(position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                              start, n, False, coefficient, diagonal)
    offsets, neighbour_rows, compact = neighbours.compact_pairs(coefficient, nl.offsets, nl.neighbours, start)
    return position, is_fluid, mu, nl, scale, frame, stick, start, (compact, diagonal, offsets, neighbour_rows)


def band_to_dense(band):
    """The symmetric matrix of a lower band storage band[i, d] = A[i, i - d]."""
    n, columns = band.shape
    a = np.zeros((n, n))
    for i in range(n):
        for d in range(min(columns, i + 1)):
            a[i, i - d] = a[i - d, i] = band[i, d]
    return a


@pytest.mark.parametrize("cell_over_re", [1.0, 0.6, 2.5])
@pytest.mark.parametrize("component", [0, 1])
def test_coarse_matrix_is_the_galerkin_product(cell_over_re, component):
    position, is_fluid, mu, nl, scale, frame, stick, start, matrix = compact_system()
    coefficient, diagonal, offsets, neighbour_rows = matrix
    n = position.shape[0]
    aggregate, cells, columns = coarse_grid.cell_aggregates(position, start, n, cell_over_re * RE, 0.0)
    width = coarse_grid.coarse_bandwidth(aggregate, offsets, neighbour_rows, start, n)
    reach = int(np.ceil(1.0 / cell_over_re))
    assert width <= reach * columns + reach  # the bound build() uses instead of this pass
    band = coarse_grid.assemble_coarse(coefficient, diagonal, offsets, neighbour_rows, aggregate, FACTOR, start, n,
                                       cells, width)
    a, _ = dense_matrix(position, is_fluid, mu, nl, scale, frame, stick, FACTOR, component)
    prolongation = np.zeros((n - start, cells))
    prolongation[np.arange(n - start), aggregate[start:]] = 1.0
    expected = prolongation.T @ a @ prolongation
    empty = prolongation.sum(axis=0) == 0
    expected[empty, empty] = 1.0  # empty cells: an identity row
    assert np.allclose(band_to_dense(band[component]), expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def test_a_drag_added_to_the_kept_galerkin_product_is_the_product_of_the_dragged_matrix():
    """The step's re-solves reuse the drag-free A_c and add P^T (factor diag(drag)) P: the factor
    must be that of A_c built from the matrix with the drag on its diagonal (to round-off)."""
    position, is_fluid, mu, nl, scale, frame, stick, start, matrix = compact_system("coulomb")
    coefficient, diagonal, offsets, neighbour_rows = matrix
    n = position.shape[0]
    drag = np.zeros(n)
    drag[start:] = np.random.default_rng(3).uniform(0.0, 5e4, n - start)
    kept = coarse_grid.galerkin_band(position, coefficient, diagonal, offsets, neighbour_rows, FACTOR, start, RE, RE)
    reused = coarse_grid.factorise(kept, FACTOR, start, drag)
    fresh = coarse_grid.build(position, coefficient, diagonal + drag[:, None], offsets, neighbour_rows, FACTOR, start,
                              RE, RE)
    assert np.array_equal(reused[0], fresh[0])
    assert np.allclose(reused[1], fresh[1], rtol=1e-12, atol=1e-12 * np.abs(fresh[1]).max())
    assert not np.allclose(reused[1], coarse_grid.factorise(kept, FACTOR, start)[1], rtol=1e-6)  # the drag counts


def test_banded_cholesky_factor_reproduces_the_matrix_and_solves():
    rng = np.random.default_rng(5)
    n, width = 40, 6
    dense = np.zeros((n, n))
    for d in range(1, width + 1):
        values = rng.uniform(-1, 0, n - d)
        dense += np.diag(values, -d) + np.diag(values, d)
    dense += np.diag(np.abs(dense).sum(axis=1) + rng.uniform(0.1, 1.0, n))  # diagonally dominant: SPD
    band = np.array([[dense[i, i - d] if i - d >= 0 else 0.0 for d in range(width + 1)] for i in range(n)])
    coarse_grid.banded_cholesky(band)
    lower = np.zeros((n, n))
    for i in range(n):
        for d in range(min(width + 1, i + 1)):
            lower[i, i - d] = band[i, d]
    assert np.allclose(lower @ lower.T, dense, rtol=0, atol=1e-12 * np.abs(dense).max())
    rhs = rng.normal(size=n)
    x = rhs.copy()
    coarse_grid.banded_solve(band, x)
    assert np.allclose(x, np.linalg.solve(dense, rhs), rtol=0, atol=1e-10 * np.abs(x).max())


def test_banded_cholesky_refuses_an_indefinite_matrix():
    band = np.array([[1.0, 0.0], [1.0, 2.0], [3.0, 1.0]])  # A = [[1, 2, 0], [2, 1, 1], [0, 1, 3]]: 1 - 4 < 0
    with pytest.raises(ValueError, match="positive definite"):
        coarse_grid.banded_cholesky(band)
    # and so does the factorisation of both components on their threads, whichever is indefinite
    spd = np.array([[2.0, 0.0], [1.0, 2.0], [1.0, 2.0]])
    for pair in (np.stack([spd, band]), np.stack([band, spd])):
        with pytest.raises(ValueError, match="positive definite"):
            coarse_grid._factorise_components(pair.copy())


def test_both_components_factorise_as_one_after_the_other():
    rng = np.random.default_rng(4)
    n, width = 40, 5
    bands = []
    for _ in range(2):
        dense = np.zeros((n, n))
        for d in range(1, width + 1):
            values = rng.uniform(-1.0, 0.0, n - d)
            dense += np.diag(values, -d) + np.diag(values, d)
        dense += np.diag(np.abs(dense).sum(axis=1) + 1.0)  # diagonally dominant: SPD
        bands.append(np.array([[dense[i, i - d] if i >= d else 0.0 for d in range(width + 1)] for i in range(n)]))
    together = np.stack(bands)
    coarse_grid._factorise_components(together)
    for component, band in enumerate(bands):
        alone = band.copy()
        coarse_grid.banded_cholesky(alone)
        assert np.array_equal(together[component], alone)


@pytest.mark.parametrize("condition", ["no_slip", "free_slip", "coulomb"])
def test_two_level_cg_matches_direct_solve_in_fewer_iterations(condition):
    """Same tolerance, same answer as the dense solve; the coarse level must also pay its way in
    iterations on this stiff system (couplings ~1e3 times the mass term at mu = 1e4 Pa s)."""
    position, is_fluid, mu, nl, scale, frame = system()
    frame, stick = with_condition(frame, is_fluid, condition)
    n = position.shape[0]
    start = int((~is_fluid).sum())
    rhs = np.zeros((n, 2))
    rhs[start:] = np.random.default_rng(7).normal(size=(n - start, 2))
    arguments = (rhs, rhs, position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                 FACTOR, start, 1e-10, 2000)
    jacobi, jacobi_iterations = viscous.solve(*arguments)
    two_level, two_level_iterations = viscous.solve(*arguments, coarse_cell=RE)
    for component in (0, 1):
        a, _ = dense_matrix(position, is_fluid, mu, nl, scale, frame, stick, FACTOR, component)
        expected = np.linalg.solve(a, rhs[start:, component])
        assert np.allclose(two_level[start:, component], expected, rtol=0, atol=1e-8 * np.abs(expected).max())
    assert np.all(two_level[:start] == 0.0)
    assert two_level_iterations < jacobi_iterations


def test_periodic_cells_measure_their_band():
    """A periodic scene's cells wrap: the band is measured, and the solve still matches Jacobi's."""
    position, is_fluid, mu, nl, scale, frame = system()
    period = 14 * 0.002
    nl = neighbours.build(position, RE * 1.05, period)
    frame, stick = with_condition(frame, is_fluid, "no_slip")
    n = position.shape[0]
    start = int((~is_fluid).sum())
    rhs = np.zeros((n, 2))
    rhs[start:] = np.random.default_rng(3).normal(size=(n - start, 2))
    arguments = (rhs, rhs, position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                 FACTOR, start, 1e-10, 4000, "harmonic", period)
    jacobi, _ = viscous.solve(*arguments)
    two_level, _ = viscous.solve(*arguments, coarse_cell=RE)
    assert np.allclose(two_level, jacobi, rtol=0, atol=1e-7 * np.abs(jacobi).max())


def test_a_grain_flung_far_away_turns_the_coarse_level_off_for_the_step():
    """One particle 10 m from the rest would fill the coarse band with empty cells: the step is
    solved by Jacobi alone (same answer, same iterations as the plain Jacobi solve)."""
    position, is_fluid, mu, nl, scale, frame, stick, start, matrix = compact_system("no_slip", flung=(0.0, 10.0))
    compact, diagonal, offsets, neighbour_rows = matrix
    n = position.shape[0]
    assert coarse_grid.build(position, compact, diagonal, offsets, neighbour_rows, FACTOR, start, RE, RE) is None
    rhs = np.zeros((n, 2))
    rhs[start:] = np.random.default_rng(2).normal(size=(n - start, 2))
    arguments = (rhs, rhs, position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                 FACTOR, start, 1e-10, 2000)
    jacobi, jacobi_iterations = viscous.solve(*arguments)
    guarded, guarded_iterations = viscous.solve(*arguments, coarse_cell=RE)
    assert guarded_iterations == jacobi_iterations and np.array_equal(guarded, jacobi)
