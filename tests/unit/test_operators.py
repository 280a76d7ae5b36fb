"""MPS operators on a regular interior lattice: exactness on polynomial fields and the
lattice constants n0 (Eq. 2) and lambda (Eq. 8) against their definitions.

On a square lattice, sums over a full neighbourhood of odd moments of r_ij vanish and
sum_j x_ij^2 W_ij / r_ij^2 = sum_j y_ij^2 W_ij / r_ij^2 = n0 / 2 by the lattice's symmetry, so
the gradient (Eq. 5) of a linear field and the Laplacian (Eq. 7) of a quadratic field are exact
up to round-off: the tolerance 1e-9 relative is round-off in sums of ~30 terms. With the lattice
jittered by 10 % of l0 the symmetry is broken and the error is first order in the jitter; we
only check it stays below a loose bound, to show the test would see a broken operator.
"""

import math

import numpy as np
import pytest

from wcmps import neighbours, operators
from wcmps.kernel import lattice_constants, weight
from tests.helpers import lattice

L0 = 0.002
RE = 3.1 * L0
SIDE = 21


def setup_lattice(jitter=0.0):
    position = lattice(SIDE, SIDE, L0, jitter)
    nl = neighbours.build(position, RE * 1.1)
    centre = position.mean(axis=0)
    interior = np.flatnonzero(np.all(np.abs(position - centre) < (SIDE / 2 - 5) * L0, axis=1))
    return position, nl, interior


def evaluate(op, position, nl, *fields, width=None):
    n = position.shape[0]
    out = np.zeros((n, width)) if width else np.zeros(n)
    lattice_c = lattice_constants(L0, RE)
    args = {
        "gradient": (position, *fields, nl.offsets, nl.neighbours, RE, lattice_c.n0, 2, 0, n, out),
        "divergence": (position, *fields, nl.offsets, nl.neighbours, RE, lattice_c.n0, 2, 0, n, out),
        "laplacian": (position, *fields, nl.offsets, nl.neighbours, RE, lattice_c.n0,
                      lattice_c.laplacian_lambda, 2, 0, n, out),
    }[op]
    getattr(operators, op)(*args)
    return out


def test_n0_and_lambda_match_their_definitions():
    position, nl, interior = setup_lattice()
    constants = lattice_constants(L0, RE)
    i = interior[0]
    r = np.linalg.norm(np.delete(position, i, axis=0) - position[i], axis=1)
    w = np.where(r < RE, (1 - r / RE) ** 3, 0.0)
    assert constants.n0 == pytest.approx(w.sum(), rel=1e-12)
    assert constants.laplacian_lambda == pytest.approx((r**2 * w).sum() / w.sum(), rel=1e-12)
    assert constants.neighbours == int((r < RE).sum())
    density = np.zeros(position.shape[0])
    operators.number_density(position, np.zeros(position.shape[0], np.int8), nl.offsets, nl.neighbours,
                             RE, 0, position.shape[0], density)
    assert np.allclose(density[interior], constants.n0, rtol=1e-12)


def test_kernel_is_eq4():
    assert weight(0.0, 1.0) == 1.0
    assert weight(0.5, 1.0) == pytest.approx(0.125)
    assert weight(1.0, 1.0) == 0.0
    assert weight(2.0, 1.0) == 0.0


def test_gradient_of_linear_field_is_exact():
    position, nl, interior = setup_lattice()
    a, b = 3.0, -7.5
    phi = 2.0 + a * position[:, 0] + b * position[:, 1]
    grad = evaluate("gradient", position, nl, phi, width=2)
    assert np.allclose(grad[interior], [a, b], rtol=1e-9, atol=0)


def test_pressure_gradient_variant_equals_eq5_on_a_symmetric_neighbourhood():
    position, nl, interior = setup_lattice()
    phi = 1000.0 + 50.0 * position[:, 1]
    n = position.shape[0]
    lattice_c = lattice_constants(L0, RE)
    out = np.zeros((n, 2))
    operators.pressure_gradient(position, phi, nl.offsets, nl.neighbours, RE, lattice_c.n0, 2, 0, n, out)
    assert np.allclose(out[interior], [0.0, 50.0], rtol=1e-9, atol=1e-9)


