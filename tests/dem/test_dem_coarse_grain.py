"""Coarse-graining: mass conservation, a lattice's solid fraction, walls, file round trips."""

import math

import numpy as np
import pytest

from dem_reference.coarse_grain import (Fields, Grid, axis_weights, coarse_grain,
                                        packing_fraction_in_box, read_field_series,
                                        read_fields, write_field_series, write_fields)

DIAMETER = 0.002
WIDTH = 1.5 * DIAMETER  # the default kernel width


def _random_grains(count, x_range, y_range, seed=7):
    rng = np.random.default_rng(seed)
    position = np.column_stack([rng.uniform(*x_range, count), rng.uniform(*y_range, count),
                                rng.uniform(0.0, 0.04, count)])
    velocity = rng.normal(size=(count, 3))
    mass = rng.uniform(5e-6, 8e-6, count)
    volume = mass / 1583.0
    return position, velocity, mass, volume


def test_each_grain_spreads_weights_summing_to_one():
    coordinate = np.array([0.0101, 0.0333, 0.05])
    index, weight = axis_weights(coordinate, 0.0, 0.002, 100, WIDTH, 3 * WIDTH, fold=False)
    assert weight.sum(axis=1) == pytest.approx(np.ones(3), abs=1e-14)
    assert (weight >= 0).all()
    centre = 0.0 + (index + 0.5) * 0.002
    assert (np.abs(centre - coordinate[:, None])[weight > 0] <= 3 * WIDTH).all()


def test_mass_is_conserved_to_round_off_when_kernels_are_inside():
    grid = Grid.covering((0.0, 0.15), (-0.02, 0.3), DIAMETER)
    margin = 3 * WIDTH + grid.spacing
    position, velocity, mass, volume = _random_grains(
        50_000, (margin, 0.15 - margin), (-0.02 + margin, 0.3 - margin))
    fields = coarse_grain(position, velocity, mass, volume, grid, WIDTH, depth=0.04,
                          chunk=7000)
    assert fields.total_mass == pytest.approx(mass.sum(), rel=1e-12)
    momentum = (fields.bulk_density[..., None] * fields.velocity).sum(axis=(0, 1)) \
        * grid.cell_area * 0.04
    assert momentum == pytest.approx((mass[:, None] * velocity).sum(axis=0), rel=1e-10)


def test_folding_at_the_walls_conserves_mass_for_grains_touching_them():
    grid = Grid.covering((0.0, 0.03), (0.0, 0.03), DIAMETER)
    position, velocity, mass, volume = _random_grains(5000, (0.0, 0.03), (0.012, 0.018))
    folded = coarse_grain(position, velocity, mass, volume, grid, WIDTH, 0.04, fold_x=True)
    open_edges = coarse_grain(position, velocity, mass, volume, grid, WIDTH, 0.04)
    assert folded.total_mass == pytest.approx(mass.sum(), rel=1e-12)
    assert open_edges.total_mass < 0.99 * mass.sum()  # weight past the edges is lost


def _lattice(spacing, x_range, y_range, depth):
    """Simple cubic lattice of 2 mm grains filling whole depth layers."""
    layers = round(depth / spacing)
    xs = np.arange(x_range[0] + spacing / 2, x_range[1], spacing)
    ys = np.arange(y_range[0] + spacing / 2, y_range[1], spacing)
    zs = (np.arange(layers) + 0.5) * spacing
    grid_x, grid_y, grid_z = np.meshgrid(xs, ys, zs, indexing="ij")
    position = np.column_stack([grid_x.ravel(), grid_y.ravel(), grid_z.ravel()])
    volume = np.full(position.shape[0], math.pi / 6 * DIAMETER ** 3)
    return position, volume, layers * spacing


