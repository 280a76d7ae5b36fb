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