def test_symmetric_pressure_gradient_equals_eq5_on_the_lattice_and_repels_equal_pressures():
    """numerics.pressure_gradient_operator = "symmetric": d/n0 sum (p_j + p_i) e_ij is Eq. 5 where
    sum_j e_ij = 0 (the lattice interior); on a particle whose neighbours all have its pressure
    and crowd on one side (+x), p_min gives no force and the symmetric form the gradient
    2 p d/n0 sum e_ij, pointing to the crowd (so the force -grad p / rho pushes it away)."""
    position, nl, interior = setup_lattice()
    n = position.shape[0]
    n0 = lattice_constants(L0, RE).n0
    pressure = 1000.0 + 50.0 * position[:, 1]
    out = np.zeros((n, 2))
    operators.pressure_gradient(position, pressure, nl.offsets, nl.neighbours, RE, n0, 2, 0, n, out, 0.0, False, True)
    # round-off: 2 p_i sum_j e_ij cancels terms of p / l0 ~ 5e5 Pa/m to 1e-16 each, over ~30 pairs
    assert np.allclose(out[interior], [0.0, 50.0], rtol=1e-9, atol=1e-6)
    crowd = np.array([[0.0, 0.0], [0.6 * L0, 0.0], [0.5 * L0, 0.4 * L0], [0.5 * L0, -0.4 * L0], [-L0, 0.0]])
    crowd_list = neighbours.build(crowd, RE)
    equal = np.full(crowd.shape[0], 800.0)
    offsets = crowd[1:] - crowd[0]
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    kernel = np.array([weight(r, RE) for r in distance])
    e_sum = (offsets * (kernel / distance**2)[:, None]).sum(axis=0)
    expected = {False: np.zeros(2), True: 2.0 * 800.0 * 2 / n0 * e_sum}
    for symmetric in (False, True):
        out = np.zeros((crowd.shape[0], 2))
        operators.pressure_gradient(crowd, equal, crowd_list.offsets, crowd_list.neighbours, RE, n0, 2, 0, 1, out,
                                    0.0, False, symmetric)
        assert np.allclose(out[0], expected[symmetric], rtol=1e-9, atol=1e-6), (symmetric, out[0])
    assert expected[True][0] > 0.0  # the crowd is on the +x side


def test_the_symmetric_pressure_gradient_conserves_momentum_where_eq5_with_p_min_does_not():
    """Newton's third law for the pressure forces. The symmetric form's pair term (p_i + p_j) e_ij
    is antisymmetric in i, j (e_ji = -e_ij), so over a set of particles that are all evaluated the
    pressure forces sum to zero, whatever the arrangement and the pressures: a periodic layer's
    pressure cannot push itself along. Under p_min the pair term (p_j - p_min,i) e_ij is not, and
    a disordered set with a noisy pressure exerts a net force on itself (on the 20-row mu(I)
    incline at re = 2.1 l0 it carried 2.6 % of the layer's down-slope weight, the symmetric form
    0.01 %; benchmarks/measured/session23_2026-12-24.md).

    Tolerance: the sum cancels terms of p / l0 ~ 1e6 Pa/m over ~1e4 pairs, so round-off leaves
    ~1e-16 * 1e6 * sqrt(1e4) ~ 1e-8 Pa/m; we allow 1e-6 and require the p_min sum to exceed
    1e3 Pa/m (it is a per-particle disorder force of order p / l0 * jitter, summed over 441)."""
    position, nl, _ = setup_lattice(jitter=0.2)
    n = position.shape[0]
    n0 = lattice_constants(L0, RE).n0
    pressure = 1000.0 + 500.0 * np.random.default_rng(7).random(n)  # positive, as the clipped EOS gives
    totals = {}
    for symmetric in (False, True):
        out = np.zeros((n, 2))
        operators.pressure_gradient(position, pressure, nl.offsets, nl.neighbours, RE, n0, 2, 0, n, out, 0.0,
                                    False, symmetric)
        totals[symmetric] = out.sum(axis=0)
    assert np.all(np.abs(totals[True]) < 1e-6), totals[True]
    assert np.hypot(*totals[False]) > 1e3, totals[False]


def _pressure_gradient(position, pressure, nl, corrected):
    n = position.shape[0]
    out = np.zeros((n, 2))
    operators.pressure_gradient(position, pressure, nl.offsets, nl.neighbours, RE, lattice_constants(L0, RE).n0, 2,
                                0, n, out, 0.0, corrected)
    return out


