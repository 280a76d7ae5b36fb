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
(f = 1 for fluid j), symmetric positive definite, so a Jacobi-preconditioned conjugate gradient
solves it; the two components share the off-diagonal C and differ only in the wall part of
their diagonals (normal and tangential to a wall). The matrix is never assembled: the pair
coefficients c_ij are stored along the CSR neighbour list and applied in a prange loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .errors import SimulationError
from .kernel import pair_dx, weight
from .boundaries import wall_factors
from .operators import pair_mean_viscosity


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


@njit(cache=True)
def _count_nonzero(coefficient, offsets, start, stop, counts):
    for i in range(start, stop):
        count = 0
        for k in range(offsets[i], offsets[i + 1]):
            if coefficient[k] != 0.0:
                count += 1
        counts[i + 1] = count


@njit(parallel=True, cache=True)
def _fill_compact(coefficient, offsets, neighbours, start, stop, compact_offsets, compact_neighbours,
                  compact_coefficient):
    for i in prange(start, stop):
        slot = compact_offsets[i]
        for k in range(offsets[i], offsets[i + 1]):
            if coefficient[k] != 0.0:
                compact_neighbours[slot] = neighbours[k]
                compact_coefficient[slot] = coefficient[k]
                slot += 1


def compact_pairs(coefficient: np.ndarray, offsets: np.ndarray, neighbours: np.ndarray,
                  start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nonzero c_ij only, as a CSR list of their own: (offsets (N+1,), neighbours, coefficient).

    The Verlet list carries a skin (pairs beyond re, c_ij = 0) and the boundary neighbours (whose
    coupling is in the diagonal); CG applies the matrix tens of times per step, so dropping those
    entries once per solve saves their loads on every product."""
    n = offsets.shape[0] - 1
    counts = np.zeros(n + 1, dtype=np.int64)
    _count_nonzero(coefficient, offsets, start, n, counts)
    compact_offsets = np.cumsum(counts)
    compact_neighbours = np.empty(compact_offsets[-1], dtype=neighbours.dtype)
    compact_coefficient = np.empty(compact_offsets[-1])
    _fill_compact(coefficient, offsets, neighbours, start, n, compact_offsets, compact_neighbours,
                  compact_coefficient)
    return compact_offsets, compact_neighbours, compact_coefficient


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


@njit(parallel=True, cache=True)
def _conjugate_gradient(rhs, u, coefficient, diagonal, offsets, neighbours, factor, start, tolerance, max_iterations):
    """Jacobi-preconditioned CG on rows [start, N) for both velocity components at once (two
    independent recurrences sharing the matrix). u: (N, 2) initial guess, overwritten.
    Returns the iterations taken, or -1 if max_iterations passed without convergence."""
    n = rhs.shape[0]
    residual = np.zeros((n, 2))
    direction = np.zeros((n, 2))
    product = np.zeros((n, 2))
    z = np.zeros((n, 2))
    inverse_diagonal = np.zeros((n, 2))
    apply_matrix(u, coefficient, diagonal, offsets, neighbours, factor, start, n, product)
    rhs_x = 0.0
    rhs_y = 0.0
    for i in prange(start, n):
        inverse_diagonal[i, 0] = 1.0 / (1.0 + factor * diagonal[i, 0])
        inverse_diagonal[i, 1] = 1.0 / (1.0 + factor * diagonal[i, 1])
        residual[i, 0] = rhs[i, 0] - product[i, 0]
        residual[i, 1] = rhs[i, 1] - product[i, 1]
        z[i, 0] = inverse_diagonal[i, 0] * residual[i, 0]
        z[i, 1] = inverse_diagonal[i, 1] * residual[i, 1]
        direction[i, 0] = z[i, 0]
        direction[i, 1] = z[i, 1]
        rhs_x += rhs[i, 0] * rhs[i, 0]
        rhs_y += rhs[i, 1] * rhs[i, 1]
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
    for iteration in range(max_iterations + 1):
        if res_x <= target_x and res_y <= target_y:
            return iteration
        apply_matrix(direction, coefficient, diagonal, offsets, neighbours, factor, start, n, product)
        curv_x = 0.0
        curv_y = 0.0
        for i in prange(start, n):
            curv_x += direction[i, 0] * product[i, 0]
            curv_y += direction[i, 1] * product[i, 1]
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
        beta_x = new_rz_x / rz_x if rz_x > 0.0 else 0.0
        beta_y = new_rz_y / rz_y if rz_y > 0.0 else 0.0
        rz_x = new_rz_x
        rz_y = new_rz_y
        for i in prange(start, n):
            direction[i, 0] = z[i, 0] + beta_x * direction[i, 0]
            direction[i, 1] = z[i, 1] + beta_y * direction[i, 1]
    return -1


def solve(rhs: np.ndarray, guess: np.ndarray, position, viscosity, is_fluid, wall_frame, stick, beta_max: float,
          offsets, neighbours, re: float, scale: float, factor: float, start: int, tolerance: float,
          max_iterations: int, pair_viscosity: str = "harmonic", period: float = 0.0) -> tuple[np.ndarray, int]:
    """Solve A u = rhs for the fluid rows [start, N) by Jacobi-preconditioned CG.

    rhs, guess: (N, 2); stick: (N, 2) Coulomb wall factors (``wcmps.boundaries.coulomb_stick``);
    factor = dt / rho0 (m^3 s / kg). Converged when the residual's norm is
    below ``tolerance`` times the right-hand side's (per component). Returns (u, iterations).
    Raises SimulationError if it does not converge within ``max_iterations``.
    pair_viscosity: "harmonic" (Eq. 18) or "arithmetic" (``wcmps.operators.pair_mean_viscosity``).
    period: the x period of a periodic scene (m), 0 for none (``wcmps.kernel.pair_dx``).
    """
    n = rhs.shape[0]
    coefficient = np.zeros(neighbours.shape[0])
    diagonal = np.zeros((n, 2))
    pair_coefficients(position, viscosity, is_fluid, wall_frame, stick, beta_max, offsets, neighbours, re, scale,
                      start, n, pair_viscosity == "arithmetic", coefficient, diagonal, period)
    compact_offsets, compact_neighbours, compact_coefficient = compact_pairs(coefficient, offsets, neighbours, start)
    u = np.ascontiguousarray(guess, dtype=np.float64).copy()
    u[:start] = 0.0
    iterations = _conjugate_gradient(np.ascontiguousarray(rhs), u, compact_coefficient, diagonal, compact_offsets,
                                     compact_neighbours, factor, start, tolerance, max_iterations)
    if iterations < 0:
        raise SimulationError(f"the implicit viscous solve did not converge in {max_iterations} iterations "
                              "(lower material.mu_max or numerics.cfl)")
    return u, iterations
