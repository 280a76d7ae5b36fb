"""MPS particle operators (METHOD.md section 3), one ``prange`` loop each.

Common arguments:
    position  (N, 2) float64, m
    offsets, neighbours: CSR neighbour list (see ``wcmps.neighbours``), searched with a radius
        >= re; distances are recomputed here, so a Verlet list with a skin is fine.
    re: kernel radius, m;  n0: reference number density;  dimension: d (2 here)
    start, stop: the operator is evaluated for particles start <= i < stop only (the solver
        keeps boundary particles first and fluid particles last, so "fluid" is a range)
    period: the x period of a periodic scene (m; pairs use the nearest image, ``kernel.pair_dx``),
        0 (the default) for none
Each loop writes only row i of its output, so iterations are independent.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .boundaries import no_slip_factor, wall_factors  # noqa: F401  (no_slip_factor: re-exported)
from .kernel import pair_dx, weight


@njit(inline="always", cache=True)
def pair_mean_viscosity(mu_i, mu_j, arithmetic):
    """The viscosity of a pair of fluid particles (Pa s): Eq. 18's harmonic mean 2 mu_i mu_j /
    (mu_i + mu_j), or the arithmetic (mu_i + mu_j) / 2 (numerics.pair_viscosity = "arithmetic").

    Why the arithmetic one for grains: the harmonic mean is the series average that keeps the
    stress continuous across a sharp interface between two phases. Inside one granular phase,
    mu_i = tau_y / gamma_dot_i varies from particle to particle by the noise of the strain-rate
    estimate, and the harmonic mean lets the less viscous particle of every pair set the pair's
    stress: measured on a layer flowing at 8 deg, the pairs transmitted 0.56 of mu_i gamma_dot_i
    (= tau_y), against 0.91 with each particle's own mu. The two agree for equal viscosities."""
    if arithmetic:
        return 0.5 * (mu_i + mu_j)
    total = mu_i + mu_j
    return 2.0 * mu_i * mu_j / total if total > 0.0 else 0.0


@njit(parallel=True, cache=True)
def number_density(position, kind, offsets, neighbours, re, start, stop, out, period=0.0):
    """Eq. 2: n_i = sum_{j != i} W(r_ij, re). out: (N,), filled for start <= i < stop except
    ghosts (kind 2): their pressure is extrapolated from walls, so their density is never used."""
    for i in prange(start, stop):
        if kind[i] == 2:
            continue
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            total += weight(math.sqrt(dx * dx + dy * dy), re)
        out[i] = total


@njit(parallel=True, cache=True)
def gradient(position, phi, offsets, neighbours, re, n0, dimension, start, stop, out, period=0.0):
    """Eq. 5: <grad phi>_i = d/n0 sum_j (phi_j - phi_i) r_ij / |r_ij|^2 W_ij. out: (N, 2)."""
    for i in prange(start, stop):
        gx = 0.0
        gy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            w = weight(math.sqrt(r2), re)
            if w > 0.0:
                f = (phi[j] - phi[i]) * w / r2
                gx += f * dx
                gy += f * dy
        out[i, 0] = dimension / n0 * gx
        out[i, 1] = dimension / n0 * gy


# The corrected operators (strain rate, pressure gradient) fall back to Eq. 15's n0/d normalisation where the moment matrix is
# nearly singular (det below this fraction of the lattice's (n0/d)^2): a particle with a few
# neighbours on one side only, e.g. spray. A half-space (a flat free surface) has det = 1/4 of it,
# a right-angle corner 1/16, so those keep the correction.
MOMENT_DETERMINANT_FLOOR = 0.01


@njit(inline="always", cache=True)
def _pressure_pair(p_j, f, dx, dy, lowest, px, py, ex, ey):
    """Eq. 5's sums with neighbour j's pressure p_j (Pa) added, f = W_ij / r_ij^2 (1/m^2): the lowest
    pressure, sum_j p_j e_ij and sum_j e_ij, e_ij = r_ij W_ij / r_ij^2 (``pressure_gradient``)."""
    if p_j < lowest:
        lowest = p_j
    return lowest, px + p_j * f * dx, py + p_j * f * dy, ex + f * dx, ey + f * dy


@njit(inline="always", cache=True)
def _moment_pair(dx, dy, f, mxx, mxy, myy):
    """The moment matrix M = sum_j r_ij r_ij^T W_ij / r_ij^2 with the pair (dx, dy) added (m, f in 1/m^2)."""
    return mxx + dx * dx * f, mxy + dx * dy * f, myy + dy * dy * f


