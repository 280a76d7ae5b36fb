"""The cell-linked-list neighbour search against brute force."""

import numpy as np
import pytest

from wcmps import neighbours
from tests.helpers import lattice


def brute_force_pairs(position, radius):
    d = np.linalg.norm(position[:, None, :] - position[None, :, :], axis=2)
    i, j = np.nonzero((d < radius) & ~np.eye(len(position), dtype=bool))
    return set(zip(i.tolist(), j.tolist()))


def listed_pairs(nl):
    pairs = set()
    for i in range(nl.offsets.size - 1):
        for j in nl.neighbours[nl.offsets[i]:nl.offsets[i + 1]]:
            pairs.add((i, int(j)))
    return pairs


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_particles_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    position = rng.uniform(-0.3, 0.7, size=(700, 2))
    radius = 0.05
    nl = neighbours.build(position, radius)
    assert listed_pairs(nl) == brute_force_pairs(position, radius)


def test_particles_on_cell_edges_and_at_exact_radius():
    # A lattice whose spacing divides the radius: many points sit exactly on cell faces and many
    # pairs are exactly one radius apart; such pairs must be excluded (strict r < radius).
    radius = 0.01
    position = lattice(25, 25, radius / 2)
    nl = neighbours.build(position, radius)
    expected = brute_force_pairs(position, radius)
    assert listed_pairs(nl) == expected
    assert len(expected) > 8 * 500  # the lattice really has many pairs near the radius


def test_coincident_and_isolated_particles():
    position = np.array([[0.0, 0.0], [0.0, 0.0], [10.0, 10.0]])
    nl = neighbours.build(position, 0.1)
    assert listed_pairs(nl) == {(0, 1), (1, 0)}


def test_max_displacement_ignores_the_fixed_range():
    ref = np.zeros((4, 2))
    moved = ref.copy()
    moved[0] = [5.0, 0.0]  # a boundary particle: ignored
    moved[3] = [0.3, 0.4]
    assert neighbours.max_displacement(moved, ref, 2) == pytest.approx(0.5)


def brute_force_periodic_pairs(position, radius, period):
    delta = position[None, :, :] - position[:, None, :]
    delta[..., 0] -= period * np.round(delta[..., 0] / period)
    d = np.linalg.norm(delta, axis=2)
    i, j = np.nonzero((d < radius) & ~np.eye(len(position), dtype=bool))
    return set(zip(i.tolist(), j.tolist()))


@pytest.mark.parametrize("period", [0.15, 0.1501, 0.2])
def test_periodic_search_finds_the_pairs_across_the_seam(period):
    # Points a little beyond both ends of the period too (the solver wraps x only at rebuilds).
    rng = np.random.default_rng(3)
    position = np.column_stack([rng.uniform(-0.01, period + 0.01, 600), rng.uniform(0.0, 0.2, 600)])
    radius = 0.05  # the period holds 3 or 4 cells of it
    nl = neighbours.build(position, radius, period)
    expected = brute_force_periodic_pairs(position, radius, period)
    assert listed_pairs(nl) == expected
    across = sum(1 for i, j in expected if abs(position[i, 0] - position[j, 0]) > period / 2)
    assert across > 100  # the seam really is crossed by many pairs


def test_periodic_search_refuses_a_period_shorter_than_three_cells():
    with pytest.raises(ValueError, match="fewer than 3 cells"):
        neighbours.build(np.zeros((2, 2)), 0.05, 0.14)


@pytest.mark.parametrize("seed", [0, 1])
def test_dropping_particles_leaves_the_list_a_fresh_search_of_the_rest_would_give(seed):
    """``neighbours.without`` (the orifice's removals): the pairs among the kept particles,
    renumbered in their order, against a search of the kept reference positions."""
    rng = np.random.default_rng(seed)
    position = rng.uniform(0.0, 1.0, size=(600, 2))
    radius = 0.07
    nl = neighbours.build(position, radius)
    keep = rng.uniform(size=600) > 0.2
    keep[0] = False  # the first and the last row: the renumbering's edges
    keep[-1] = False
    kept = neighbours.without(nl, keep)
    assert kept.offsets.size == keep.sum() + 1
    assert np.array_equal(kept.reference_positions, position[keep])
    assert listed_pairs(kept) == brute_force_pairs(position[keep], radius)
    assert kept.radius == radius


def test_the_one_pass_search_lists_the_pairs_in_the_order_of_the_cell_scan():
    """``build`` without a period scans contiguous runs of cell-sorted coordinates once; the list,
    order included (the operators' sums follow it), must be the two-pass ``_scan``'s."""
    rng = np.random.default_rng(4)
    position = rng.uniform(0.0, 0.3, size=(900, 2))
    radius = 0.021
    fast = neighbours.build(position, radius)
    low = position.min(axis=0)
    high = position.max(axis=0)
    cell = radius * (1.0 + 1e-9)
    cells_x, cells_y = int((high[0] - low[0]) / cell) + 1, int((high[1] - low[1]) / cell) + 1
    cell_start, order = neighbours._bucket(position, low[0], low[1], cell, cell, cells_x, cells_y, 0.0)
    offsets = np.zeros(position.shape[0] + 1, dtype=np.int64)
    neighbours._scan(position, radius, low[0], low[1], cell, cell, cells_x, cells_y, cell_start, order, offsets,
                     np.zeros(0, dtype=np.int32), True, 0.0)
    np.cumsum(offsets, out=offsets)
    listed = np.empty(offsets[-1], dtype=np.int32)
    neighbours._scan(position, radius, low[0], low[1], cell, cell, cells_x, cells_y, cell_start, order, offsets,
                     listed, False, 0.0)
    assert np.array_equal(fast.offsets, offsets)
    assert np.array_equal(fast.neighbours, listed)