@pytest.mark.parametrize("stretch", [(1.0, 0.97), (1.08, 0.95)])
def test_corrected_pressure_gradient_is_exact_on_a_deformed_lattice(stretch):
    """numerics.pressure_gradient_operator = "corrected": on an affinely deformed lattice (every
    neighbourhood centrally symmetric, so the p_min shift of Eq. 5 vanishes, but M != (n0/d) I)
    the renormalised gradient of a linear pressure is exact to round-off, where Eq. 5 errs by
    the factor M d/n0 (1.7 % and 3 % for these two deformations)."""
    position, nl, interior = setup_lattice()
    position = position * np.array(stretch)
    nl = neighbours.build(position, RE * 1.1)
    a, b = 40.0, -9000.0  # Pa/m: a lithostatic-like vertical gradient with a small slope along x
    pressure = 2000.0 + a * position[:, 0] + b * position[:, 1]
    corrected = _pressure_gradient(position, pressure, nl, True)
    assert np.allclose(corrected[interior], [a, b], rtol=1e-9, atol=1e-9 * abs(b))
    plain = _pressure_gradient(position, pressure, nl, False)
    assert abs(plain[interior, 1].mean() / b - 1.0) > 0.01  # Eq. 5 sees the deformation (1.7-3 % here)


def test_corrected_pressure_gradient_equals_eq5_on_the_lattice_interior():
    position, nl, interior = setup_lattice()
    rng = np.random.default_rng(11)
    pressure = 1000.0 + rng.normal(scale=50.0, size=position.shape[0])
    corrected = _pressure_gradient(position, pressure, nl, True)
    plain = _pressure_gradient(position, pressure, nl, False)
    assert np.allclose(corrected[interior], plain[interior], rtol=1e-9, atol=1e-9 * np.abs(plain).max())


def test_divergence_of_linear_field_is_exact():
    position, nl, interior = setup_lattice()
    u = np.column_stack([4.0 * position[:, 0] + position[:, 1], -1.5 * position[:, 1] + 2 * position[:, 0]])
    div = evaluate("divergence", position, nl, u)
    assert np.allclose(div[interior], 4.0 - 1.5, rtol=1e-9)


@pytest.mark.parametrize("field, expected", [
    (lambda x, y: x**2 + y**2, 4.0),
    (lambda x, y: 3 * x**2 - y**2 + 5 * x * y + x, 4.0),
])
def test_laplacian_of_quadratic_field_is_exact(field, expected):
    position, nl, interior = setup_lattice()
    # distances in units of l0 keep the field O(1) so round-off stays small
    phi = field(position[:, 0] / L0, position[:, 1] / L0) * L0**2
    lap = evaluate("laplacian", position, nl, phi)
    assert np.allclose(lap[interior], expected, rtol=1e-9)


def test_strain_rate_of_linear_velocity_is_exact():
    position, nl, interior = setup_lattice()
    # u = (a x + b y, c x - a y): E_xx = a, E_yy = -a, E_xy = (b + c) / 2
    a, b, c = 2.0, 3.0, -1.0
    velocity = np.column_stack([a * position[:, 0] + b * position[:, 1], c * position[:, 0] - a * position[:, 1]])
    n = position.shape[0]
    tensor = np.zeros((n, 3))
    magnitude = np.zeros(n)
    lattice_c = lattice_constants(L0, RE)
    operators.strain_rate(position, velocity, np.ones(n, bool), np.zeros((n, 5)), np.ones((n, 2)), 1.0, nl.offsets, nl.neighbours,
                          RE, lattice_c.n0, 2, 0, n, tensor, magnitude)
    exy = (b + c) / 2
    assert np.allclose(tensor[interior], [a, -a, exy], rtol=1e-9)
    assert np.allclose(magnitude[interior], math.sqrt(0.5 * (a * a + a * a + 2 * exy * exy)), rtol=1e-9)


def test_simple_shear_rate_convention():
    # u = (gamma_dot y, 0): ||E|| = gamma_dot / 2, i.e. 2 ||E|| = gamma_dot (METHOD.md section 5)
    position, nl, interior = setup_lattice()
    velocity = np.column_stack([7.0 * position[:, 1], np.zeros(position.shape[0])])
    n = position.shape[0]
    tensor, magnitude = np.zeros((n, 3)), np.zeros(n)
    lattice_c = lattice_constants(L0, RE)
    operators.strain_rate(position, velocity, np.ones(n, bool), np.zeros((n, 5)), np.ones((n, 2)), 1.0, nl.offsets, nl.neighbours,
                          RE, lattice_c.n0, 2, 0, n, tensor, magnitude)
    assert np.allclose(2 * magnitude[interior], 7.0, rtol=1e-9)