@njit(parallel=True, cache=True)
def pressure_gradient(position, pressure, offsets, neighbours, re, n0, dimension, start, stop, out, period=0.0,
                      corrected=False, symmetric=False):
    """Eq. 5 with the minimum-pressure variant of Koshizuka & Oka (1996):

        <grad p>_i = d/n0 sum_j (p_j - p_min,i) r_ij / |r_ij|^2 W_ij,
        p_min,i = min(p_i, min_{j: r_ij < re} p_j).

    Every pair term is then repulsive, which suppresses the tensile (clumping) instability near
    the free surface; for a symmetric neighbourhood it equals Eq. 5 exactly, because the extra
    term (p_i - p_min,i) sum_j r_ij W_ij / r_ij^2 vanishes. Evaluated in one pass over the
    neighbours as d/n0 (sum_j p_j e_ij - p_min,i sum_j e_ij), e_ij = r_ij W_ij / |r_ij|^2.
    Pa/m; out: (N, 2).

    ``corrected`` (numerics.pressure_gradient_operator = "corrected"): the normalisation d/n0 I is
    replaced by M_i^-1, M_i = sum_j r_ij r_ij^T W_ij / r_ij^2 (all neighbours, boundary included),
    the corrective matrix of Khayyer & Gotoh (2011), as the corrected strain rate does. For a
    linear pressure Eq. 5 gives (d/n0) M grad p + (p_i - p_min,i)(d/n0) sum_j e_ij: exact only
    where M = (n0/d) I (the undisturbed lattice interior), so the pressure that balances a given
    body force errs by the factor M (d/n0) (a compressed or disordered arrangement); the
    corrected form removes that factor, and is exact wherever sum_j e_ij = 0 (centrally symmetric
    neighbourhoods, e.g. any affinely deformed lattice), the p_min shift remaining on a
    disordered set. Falls back to d/n0 where det M is below MOMENT_DETERMINANT_FLOOR of the
    lattice's (particles with few neighbours on one side).

    ``symmetric`` (numerics.pressure_gradient_operator = "symmetric"; METHOD.md section 3 names
    it): p_j + p_i in place of p_j - p_min,i, d/n0 sum_j (p_j + p_i) e_ij, the MPS form of SPH's
    symmetric pressure term. It equals Eq. 5 on a centrally symmetric neighbourhood too (the
    extra term 2 p_i sum_j e_ij vanishes there), but every pair repels by p_i + p_j, not by
    p_j - p_min,i: two neighbours at the same pressure push each other apart, where under p_min
    they exert no force on each other at all. Why it exists: under p_min, particles of equal
    pressure can close up freely, and in the silo's shear zones they line up in chains 0.5-0.8 l0
    apart along the flow (validation.operator_orders, the stored 2 mm snapshot), which biases
    Eq. 15's shear rate by the arrangement's moment matrix (x 0.72 to x 1.16 at re = 3.1 l0). Its
    price: on a disordered set the extra term is a force of order p / l0 times the disorder, which
    pushes the particles back towards arrangements where sum_j e_ij = 0; it is not a consistent
    gradient. Measured at 2 mm (benchmarks/measured/session17_2026-12-22.md): it thins the
    channel's chains a little and leaves those beside the walls, and the silo drains 5 % faster.
    """
    for i in prange(start, stop):
        lowest = pressure[i]
        px = 0.0
        py = 0.0
        ex = 0.0
        ey = 0.0
        mxx = 0.0
        mxy = 0.0
        myy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            w = weight(math.sqrt(r2), re)
            if w > 0.0:
                f = w / r2
                lowest, px, py, ex, ey = _pressure_pair(pressure[j], f, dx, dy, lowest, px, py, ex, ey)
                if corrected:
                    mxx, mxy, myy = _moment_pair(dx, dy, f, mxx, mxy, myy)
        _write_gradient(out, i, pressure[i], lowest, px, py, ex, ey, mxx, mxy, myy, n0, dimension, corrected,
                        symmetric)


