"""The implicit viscous solve (Eq. 18) against a dense direct solve of the same system."""

import numpy as np
import pytest

from wcmps import boundaries, neighbours, viscous
from wcmps.boundaries import COULOMB, FREE_SLIP, NO_SLIP
from wcmps.kernel import lattice_constants
from tests.helpers import lattice

L0 = 0.002
RE = 3.1 * L0
BETA_MAX = 1.5  # with the no-slip extrapolation of Morris et al. (1997)


def system(seed=3):
    position = lattice(14, 14, L0, jitter=0.1, seed=seed)
    n = position.shape[0]
    is_fluid = np.ones(n, bool)
    is_fluid[:28] = False  # the two bottom rows are wall: u = 0 there
    order = np.argsort(is_fluid, kind="stable")  # boundary first, as in the solver
    position, is_fluid = position[order], is_fluid[order]
    rng = np.random.default_rng(seed)
    mu = np.where(is_fluid, 10.0 ** rng.uniform(-1, 4, n), 0.0)  # 0.1 .. 1e4 Pa s
    nl = neighbours.build(position, RE * 1.05)
    constants = lattice_constants(L0, RE)
    scale = 8.0 / (constants.laplacian_lambda * constants.n0)
    frame = np.zeros((n, 5))
    frame[~is_fluid, :3] = (1.0, 1.5 * L0, -1.0)  # the wall face between the second and third rows
    return position, is_fluid, mu, nl, scale, frame


# wall conditions of the bed: (condition code, friction coefficient, Coulomb factor of the fluid)
CONDITIONS = {"no_slip": (NO_SLIP, 0.0, 1.0), "free_slip": (FREE_SLIP, 0.0, 1.0), "coulomb": (COULOMB, 0.17, 0.3)}


def with_condition(frame, is_fluid, name):
    code, friction, factor = CONDITIONS[name]
    frame = frame.copy()
    frame[~is_fluid, 3] = code
    frame[~is_fluid, 4] = friction
    stick = np.ones((frame.shape[0], 2))
    stick[is_fluid, 0] = factor  # the bed's tangent is x
    return frame, stick


def dense_matrix(position, is_fluid, mu, nl, scale, frame, stick, factor, component):
    """The dense matrix A_c of velocity component c (the two differ only in their diagonals)."""
    n = position.shape[0]
    coefficient = np.zeros(nl.neighbours.size)
    diagonal = np.zeros((n, 2))
    start = int((~is_fluid).sum())
    viscous.pair_coefficients(position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                              start, n, False, coefficient, diagonal)
    a = np.eye(n)
    for i in range(start, n):
        a[i, i] += factor * diagonal[i, component]
        for k in range(nl.offsets[i], nl.offsets[i + 1]):
            a[i, nl.neighbours[k]] -= factor * coefficient[k]
    return a[start:, start:], start


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("component", [0, 1])
def test_system_is_symmetric_positive_definite(condition, component):
    position, is_fluid, mu, nl, scale, frame = system()
    frame, stick = with_condition(frame, is_fluid, condition)
    a, _ = dense_matrix(position, is_fluid, mu, nl, scale, frame, stick, 1e-5 / 950, component)
    assert np.allclose(a, a.T, rtol=1e-12, atol=0)
    assert np.linalg.eigvalsh(a).min() > 0.99  # I + positive semi-definite


def test_wall_conditions_set_the_wall_part_of_each_diagonal():
    """No slip couples the wall to both components alike; a free-slip or Coulomb wall has no
    viscous grip on the normal component (y for the bed: it pushes only through its pressure);
    along the tangent (x) free slip has no coupling and a Coulomb factor s scales the no-slip one."""
    position, is_fluid, mu, nl, scale, frame = system()
    n = position.shape[0]
    start = int((~is_fluid).sum())
    diagonals = {}
    for name in CONDITIONS:
        f, stick = with_condition(frame, is_fluid, name)
        diagonal = np.zeros((n, 2))
        viscous.pair_coefficients(position, mu, is_fluid, f, stick, BETA_MAX, nl.offsets, nl.neighbours, RE, scale,
                                  start, n, False, np.zeros(nl.neighbours.size), diagonal)
        diagonals[name] = diagonal[start:]
    no_slip, free_slip, coulomb = diagonals["no_slip"], diagonals["free_slip"], diagonals["coulomb"]
    assert np.array_equal(no_slip[:, 0], no_slip[:, 1])
    assert np.array_equal(free_slip[:, 1], coulomb[:, 1]) and np.array_equal(free_slip[:, 0], free_slip[:, 1])
    wall_part = no_slip[:, 0] - free_slip[:, 0]
    assert wall_part.max() > 0 and wall_part.min() >= 0
    # the sums differ only in rounding (each diagonal sums terms up to 1e9 apart)
    assert np.allclose(coulomb[:, 0] - free_slip[:, 0], 0.3 * wall_part, rtol=1e-9, atol=1e-12 * no_slip.max())


