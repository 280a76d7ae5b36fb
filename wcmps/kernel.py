"""The MPS kernel (Eq. 4) and the lattice constants n0 (Eq. 2) and lambda (Eq. 8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(inline="always", cache=True)
def weight(r, re):
    """Third-order polynomial kernel, Eq. 4: W = (1 - r/re)^3 for 0 <= r < re, else 0.

    Dimensionless; r and re in m. Unlike Koshizuka's re/r - 1 it is finite at r = 0.
    """
    if r >= re:
        return 0.0
    s = 1.0 - r / re
    return s * s * s


@dataclass(frozen=True)
class LatticeConstants:
    """Constants of the initial square lattice seen by an interior particle.

    n0: reference number density (Eq. 2), dimensionless.
    laplacian_lambda: lambda of Eq. 8, m^2.
    neighbours: number of lattice points with 0 < r < re.
    """

    n0: float
    laplacian_lambda: float
    neighbours: int


def lattice_constants(l0: float, re: float, dimension: int = 2) -> LatticeConstants:
    """n0 = sum_j W(r_ij) and lambda = sum_j r_ij^2 W_ij / sum_j W_ij over the lattice points j
    around an interior point i of a square (cubic) lattice of spacing l0 (m), kernel radius re (m).
    """
    if dimension not in (2, 3):
        raise ValueError(f"dimension must be 2 or 3, got {dimension}")
    reach = int(math.ceil(re / l0)) + 1
    axis = np.arange(-reach, reach + 1) * l0
    grids = np.meshgrid(*([axis] * dimension), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids)).ravel()
    r = r[(r > 0) & (r < re)]
    w = (1.0 - r / re) ** 3
    n0 = float(w.sum())
    return LatticeConstants(n0=n0, laplacian_lambda=float((r**2 * w).sum() / n0), neighbours=int(r.size))


@njit(inline="always", cache=True)
def pair_dx(position, i, j, period):
    """x_j - x_i (m) for the pair (i, j), the nearest periodic image when ``period`` > 0.

    A scene with ``geometry.periodic`` is periodic in x with period = its width (m); 0 means no
    periodicity (then this is the plain difference). The minimum image is exact because a
    pair is only ever formed within re + skin, less than half the period (scene check)."""
    dx = position[j, 0] - position[i, 0]
    if period > 0.0:
        if dx > 0.5 * period:
            dx -= period
        elif dx < -0.5 * period:
            dx += period
    return dx