@njit(inline="always", cache=True)
def _write_gradient(out, i, p_i, lowest, px, py, ex, ey, mxx, mxy, myy, n0, dimension, corrected, symmetric):
    """Row i of ``pressure_gradient`` (out (N, 2), Pa/m) from its pair sums: px, py = sum_j p_j
    e_ij, ex, ey = sum_j e_ij, the moment matrix M (used if ``corrected``), the lowest p_j."""
    shift = -p_i if symmetric else lowest  # the pressure subtracted from every p_j
    gx = px - shift * ex
    gy = py - shift * ey
    lattice = n0 / dimension
    determinant = mxx * myy - mxy * mxy
    if corrected and determinant > MOMENT_DETERMINANT_FLOOR * lattice * lattice:
        out[i, 0] = (myy * gx - mxy * gy) / determinant
        out[i, 1] = (mxx * gy - mxy * gx) / determinant
    else:
        out[i, 0] = dimension / n0 * gx
        out[i, 1] = dimension / n0 * gy


@njit(parallel=True, cache=True)
def divergence(position, vector, offsets, neighbours, re, n0, dimension, start, stop, out, period=0.0):
    """Eq. 6: <div u>_i = d/n0 sum_j (u_j - u_i).r_ij / |r_ij|^2 W_ij. vector: (N, 2); out: (N,)."""
    for i in prange(start, stop):
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            w = weight(math.sqrt(r2), re)
            if w > 0.0:
                total += ((vector[j, 0] - vector[i, 0]) * dx + (vector[j, 1] - vector[i, 1]) * dy) * w / r2
        out[i] = dimension / n0 * total


@njit(parallel=True, cache=True)
def laplacian(position, phi, offsets, neighbours, re, n0, laplacian_lambda, dimension, start, stop, out, period=0.0):
    """Eq. 7: <lap phi>_i = 2d/(lambda n0) sum_j (phi_j - phi_i) W_ij, lambda from Eq. 8. out: (N,)."""
    scale = 2.0 * dimension / (laplacian_lambda * n0)
    for i in prange(start, stop):
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            total += (phi[j] - phi[i]) * weight(math.sqrt(dx * dx + dy * dy), re)
        out[i] = scale * total


@njit(parallel=True, cache=True)
def strain_rate(position, velocity, is_fluid, wall_frame, stick, beta_max, offsets, neighbours, re, n0, dimension,
                start, stop, tensor, magnitude, period=0.0, corrected=False):
    """Eq. 15 strain-rate tensor and its magnitude ||E|| = sqrt(E:E/2) (Eq. 11).

    tensor: (N, 3) with columns E_xx, E_yy, E_xy (1/s); magnitude: (N,) (1/s).
    The velocity differences u_j - u_i are used (the paper prints u_j); for a boundary
    neighbour j the difference is -(f_x u_i,x, f_y u_i,y) under j's wall condition
    (``wcmps.boundaries.wall_factors``; stick (N, 2) the Coulomb factors).

    The velocity gradient is G = A B with A_ab = sum_j (u_j - u_i)_a r_ij,b W_ij / r_ij^2 and
    B = (d/n0) I (Eq. 15), or, ``corrected``, B = M^-1 with M = sum_j r_ij r_ij^T W_ij / r_ij^2
    (boundary neighbours included): then G is exact for any linear velocity field on any
    particle set (first-order consistent), where Eq. 15 is exact only where M = (n0/d) I, i.e.
    on the undisturbed lattice, and on a disordered set errs by a factor of order one (measured
    in a sheared layer: below). E = (G + G^T) / 2.
    """
    for i in prange(start, stop):
        gxx = 0.0  # A: sum (u_j - u_i)_a r_b W / r^2, velocity component a, direction b
        gxy = 0.0
        gyx = 0.0
        gyy = 0.0
        mxx = 0.0  # M: sum r_a r_b W / r^2
        mxy = 0.0
        myy = 0.0
        shear = 0.0  # gxy + gyx, summed pairwise as Eq. 15 is (the mps branch keeps its round-off)
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            w = weight(math.sqrt(r2), re)
            if w > 0.0:
                du, dv = _velocity_difference(position, velocity, is_fluid, wall_frame, stick, beta_max, i, j)
                f = w / r2
                gxx += du * dx * f
                gyy += dv * dy * f
                if corrected:  # the full gradient and the moment matrix, only where they are used
                    gxy += du * dy * f
                    gyx += dv * dx * f
                    mxx, mxy, myy = _moment_pair(dx, dy, f, mxx, mxy, myy)
                else:
                    shear += (du * dy + dv * dx) * f
        _write_strain(tensor, magnitude, i, gxx, gyy, gxy, gyx, shear, mxx, mxy, myy, n0, dimension, corrected)