@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("dt", [1e-5, 1e-3])
def test_cg_matches_direct_solve(dt, condition):
    position, is_fluid, mu, nl, scale, frame = system()
    frame, stick = with_condition(frame, is_fluid, condition)
    factor = dt / 950.0
    rng = np.random.default_rng(7)
    rhs = np.zeros((position.shape[0], 2))
    start = int((~is_fluid).sum())
    rhs[start:] = rng.normal(size=(position.shape[0] - start, 2))
    u, iterations = viscous.solve(rhs, rhs, position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours,
                                  RE, scale, factor, start, 1e-10, 2000)
    assert iterations > 0
    for component in (0, 1):
        a, _ = dense_matrix(position, is_fluid, mu, nl, scale, frame, stick, factor, component)
        expected = np.linalg.solve(a, rhs[start:, component])
        assert np.allclose(u[start:, component], expected, rtol=0, atol=1e-8 * np.abs(expected).max())
    assert np.all(u[:start] == 0.0)


def test_front_back_drag_sweeps_reach_the_block_momentum_balance():
    """A near-rigid block (mu = 1e6 Pa s, no walls) moving at u~ = 10 mm/s, whose grains' front/back
    friction b_i spreads from 0 to 2 b_mean with dt b_mean = u~ / 2. The viscous forces are
    internal (c_ij = c_ji), so at the fixed point D_i = rho0 b_i / |u_i| of the reweighted solves
    the block's momentum balance is mean(u) = u~ - dt b_mean (all grains still sliding) = 5 mm/s.
    One solve, with D from the speed at the start (u~), under-brakes: u~ / (1 + dt b / u~), 6.67
    mm/s; each further solve halves the excess (5.71, 5.33, 5.16 ...), ten reach 5.002 (tolerance
    0.1 %)."""
    position = lattice(14, 14, L0, jitter=0.1, seed=4)
    n = position.shape[0]
    is_fluid = np.ones(n, bool)
    mu = np.full(n, 1e6)
    nl = neighbours.build(position, RE * 1.05)
    constants = lattice_constants(L0, RE)
    scale = 8.0 / (constants.laplacian_lambda * constants.n0)
    frame, stick = np.zeros((n, 5)), np.ones((n, 2))
    rho0, dt, speed = 1000.0, 1e-4, 0.01
    b = np.linspace(0.0, 2.0, n) * (0.5 * speed / dt)  # m/s^2; mean 0.5 u~ / dt
    coefficient = 1.0 / rho0  # boundaries.front_back_drag's b = coefficient p: p = rho0 b
    pressure = rho0 * b
    rhs = np.zeros((n, 2))
    rhs[:, 0] = speed
    velocity = rhs.copy()
    means = []
    for _ in range(10):
        drag = np.zeros(n)
        boundaries.front_back_drag(velocity, pressure, coefficient, rho0, dt, 1e3, 0, n, drag)
        velocity, _ = viscous.solve(rhs, velocity, position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets,
                                    nl.neighbours, RE, scale, dt / rho0, 0, 1e-12, 20000, drag=drag)
        means.append(float(velocity[:, 0].mean()))
    expected = speed - dt * b.mean()
    assert abs(means[0] / expected - 1.0) > 0.1  # one lagged solve is off by > 10 %
    assert means[-1] == pytest.approx(expected, rel=1e-3)
    assert np.all(velocity[:, 0] > 0.0) and np.abs(velocity[:, 1]).max() < 1e-9


def test_a_re_solve_with_the_assembled_operator_is_the_fresh_solve():
    """The re-solves of one step change only the front/back drag, so they reuse Eq. 18's pair
    coefficients (``viscous.assemble``): the answer must be the fresh solve's, bit for bit."""
    position, is_fluid, mu, nl, scale, frame = system()
    frame, stick = with_condition(frame, is_fluid, "coulomb")
    start = int((~is_fluid).sum())
    rng = np.random.default_rng(11)
    rhs = np.zeros((position.shape[0], 2))
    rhs[start:] = rng.normal(size=(position.shape[0] - start, 2))
    drag = np.zeros(position.shape[0])
    drag[start:] = rng.uniform(0.0, 5e3, size=position.shape[0] - start)
    factor = 1e-4 / 950.0
    assembled = viscous.assemble(position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE,
                                 scale, start)
    before = assembled.diagonal.copy()
    for with_drag in (None, drag):
        fresh, fresh_iterations = viscous.solve(rhs, rhs, position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets,
                                                nl.neighbours, RE, scale, factor, start, 1e-10, 2000, drag=with_drag)
        reused, reused_iterations = viscous.solve(rhs, rhs, position, mu, is_fluid, frame, stick, BETA_MAX,
                                                  nl.offsets, nl.neighbours, RE, scale, factor, start, 1e-10, 2000,
                                                  drag=with_drag, assembled=assembled)
        assert np.array_equal(fresh, reused) and fresh_iterations == reused_iterations
    assert np.array_equal(assembled.diagonal, before)  # the drag went onto a copy
