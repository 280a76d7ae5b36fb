"""numerics.density_radius_over_l0: the number density n_i and its n0 (Eq. 2), the pressure
(Eq. 9) and the free surface (Eq. 19) on a radius of their own, the other operators on re.

Session 24 traced most of the silo's dependence on re / l0 to the number density's radius
(benchmarks/measured/session24_2026-12-24.md, section 5); these tests pin what the option must do
and that leaving it out changes nothing."""

import numpy as np
import pytest

from wcmps import geometry, solver
from wcmps import scene as scene_module
from wcmps.kernel import lattice_constants
from tests.helpers import tank_scene
from tests.unit.test_scene import BASE, error_of, with_changes

L0 = 0.005


def test_same_is_the_default_and_gives_one_radius():
    numerics = scene_module.from_dict(BASE).numerics
    assert numerics.density_radius_over_l0 == numerics.re_over_l0
    assert numerics.re_density == numerics.re == numerics.support_radius


def test_a_larger_density_radius_sets_the_support():
    numerics = scene_module.from_dict(with_changes(("numerics", "density_radius_over_l0"), 4.0)).numerics
    assert numerics.re == pytest.approx(3.1 * 0.002)
    assert numerics.re_density == pytest.approx(4.0 * 0.002)
    assert numerics.support_radius == numerics.re_density


def test_same_follows_re_when_a_study_changes_it():
    """A study that varies re_over_l0 (--study kernel_radius) moves an unset density radius with
    it, and leaves a set one where the scene put it."""
    same = scene_module.from_dict(BASE).with_numerics(re_over_l0=4.0).numerics
    assert same.re_density == same.re == pytest.approx(4.0 * 0.002)
    fixed = scene_module.from_dict(with_changes(("numerics", "density_radius_over_l0"), 4.0))
    moved = fixed.with_numerics(re_over_l0=2.1).numerics
    assert moved.re == pytest.approx(2.1 * 0.002) and moved.re_density == pytest.approx(4.0 * 0.002)


@pytest.mark.parametrize("value, words", [
    (5.0, ["numerics.density_radius_over_l0", "[2, 4.5]"]),
    (1.5, ["numerics.density_radius_over_l0", "[2, 4.5]"]),
    ("auto", ["numerics.density_radius_over_l0", "\"same\""]),
])
def test_a_bad_density_radius_is_one_line_naming_the_key(value, words):
    message = error_of(with_changes(("numerics", "density_radius_over_l0"), value))
    for word in words:
        assert word in message, message


def test_the_default_constants_are_the_single_radius_ones_to_the_bit():
    c = solver.Constants.from_scene(tank_scene(l0=L0))
    assert c.re_density == c.re == c.support_radius
    assert c.n0_density == c.n0  # the same Eq. 2 sum, so Eq. 9 sees the same n0
    assert c.boundary_thickness == geometry.boundary_rows(L0, c.re) * L0


def tank_with_radii(re_over_l0: float, density_over_l0: float):
    scene = tank_scene(l0=L0, extra_numerics=f"re_over_l0 = {re_over_l0}\n"
                                             f"density_radius_over_l0 = {density_over_l0}")
    return scene, solver.Constants.from_scene(scene)


def test_the_density_constants_are_eq2_at_their_own_radius():
    _, c = tank_with_radii(2.1, 4.0)
    assert c.re == pytest.approx(2.1 * L0) and c.re_density == pytest.approx(4.0 * L0)
    assert c.n0 == lattice_constants(L0, 2.1 * L0).n0
    assert c.n0_density == lattice_constants(L0, 4.0 * L0).n0
    # the walls fill the larger kernel; the wall coupling of the operators keeps re's normalisation
    assert c.boundary_thickness == geometry.boundary_rows(L0, 4.0 * L0) * L0
    _, single = tank_with_radii(2.1, 2.1)
    assert c.wall_area_norm == pytest.approx(single.wall_area_norm, rel=1e-12)


