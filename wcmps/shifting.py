"""Particle shifting: keep the particles near a uniform arrangement in long shear flows.

Why. The MPS operators (METHOD.md section 3) are consistent on the lattice the particles start
on; a sustained shear flow scrambles it, and then they are not. Measured on the periodic mu(I)
layer on a 25 deg incline (validation/bagnold.py, l0 = 2 mm, 20 layers): the mean distance to the
nearest neighbour falls from 0.99 l0 to 0.80-0.87 l0 after a shear strain of order 100, pairs
close to 0.24 l0, the layer dilates, and the flow that was converging to Bagnold's profile
stops dead within 0.5 s and creeps at the viscosity cap, on a slope 5 deg steeper than its
friction angle (with Eq. 15's strain rate and with the corrected one alike).

What. Fickian shifting (Lind, Xu, Stansby & Rogers 2012, J. Comput. Phys. 231:1499; the
velocity-scaled coefficient of Skillen, Lind, Stansby & Rogers 2013, CMAME 265:163): after each
step every fluid particle moves by

    delta r_i = -D_i grad C_i,   C_i = n_i / n0,   grad C_i = (1/n0) sum_j grad_i W(r_ij),
    D_i = A l0 |u_i| dt,

down the gradient of its own number density (away from where particles crowd), with
grad_i W(r_ij) = 3 (1 - r/re)^2 / re * r_ij / r for Eq. 4's kernel (r_ij = r_j - r_i; wall and
ghost particles count as neighbours, so a wall repels as the bulk does). A shift is capped at
``MAX_SHIFT`` l0 per step. Particles of the free-surface layer (n_i <= beta n0, where Eq. 19
sets p = 0) are not shifted: there grad C is the missing half of the neighbourhood, and shifting
down it would spray the surface outwards (Lind et al. shift them along the surface only; we
leave them, a stated simplification). The velocity is not re-interpolated to the new position:
the shift is a fraction of the step's own displacement (|delta r| <= A l0 |grad C| |u| dt, and
l0 |grad C| is 0.1-0.3 in a disordered bulk), so the momentum it carries across a shear layer
is that fraction of one step's advection.

A numerical regularisation of the particle arrangement, not physics: it is a scene option
(numerics.particle_shifting), off unless a scene asks for it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .kernel import pair_dx

MAX_SHIFT = 0.1  # largest shift per step, in l0 (a tenth of a spacing: the lattice is never torn)


@njit(parallel=True, cache=True)
def concentration_gradient(position, offsets, neighbours, re, n0, start, stop, out, period=0.0):
    """grad C_i = (1/n0) sum_j 3 (1 - r_ij/re)^2 / re * r_ij / r_ij (1/m), the gradient of
    n_i / n0 with respect to r_i (Eq. 4's kernel). out: (N, 2), rows start <= i < stop."""
    for i in prange(start, stop):
        gx = 0.0
        gy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r = math.sqrt(dx * dx + dy * dy)
            if 0.0 < r < re:
                s = 1.0 - r / re
                f = 3.0 * s * s / (re * r)
                gx += f * dx
                gy += f * dy
        out[i, 0] = gx / n0
        out[i, 1] = gy / n0


@njit(parallel=True, cache=True)
def shift(position, velocity, number_density, gradient, n0, beta, coefficient, l0, dt, start, stop):
    """delta r_i = -A l0 |u_i| dt grad C_i, capped at MAX_SHIFT l0, for fluid particles outside
    the free-surface layer (n_i > beta n0). position: (N, 2), moved in place; gradient: (N, 2),
    1/m; coefficient: A (dimensionless)."""
    cap = MAX_SHIFT * l0
    for i in prange(start, stop):
        if number_density[i] <= beta * n0:
            continue
        speed = math.sqrt(velocity[i, 0] ** 2 + velocity[i, 1] ** 2)
        sx = -coefficient * l0 * speed * dt * gradient[i, 0]
        sy = -coefficient * l0 * speed * dt * gradient[i, 1]
        length = math.sqrt(sx * sx + sy * sy)
        if length > cap:
            sx *= cap / length
            sy *= cap / length
        position[i, 0] += sx
        position[i, 1] += sy


def apply(position: np.ndarray, velocity: np.ndarray, number_density: np.ndarray, offsets: np.ndarray,
          neighbours: np.ndarray, re: float, n0: float, beta: float, coefficient: float, l0: float, dt: float,
          start: int, period: float = 0.0) -> None:
    """One shifting pass over the fluid particles [start, N) (module docstring); in place."""
    stop = position.shape[0]
    gradient = np.zeros((stop, 2))
    concentration_gradient(position, offsets, neighbours, re, n0, start, stop, gradient, period)
    shift(position, velocity, number_density, gradient, n0, beta, coefficient, l0, dt, start, stop)
