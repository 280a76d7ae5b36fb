"""The extrapolated wall pressure (numerics.wall_pressure = "extrapolated",
``wcmps.eos.extrapolated_wall_pressure``) against the hydrostatic answer it must reproduce
exactly, and Eq. 9's wall pressure at an orifice's edge, which it replaces."""
import numpy as np
import pytest

from wcmps import eos, neighbours, operators
from wcmps.kernel import lattice_constants
from wcmps.particles import FLUID, WALL

L0, RE, RHO, G = 0.002, 0.0062, 950.0, -9.81
HEIGHT = 0.04  # m of material over the wall line


COLUMNS = 50


def bed_with_orifice(gap_columns=0, rows=4):
    """``rows`` wall rows (y = -l0/2, -3 l0/2, ...; 4 fill the kernel's reach of 3.1 l0, as the
    solver's wall and ghost rows do) under 20 rows of material 50 columns wide; the middle
    ``gap_columns`` wall columns removed (an orifice). Returns position (N, 2), kind (N,)."""
    xs = (np.arange(COLUMNS) + 0.5) * L0
    gap = np.zeros(COLUMNS, dtype=bool)
    if gap_columns:
        middle = COLUMNS // 2 - gap_columns // 2
        gap[middle:middle + gap_columns] = True
    walls = [(x, -(k + 0.5) * L0) for k in range(rows) for x, cut in zip(xs, gap) if not cut]
    fluid = [(x, (k + 0.5) * L0) for k in range(20) for x in xs]
    position = np.array(walls + fluid)
    kind = np.array([WALL] * len(walls) + [FLUID] * len(fluid))
    return position, kind


def hydrostatic(position, kind):
    """p = rho g (H - y) on the fluid rows, NaN on the walls (the function must overwrite them)."""
    pressure = np.where(kind == FLUID, RHO * -G * (HEIGHT - position[:, 1]), np.nan)
    return pressure


def extrapolate(position, kind, pressure):
    nl = neighbours.build(position, RE)
    out = pressure.copy()
    eos.extrapolated_wall_pressure(position, kind, nl.offsets, nl.neighbours, RE, RHO, 0.0, G, out)
    return out


def test_the_wall_gets_the_hydrostatic_pressure_at_its_own_height_exactly():
    """Each fluid term p_f + rho g (y_f - y_w) is rho g (H - y_w) for a hydrostatic p, so their
    weighted mean is exact for every wall particle within re of the material, including those
    at the orifice's edges; the second wall row (1.5 l0 deep) is reached by the first fluid
    rows through re = 3.1 l0, and gets its own depth's pressure."""
    position, kind = bed_with_orifice(gap_columns=10, rows=2)
    out = extrapolate(position, kind, hydrostatic(position, kind))
    walls = kind == WALL
    np.testing.assert_allclose(out[walls], RHO * -G * (HEIGHT - position[walls, 1]), rtol=1e-12)
    # the fluid rows are untouched
    np.testing.assert_array_equal(out[~walls], hydrostatic(position, kind)[~walls])


def test_a_wall_particle_out_of_reach_of_the_material_reads_zero_and_pressure_never_goes_negative():
    position, kind = bed_with_orifice(rows=2)
    far = np.vstack([position, [[0.03, -0.05]]])
    far_kind = np.append(kind, WALL)
    pressure = hydrostatic(far, far_kind)
    out = extrapolate(far, far_kind, pressure)
    assert out[-1] == 0.0
    # a material at zero pressure over a wall above it (upside down: the hydrostatic step is
    # negative) gives 0, not a tension
    flipped = far.copy()
    flipped[:, 1] *= -1.0
    zero = np.where(far_kind == FLUID, 0.0, np.nan)
    out = extrapolate(flipped, far_kind, zero)
    assert np.all(out[far_kind == WALL] == 0.0)


def test_eq9_reads_the_orifice_edge_wall_zero_where_the_extrapolation_keeps_the_material_pressure():
    """Why the option exists: a material compressed uniformly by 1 % in number density (Eq. 9's
    bulk pressure, 2.9 kPa) over a bed with a 10-column gap. Eq. 9 from each wall particle's own
    number density gives the last two wall columns beside the gap p = 0 (their kernels' far
    side is the empty gap) although the material three rows above them is at the bulk pressure;
    the extrapolated pressure of each is the kernel-weighted mean of the material pressure in
    front of it (g = 0 here: no hydrostatic step), computed here independently, and positive."""
    position, kind = bed_with_orifice(gap_columns=10)
    lattice = lattice_constants(L0, RE, 2)
    position = position / np.sqrt(1.01)  # a uniform compression by 1 % in number density
    nl = neighbours.build(position, RE)
    count = position.shape[0]
    density = np.zeros(count)
    operators.number_density(position, kind, nl.offsets, nl.neighbours, RE, 0, count, density)
    pressure = np.zeros(count)
    eos.tait_pressure(density, kind, lattice.n0, RHO, 15.0, 0.97, np.ones(count), pressure)
    top = np.flatnonzero((kind == WALL) & (position[:, 1] > -L0))
    top = top[np.argsort(position[top, 0])]
    last_two = top[18:20]  # the gap is columns 20-29
    fluid = np.flatnonzero(kind == FLUID)
    interior = fluid[np.argmin(np.hypot(position[fluid, 0] - position[top[10], 0], position[fluid, 1] - 0.01))]
    bulk = pressure[interior]  # the material's pressure 10 mm up, over the wall column 10 columns out
    assert bulk > 2000.0 and pressure[top[10]] == pytest.approx(bulk, rel=1e-6)
    assert np.all(pressure[last_two] == 0.0)
    out = pressure.copy()
    eos.extrapolated_wall_pressure(position, kind, nl.offsets, nl.neighbours, RE, RHO, 0.0, 0.0, out)
    for wall in last_two:
        distance = np.hypot(*(position[fluid] - position[wall]).T)
        w = np.where(distance < RE, (1.0 - distance / RE) ** 3, 0.0)
        assert out[wall] == pytest.approx((pressure[fluid] * w).sum() / w.sum(), rel=1e-12)
        assert out[wall] > 0.1 * bulk