@njit(inline="always", cache=True)
def _velocity_difference(position, velocity, is_fluid, wall_frame, stick, beta_max, i, j):
    """u_j - u_i (m/s) of Eq. 15's pair (i, j); for a boundary neighbour j, -(f_x u_i,x, f_y u_i,y)
    under j's wall condition (``wcmps.boundaries.wall_factors``)."""
    if is_fluid[j]:
        return velocity[j, 0] - velocity[i, 0], velocity[j, 1] - velocity[i, 1]
    fx, fy = wall_factors(position, i, j, wall_frame, stick, beta_max)
    return -fx * velocity[i, 0], -fy * velocity[i, 1]


@njit(inline="always", cache=True)
def _write_strain(tensor, magnitude, i, gxx, gyy, gxy, gyx, shear, mxx, mxy, myy, n0, dimension, corrected):
    """Row i of ``strain_rate`` (tensor (N, 3), magnitude (N,), 1/s) from its pair sums: A's
    gxx, gyy (and gxy, gyx if ``corrected``), shear = sum of (du dy + dv dx) W / r^2 (Eq. 15's
    pairwise sum), the moment matrix M."""
    lattice = n0 / dimension
    determinant = mxx * myy - mxy * mxy
    if corrected and determinant > MOMENT_DETERMINANT_FLOOR * lattice * lattice:
        # G = A M^-1, M^-1 = [[myy, -mxy], [-mxy, mxx]] / det
        exx = (gxx * myy - gxy * mxy) / determinant
        dudy = (gxy * mxx - gxx * mxy) / determinant
        dvdx = (gyx * myy - gyy * mxy) / determinant
        eyy = (gyy * mxx - gyx * mxy) / determinant
        exy = 0.5 * (dudy + dvdx)
    else:
        exx = gxx * (dimension / n0)
        eyy = gyy * (dimension / n0)
        exy = shear * (0.5 * dimension / n0)
    tensor[i, 0] = exx
    tensor[i, 1] = eyy
    tensor[i, 2] = exy
    magnitude[i] = math.sqrt(0.5 * (exx * exx + eyy * eyy + 2.0 * exy * exy))


@njit(parallel=True, cache=True)
def strain_rate_and_pressure_sums(position, velocity, pressure, is_fluid, wall_frame, stick, beta_max, offsets,
                                  neighbours, re, n0, dimension, start, stop, tensor, magnitude, mech, gradient,
                                  period=0.0, corrected_strain=False, corrected_gradient=False, symmetric=False):
    """``strain_rate`` (Eq. 15 into tensor (N, 3), magnitude (N,)), ``mech_pressure`` (Eq. 16
    into mech (N,), Pa) and ``pressure_gradient`` (Eq. 5 into gradient (N, 2), Pa/m) in one pass
    over the pairs, bitwise the three kernels' results (the same terms summed in the same order:
    tests/unit/test_operator_list.py).

    Why: at the start of a step the three read the same positions, list and radius, and each
    pass spends most of its time on what they share, the neighbour's position, the distance
    and W. Measured on a 2 mm silo state (12,000 particles, 36 pairs per row): 6.2 -> 3.2 ms on
    one thread, 3.1 -> 1.6 ms on two."""
    with_moments = corrected_strain or corrected_gradient
    for i in prange(start, stop):
        gxx = 0.0
        gxy = 0.0
        gyx = 0.0
        gyy = 0.0
        shear = 0.0
        mxx = 0.0
        mxy = 0.0
        myy = 0.0
        lowest = pressure[i]
        px = 0.0
        py = 0.0
        ex = 0.0
        ey = 0.0
        weighted = 0.0
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            w = weight(math.sqrt(r2), re)
            if w > 0.0:  # (Eq. 16's sums skip W = 0 too: adding 0 leaves them as they are)
                du, dv = _velocity_difference(position, velocity, is_fluid, wall_frame, stick, beta_max, i, j)
                f = w / r2
                gxx += du * dx * f
                gyy += dv * dy * f
                if corrected_strain:
                    gxy += du * dy * f
                    gyx += dv * dx * f
                else:
                    shear += (du * dy + dv * dx) * f
                if with_moments:
                    mxx, mxy, myy = _moment_pair(dx, dy, f, mxx, mxy, myy)
                lowest, px, py, ex, ey = _pressure_pair(pressure[j], f, dx, dy, lowest, px, py, ex, ey)
                weighted += pressure[j] * w
                total += w
        _write_strain(tensor, magnitude, i, gxx, gyy, gxy, gyx, shear, mxx, mxy, myy, n0, dimension,
                      corrected_strain)
        _write_gradient(gradient, i, pressure[i], lowest, px, py, ex, ey, mxx, mxy, myy, n0, dimension,
                        corrected_gradient, symmetric)
        mech[i] = max(weighted / total if total > 0.0 else pressure[i], 0.0)


