"""A two-level preconditioner for the implicit viscous solve of Eq. 18 (``wcmps.viscous``).

Why. Grains at the viscosity cap couple their neighbours with dt mu_max / (rho0 l0^2) ~ 1e3 times
the unit mass term, so the matrix A = I + (dt/rho0)(D - C) is, over a resting region, a
Laplacian scaled by 1e3 plus a small shift. Jacobi-preconditioned CG needs a number of
iterations that grows with the region's size in particles: its smooth modes (a region sliding
as one piece) are the ones the shift I barely restrains. A coarse space of piecewise-constant
velocities over square cells captures exactly those, and Jacobi deals with the rest.

The preconditioner (additive two-level, symmetric positive definite, so CG stays CG):

    z = D_A^{-1} r + P A_c^{-1} P^T r,    A_c = P^T A P,                                   (1)

D_A the diagonal of A, P (N x n_c) the indicator of each fluid particle's cell ("aggregate"),
so A_c[I, J] = sum_{i in I, j in J} A_ij (a Galerkin product, rebuilt every step from the same
pair coefficients as the matrix: one pass over the list). With cells of side h >= re the
neighbour pairs join only adjacent cells, and with the cells numbered row by row A_c is banded
(half-bandwidth about the number of cell columns): its Cholesky factor costs n_c b^2 / 2
operations, a fraction of one matrix product at the silo's size, and each application two
triangular sweeps of 2 n_c b. Empty cells get an identity row (no particle, nothing to solve).

Reference for the method: the two-level additive Schwarz / aggregation preconditioners
(e.g. Y. Saad, Iterative Methods for Sparse Linear Systems, 2nd ed., SIAM 2003, sections 13.4
and 14.3; P. Vanek, J. Mandel, M. Brezina 1996 for aggregation). The component equations of
Eq. 18 differ only in their wall diagonals, so each component gets its own A_c.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# A silo's fluid fills its bounding box, about 20 particles to a cell of 1.5 re; a box with more
# cells than particles holds mostly empty cells (``build``).
MAX_CELLS_PER_PARTICLE = 1


@njit(cache=True)
def cell_aggregates(position, start, stop, cell_size, period):
    """The aggregate (cell) of each fluid particle: cells of side cell_size (m) over the fluid's
    bounding box, numbered row by row. Returns (aggregate (N,) int64, -1 for rows < start;
    the number of cells n_c; the number of cell columns). period > 0: x is taken modulo the period
    (a periodic scene's cells wrap, which the bandwidth of ``coarse_bandwidth`` then accounts for)."""
    n = position.shape[0]
    aggregate = np.full(n, -1, dtype=np.int64)
    if stop <= start:
        return aggregate, 0, 1
    x_min = math.inf
    y_min = math.inf
    x_max = -math.inf
    y_max = -math.inf
    for i in range(start, stop):
        x = position[i, 0] % period if period > 0.0 else position[i, 0]
        x_min = min(x_min, x)
        x_max = max(x_max, x)
        y_min = min(y_min, position[i, 1])
        y_max = max(y_max, position[i, 1])
    columns = int((x_max - x_min) / cell_size) + 1
    rows = int((y_max - y_min) / cell_size) + 1
    for i in range(start, stop):
        x = position[i, 0] % period if period > 0.0 else position[i, 0]
        cx = min(int((x - x_min) / cell_size), columns - 1)
        cy = min(int((position[i, 1] - y_min) / cell_size), rows - 1)
        aggregate[i] = cy * columns + cx
    return aggregate, columns * rows, columns


@njit(cache=True)
def coarse_bandwidth(aggregate, offsets, neighbours, start, stop):
    """The half-bandwidth max |I - J| of A_c over the pairs of the (compacted) list."""
    width = 0
    for i in range(start, stop):
        a = aggregate[i]
        for k in range(offsets[i], offsets[i + 1]):
            width = max(width, abs(a - aggregate[neighbours[k]]))
    return width


@njit(cache=True)
def assemble_coarse(coefficient, diagonal, offsets, neighbours, aggregate, factor, start, stop, cells, width):
    """A_c = P^T A P of Eq. 1 for both components, in lower band storage:
    band[c, I, d] = A_c[I, I - d] for d = 0..width (shape (2, cells, width + 1)).
    A = I + factor (D_c - C) with (coefficient, diagonal, offsets, neighbours) the matrix of
    ``wcmps.viscous.apply_matrix``. Each ordered pair (i, j) adds -factor c_ij to (I, J); only
    J <= I is stored (the pair (j, i) supplies the mirror entry). Empty cells get A_c[I, I] = 1."""
    band = np.zeros((2, cells, width + 1))
    occupied = np.zeros(cells, dtype=np.bool_)
    for i in range(start, stop):
        a = aggregate[i]
        occupied[a] = True
        band[0, a, 0] += 1.0 + factor * diagonal[i, 0]
        band[1, a, 0] += 1.0 + factor * diagonal[i, 1]
        for k in range(offsets[i], offsets[i + 1]):
            b = aggregate[neighbours[k]]
            if b <= a:
                entry = factor * coefficient[k]
                band[0, a, a - b] -= entry
                band[1, a, a - b] -= entry
    for a in range(cells):
        if not occupied[a]:
            band[0, a, 0] = 1.0
            band[1, a, 0] = 1.0
    return band


@njit(cache=True)
def banded_cholesky(band):
    """In-place Cholesky factor L (A = L L^T) of a symmetric positive definite band matrix in
    lower band storage band[i, d] = A[i, i - d] (shape (n, width + 1)); L in the same storage.
    Raises if a pivot is not positive (A_c is SPD when A is, so this means a broken matrix)."""
    if not _cholesky_in_place(band):
        raise ValueError("coarse matrix not positive definite")


@njit(cache=True)
def _cholesky_in_place(band):
    """``banded_cholesky``'s factorisation; False (the band part-factorised) at a pivot that is
    not positive. It returns rather than raises so that it can run inside a parallel loop."""
    n, columns = band.shape
    width = columns - 1
    for i in range(n):
        first = max(0, i - width)
        for j in range(first, i):
            total = band[i, i - j]
            for k in range(max(first, j - width), j):
                total -= band[i, i - k] * band[j, j - k]
            band[i, i - j] = total / band[j, 0]
        total = band[i, 0]
        for k in range(first, i):
            total -= band[i, i - k] * band[i, i - k]
        if total <= 0.0:
            return False
        band[i, 0] = math.sqrt(total)
    return True


@njit(cache=True)
def banded_solve(factor_band, rhs):
    """Solve L L^T x = rhs in place (rhs (n,)), L from ``banded_cholesky``."""
    n, columns = factor_band.shape
    width = columns - 1
    for i in range(n):
        total = rhs[i]
        for k in range(max(0, i - width), i):
            total -= factor_band[i, i - k] * rhs[k]
        rhs[i] = total / factor_band[i, 0]
    for i in range(n - 1, -1, -1):
        total = rhs[i]
        for k in range(i + 1, min(n, i + width + 1)):
            total -= factor_band[k, k - i] * rhs[k]
        rhs[i] = total / factor_band[i, 0]


@njit(cache=True)
def restrict(residual, aggregate, start, stop, coarse):
    """coarse[c, I] = sum_{i in I} residual[i, c] (P^T r), coarse (2, n_c) overwritten."""
    coarse[:] = 0.0
    for i in range(start, stop):
        a = aggregate[i]
        coarse[0, a] += residual[i, 0]
        coarse[1, a] += residual[i, 1]


@njit(parallel=True, cache=True)
def add_prolonged(coarse, aggregate, start, stop, out):
    """out[i, c] += coarse[c, aggregate[i]] (P e) for start <= i < stop."""
    for i in prange(start, stop):
        a = aggregate[i]
        out[i, 0] += coarse[0, a]
        out[i, 1] += coarse[1, a]


@njit(cache=True)
def coarse_correction(residual, aggregate, factors, start, stop, coarse, out):
    """out += P A_c^{-1} P^T residual, the coarse term of Eq. 1, for both components.
    factors: (2, n_c, width + 1) Cholesky factors of A_c; coarse: (2, n_c) scratch."""
    restrict(residual, aggregate, start, stop, coarse)
    banded_solve(factors[0], coarse[0])
    banded_solve(factors[1], coarse[1])
    add_prolonged(coarse, aggregate, start, stop, out)


def galerkin_band(position: np.ndarray, coefficient: np.ndarray, diagonal: np.ndarray, offsets: np.ndarray,
                  neighbours: np.ndarray, factor: float, start: int, cell_size: float, re: float,
                  period: float = 0.0) -> tuple | None:
    """The aggregates and A_c of Eq. 1, not yet factorised: (aggregate (N,), band (2, n_c, width + 1)),
    for the matrix of ``wcmps.viscous.apply_matrix`` (arguments as ``build``); None when the
    fluid's bounding box holds more than MAX_CELLS_PER_PARTICLE cells per particle."""
    stop = position.shape[0]
    aggregate, cells, columns = cell_aggregates(position, start, stop, cell_size, period)
    if cells > MAX_CELLS_PER_PARTICLE * max(stop - start, 1) + 1:
        return None
    cells = max(cells, 1)
    if period > 0.0:  # wrapped cells join the first and last columns: measure the band
        width = coarse_bandwidth(aggregate, offsets, neighbours, start, stop)
    else:  # a pair (r < re) spans at most `reach` cells in x and in y
        reach = math.ceil(re / cell_size)
        width = min(reach * columns + reach, cells - 1)
    band = assemble_coarse(coefficient, diagonal, offsets, neighbours, aggregate, factor, start, stop, cells, width)
    return aggregate, band


@njit(cache=True)
def _add_diagonal(band, aggregate, extra, factor, start, stop):
    """band[c, I, 0] += factor sum_{i in I} extra[i]: P^T (factor diag(extra)) P, for both components."""
    for i in range(start, stop):
        a = aggregate[i]
        band[0, a, 0] += factor * extra[i]
        band[1, a, 0] += factor * extra[i]


def factorise(galerkin: tuple, factor: float, start: int, extra_diagonal: np.ndarray | None = None) -> tuple:
    """The coarse level ready to apply, (aggregate, factors, scratch), from ``galerkin_band``'s
    (aggregate, band), with ``extra_diagonal`` (N,) kg/(m^3 s) times ``factor`` added to both
    components' diagonals first (the front/back drag: a re-solve of one step changes only that,
    so the Galerkin product is assembled once and only the Cholesky factor is redone)."""
    aggregate, band = galerkin
    factors = band.copy()
    if extra_diagonal is not None:
        _add_diagonal(factors, aggregate, extra_diagonal, factor, start, aggregate.shape[0])
    _factorise_components(factors)
    return aggregate, factors, np.zeros((2, band.shape[1]))


def _factorise_components(factors: np.ndarray) -> None:
    """``banded_cholesky`` of both components' A_c (factors (2, n_c, width + 1)), one per thread:
    the same factors as one after the other (0.37 -> 0.20 ms per step on two threads, 2 mm silo).
    ValueError if either is not positive definite."""
    if not _cholesky_both(factors).all():
        raise ValueError("coarse matrix not positive definite")


@njit(parallel=True, cache=True)
def _cholesky_both(factors):
    factorised = np.zeros(2, dtype=np.bool_)
    for component in prange(2):
        factorised[component] = _cholesky_in_place(factors[component])
    return factorised


def build(position: np.ndarray, coefficient: np.ndarray, diagonal: np.ndarray, offsets: np.ndarray,
          neighbours: np.ndarray, factor: float, start: int, cell_size: float, re: float,
          period: float = 0.0) -> tuple | None:
    """The coarse level of Eq. 1 for the matrix of ``wcmps.viscous.apply_matrix``: returns
    (aggregate (N,), factors (2, n_c, width + 1), scratch (2, n_c)). cell_size in m (>= re keeps
    the band narrow); factor = dt / rho0; re (m): the pairs' reach, which bounds the band.
    None when the fluid's bounding box holds more than MAX_CELLS_PER_PARTICLE cells per particle
    (a few grains flung far from the rest): the empty cells would cost more than the coarse level
    saves, and the step is solved with Jacobi alone."""
    galerkin = galerkin_band(position, coefficient, diagonal, offsets, neighbours, factor, start, cell_size, re,
                             period)
    return None if galerkin is None else factorise(galerkin, factor, start)
