"""Two ways the step saves pair passes (issue 13), each of which must change nothing, to the bit:

- The operators on re walk a sub-list of the neighbour list (``State.operator_list``) when the
  number density's radius is the larger (numerics.density_radius_over_l0): its pairs within
  re + skin, in the list's order (``neighbours.within``), dropping pairs the operators would
  skip (W = 0 beyond re).
- The strain rate, p_mech and the predictor's grad p^n come from one pass
  (``operators.strain_rate_and_pressure_sums``).

Checked on the whole step of the silo scene's model (Coulomb split-step walls, the front/back
drag in the implicit solve, Xu's shift, mu(I)) with particles leaving through the orifice, so
that the removals' update of both lists is covered, and on the kernels for every operator form."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from wcmps import neighbours, operators, solver
from wcmps import scene as scene_module
from wcmps.kernel import pair_dx
from tests.helpers import lattice

SILO = Path(__file__).resolve().parents[2] / "validation" / "cases" / "silo" / "scene.toml"


def brute_rows(position, nl, radius, period=0.0):
    """Each row of nl filtered by distance in Python: what within() must return."""
    rows = []
    for i in range(position.shape[0]):
        row = nl.neighbours[nl.offsets[i]:nl.offsets[i + 1]]
        kept = [j for j in row
                if pair_dx(position, i, j, period) ** 2 + (position[j, 1] - position[i, 1]) ** 2 < radius ** 2]
        rows.append(kept)
    return rows


@pytest.mark.parametrize("period", [0.0, 0.05])
def test_within_keeps_the_pairs_inside_the_radius_in_list_order(period):
    l0 = 0.002
    position = lattice(25, 12, l0, jitter=0.3)
    if period:
        position[:, 0] %= period
    full = neighbours.build(position, 4.3 * l0, period)
    sub = neighbours.within(full, 3.4 * l0, period)
    expected = brute_rows(position, full, 3.4 * l0, period)
    assert sub.radius == 3.4 * l0 and sub.reference_positions is full.reference_positions
    assert [list(sub.neighbours[sub.offsets[i]:sub.offsets[i + 1]]) for i in range(position.shape[0])] == expected
    assert 0 < sub.offsets[-1] < full.offsets[-1]
    # the build's own sub-list is the same list
    together, inner = neighbours.build_with_sub_list(position, 4.3 * l0, 3.4 * l0, period)
    assert np.array_equal(together.offsets, full.offsets) and np.array_equal(together.neighbours, full.neighbours)
    assert np.array_equal(inner.offsets, sub.offsets) and np.array_equal(inner.neighbours, sub.neighbours)
    assert inner.radius == 3.4 * l0 and inner.reference_positions is together.reference_positions
    # the same pairs as a search at the smaller radius, as sets (a search may order them otherwise)
    direct = neighbours.build(position, 3.4 * l0, period)
    for i in range(position.shape[0]):
        assert set(sub.neighbours[sub.offsets[i]:sub.offsets[i + 1]]) == \
            set(direct.neighbours[direct.offsets[i]:direct.offsets[i + 1]])


def small_silo(removal_distance: float = 0.005):
    """The shipped silo scene at l0 = 5 mm, opened at once (no settling), with particles removed
    5 mm below the bed so that some leave within the test's steps."""
    raw = tomllib.loads(SILO.read_text())
    raw["numerics"]["l0"] = 0.005
    raw["geometry"]["orifice"]["removal_distance"] = removal_distance
    raw.pop("settling")
    return scene_module.from_dict(raw, "test silo")


def run_steps(scene, steps):
    from wcmps import geometry
    c = solver.Constants.from_scene(scene)
    particles, _ = geometry.build(scene)
    state = solver.new_state(particles)
    solver.initialise(state, c)
    for _ in range(steps):
        solver.step(state, c)
        solver.remove_outflow(state, c)
    return state, c


def test_the_silo_step_is_bitwise_the_same_with_the_full_list(monkeypatch):
    scene = small_silo()
    filtered, c = run_steps(scene, 320)
    assert c.re < c.support_radius  # the scene's two radii: the sub-list is in use
    assert filtered.operator_list is not filtered.neighbour_list
    assert filtered.removed_count > 0  # removals happened with both lists in use
    assert filtered.neighbour_builds > 1
    monkeypatch.setattr(solver, "has_operator_sub_list", lambda c: False)
    full, _ = run_steps(scene, 320)
    assert full.operator_list is full.neighbour_list
    assert full.removed_count == filtered.removed_count
    assert np.array_equal(full.particles.position, filtered.particles.position)
    assert np.array_equal(full.particles.velocity, filtered.particles.velocity)
    assert np.array_equal(full.particles.pressure, filtered.particles.pressure)


def test_the_operator_list_follows_removals_and_rebuilds():
    """After removals (which renumber both lists) the operator list is still exactly the full
    list's pairs within re + skin at the build positions."""
    state, c = run_steps(small_silo(), 320)
    nl, ops = state.neighbour_list, state.operator_list
    assert ops.offsets.shape == nl.offsets.shape
    again = neighbours.within(nl, c.re + c.skin, c.period)
    assert np.array_equal(ops.offsets, again.offsets) and np.array_equal(ops.neighbours, again.neighbours)


def test_one_radius_uses_the_list_itself():
    raw = tomllib.loads(SILO.read_text())
    raw["numerics"]["l0"] = 0.005
    raw["numerics"].pop("density_radius_over_l0")
    raw.pop("settling")
    state, c = run_steps(scene_module.from_dict(raw, "test silo"), 3)
    assert state.operator_list is state.neighbour_list