@njit(parallel=True, cache=True)
def _kernel_average(position, values, kind, fluid_only, lowest, offsets, neighbours, re, start, stop, out, period):
    """out[i] = max(sum_j v_j W_ij / sum_j W_ij, lowest) over the neighbours j of i (only the
    fluid ones if ``fluid_only``; ``kind`` is read only then); a particle without such
    neighbours keeps v_i. The one weighting loop of ``mech_pressure`` and ``fluid_average``."""
    for i in prange(start, stop):
        weighted = 0.0
        total = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            if fluid_only and kind[j] != 0:
                continue
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            w = weight(math.sqrt(dx * dx + dy * dy), re)
            weighted += values[j] * w
            total += w
        value = weighted / total if total > 0.0 else values[i]
        out[i] = max(value, lowest)


_NO_KINDS = np.zeros(0, dtype=np.int8)  # mech_pressure averages over every neighbour: no kind is read


def mech_pressure(position, pressure, offsets, neighbours, re, start, stop, out, period=0.0):
    """Eq. 16 smoothed mechanical pressure p_mech,i = sum_j p_j W_ij / sum_j W_ij, clipped at 0
    (tension gives no yield strength). Pa; out: (N,). A particle without neighbours keeps p_i."""
    _kernel_average(position, pressure, _NO_KINDS, False, 0.0, offsets, neighbours, re, start, stop, out, period)


def fluid_average(position, values, kind, offsets, neighbours, re, start, stop, out, period=0.0):
    """sum_j v_j W_ij / sum_j W_ij over the fluid neighbours j of each fluid particle i (the
    weighting of Eq. 16, without boundary particles, whose field values are not the material's).
    A particle without fluid neighbours keeps v_i. values, out: (N,), rows start <= i < stop."""
    _kernel_average(position, values, kind, True, -math.inf, offsets, neighbours, re, start, stop, out, period)


@njit(parallel=True, cache=True)
def free_surface_layer(position, number_density, packing, kind, n0, beta, offsets, neighbours, re, start, stop, out,
                       period=0.0):
    """out[i] = True for a fluid particle of the free-surface layer: itself or a fluid neighbour
    within re on the free surface of Eq. 19 (n_j <= beta packing_j n0, where p_j = 0). There the
    kernel is truncated, n_i falls below its packing's n0 for want of neighbours, and p_mech is
    not the confining pressure of the grains. position: (N, 2) m; number_density, packing, kind:
    (N,); out: (N,) bool, rows start <= i < stop."""
    for i in prange(start, stop):
        near = number_density[i] <= beta * packing[i] * n0
        k = offsets[i]
        while not near and k < offsets[i + 1]:
            j = neighbours[k]
            k += 1
            if kind[j] != 0 or number_density[j] > beta * packing[j] * n0:
                continue
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            near = dx * dx + dy * dy < re * re
        out[i] = near


@njit(parallel=True, cache=True)
def viscous_force(position, velocity, viscosity, is_fluid, wall_frame, stick, beta_max, offsets, neighbours, re, n0,
                  laplacian_lambda, dimension, start, stop, arithmetic, out, period=0.0):
    """Eqs. 17-18: <div tau>_i = 4d/(lambda n0) sum_j mu_i mu_j/(mu_i + mu_j) (u_j - u_i) W_ij.

    Force per volume, N/m^3; out: (N, 2). For a boundary neighbour j (no slip) the pair
    viscosity is mu_i, i.e. mu_j = mu_i: the wall takes the viscosity of the material sliding on
    it, since it has no rheology of its own; and the velocity difference is
    -(f_x u_i,x, f_y u_i,y) under j's wall condition (``wcmps.boundaries.wall_factors``: Morris
    et al. 1997 extrapolation, tangential part by the condition; stick (N, 2) the Coulomb factors).
    arithmetic: the pair viscosity is (mu_i + mu_j) / 2 instead of Eq. 18's harmonic
    2 mu_i mu_j / (mu_i + mu_j) (numerics.pair_viscosity; why: ``pair_mean_viscosity``).
    """
    scale = 4.0 * dimension / (laplacian_lambda * n0)
    for i in prange(start, stop):
        fx = 0.0
        fy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            w = weight(math.sqrt(dx * dx + dy * dy), re)
            if w > 0.0:
                ax, ay = _viscous_pair(position, velocity, viscosity, is_fluid, wall_frame, stick, beta_max, i, j, w,
                                       arithmetic)
                fx += ax
                fy += ay
        out[i, 0] = scale * fx
        out[i, 1] = scale * fy