@pytest.mark.parametrize("re_over_l0, density_over_l0", [(2.0, 4.0), (4.0, 2.0)])
def test_the_initial_lattice_reads_n0_below_the_surface_layer(re_over_l0, density_over_l0):
    """On the initial lattice every fluid particle farther than re_density from the free surface
    has its full kernel of particles (fluid, or wall rows as thick as the larger radius), so
    n_i = n0_density to rounding and the pressure of Eq. 9 is zero: the consistency Eq. 2 defines
    n0 by. A wall built for the smaller radius would leave the particles beside it short: with
    re = 2 l0 it has ceil(re / l0) = 2 rows, and the first fluid row sees a third and a fourth
    at 3 l0 and nearly 4 l0 inside the density's 4 l0."""
    scene, c = tank_with_radii(re_over_l0, density_over_l0)
    particles, _ = geometry.build(scene)
    state = solver.new_state(particles)
    solver.initialise(state, c)
    p = state.particles
    fluid = slice(p.first_fluid, None)
    top = p.position[fluid, 1].max()
    deep = p.position[fluid, 1] < top - c.re_density
    assert deep.sum() > 100
    ratio = p.number_density[fluid][deep] / c.n0_density
    np.testing.assert_allclose(ratio, 1.0, rtol=0, atol=1e-12)
    # Eq. 9's p = rho0 c0^2 / 7 ((n/n0)^7 - 1) of a rounding error 1e-12 in n/n0
    assert np.abs(p.pressure[fluid][deep]).max() < c.rho0 * c.c0**2 * 1e-11
    # and the surface rows of Eq. 19 are found at the density's radius: the top row reads
    # about half a kernel, far below beta n0
    surface = p.position[fluid, 1] > top - 0.5 * L0
    assert np.all(p.number_density[fluid][surface] < c.beta * c.n0_density)


def linearised_density_scatter(re_over_l0: float, jitter_sd: float) -> float:
    """sd(n_i) / n0 on a lattice whose points move by independent displacements of standard
    deviation ``jitter_sd`` (in l0) per coordinate, to first order: dn_i = sum_j W'(R_ij)
    e_ij . (d_j - d_i), and sum_j W'(R_ij) e_ij = 0 on the lattice, so
    Var(n_i) = jitter_sd^2 sum_j W'(R_ij)^2 (Eq. 4: W' = -3 (1 - r/re)^2 / re, lengths in l0)."""
    k = np.arange(-5, 6)
    r = np.hypot(*np.meshgrid(k, k)).ravel()
    r = r[(r > 0) & (r < re_over_l0)]
    slope = -3.0 * (1.0 - r / re_over_l0) ** 2 / re_over_l0
    return jitter_sd * float(np.sqrt((slope ** 2).sum())) / lattice_constants(1.0, re_over_l0).n0


@pytest.mark.parametrize("re_over_l0", [2.1, 3.1, 4.0])
def test_the_number_density_scatter_of_a_jittered_lattice_is_the_linearised_one(re_over_l0):
    """Why the radius of n matters: a displacement of 1 % of l0 scatters n / n0 by 1.18 % at
    2.1 l0 and 0.29 % at 4.0 l0 (the formula above), against the silo's hydrostatic compression
    g H / c0^2 of 1.3 % at the bed. Measured on 60 x 60 points jittered uniformly by +-0.02 l0 (sd 0.0115 l0),
    interior points only: the sample sd of ~2,300 correlated values is within 5 % of the
    linearised one (the second-order terms are ~(jitter / l0) = 2 % of it)."""
    from tests.helpers import lattice
    from wcmps import neighbours, operators
    amplitude = 0.02
    points = lattice(60, 60, 1.0, jitter=amplitude, seed=3)
    re = re_over_l0
    nl = neighbours.build(points, re)
    n = np.zeros(points.shape[0])
    operators.number_density(points, np.zeros(points.shape[0], dtype=np.int8), nl.offsets, nl.neighbours, re, 0,
                             points.shape[0], n)
    inside = np.all((points > 5.0) & (points < 54.0), axis=1)
    measured = float(n[inside].std()) / lattice_constants(1.0, re).n0
    expected = linearised_density_scatter(re_over_l0, amplitude / np.sqrt(3.0))
    assert measured == pytest.approx(expected, rel=0.05), (measured, expected)