def test_jittered_lattice_is_approximate_but_close():
    position, nl, interior = setup_lattice(jitter=0.1)
    phi = 3.0 * position[:, 0]
    grad = evaluate("gradient", position, nl, phi, width=2)
    error = np.abs(grad[interior, 0] - 3.0) / 3.0
    assert error.max() > 1e-6  # the symmetry is really broken ...
    assert error.mean() < 0.15  # ... but the operator still approximates the gradient


def test_viscous_force_of_newtonian_fluid_is_mu_laplacian():
    position, nl, interior = setup_lattice()
    n = position.shape[0]
    x, y = position[:, 0] / L0, position[:, 1] / L0
    velocity = np.column_stack([(x**2 + y**2) * L0**2, (2 * x * y) * L0**2])  # lap = (4, 0)
    mu = np.full(n, 0.7)
    lattice_c = lattice_constants(L0, RE)
    out = np.zeros((n, 2))
    operators.viscous_force(position, velocity, mu, np.ones(n, bool), np.zeros((n, 5)), np.ones((n, 2)), 1.0, nl.offsets, nl.neighbours, RE,
                            lattice_c.n0, lattice_c.laplacian_lambda, 2, 0, n, False, out)
    assert np.allclose(out[interior], [0.7 * 4.0, 0.0], rtol=1e-9, atol=1e-9)


def test_mech_pressure_is_weighted_mean_and_clipped():
    position, nl, interior = setup_lattice()
    n = position.shape[0]
    out = np.zeros(n)
    operators.mech_pressure(position, np.full(n, 123.0), nl.offsets, nl.neighbours, RE, 0, n, out)
    assert np.allclose(out[interior], 123.0)
    operators.mech_pressure(position, np.full(n, -5.0), nl.offsets, nl.neighbours, RE, 0, n, out)
    assert np.all(out == 0.0)


def test_no_slip_factor_is_morris():
    # a wall along y = 0 (outward -y): boundary particle 0.75 l0 behind it, fluid 0.5 l0 in front
    position = np.array([[0.0, 0.5 * L0], [0.0, -0.75 * L0]])
    frame = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, -1.0]])
    assert operators.no_slip_factor(position, 0, 1, frame, 10.0) == pytest.approx(1.0 + 0.75 / 0.5)
    assert operators.no_slip_factor(position, 0, 1, frame, 1.5) == 1.5  # the cap
    assert operators.no_slip_factor(position, 0, 1, frame, 1.0) == 1.0  # zero-velocity walls


def _strain_rate(position, velocity, nl, corrected, start=0):
    n = position.shape[0]
    tensor, magnitude = np.zeros((n, 3)), np.zeros(n)
    lattice_c = lattice_constants(L0, RE)
    operators.strain_rate(position, velocity, np.ones(n, bool), np.zeros((n, 5)), np.ones((n, 2)), 1.0,
                          nl.offsets, nl.neighbours, RE, lattice_c.n0, 2, start, n, tensor, magnitude, 0.0,
                          corrected)
    return tensor


@pytest.mark.parametrize("jitter", [0.1, 0.3])
def test_corrected_strain_rate_is_exact_for_linear_velocity_on_a_disordered_set(jitter):
    """numerics.strain_rate_operator = "corrected": G = A M^-1 reproduces any linear field on any
    particle set (round-off: 1e-9), in the interior and on the free edge of the patch alike;
    Eq. 15 (mps) does not (errors of order the jitter: the test sees the difference)."""
    position, nl, interior = setup_lattice(jitter=jitter)
    a, b, c = 2.0, 3.0, -1.0
    velocity = np.column_stack([a * position[:, 0] + b * position[:, 1], c * position[:, 0] - a * position[:, 1]])
    expected = np.array([a, -a, (b + c) / 2])
    corrected = _strain_rate(position, velocity, nl, True)
    assert np.allclose(corrected, expected, rtol=0, atol=1e-9 * 3.0)  # every particle, edges included
    plain = _strain_rate(position, velocity, nl, False)
    assert np.abs(plain[interior] - expected).max() > 0.5 * jitter  # Eq. 15 errs on the disordered set


def test_corrected_strain_rate_equals_eq15_on_the_lattice_interior():
    position, nl, interior = setup_lattice()
    rng = np.random.default_rng(5)
    velocity = rng.normal(size=position.shape)  # any field: M = (n0/2) I makes the two the same
    corrected = _strain_rate(position, velocity, nl, True)
    plain = _strain_rate(position, velocity, nl, False)
    assert np.allclose(corrected[interior], plain[interior], rtol=1e-9, atol=1e-9 * np.abs(plain).max())