@njit(inline="always", cache=True)
def _viscous_pair(position, velocity, viscosity, is_fluid, wall_frame, stick, beta_max, i, j, w, arithmetic):
    """The pair term of Eq. 18 before its factor 4d/(lambda n0): mu_ij W_ij (u_j - u_i) / 2, with
    mu_ij = mu_i and u_j - u_i = -(f_x u_i,x, f_y u_i,y) for a boundary neighbour j (see
    ``viscous_force``). Pa s / m^2 * m/s."""
    if is_fluid[j]:
        pair = 0.5 * pair_mean_viscosity(viscosity[i], viscosity[j], arithmetic) * w
        return pair * (velocity[j, 0] - velocity[i, 0]), pair * (velocity[j, 1] - velocity[i, 1])
    factor_x, factor_y = wall_factors(position, i, j, wall_frame, stick, beta_max)
    pair = 0.5 * viscosity[i] * w
    return -(pair * factor_x * velocity[i, 0]), -(pair * factor_y * velocity[i, 1])


@njit(parallel=True, cache=True)
def viscous_force_and_pressure_gradient(position, velocity, viscosity, pressure, is_fluid, wall_frame, stick,
                                        beta_max, offsets, neighbours, re, n0, laplacian_lambda, dimension, start,
                                        stop, arithmetic, force, gradient, period=0.0, corrected=False,
                                        symmetric=False):
    """``viscous_force`` (Eqs. 17-18 into force (N, 2), N/m^3) and ``pressure_gradient`` (Eq. 5
    into gradient (N, 2), Pa/m) in one pass over the pairs, bitwise the two kernels' results
    (tests/unit/test_operator_list.py): the explicit step's viscous term and its predictor's
    grad p^n read the same positions, list and radius (the dam break's step: 1.14-1.17x,
    benchmarks/measured/session26_2026-12-24.md, section 4).
    corrected, symmetric: the pressure gradient's forms, as ``pressure_gradient``."""
    scale = 4.0 * dimension / (laplacian_lambda * n0)
    for i in prange(start, stop):
        fx = 0.0
        fy = 0.0
        lowest = pressure[i]
        px = 0.0
        py = 0.0
        ex = 0.0
        ey = 0.0
        mxx = 0.0
        mxy = 0.0
        myy = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            w = weight(math.sqrt(r2), re)
            if w > 0.0:
                ax, ay = _viscous_pair(position, velocity, viscosity, is_fluid, wall_frame, stick, beta_max, i, j, w,
                                       arithmetic)
                fx += ax
                fy += ay
                f = w / r2
                lowest, px, py, ex, ey = _pressure_pair(pressure[j], f, dx, dy, lowest, px, py, ex, ey)
                if corrected:
                    mxx, mxy, myy = _moment_pair(dx, dy, f, mxx, mxy, myy)
        force[i, 0] = scale * fx
        force[i, 1] = scale * fy
        _write_gradient(gradient, i, pressure[i], lowest, px, py, ex, ey, mxx, mxy, myy, n0, dimension, corrected,
                        symmetric)


@njit(parallel=True, cache=True)
def deviatoric_magnitude(tensor, start, stop, magnitude):
    """||E_dev|| = sqrt(E_dev:E_dev / 2) with E_dev = E - tr(E)/2 I (2-D), from tensor (N, 3)
    (E_xx, E_yy, E_xy, 1/s) into magnitude (N,) (1/s).

    Why: yield criteria and the Herschel-Bulkley law are statements about shear (von Mises /
    Drucker-Prager use the second invariant of the *deviatoric* tensors). In an incompressible
    flow tr(E) = 0 and Eq. 11 is that invariant; in weakly compressible MPS tr(E) = div u is the
    artificial compressibility (acoustic noise, the slow compaction of a resting bed), and
    counting it as shear raises gamma_dot, lowers mu = tau_y / gamma_dot and so lowers the shear
    stress the material can hold below tau_y. Simple shear is unchanged.
    """
    for i in prange(start, stop):
        half = 0.5 * (tensor[i, 0] - tensor[i, 1])
        magnitude[i] = math.sqrt(half * half + tensor[i, 2] * tensor[i, 2])
