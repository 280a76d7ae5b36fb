"""Pressure from number density: Tait equation (Eq. 9), free surface (Eq. 19), ghost pressure."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernel import pair_dx, weight

TAIT_GAMMA = 7.0


@njit(parallel=True, cache=True)
def tait_pressure(number_density, kind, n0, rho0, c0, beta, packing, out):
    """Eq. 9 with Eq. 19, for fluid and wall particles (ghosts are set by ``ghost_pressure``):

        p_i = rho0 c0^2 / gamma ((n_i / n0_i)^gamma - 1)   if n_i > beta n0_i, else 0 (free surface),

    with n0_i = packing_i n0: a dilated particle (packing < 1, ``wcmps.rheology.relax_packing``)
    is at rest at a lower number density, so the equation of state holds the material at the
    packing its dilatancy law asks for. packing = 1 (every particle without dilatancy) is Eq. 9
    exactly, to the last bit (n0 * 1.0 == n0).

    The free-surface rule applies to fluid particles only: a wall particle under a thin layer has
    a low n_i because the layer is thin, and zeroing its pressure would remove the only force that
    keeps the layer out of the wall; Eq. 9 with the clip below already gives it p = 0 when n_i < n0.

    clipped at 0 from below: the material (grains, or a liquid with a free surface) carries no
    tension, and negative pressure would pull particles into clumps (tensile instability).
    number_density, kind, packing: (N,); out: (N,) Pa. rho0 kg/m^3, c0 m/s.
    """
    stiffness = rho0 * c0 * c0 / TAIT_GAMMA
    for i in prange(number_density.shape[0]):
        if kind[i] == 2:
            continue
        ratio = number_density[i] / (n0 * packing[i])
        if ratio <= beta and kind[i] == 0:
            out[i] = 0.0
        else:
            out[i] = max(stiffness * (ratio**TAIT_GAMMA - 1.0), 0.0)


@njit(parallel=True, cache=True)
def ghost_pressure(ghost_wall, out):
    """Ghost pressure extrapolated from the nearest wall particle (zero normal gradient):
    p_ghost = p_wall. ghost_wall: (N,) index of the wall particle, -1 for non-ghosts."""
    for i in prange(ghost_wall.shape[0]):
        w = ghost_wall[i]
        if w >= 0:
            out[i] = out[w]


@njit(parallel=True, cache=True)
def extrapolated_wall_pressure(position, kind, offsets, neighbours, re, rho0, gravity_x, gravity_y, out, period=0.0):
    """Wall-particle pressure from the material in front of it (numerics.wall_pressure =
    "extrapolated"; Adami, Hu & Adams 2012, J. Comput. Phys. 231:7057, Eq. 27 for a wall at rest):

        p_w = sum_f (p_f + rho0 g . (r_w - r_f)) W_wf / sum_f W_wf,   clipped at 0,

    over the fluid neighbours f of wall particle w (0 where it has none). Why: Eq. 9 reads a
    wall particle's pressure off its own number density, which is right only where the ghost
    rows behind it and the material in front fill its kernel. At the edge of an orifice the
    gap empties the kernel's far side, so the last wall columns read n < n0 and p = 0 however
    hard the grains above press on them (measured in the 2 mm silo: 0-70 Pa at the last column
    at re = 2.1 l0 and the last two at 4.0 l0, against 670-1900 Pa 3-25 mm further out), and
    the grains over them lose their support from below. The extrapolation gives them the
    pressure of the grains they carry plus the hydrostatic step to the wall point, wherever the
    gap is (in that silo it takes about 40 % off the kernel radius's effect on the rate,
    benchmarks/measured/session20_2026-12-23.md). Call after ``tait_pressure``
    (the fluid's p) and before ``ghost_pressure`` (which copies the wall's to its ghosts).
    position (N, 2) m; kind (N,); out (N,) Pa, wall rows overwritten; gravity m/s^2."""
    for i in prange(position.shape[0]):
        if kind[i] != 1:
            continue
        weight_sum = 0.0
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            if kind[j] != 0:
                continue
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            w = weight(np.sqrt(dx * dx + dy * dy), re)
            if w <= 0.0:
                continue
            # r_w - r_f = (-dx, -dy)
            total += (out[j] - rho0 * (gravity_x * dx + gravity_y * dy)) * w
            weight_sum += w
        out[i] = max(total / weight_sum, 0.0) if weight_sum > 0.0 else 0.0
