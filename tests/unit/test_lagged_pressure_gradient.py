"""numerics.pressure_splitting = "incremental_lagged" (``wcmps.solver.predictor_pressure_gradient``):
the predictor takes the last corrector's grad p^{n+1}. What must hold for that to be the same
scheme: the kept gradient is exactly the one the corrector computed, it is reused (not
recomputed) by the next step, and it keeps its rows in step with the particles when the
orifice removes some (a row mismatch would push one grain with another's pressure gradient)."""
import dataclasses

import numpy as np
import pytest

from wcmps import geometry, scene as scene_module, solver

SILO = "validation/cases/silo/scene.toml"


@pytest.fixture(scope="module")
def silo():
    """The shipped silo at l0 = 10 mm (a few hundred particles), orifice open, a few steps run."""
    scene = scene_module.load(SILO).with_overrides({"numerics.l0": 0.01, "settling": None,
                                                    "numerics.pressure_splitting": "incremental_lagged"})
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    solver.open_orifice(state)
    solver.initialise(state, c)
    for _ in range(3):
        solver.step(state, c)
    return state, c


def test_the_lagged_variant_is_the_incremental_splitting_with_the_gradient_kept(silo):
    _, c = silo
    assert c.incremental_pressure and c.lagged_pressure_gradient
    default = solver.Constants.from_scene(scene_module.load(SILO))
    assert default.incremental_pressure and not default.lagged_pressure_gradient


def test_the_kept_gradient_is_reused_by_the_next_predictor(silo):
    state, c = silo
    kept = state.pressure_gradient
    assert kept is not None and kept.shape == (state.particles.count, 2)
    assert solver.predictor_pressure_gradient(state, c, state.neighbour_list) is kept


def test_the_recomputing_variant_keeps_nothing_and_evaluates_grad_p_now(silo):
    state, c = silo
    recompute = dataclasses.replace(c, lagged_pressure_gradient=False)
    grad = solver.predictor_pressure_gradient(state, recompute, state.neighbour_list)
    expected = np.zeros_like(grad)
    solver.pressure_gradient(state.particles, c, state.neighbour_list, expected)
    np.testing.assert_array_equal(grad, expected)


def test_a_removal_drops_the_removed_rows_of_the_kept_gradient(silo):
    state, c = silo
    p = state.particles
    marked = np.zeros((p.count, 2))
    marked[:, 0] = p.id  # each row carries its particle's id
    state.pressure_gradient = marked
    lowest = p.first_fluid + np.argsort(p.position[p.first_fluid:, 1])[:3]
    out_x = 0.5 * (c.orifice_gap[1] + c.orifice_gap[2])
    p.position[lowest] = (out_x, -2.0 * c.orifice.removal_distance - 0.05)  # below the orifice
    assert solver.remove_outflow(state, c) == 3
    np.testing.assert_array_equal(state.pressure_gradient[:, 0], state.particles.id)
