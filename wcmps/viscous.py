"""The implicit viscous step (METHOD.md section 7, the "semi-implicit" option).

With kPa yield stresses and m = 50 s the effective viscosity of resting grains reaches
m tau_y ~ 1e4-1e5 Pa s, and the explicit viscous term of Eq. 18 would need
dt <= rho0 lambda / (2 d mu_max), orders of magnitude below the CFL bound. Treating that term
implicitly, the predictor velocity solves

    u*_i - (dt / rho0) <div tau(u*)>_i = u_i^n + dt (g + other forces / rho0),         (Eq. 18)
    <div tau(u)>_i = sum_j c_ij (u_j - u_i),  c_ij = 4d/(lambda n0) mu_i mu_j/(mu_i + mu_j) W_ij,

with the viscosities mu from the start of the step (lagged: the system is linear) and boundary
neighbours j extrapolated from u_i by their wall condition (``wcmps.boundaries.wall_factors``,
mu_j = mu_i). The matrix of component c is A_c = I + (dt/rho0)(D_c - C), D_c,ii = sum_j c_ij f_c,ij
(f = 1 for fluid j), symmetric positive definite, so a preconditioned conjugate gradient
solves it (Jacobi, or Jacobi plus the coarse level of ``wcmps.coarse_grid``); the two
components share the off-diagonal C and differ only in the wall part of their diagonals (normal
and tangential to a wall). The matrix is never assembled: the pair
coefficients c_ij are stored along the CSR neighbour list and applied in a prange loop.

With numerics.viscous_form = "stress" the same CG solves A = I + (dt/rho0) K instead, K the
stress-divergence operator of ``wcmps.stress_divergence`` (symmetric positive semidefinite too;
its components couple, so CG then runs one recurrence over both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .errors import SimulationError
from .kernel import pair_dx, weight
from .boundaries import wall_factors
from .coarse_grid import coarse_correction, factorise, galerkin_band
from .neighbours import compact_pairs
from .operators import pair_mean_viscosity
from .stress_divergence import StressGeometry, apply_operator, operator_diagonal


@njit(parallel=True, cache=True)
def pair_coefficients(position, viscosity, is_fluid, wall_frame, stick, beta_max, offsets, neighbours, re, scale,
                      start, stop, arithmetic, coefficient, diagonal, period=0.0):
    """c_ij along the list (coefficient, shape (offsets[-1],), 0 for boundary j and r >= re) and
    D_c,ii = sum_j c_ij f_c,ij over all j, boundary included with its wall factors f_c,ij
    (``wcmps.boundaries.wall_factors``; 1 for fluid j) (diagonal, (N, 2)). scale = 4d/(lambda n0);
    arithmetic: the pair viscosity (``wcmps.operators.pair_mean_viscosity``); a boundary j takes mu_j = mu_i.
    The extrapolated wall velocity depends on u_i alone, so it only adds to the diagonal and
    A stays symmetric positive definite."""
    for i in prange(start, stop):
        mu_i = viscosity[i]
        total_x = 0.0
        total_y = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            w = weight(math.sqrt(dx * dx + dy * dy), re)
            c = 0.0
            if w > 0.0:
                mu_j = viscosity[j] if is_fluid[j] else mu_i
                c = scale * 0.5 * pair_mean_viscosity(mu_i, mu_j, arithmetic) * w
            if is_fluid[j]:
                total_x += c
                total_y += c
                coefficient[k] = c
            else:
                if c > 0.0:
                    factor_x, factor_y = wall_factors(position, i, j, wall_frame, stick, beta_max)
                    total_x += c * factor_x
                    total_y += c * factor_y
                coefficient[k] = 0.0
        diagonal[i, 0] = total_x
        diagonal[i, 1] = total_y


@njit(parallel=True, cache=True)
def apply_matrix(vector, coefficient, diagonal, offsets, neighbours, factor, start, stop, out):
    """out_i,c = v_i,c + factor (D_c,ii v_i,c - sum_j c_ij v_j,c) for start <= i < stop; vector, out,
    diagonal (N, 2);
    (offsets, neighbours, coefficient) is a CSR list of the c_ij (zeros allowed, see compact_pairs).
    Rows outside the range (boundary particles) are left untouched (their velocity is 0)."""
    for i in prange(start, stop):
        sx = 0.0
        sy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            c = coefficient[k]
            j = neighbours[k]
            sx += c * vector[j, 0]
            sy += c * vector[j, 1]
        out[i, 0] = vector[i, 0] + factor * (diagonal[i, 0] * vector[i, 0] - sx)
        out[i, 1] = vector[i, 1] + factor * (diagonal[i, 1] * vector[i, 1] - sy)


@njit(parallel=True, cache=True)
def apply_stress_form(vector, viscosity, shape, work, factor, start, stop, out):
    """out = v + factor K v for rows [start, stop): the matrix of numerics.viscous_form = "stress",
    K = ``stress_divergence.apply_operator`` (shape: ``StressGeometry.as_tuple()``; work: its
    scratch arrays)."""
    apply_operator(vector, viscosity, shape, work, start, stop, out)
    for i in prange(start, stop):
        out[i, 0] = vector[i, 0] + factor * out[i, 0]
        out[i, 1] = vector[i, 1] + factor * out[i, 1]


@dataclass
class SolveStats:
    """Iterations of the implicit solves of a run (for run.json)."""

    solves: int = 0
    iterations: int = 0
    max_iterations: int = 0

    def add(self, iterations: int) -> None:
        self.solves += 1
        self.iterations += iterations
        self.max_iterations = max(self.max_iterations, iterations)

    def as_dict(self) -> dict:
        return {"solves": self.solves, "mean_iterations": self.iterations / max(self.solves, 1),
                "max_iterations": self.max_iterations}


@njit(cache=True)
def _apply(vector, laplacian, stress_form, viscosity, shape, work, factor, start, stop, out):
    """The operator of the solve: Eq. 18 (``laplacian``) or the stress form (``shape``)."""
    if stress_form:
        apply_stress_form(vector, viscosity, shape, work, factor, start, stop, out)
    else:
        coefficient, diagonal, offsets, neighbours = laplacian
        apply_matrix(vector, coefficient, diagonal, offsets, neighbours, factor, start, stop, out)


@njit(parallel=True, cache=True)
def _conjugate_gradient(rhs, u, laplacian, stress_form, viscosity, shape, preconditioner, factor, start, tolerance,
                        max_iterations, two_level, coarse):
    """Preconditioned CG on rows [start, N) for both velocity components at once: two
    independent recurrences sharing the matrix for Eq. 18, whose components do not couple, one
    recurrence over the whole (N, 2) vector for the stress form, whose E_xy and deviator couple
    them. u: (N, 2) initial guess, overwritten.
    laplacian, stress_form, viscosity, shape: the operator (``_apply``); preconditioner (N, 2):
    the diagonal of the operator's viscous part (the matrix's diagonal is 1 + factor times it).
    two_level: add the coarse term of ``wcmps.coarse_grid`` (Eq. 1 there) to the Jacobi step;
    coarse: its (aggregate, factors, scratch) from ``coarse_grid.build``.
    Returns the iterations taken, or -1 if max_iterations passed without convergence."""
    n = rhs.shape[0]
    residual = np.zeros((n, 2))
    direction = np.zeros((n, 2))
    product = np.zeros((n, 2))
    z = np.zeros((n, 2))
    inverse_diagonal = np.zeros((n, 2))
    rows = n if stress_form else 0
    work = (np.zeros((rows, 4)), np.zeros((rows, 4)), np.zeros((rows, 4)), np.zeros((rows, 2)))
    _apply(u, laplacian, stress_form, viscosity, shape, work, factor, start, n, product)
    rhs_x = 0.0
    rhs_y = 0.0
    for i in prange(start, n):
        inverse_diagonal[i, 0] = 1.0 / (1.0 + factor * preconditioner[i, 0])
        inverse_diagonal[i, 1] = 1.0 / (1.0 + factor * preconditioner[i, 1])
        residual[i, 0] = rhs[i, 0] - product[i, 0]
        residual[i, 1] = rhs[i, 1] - product[i, 1]
        z[i, 0] = inverse_diagonal[i, 0] * residual[i, 0]
        z[i, 1] = inverse_diagonal[i, 1] * residual[i, 1]
        rhs_x += rhs[i, 0] * rhs[i, 0]
        rhs_y += rhs[i, 1] * rhs[i, 1]
    aggregate, coarse_factors, coarse_scratch = coarse
    if two_level:
        coarse_correction(residual, aggregate, coarse_factors, start, n, coarse_scratch, z)
    for i in prange(start, n):
        direction[i, 0] = z[i, 0]
        direction[i, 1] = z[i, 1]
    coupled = stress_form
    if coupled:  # converged when the residual of the whole vector is below tolerance times the rhs's
        rhs_x += rhs_y
        rhs_y = rhs_x
    target_x = tolerance * tolerance * max(rhs_x, 1e-60)
    target_y = tolerance * tolerance * max(rhs_y, 1e-60)
    rz_x = 0.0
    rz_y = 0.0
    res_x = 0.0
    res_y = 0.0
    for i in prange(start, n):
        rz_x += residual[i, 0] * z[i, 0]
        rz_y += residual[i, 1] * z[i, 1]
        res_x += residual[i, 0] * residual[i, 0]
        res_y += residual[i, 1] * residual[i, 1]
    if coupled:
        rz_x += rz_y
        rz_y = rz_x
    for iteration in range(max_iterations + 1):
        if coupled:
            res_x += res_y
            res_y = res_x
        if res_x <= target_x and res_y <= target_y:
            return iteration
        _apply(direction, laplacian, stress_form, viscosity, shape, work, factor, start, n, product)
        curv_x = 0.0
        curv_y = 0.0
        for i in prange(start, n):
            curv_x += direction[i, 0] * product[i, 0]
            curv_y += direction[i, 1] * product[i, 1]
        if coupled:  # one recurrence over both components: the stress form couples them
            curv_x += curv_y
            curv_y = curv_x
        step_x = rz_x / curv_x if curv_x > 0.0 else 0.0
        step_y = rz_y / curv_y if curv_y > 0.0 else 0.0
        new_rz_x = 0.0
        new_rz_y = 0.0
        res_x = 0.0
        res_y = 0.0
        for i in prange(start, n):
            u[i, 0] += step_x * direction[i, 0]
            u[i, 1] += step_y * direction[i, 1]
            residual[i, 0] -= step_x * product[i, 0]
            residual[i, 1] -= step_y * product[i, 1]
            z[i, 0] = inverse_diagonal[i, 0] * residual[i, 0]
            z[i, 1] = inverse_diagonal[i, 1] * residual[i, 1]
            new_rz_x += residual[i, 0] * z[i, 0]
            new_rz_y += residual[i, 1] * z[i, 1]
            res_x += residual[i, 0] * residual[i, 0]
            res_y += residual[i, 1] * residual[i, 1]
        if two_level:  # z gains the coarse term, so r.z is taken again
            coarse_correction(residual, aggregate, coarse_factors, start, n, coarse_scratch, z)
            new_rz_x = 0.0
            new_rz_y = 0.0
            for i in prange(start, n):
                new_rz_x += residual[i, 0] * z[i, 0]
                new_rz_y += residual[i, 1] * z[i, 1]
        if coupled:
            new_rz_x += new_rz_y
            new_rz_y = new_rz_x
        beta_x = new_rz_x / rz_x if rz_x > 0.0 else 0.0
        beta_y = new_rz_y / rz_y if rz_y > 0.0 else 0.0
        rz_x = new_rz_x
        rz_y = new_rz_y
        for i in prange(start, n):
            direction[i, 0] = z[i, 0] + beta_x * direction[i, 0]
            direction[i, 1] = z[i, 1] + beta_y * direction[i, 1]
    return -1


def _empty_shape(neighbours_dtype) -> tuple:
    """A StressGeometry tuple of empty arrays, for the Eq. 18 solve (same types: one compilation)."""
    return (np.zeros(1, dtype=np.int64), np.zeros(0, dtype=neighbours_dtype), np.zeros((0, 2)), np.zeros((0, 2)),
            np.zeros(0), np.zeros((0, 3)), np.zeros((0, 2, 2)))


@dataclass
class Assembled:
    """Eq. 18's operator without the drag: the pair coefficients c_ij (P,) on the compact CSR list
    (offsets (N+1,), neighbours (P,); ``wcmps.neighbours.compact_pairs``) and the diagonal D (N, 2)
    of the viscous part, kg/(m^3 s)."""

    coefficient: np.ndarray
    diagonal: np.ndarray
    offsets: np.ndarray
    neighbours: np.ndarray
    # the coarse level's Galerkin product without the drag (``coarse_grid.galerkin_band``), with the
    # (factor, cell) it was built for, once a two-level solve has needed it
    coarse_galerkin: tuple | None = None
    coarse_key: tuple | None = None


def assemble(position, viscosity, is_fluid, wall_frame, stick, beta_max: float, offsets, neighbours, re: float,
             scale: float, start: int, pair_viscosity: str = "harmonic", period: float = 0.0) -> Assembled:
    """The pair coefficients and diagonal of Eq. 18 for rows [start, N) (arguments as ``solve``).
    They depend on the positions, viscosities and wall factors only, so the re-solves of one step
    that change only the front/back drag share them."""
    n = position.shape[0]
    coefficient = np.zeros(neighbours.shape[0])
    diagonal = np.zeros((n, 2))
    pair_coefficients(position, viscosity, is_fluid, wall_frame, stick, beta_max, offsets, neighbours, re, scale,
                      start, n, pair_viscosity == "arithmetic", coefficient, diagonal, period)
    compact_offsets, compact_neighbours, compact_coefficient = compact_pairs(coefficient, offsets, neighbours, start)
    return Assembled(compact_coefficient, diagonal, compact_offsets, compact_neighbours)


def _coarse_level(assembled: Assembled, position, factor: float, start: int, cell: float, re: float, period: float,
                  drag: np.ndarray | None) -> tuple | None:
    """The two-level preconditioner's coarse level for ``assembled`` plus ``drag``: the Galerkin
    product of the drag-free matrix is kept on ``assembled`` and reused by the step's re-solves,
    whose matrices differ only in the drag on the diagonal (P^T diag(drag) P is diagonal)."""
    key = (factor, cell)
    if assembled.coarse_key != key:
        assembled.coarse_galerkin = galerkin_band(position, assembled.coefficient, assembled.diagonal,
                                                  assembled.offsets, assembled.neighbours, factor, start, cell, re,
                                                  period)
        assembled.coarse_key = key
    if assembled.coarse_galerkin is None:
        return None
    return factorise(assembled.coarse_galerkin, factor, start, drag)


def solve(rhs: np.ndarray, guess: np.ndarray, position, viscosity, is_fluid, wall_frame, stick, beta_max: float,
          offsets, neighbours, re: float, scale: float, factor: float, start: int, tolerance: float,
          max_iterations: int, pair_viscosity: str = "harmonic", period: float = 0.0,
          stress: StressGeometry | None = None, coarse_cell: float = 0.0,
          drag: np.ndarray | None = None, assembled: Assembled | None = None) -> tuple[np.ndarray, int]:
    """Solve A u = rhs for the fluid rows [start, N) by CG, preconditioned by Jacobi or (coarse_cell
    > 0) by Jacobi plus a coarse level.

    rhs, guess: (N, 2); stick: (N, 2) Coulomb wall factors (``wcmps.boundaries.coulomb_stick``);
    factor = dt / rho0 (m^3 s / kg). Converged when the residual's norm is
    below ``tolerance`` times the right-hand side's (per component). Returns (u, iterations).
    Raises SimulationError if it does not converge within ``max_iterations``.
    pair_viscosity: "harmonic" (Eq. 18) or "arithmetic" (``wcmps.operators.pair_mean_viscosity``).
    period: the x period of a periodic scene (m), 0 for none (``wcmps.kernel.pair_dx``).
    stress: numerics.viscous_form = "stress": A = I + factor K with K the stress form and its
    hourglass term (``wcmps.stress_divergence``), symmetric positive semidefinite, instead of Eq. 18.
    coarse_cell: > 0 (m, Eq. 18 only): precondition with Jacobi plus the coarse level of
    ``wcmps.coarse_grid`` on cells of that side (numerics.viscous_preconditioner = "two_level");
    0: Jacobi alone.
    drag: (N,) kg/(m^3 s) or None (Eq. 18 only): a drag D_i added to both diagonals,
    A = I + factor (D - C + diag(drag)) (``wcmps.boundaries.front_back_drag``).
    assembled: Eq. 18's pair coefficients from ``assemble`` with the same positions, viscosities
    and wall factors (a re-solve with only a new drag reuses them; position ... scale are then
    not read again).
    """
    n = rhs.shape[0]
    u = np.ascontiguousarray(guess, dtype=np.float64).copy()
    u[:start] = 0.0
    mu = np.ascontiguousarray(viscosity, dtype=np.float64)
    if stress is None:
        if assembled is None:
            assembled = assemble(position, viscosity, is_fluid, wall_frame, stick, beta_max, offsets, neighbours, re,
                                 scale, start, pair_viscosity, period)
        compact_coefficient, compact_offsets, compact_neighbours = (assembled.coefficient, assembled.offsets,
                                                                    assembled.neighbours)
        diagonal = assembled.diagonal.copy()
        if drag is not None:
            diagonal[start:] += drag[start:, None]
        laplacian = (compact_coefficient, diagonal, compact_offsets, compact_neighbours)
        shape, preconditioner = _empty_shape(compact_neighbours.dtype), diagonal
        coarse = None
        if coarse_cell > 0.0:
            coarse = _coarse_level(assembled, position, factor, start, coarse_cell, re, period, drag)
    else:
        shape = stress.as_tuple()
        preconditioner = np.zeros((n, 2))
        operator_diagonal(mu, shape, start, n, preconditioner)
        laplacian = (np.zeros(0), np.zeros((0, 2)), np.zeros(1, dtype=np.int64),
                     np.zeros(0, dtype=stress.neighbours.dtype))
        coarse = None  # the stress form couples the components: Jacobi
        if drag is not None:
            raise ValueError("a drag needs the Eq. 18 solve (numerics.viscous_form = \"laplacian\")")
    two_level = coarse is not None
    if not two_level:
        coarse = (np.zeros(0, dtype=np.int64), np.ones((2, 1, 1)), np.zeros((2, 1)))
    iterations = _conjugate_gradient(np.ascontiguousarray(rhs), u, laplacian, stress is not None, mu, shape,
                                     preconditioner, factor, start, tolerance, max_iterations, two_level, coarse)
    if iterations < 0:
        raise SimulationError(f"the implicit viscous solve did not converge in {max_iterations} iterations "
                              "(lower material.mu_max or numerics.cfl)")
    return u, iterations