@pytest.mark.parametrize("lattice_spacing", [0.0021, 0.0025, 0.0033])
def test_a_lattice_gives_its_solid_fraction_away_from_its_edges(lattice_spacing):
    depth_wanted = 0.02
    position, volume, depth = _lattice(lattice_spacing, (0.0, 0.08), (0.0, 0.08), depth_wanted)
    expected = math.pi / 6 * DIAMETER ** 3 / lattice_spacing ** 3
    grid = Grid.covering((-0.01, 0.09), (-0.01, 0.09), DIAMETER)
    fields = coarse_grain(position, np.zeros_like(position), volume * 1583.0, volume, grid,
                          WIDTH, depth)
    interior = (np.abs(grid.x - 0.04) < 0.02)[None, :] & (np.abs(grid.y - 0.04) < 0.02)[:, None]
    measured = fields.solid_fraction[interior]
    # Tolerance: smoothing a periodic comb of period a with a Gaussian of width w leaves a
    # ripple ~exp(-2 (pi w / a)^2) < 1e-4 for a <= 1.65 w; the truncation at 3 w and the cell
    # integration add a ripple bounded by the cut tail, 2 (1 - Phi(3)) = 0.27 % per axis.
    # So 1 % of the lattice's fraction is a safe bound that still catches a wrong volume,
    # depth or normalisation (each an error of order one).
    assert measured == pytest.approx(np.full(measured.shape, expected), rel=1e-2)
    assert fields.bulk_density[interior] == pytest.approx(1583.0 * measured, rel=1e-12)


def test_folding_keeps_a_uniform_lattice_uniform_up_to_the_walls():
    position, volume, depth = _lattice(0.0021, (0.0, 0.0315), (0.0, 0.0315), 0.0105)
    grid = Grid.covering((0.0, 0.0315), (-0.01, 0.04), 0.0021)
    fields = coarse_grain(position, np.zeros_like(position), volume, volume, grid, WIDTH,
                          depth, fold_x=True)
    expected = math.pi / 6 * DIAMETER ** 3 / 0.0021 ** 3
    rows = np.abs(grid.y - 0.0158) < 0.004
    assert fields.solid_fraction[rows] == pytest.approx(
        np.full(fields.solid_fraction[rows].shape, expected), rel=1e-2)


def test_uniform_motion_gives_that_velocity_wherever_there_is_mass():
    grid = Grid.covering((0.0, 0.03), (0.0, 0.03), DIAMETER)
    position, _, mass, volume = _random_grains(3000, (0.005, 0.025), (0.005, 0.025))
    velocity = np.tile([0.1, -0.3, 0.02], (3000, 1))
    fields = coarse_grain(position, velocity, mass, volume, grid, WIDTH, 0.04)
    filled = fields.bulk_density > 0
    assert fields.velocity[filled] == pytest.approx(np.tile([0.1, -0.3, 0.02],
                                                            (filled.sum(), 1)), rel=1e-12)
    assert (fields.velocity[~filled] == 0).all()


def test_fields_round_trip_through_vti_and_pvd(tmp_path):
    grid = Grid.covering((0.0, 0.03), (-0.01, 0.02), DIAMETER)
    position, velocity, mass, volume = _random_grains(2000, (0.0, 0.03), (0.0, 0.01))
    fields = coarse_grain(position, velocity, mass, volume, grid, WIDTH, 0.04, time=0.25)
    write_fields(tmp_path / "exact.vti", fields, dtype=np.float64)
    back = read_fields(tmp_path / "exact.vti")
    assert back.grid == grid
    assert back.time == 0.25 and back.depth == 0.04
    assert np.array_equal(back.solid_fraction, fields.solid_fraction)
    assert np.array_equal(back.velocity, fields.velocity)
    later = Fields(time=0.5, grid=grid, depth=0.04, solid_fraction=fields.solid_fraction * 0,
                   bulk_density=fields.bulk_density * 0, velocity=fields.velocity * 0)
    pvd = write_field_series([fields, later], tmp_path / "series")
    series = read_field_series(pvd)
    assert [item.time for item in series] == [0.25, 0.5]
    assert series[0].bulk_density == pytest.approx(fields.bulk_density, rel=1e-6, abs=1e-3)


def test_packing_fraction_of_a_lattice_box():
    position, volume, _ = _lattice(0.0025, (0.0, 0.05), (0.0, 0.05), 0.05)
    radius = np.full(position.shape[0], DIAMETER / 2)
    # the box holds exactly 8 x 8 x 8 lattice cells, so the count is exact
    box = ((0.01, 0.03), (0.01, 0.03), (0.01, 0.03))
    fraction, grains = packing_fraction_in_box(position, radius, box)
    assert grains == 512
    assert fraction == pytest.approx(math.pi / 6 * 0.002 ** 3 / 0.0025 ** 3, rel=1e-12)
