"""The Coulomb walls' split step (boundaries.coulomb_split_step) must compute every particle's
friction from the positions before any particle moves.

It used to move each particle inside the parallel loop while other iterations read its
position as a neighbour's: two-thread runs of the 3 mm silo then gave a different state every
time (320 steps, two hashes), and one thread gave an order-dependent update. The whole update
must equal the particles updated one at a time from the same starting arrays, exactly."""

import numpy as np

from wcmps import boundaries, geometry, scene as scene_module, solver
from wcmps.particles import FLUID


def test_split_step_is_the_same_whoever_is_updated_first():
    scene = scene_module.load("validation/cases/silo/scene.toml").with_numerics(l0=0.005)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    solver.initialise(state, c)
    for _ in range(30):  # pressures and velocities of a material settling on its walls
        solver.step(state, c)
    p = state.particles
    nl = state.neighbour_list
    is_fluid = p.kind == FLUID
    dt = 1e-3  # a large step, so that the positions move enough to change neighbours' sums

    def update(start, stop):
        position, velocity = p.position.copy(), p.velocity.copy()
        boundaries.coulomb_split_step(position, velocity, p.pressure, is_fluid, p.wall_frame, nl.offsets,
                                      nl.neighbours, c.re, c.wall_area_norm, c.rho0, dt, start, stop)
        return position, velocity

    whole_position, whole_velocity = update(p.first_fluid, p.count)
    one_position, one_velocity = p.position.copy(), p.velocity.copy()
    for i in range(p.first_fluid, p.count):
        position, velocity = update(i, i + 1)
        one_position[i], one_velocity[i] = position[i], velocity[i]
    moved = np.flatnonzero(np.any(whole_velocity != p.velocity, axis=1))
    assert moved.size > 20  # the friction really acted on many particles near the walls
    assert np.array_equal(whole_velocity, one_velocity)
    assert np.array_equal(whole_position, one_position)
