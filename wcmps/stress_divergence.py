"""The viscous term as the divergence of each particle's own stress (numerics.viscous_form = "stress").

Eq. 18 writes the viscous force as a Laplacian, sum_j c_ij (u_j - u_i) with a pair viscosity
mu_ij: div(mu grad u). A pair then passes on mu_ij (u_j - u_i)/r, which is not the stress either
particle has: where mu and the shear rate vary from particle to particle (a plastic material,
mu ~ tau_y / gamma_dot), the pair flux exceeds the particles' own mu gamma_dot (arithmetic mean,
by Jensen's inequality) or falls short of it (harmonic mean). On the mu(I) incline this made the
layer 2 % stiffer than its law and flow 13 % under Pouliquen's flow rule (session 7 measurements).

This module builds the force from the stress itself,

    sigma_i = 2 mu_i dev(E_i),   E_i = (G_i + G_i^T) / 2,                                  (Eq. SD1)
    G_i = sum_j (u_j - u_i) (B_i r_ij)^T W_ij / r_ij^2,                                      (Eq. 15)
    f_i = (div sigma)_i = -(G^T sigma)_i = sum_j (sigma_i B_i + sigma_j B_j) r_ij W_ij / r_ij^2,  (Eq. SD2)

B_i = (d/n0) I (Eq. 15) or, with numerics.strain_rate_operator = "corrected", the inverse moment
matrix M_i^-1 (``wcmps.operators.strain_rate``). The last form of Eq. SD2 holds for fluid
neighbours (equal particle volumes, symmetric neighbour list): the divergence is minus the
transpose of the gradient, so the pair forces are equal and opposite (momentum is conserved)
and the implicit operator G^T 2 mu dev sym G is symmetric positive semidefinite, solvable by the
same CG as Eq. 18. dev is the 2-D deviator E - tr(E)/2 I: the artificial compressibility div u
of weakly compressible MPS is not sheared (numerics.strain_rate_invariant = "deviatoric" argues
the same for the rheology). A boundary neighbour j enters G_i through the wall extrapolation of
``wcmps.boundaries.wall_factors`` (u_j - u_i = -F u_i), so it only adds to G_i's dependence on
u_i (the "self coefficient" s_i below) and the operator stays symmetric.

Why an hourglass term: the MPS gradient, summing u_j - u_i over a centrally symmetric stencil,
does not see a velocity that is even about each particle (rows sliding alternately one way and
the other, the checkerboard): G u = 0, so the stress form alone neither damps nor resists such a
mode (an hourglass mode). Measured on the mu(I) incline with the stress form alone plus 10 % of
Eq. 18 (session 8): the layer lost its lattice within 1 s and ran 30 % ahead of the continuum,
with and without particle shifting. The term added penalises only what the gradients do not
explain, the pair mismatch

    delta_ij = (u_j - u_i) - (G_i + G_j) r_ij / 2,                                            (Eq. SD3)

which vanishes for any velocity field up to quadratic on the lattice (the trapezoidal rule), so
it leaves smooth flows alone, through the energy E = (kappa/2) sum_pairs c_ij |delta_ij|^2 with
Eq. 18's pair coefficients c_ij (numerics.pair_viscosity). Its force -dE/du is symmetric
positive semidefinite like the stress part; for a mode with G u = 0 it is exactly kappa times
Eq. 18's force, so kappa = 1 (numerics.hourglass_coefficient) gives those modes the damping the
paper's Laplacian gives them. Wall pairs are left out of it: a wall breaks the symmetry that
hides a mode, and its grip is in G_i (s_i below).

Data per step (positions and viscosities fixed during the step), over the compact list of fluid
pairs with W_ij > 0: pair_vector h_ij = r_ij W_ij / r_ij^2 (P, 2), 1/m; pair_offset r_ij (P, 2),
m; pair_coefficient kappa c_ij (P,), Pa s / m^2; per particle the metric B_i (N, 3: xx, yy, xy),
dimensionless, and the self coefficients s_i (N, 2, 2), 1/m,
s_i,a = -B_i (sum_j fluid h_ij + sum_j boundary f_a,ij h_ij), so that the row a of G_i v is
sum_j v_j,a B_i h_ij + v_i,a s_i,a. Tensors of shape (N, 4) are stored xx, xy, yx, yy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .boundaries import wall_factors
from .kernel import pair_dx, weight
from .neighbours import compact_pairs
from .operators import MOMENT_DETERMINANT_FLOOR, pair_mean_viscosity


@dataclass
class StressGeometry:
    """The per-step arrays of Eqs. SD1-SD3 (see the module docstring for shapes and units)."""

    offsets: np.ndarray  # (N + 1,) CSR of the fluid pairs with W > 0
    neighbours: np.ndarray  # (P,)
    pair_vector: np.ndarray  # (P, 2) h_ij, 1/m
    pair_offset: np.ndarray  # (P, 2) r_ij, m
    pair_coefficient: np.ndarray  # (P,) kappa c_ij, Pa s / m^2
    metric: np.ndarray  # (N, 3) B_i
    self_coefficient: np.ndarray  # (N, 2, 2) s_i,a,b, 1/m

    def as_tuple(self) -> tuple:
        """The arrays in the order the jitted kernels take them."""
        return (self.offsets, self.neighbours, self.pair_vector, self.pair_offset, self.pair_coefficient,
                self.metric, self.self_coefficient)


@njit(parallel=True, cache=True)
def _fluid_weights(position, is_fluid, offsets, neighbours, re, start, stop, out, period=0.0):
    """W_ij along the list for fluid neighbours j, 0 for boundary ones (out: (offsets[-1],))."""
    for i in prange(start, stop):
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            w = 0.0
            if is_fluid[j]:
                dx = pair_dx(position, i, j, period)
                dy = position[j, 1] - position[i, 1]
                w = weight(math.sqrt(dx * dx + dy * dy), re)
            out[k] = w


@njit(parallel=True, cache=True)
def _geometry(position, viscosity, is_fluid, wall_frame, stick, beta_max, offsets, neighbours, compact_offsets,
              compact_neighbours, re, n0, dimension, start, stop, corrected, hourglass_scale, arithmetic,
              pair_vector, pair_offset, pair_coefficient, metric, self_coefficient, period=0.0):
    """Fill the StressGeometry arrays for rows [start, stop). hourglass_scale = kappa 4d/(lambda n0)."""
    lattice = n0 / dimension
    for i in prange(start, stop):
        mxx = 0.0  # M = sum r r^T W / r^2 over every neighbour (as operators.strain_rate)
        mxy = 0.0
        myy = 0.0
        hx = 0.0  # sum over fluid j of h_ij
        hy = 0.0
        wxx = 0.0  # sum over boundary j of f_a h_ij: w_ab, velocity component a, direction b
        wxy = 0.0
        wyx = 0.0
        wyy = 0.0
        slot = compact_offsets[i]  # the compact list holds the fluid pairs with W > 0, in list order
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            w = weight(math.sqrt(r2), re)
            if w <= 0.0:
                continue
            f = w / r2
            mxx += dx * dx * f
            mxy += dx * dy * f
            myy += dy * dy * f
            if is_fluid[j]:
                hx += dx * f
                hy += dy * f
                pair_vector[slot, 0] = dx * f
                pair_vector[slot, 1] = dy * f
                pair_offset[slot, 0] = dx
                pair_offset[slot, 1] = dy
                pair_coefficient[slot] = hourglass_scale * 0.5 * pair_mean_viscosity(viscosity[i], viscosity[j],
                                                                                     arithmetic) * w
                slot += 1
            else:
                fx, fy = wall_factors(position, i, j, wall_frame, stick, beta_max)
                wxx += fx * dx * f
                wxy += fx * dy * f
                wyx += fy * dx * f
                wyy += fy * dy * f
        determinant = mxx * myy - mxy * mxy
        if corrected and determinant > MOMENT_DETERMINANT_FLOOR * lattice * lattice:
            bxx = myy / determinant
            byy = mxx / determinant
            bxy = -mxy / determinant
        else:
            bxx = 1.0 / lattice
            byy = 1.0 / lattice
            bxy = 0.0
        metric[i, 0] = bxx
        metric[i, 1] = byy
        metric[i, 2] = bxy
        ax = -(hx + wxx)  # component x: -(sum h + sum f_x h)
        ay = -(hy + wxy)
        self_coefficient[i, 0, 0] = bxx * ax + bxy * ay
        self_coefficient[i, 0, 1] = bxy * ax + byy * ay
        ax = -(hx + wyx)  # component y
        ay = -(hy + wyy)
        self_coefficient[i, 1, 0] = bxx * ax + bxy * ay
        self_coefficient[i, 1, 1] = bxy * ax + byy * ay


def geometry(position, viscosity, is_fluid, wall_frame, stick, beta_max: float, offsets, neighbours, re: float,
             n0: float, laplacian_lambda: float, dimension: int, start: int, corrected: bool,
             hourglass_coefficient: float = 1.0, pair_viscosity: str = "arithmetic",
             period: float = 0.0) -> StressGeometry:
    """The arrays of Eqs. SD1-SD3 for the fluid rows [start, N) at the current positions and
    viscosities (N,) Pa s. stick: (N, 2) Coulomb wall factors (``wcmps.boundaries.coulomb_stick``);
    hourglass_coefficient: kappa of Eq. SD3; pair_viscosity: the mean of its c_ij (Eq. 18)."""
    n = position.shape[0]
    weights = np.zeros(neighbours.shape[0])
    _fluid_weights(position, is_fluid, offsets, neighbours, re, start, n, weights, period)
    compact_offsets, compact_neighbours, _ = compact_pairs(weights, offsets, neighbours, start)
    pairs = compact_neighbours.shape[0]
    shape = StressGeometry(compact_offsets, compact_neighbours, np.zeros((pairs, 2)), np.zeros((pairs, 2)),
                           np.zeros(pairs), np.zeros((n, 3)), np.zeros((n, 2, 2)))
    hourglass_scale = hourglass_coefficient * 4.0 * dimension / (laplacian_lambda * n0)
    _geometry(position, np.ascontiguousarray(viscosity, dtype=np.float64), is_fluid, wall_frame, stick, beta_max,
              offsets, neighbours, compact_offsets, compact_neighbours, re, n0, dimension, start, n, corrected,
              hourglass_scale, pair_viscosity == "arithmetic", shape.pair_vector, shape.pair_offset,
              shape.pair_coefficient, shape.metric, shape.self_coefficient, period)
    return shape


@njit(parallel=True, cache=True)
def velocity_gradient(vector, shape, start, stop, gradient):
    """G_i v of Eq. 15 (N, 4: d v_x/dx, d v_x/dy, d v_y/dx, d v_y/dy), 1/s for v in m/s."""
    offsets, neighbours, pair_vector, _, _, metric, self_coefficient = shape
    for i in prange(start, stop):
        a_xx = 0.0  # A = sum_j v_j h_ij^T: component, direction
        a_xy = 0.0
        a_yx = 0.0
        a_yy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            hx = pair_vector[k, 0]
            hy = pair_vector[k, 1]
            a_xx += vector[j, 0] * hx
            a_xy += vector[j, 0] * hy
            a_yx += vector[j, 1] * hx
            a_yy += vector[j, 1] * hy
        bxx = metric[i, 0]
        byy = metric[i, 1]
        bxy = metric[i, 2]
        gradient[i, 0] = a_xx * bxx + a_xy * bxy + vector[i, 0] * self_coefficient[i, 0, 0]
        gradient[i, 1] = a_xx * bxy + a_xy * byy + vector[i, 0] * self_coefficient[i, 0, 1]
        gradient[i, 2] = a_yx * bxx + a_yy * bxy + vector[i, 1] * self_coefficient[i, 1, 0]
        gradient[i, 3] = a_yx * bxy + a_yy * byy + vector[i, 1] * self_coefficient[i, 1, 1]


@njit(parallel=True, cache=True)
def _stress_and_hourglass(vector, viscosity, gradient, shape, start, stop, tensor, flux, direct):
    """Per particle: tensor (N, 4) = sigma_i (Eq. SD1) + Q_i, Q_i = -(1/2) sum_j kappa c_ij delta_ij r_ij^T
    (Eq. SD3's dE/dG_i), flux (N, 4) = tensor_i B_i, and direct (N, 2) = -sum_j kappa c_ij delta_ij
    (dE/du_i at fixed G)."""
    offsets, neighbours, _, pair_offset, pair_coefficient, metric, _ = shape
    for i in prange(start, stop):
        qxx = 0.0
        qxy = 0.0
        qyx = 0.0
        qyy = 0.0
        dx_sum = 0.0
        dy_sum = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            c = pair_coefficient[k]
            if c == 0.0:
                continue
            rx = pair_offset[k, 0]
            ry = pair_offset[k, 1]
            mismatch_x = vector[j, 0] - vector[i, 0] - 0.5 * ((gradient[i, 0] + gradient[j, 0]) * rx
                                                              + (gradient[i, 1] + gradient[j, 1]) * ry)
            mismatch_y = vector[j, 1] - vector[i, 1] - 0.5 * ((gradient[i, 2] + gradient[j, 2]) * rx
                                                              + (gradient[i, 3] + gradient[j, 3]) * ry)
            dx_sum -= c * mismatch_x
            dy_sum -= c * mismatch_y
            qxx -= 0.5 * c * mismatch_x * rx
            qxy -= 0.5 * c * mismatch_x * ry
            qyx -= 0.5 * c * mismatch_y * rx
            qyy -= 0.5 * c * mismatch_y * ry
        twice_mu = 2.0 * viscosity[i]
        deviator = 0.5 * twice_mu * (gradient[i, 0] - gradient[i, 3])  # 2 mu (G_xx - G_yy) / 2
        shear = 0.5 * twice_mu * (gradient[i, 1] + gradient[i, 2])
        txx = deviator + qxx
        txy = shear + qxy
        tyx = shear + qyx
        tyy = -deviator + qyy
        tensor[i, 0] = txx
        tensor[i, 1] = txy
        tensor[i, 2] = tyx
        tensor[i, 3] = tyy
        bxx = metric[i, 0]
        byy = metric[i, 1]
        bxy = metric[i, 2]
        flux[i, 0] = txx * bxx + txy * bxy
        flux[i, 1] = txx * bxy + txy * byy
        flux[i, 2] = tyx * bxx + tyy * bxy
        flux[i, 3] = tyx * bxy + tyy * byy
        direct[i, 0] = dx_sum
        direct[i, 1] = dy_sum


@njit(parallel=True, cache=True)
def _transpose_gradient(tensor, flux, direct, shape, start, stop, out):
    """out (N, 2) = (G^T tensor)_i + direct_i, (G^T T)_i = -sum_j T_j B_j h_ij + sum_b T_i,ab s_i,a,b."""
    offsets, neighbours, pair_vector, _, _, _, self_coefficient = shape
    for i in prange(start, stop):
        sx = 0.0
        sy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            hx = pair_vector[k, 0]
            hy = pair_vector[k, 1]
            sx += flux[j, 0] * hx + flux[j, 1] * hy
            sy += flux[j, 2] * hx + flux[j, 3] * hy
        out[i, 0] = (-sx + tensor[i, 0] * self_coefficient[i, 0, 0] + tensor[i, 1] * self_coefficient[i, 0, 1]
                     + direct[i, 0])
        out[i, 1] = (-sy + tensor[i, 2] * self_coefficient[i, 1, 0] + tensor[i, 3] * self_coefficient[i, 1, 1]
                     + direct[i, 1])


@njit(cache=True)
def apply_operator(vector, viscosity, shape, work, start, stop, out):
    """out (N, 2) = K v, K = G^T 2 mu dev sym G + the hourglass term of Eq. SD3: minus the viscous
    force (N/m^3) for a velocity v (m/s). work: (gradient (N, 4), tensor (N, 4), flux (N, 4),
    direct (N, 2)) scratch arrays."""
    gradient, tensor, flux, direct = work
    velocity_gradient(vector, shape, start, stop, gradient)
    _stress_and_hourglass(vector, viscosity, gradient, shape, start, stop, tensor, flux, direct)
    _transpose_gradient(tensor, flux, direct, shape, start, stop, out)


def scratch(n: int) -> tuple:
    """The work arrays of ``apply_operator`` for n particles."""
    return np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 2))


@njit(parallel=True, cache=True)
def operator_diagonal(viscosity, shape, start, stop, out):
    """An estimate of K's diagonal (N, 2), Pa s / m^2, for the Jacobi preconditioner: the stress
    part exactly, mu_i |s_i,a|^2 + sum_j mu_j |B_j h_ij|^2 (2 mu |dev sym(e_a g^T)|^2 = mu |g|^2
    in 2-D), plus the hourglass term's direct part sum_j kappa c_ij (its exact value also has
    the terms through G, which a preconditioner can do without)."""
    offsets, neighbours, pair_vector, _, pair_coefficient, metric, self_coefficient = shape
    for i in prange(start, stop):
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            hx = pair_vector[k, 0]
            hy = pair_vector[k, 1]
            gx = metric[j, 0] * hx + metric[j, 2] * hy
            gy = metric[j, 2] * hx + metric[j, 1] * hy
            total += viscosity[j] * (gx * gx + gy * gy) + pair_coefficient[k]
        for a in range(2):
            s0 = self_coefficient[i, a, 0]
            s1 = self_coefficient[i, a, 1]
            out[i, a] = total + viscosity[i] * (s0 * s0 + s1 * s1)


def force(velocity: np.ndarray, viscosity: np.ndarray, shape: StressGeometry, start: int) -> np.ndarray:
    """The viscous force -K u (N, 2), N/m^3, for velocity (N, 2) m/s and viscosity (N,) Pa s (the
    one the geometry's hourglass coefficients were built with); rows below start are 0."""
    n = velocity.shape[0]
    out = np.zeros((n, 2))
    apply_operator(np.ascontiguousarray(velocity, dtype=np.float64), np.ascontiguousarray(viscosity, dtype=np.float64),
                   shape.as_tuple(), scratch(n), start, n, out)
    return -out
