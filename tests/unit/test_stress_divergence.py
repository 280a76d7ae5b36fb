"""The stress-form viscous term (wcmps.stress_divergence, numerics.viscous_form = "stress").

What is checked: the operator (stress part: minus the adjoint of the Eq. 15 gradient; hourglass
part: an energy's gradient) is symmetric and positive semidefinite (the implicit solve's CG
relies on both) with walls of every condition; it conserves momentum among fluid particles; it
is exact on the lattice for a quadratic velocity and a linear viscosity (the divergence of the
stress, grad mu terms included, and no hourglass force); a mode the gradient cannot see gets
exactly Eq. 18's force; and the implicit solve with it agrees with a dense direct solve.
"""

import numpy as np
import pytest

from wcmps import neighbours, operators, stress_divergence, viscous
from wcmps.kernel import lattice_constants
from tests.helpers import lattice
from tests.unit.test_viscous import BETA_MAX, L0, RE, dense_matrix, system, with_condition


def shape_of(position, mu, is_fluid, frame, stick, nl, corrected=False, kappa=1.0):
    constants = lattice_constants(L0, RE)
    start = int((~is_fluid).sum())
    shape = stress_divergence.geometry(position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets, nl.neighbours, RE,
                                       constants.n0, constants.laplacian_lambda, 2, start, corrected, kappa)
    return shape, start


def dense_operator(mu, shape, start, n):
    """K with K[(i, a), (j, b)] = -(div sigma(e_jb))_ia over the fluid rows: the G^T 2 mu dev sym G
    of the implicit solve, column by column."""
    rows = n - start
    k = np.zeros((2 * rows, 2 * rows))
    for j in range(rows):
        for b in range(2):
            unit = np.zeros((n, 2))
            unit[start + j, b] = 1.0
            column = -stress_divergence.force(unit, mu, shape, start)[start:]
            k[:, 2 * j + b] = column.reshape(-1)
    return k


@pytest.mark.parametrize("condition", ["no_slip", "free_slip", "coulomb"])
@pytest.mark.parametrize("corrected", [False, True])
def test_operator_is_symmetric_positive_semidefinite(condition, corrected):
    position, is_fluid, mu, nl, _, frame = system()
    frame, stick = with_condition(frame, is_fluid, condition)
    shape, start = shape_of(position, mu, is_fluid, frame, stick, nl, corrected)
    k = dense_operator(mu, shape, start, position.shape[0])
    size = np.abs(k).max()
    assert np.abs(k - k.T).max() <= 1e-10 * size  # round-off of sums of ~50 terms
    assert np.linalg.eigvalsh(0.5 * (k + k.T)).min() >= -1e-10 * size


def test_preconditioner_is_the_stress_part_diagonal():
    """Without the hourglass term (kappa = 0) operator_diagonal is K's diagonal exactly."""
    position, is_fluid, mu, nl, _, frame = system()
    frame, stick = with_condition(frame, is_fluid, "coulomb")
    shape, start = shape_of(position, mu, is_fluid, frame, stick, nl, kappa=0.0)
    n = position.shape[0]
    k = dense_operator(mu, shape, start, n)
    diagonal = np.zeros((n, 2))
    stress_divergence.operator_diagonal(mu, shape.as_tuple(), start, n, diagonal)
    assert np.allclose(np.diag(k), diagonal[start:].reshape(-1), rtol=1e-10, atol=0.0)


def test_pair_forces_cancel_among_fluid_particles():
    """Without walls the forces are internal: their sum is zero (momentum conservation), for any
    velocity and a viscosity varying over five decades."""
    position = lattice(12, 12, L0, jitter=0.2, seed=5)
    n = position.shape[0]
    is_fluid = np.ones(n, bool)
    rng = np.random.default_rng(5)
    mu = 10.0 ** rng.uniform(-1, 4, n)
    velocity = rng.normal(size=(n, 2))
    nl = neighbours.build(position, RE * 1.05)
    shape, start = shape_of(position, mu, is_fluid, np.zeros((n, 5)), np.ones((n, 2)), nl)
    force = stress_divergence.force(velocity, mu, shape, start)
    assert np.abs(force.sum(axis=0)).max() <= 1e-12 * np.abs(force).sum()


