"""The implicit viscous step (METHOD.md section 7, the "semi-implicit" option).

With kPa yield stresses and m = 50 s the effective viscosity of resting grains reaches
m tau_y ~ 1e4-1e5 Pa s, and the explicit viscous term of Eq. 18 would need
dt <= rho0 lambda / (2 d mu_max), orders of magnitude below the CFL bound. Treating that term
implicitly, the predictor velocity solves

    u*_i - (dt / rho0) <div tau(u*)>_i = u_i^n + dt (g + other forces / rho0),         (Eq. 18)
    <div tau(u)>_i = sum_j c_ij (u_j - u_i),  c_ij = 4d/(lambda n0) mu_i mu_j/(mu_i + mu_j) W_ij,

with the viscosities mu from the start of the step (lagged: the system is linear) and boundary
neighbours j at rest (no slip, u_j = 0, mu_j = mu_i). The matrix A = I + (dt/rho0)(D - C),
D_ii = sum_j c_ij, is symmetric positive definite, so a Jacobi-preconditioned conjugate gradient
solves it; both velocity components share A. The matrix is never assembled: the pair
coefficients c_ij are stored along the CSR neighbour list and applied in a prange loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .errors import SimulationError
from .kernel import weight


@njit(parallel=True, cache=True)
def pair_coefficients(position, viscosity, is_fluid, offsets, neighbours, re, scale, start, stop,
                      coefficient, diagonal):
    """c_ij along the list (coefficient, shape (offsets[-1],), 0 for boundary j and r >= re) and
    D_ii = sum over all j, boundary included (diagonal, (N,)). scale = 4d/(lambda n0)."""
    for i in prange(start, stop):
        mu_i = viscosity[i]
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = position[j, 0] - position[i, 0]
            dy = position[j, 1] - position[i, 1]
            w = weight(math.sqrt(dx * dx + dy * dy), re)
            c = 0.0
            if w > 0.0:
                mu_j = viscosity[j] if is_fluid[j] else mu_i
                if mu_i + mu_j > 0.0:
                    c = scale * mu_i * mu_j / (mu_i + mu_j) * w
            total += c
            coefficient[k] = c if is_fluid[j] else 0.0
        diagonal[i] = total


@njit(parallel=True, cache=True)
def apply_matrix(vector, coefficient, diagonal, offsets, neighbours, factor, start, stop, out):
    """out_i = v_i + factor (D_ii v_i - sum_j c_ij v_j) for start <= i < stop; vector, out (N, 2).
    Rows outside the range (boundary particles) are left untouched (their velocity is 0)."""
    for i in prange(start, stop):
        sx = 0.0
        sy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            c = coefficient[k]
            if c != 0.0:
                j = neighbours[k]
                sx += c * vector[j, 0]
                sy += c * vector[j, 1]
        out[i, 0] = vector[i, 0] + factor * (diagonal[i] * vector[i, 0] - sx)
        out[i, 1] = vector[i, 1] + factor * (diagonal[i] * vector[i, 1] - sy)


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


def solve(rhs: np.ndarray, guess: np.ndarray, position, viscosity, is_fluid, offsets, neighbours, re: float,
          scale: float, factor: float, start: int, tolerance: float, max_iterations: int) -> tuple[np.ndarray, int]:
    """Solve A u = rhs for the fluid rows [start, N) by Jacobi-preconditioned CG.

    rhs, guess: (N, 2); factor = dt / rho0 (m^3 s / kg). Converged when the residual's norm is
    below ``tolerance`` times the right-hand side's (per component). Returns (u, iterations).
    Raises SimulationError if it does not converge within ``max_iterations``.
    """
    n = rhs.shape[0]
    coefficient = np.zeros(neighbours.shape[0])
    diagonal = np.zeros(n)
    pair_coefficients(position, viscosity, is_fluid, offsets, neighbours, re, scale, start, n, coefficient, diagonal)
    inverse_diagonal = np.zeros((n, 1))
    inverse_diagonal[start:, 0] = 1.0 / (1.0 + factor * diagonal[start:])

    u = guess.copy()
    u[:start] = 0.0
    product = np.zeros_like(rhs)
    apply_matrix(u, coefficient, diagonal, offsets, neighbours, factor, start, n, product)
    residual = np.zeros_like(rhs)
    residual[start:] = rhs[start:] - product[start:]
    target = tolerance * np.maximum(np.linalg.norm(rhs[start:], axis=0), 1e-30)
    z = inverse_diagonal * residual
    direction = z.copy()
    rz = (residual * z).sum(axis=0)
    for iteration in range(max_iterations + 1):
        if np.all(np.linalg.norm(residual[start:], axis=0) <= target):
            return u, iteration
        apply_matrix(direction, coefficient, diagonal, offsets, neighbours, factor, start, n, product)
        curvature = (direction[start:] * product[start:]).sum(axis=0)
        step = np.where(curvature > 0, rz / np.where(curvature > 0, curvature, 1.0), 0.0)
        u[start:] += step * direction[start:]
        residual[start:] -= step * product[start:]
        z = inverse_diagonal * residual
        rz_new = (residual * z).sum(axis=0)
        beta = np.where(rz > 0, rz_new / np.where(rz > 0, rz, 1.0), 0.0)
        direction[start:] = z[start:] + beta * direction[start:]
        rz = rz_new
    raise SimulationError(f"the implicit viscous solve did not converge in {max_iterations} iterations "
                          "(lower material.mu_max or numerics.cfl)")