def test_the_silo_step_is_bitwise_the_same_with_separate_passes(monkeypatch):
    scene = small_silo()
    fused, _ = run_steps(scene, 320)
    monkeypatch.setattr(solver, "can_fuse_start_of_step", lambda c, with_strain_rate: False)
    separate, _ = run_steps(scene, 320)
    assert separate.removed_count == fused.removed_count > 0
    assert np.array_equal(separate.particles.position, fused.particles.position)
    assert np.array_equal(separate.particles.velocity, fused.particles.velocity)
    assert np.array_equal(separate.particles.viscosity, fused.particles.viscosity)


@pytest.mark.parametrize("corrected_strain", [False, True])
@pytest.mark.parametrize("corrected_gradient, symmetric", [(False, False), (True, False), (False, True)])
def test_the_fused_pass_is_the_three_kernels(corrected_strain, corrected_gradient, symmetric):
    """On a flowing silo state with partly sticking walls (random Coulomb factors), for every
    strain-rate and pressure-gradient form."""
    state, c = run_steps(small_silo(), 60)
    p, ops = state.particles, state.operator_list
    is_fluid = p.kind == 0
    stick = np.random.default_rng(3).uniform(0.0, 1.0, (p.count, 2))
    start, n = p.first_fluid, p.count
    args = (ops.offsets, ops.neighbours, c.re)
    tensor, magnitude, mech, gradient = np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros((n, 2))
    operators.strain_rate(p.position, p.velocity, is_fluid, p.wall_frame, stick, c.no_slip_beta_max, *args, c.n0, 2,
                          start, n, tensor, magnitude, c.period, corrected_strain)
    operators.mech_pressure(p.position, p.pressure, *args, start, n, mech, c.period)
    operators.pressure_gradient(p.position, p.pressure, *args, c.n0, 2, start, n, gradient, c.period,
                                corrected_gradient, symmetric)
    fused = np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros((n, 2))
    operators.strain_rate_and_pressure_sums(p.position, p.velocity, p.pressure, is_fluid, p.wall_frame, stick,
                                            c.no_slip_beta_max, *args, c.n0, 2, start, n, *fused, c.period,
                                            corrected_strain, corrected_gradient, symmetric)
    assert np.abs(magnitude[start:]).max() > 0 and np.abs(gradient[start:]).max() > 0
    for separate, together in zip((tensor, magnitude, mech, gradient), fused):
        assert np.array_equal(separate, together)


def dam_break(l0_factor: float = 4.0):
    """The dam-break case (explicit Newtonian viscosity, one radius) at a coarser spacing."""
    from validation.dam_break import SCENE_FILE
    raw = tomllib.loads(SCENE_FILE.read_text())
    raw["numerics"]["l0"] *= l0_factor
    return scene_module.from_dict(raw, "test dam break")


def test_the_explicit_step_is_bitwise_the_same_with_separate_passes(monkeypatch):
    scene = dam_break()
    c = solver.Constants.from_scene(scene)
    assert not c.implicit_viscosity and c.incremental_pressure  # the predictor takes grad p^n: the fused path
    fused, _ = run_steps(scene, 200)
    monkeypatch.setattr(solver, "predictor_needs_gradient", lambda state, c: False)
    separate, _ = run_steps(scene, 200)
    moved = np.abs(fused.particles.velocity).max()
    assert moved > 0.05  # the column has started to collapse
    assert np.array_equal(separate.particles.position, fused.particles.position)
    assert np.array_equal(separate.particles.velocity, fused.particles.velocity)


@pytest.mark.parametrize("corrected, symmetric", [(False, False), (True, False), (False, True)])
def test_the_fused_viscous_pass_is_the_two_kernels(corrected, symmetric):
    """On a collapsing dam-break state with no-slip walls, and on the silo's Coulomb walls with
    random factors, for every pressure-gradient form and both pair viscosities."""
    for scene, steps in ((dam_break(), 150), (small_silo(), 60)):
        state, c = run_steps(scene, steps)
        p, ops = state.particles, state.operator_list
        is_fluid = p.kind == 0
        stick = np.random.default_rng(5).uniform(0.0, 1.0, (p.count, 2))
        viscosity = np.random.default_rng(6).uniform(0.1, 10.0, p.count)  # unequal: the pair mean matters
        start, n = p.first_fluid, p.count
        for arithmetic in (False, True):
            force, gradient = np.zeros((n, 2)), np.zeros((n, 2))
            operators.viscous_force(p.position, p.velocity, viscosity, is_fluid, p.wall_frame, stick,
                                    c.no_slip_beta_max, ops.offsets, ops.neighbours, c.re, c.n0, c.laplacian_lambda,
                                    2, start, n, arithmetic, force, c.period)
            operators.pressure_gradient(p.position, p.pressure, ops.offsets, ops.neighbours, c.re, c.n0, 2, start, n,
                                        gradient, c.period, corrected, symmetric)
            fused_force, fused_gradient = np.zeros((n, 2)), np.zeros((n, 2))
            operators.viscous_force_and_pressure_gradient(
                p.position, p.velocity, viscosity, p.pressure, is_fluid, p.wall_frame, stick, c.no_slip_beta_max,
                ops.offsets, ops.neighbours, c.re, c.n0, c.laplacian_lambda, 2, start, n, arithmetic, fused_force,
                fused_gradient, c.period, corrected, symmetric)
            assert np.abs(force[start:]).max() > 0 and np.abs(gradient[start:]).max() > 0
            assert np.array_equal(force, fused_force) and np.array_equal(gradient, fused_gradient)