def test_exact_on_the_lattice_for_a_quadratic_velocity_and_a_linear_viscosity():
    """u = (x y + y^2, x^2 - x y / 2) (m/s, x, y in m), mu = 1 + 30 x + 20 y (Pa s): sigma = 2 mu dev E
    is quadratic, and on a centrally symmetric stencil Eq. 15 and Eq. SD2 are exact for quadratic
    fields (the even terms cancel), and the hourglass mismatch of Eq. SD3 vanishes (the trapezoidal
rule is exact for quadratics). The analytic divergence includes grad mu . sigma."""
    position = lattice(24, 24, L0)
    n = position.shape[0]
    x, y = position[:, 0], position[:, 1]
    velocity = np.column_stack([x * y + y**2, x**2 - 0.5 * x * y])
    mu = 1.0 + 30.0 * x + 20.0 * y
    nl = neighbours.build(position, RE * 1.05)
    shape, start = shape_of(position, mu, np.ones(n, bool), np.zeros((n, 5)), np.ones((n, 2)), nl)
    force = stress_divergence.force(velocity, mu, shape, start)
    # E_xx = y, E_yy = -x/2, E_xy = (x + 2y + 2x - y/2)/2; dev: s = (E_xx - E_yy)/2 = (y + x/2)/2
    s = 0.5 * (y + 0.5 * x)
    shear = 0.5 * (3.0 * x + 1.5 * y)
    # div(2 mu [[s, e], [e, -s]]) = 2 (d_x(mu s) + d_y(mu e), d_x(mu e) - d_y(mu s))
    fx = 2.0 * (30.0 * s + mu * 0.25 + 20.0 * shear + mu * 0.75)
    fy = 2.0 * (30.0 * shear + mu * 1.5 - 20.0 * s - mu * 0.5)
    margin = 2.0 * RE + 0.5 * L0  # the particle and every neighbour have a full stencil
    interior = (x > x.min() + margin) & (x < x.max() - margin) & (y > y.min() + margin) & (y < y.max() - margin)
    assert interior.sum() >= 64
    expected = np.column_stack([fx, fy])[interior]
    assert np.allclose(force[interior], expected, rtol=1e-8, atol=1e-8 * np.abs(expected).max())


@pytest.mark.parametrize("kappa", [0.5, 2.0])
def test_a_mode_the_gradient_cannot_see_gets_eq18_force_times_kappa(kappa):
    """Rows of the lattice sliding alternately +1 and -1 m/s: Eq. 15 gives G u = 0 wherever the
    stencil is full, so the stress is 0 and the force is all hourglass: kappa times Eq. 18's for a
    uniform viscosity (then the mismatches' first moments Q_i cancel by symmetry too)."""
    position = lattice(24, 24, L0)
    n = position.shape[0]
    x, y = position[:, 0], position[:, 1]
    rows = np.rint(y / L0).astype(int)
    velocity = np.column_stack([np.where(rows % 2 == 0, 1.0, -1.0), np.zeros(n)])
    mu = np.full(n, 30.0)
    nl = neighbours.build(position, RE * 1.05)
    is_fluid = np.ones(n, bool)
    shape, start = shape_of(position, mu, is_fluid, np.zeros((n, 5)), np.ones((n, 2)), nl, kappa=kappa)
    force = stress_divergence.force(velocity, mu, shape, start)
    constants = lattice_constants(L0, RE)
    laplacian = np.zeros((n, 2))
    operators.viscous_force(position, velocity, mu, is_fluid, np.zeros((n, 5)), np.ones((n, 2)), BETA_MAX, nl.offsets,
                            nl.neighbours, RE, constants.n0, constants.laplacian_lambda, 2, 0, n, True, laplacian)
    margin = 2.0 * RE + 0.5 * L0
    interior = (x > x.min() + margin) & (x < x.max() - margin) & (y > y.min() + margin) & (y < y.max() - margin)
    assert np.allclose(force[interior], kappa * laplacian[interior], rtol=1e-9, atol=1e-9 * np.abs(laplacian).max())


def test_implicit_solve_with_the_stress_form_matches_a_direct_solve():
    position, is_fluid, mu, nl, scale, frame = system(seed=7)
    frame, stick = with_condition(frame, is_fluid, "coulomb")
    shape, start = shape_of(position, mu, is_fluid, frame, stick, nl)
    n = position.shape[0]
    factor = 1e-4 / 950.0  # dt / rho0
    rng = np.random.default_rng(7)
    rhs = np.zeros((n, 2))
    rhs[start:] = rng.normal(size=(n - start, 2))
    u, iterations = viscous.solve(rhs, rhs, position, mu, is_fluid, frame, stick, BETA_MAX, nl.offsets,
                                  nl.neighbours, RE, scale, factor, start, 1e-12, 5000, "arithmetic", 0.0, shape)
    assert iterations > 0
    rows = n - start
    a = np.eye(2 * rows) + factor * dense_operator(mu, shape, start, n)
    direct = np.linalg.solve(a, rhs[start:].reshape(-1)).reshape(rows, 2)
    assert np.allclose(u[start:], direct, rtol=0.0, atol=1e-8 * np.abs(direct).max())
