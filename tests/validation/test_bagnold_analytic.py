"""The analytic steady incline flow of validation/bagnold.py against the solver's own mu(I)
(wcmps.rheology.friction_coefficient): the profile must be the one the law gives at every depth."""

import math

import numpy as np
import pytest

from validation import bagnold
from wcmps.rheology import friction_coefficient

M = bagnold.MATERIAL


@pytest.mark.parametrize("theta_deg", [21.0, 25.0, 30.0])
def test_the_bagnold_profile_is_the_mu_i_law_at_every_depth(theta_deg):
    theta, depth = math.radians(theta_deg), 0.04
    z = np.linspace(0.002, 0.038, 10)
    h = 1e-7
    rate = (bagnold.bagnold_profile(z + h, depth, theta) - bagnold.bagnold_profile(z - h, depth, theta)) / (2 * h)
    pressure = M["density"] * bagnold.G * math.cos(theta) * (depth - z)  # lithostatic
    inertial = rate * M["grain_diameter"] / np.sqrt(pressure / M["solid_density"])
    mu = [friction_coefficient(i, math.tan(M["friction_angle"]), math.tan(M["friction_angle_2"]), M["i0"])
          for i in inertial]
    # shear over normal stress is tan(theta) on every plane of a steady infinite layer
    assert np.allclose(mu, math.tan(theta), rtol=1e-6)


def test_the_flow_rule_is_the_depth_average_of_the_profile():
    theta, depth = math.radians(25.0), 0.04
    z = np.linspace(0.0, depth, 20001)
    mean = np.trapezoid(bagnold.bagnold_profile(z, depth, theta), z) / depth
    assert bagnold.flow_rule_speed(depth, theta) == pytest.approx(mean, rel=1e-6)


def test_no_steady_flow_outside_the_two_friction_angles():
    with pytest.raises(ValueError, match="steady flow needs"):
        bagnold.inertial_number(math.radians(15.0))


def test_the_continuum_transient_converges_to_the_flow_rule_and_in_its_grid():
    """validation.bagnold.continuum_transient, the 1-D reference for the particle run's approach to
    steady flow. (1) Long after the start (12 s, twelve relaxation times of about 1 s) its mean
    speed is the flow rule, within 1 %: the first-order error of 100 finite volumes (h = H/100)
    and backward Euler; the regularisation mu_max = 1e4 Pa s acts only where gamma_dot < mu_s p /
    mu_max < 0.01 1/s, i.e. nowhere in the flowing layer. (2) Over the transient (0.5-4 s) halving
    both the cell size and dt moves it by under 1 % of the flow rule: it is converged at the grid
    the measurements use (200 cells, dt = 2e-4 s)."""
    theta = 25.0
    expected = bagnold.flow_rule_speed(0.04, math.radians(theta))
    late = bagnold.continuum_transient(theta, times=[12.0], cells=100, dt=4e-4)[0]
    assert late == pytest.approx(expected, rel=0.01)
    times = [0.5, 1.0, 2.0, 4.0]
    coarse = bagnold.continuum_transient(theta, times=times, cells=50, dt=8e-4)
    fine = bagnold.continuum_transient(theta, times=times, cells=100, dt=4e-4)
    assert np.abs(coarse - fine).max() < 0.01 * expected, (coarse, fine)
    assert np.all(np.diff(fine) > 0)  # from rest, the layer only accelerates towards the flow rule


def test_the_incline_scene_runs_and_slides_no_faster_than_without_friction():
    """measure() builds the periodic layer and runs it (a shallow one, 0.05 s): no failure, the
    history is recorded, and the mean down-slope speed lies between rest and the frictionless
    slide g sin(theta) t, which no frictional layer can pass."""
    theta_deg, end_time = 25.0, 0.05
    result = bagnold.measure(theta_deg, depth=0.01, l0=0.002, end_time=end_time, sample=0.025)
    assert result["failure"] is None
    assert len(result["history"]) >= 2
    slide = bagnold.G * math.sin(math.radians(theta_deg)) * end_time
    assert -1e-3 * slide <= result["mean_speed_m_per_s"] <= slide


def test_both_viscous_forms_hold_the_exact_steady_state_in_the_bulk():
    """Given Bagnold's profile and the lithostatic pressure, both viscous forms (Eq. 18 and the
    stress form) balance gravity row by row in the bulk of the layer, 10-30 mm above the bed:
    the operators are exact for quadratic fields on the lattice, and the z^(3/2) profile departs
    from a quadratic over one kernel radius by O((re / (H - z))^2) = 1-10 % of its curvature term,
    which is itself a fraction of the force: 1 % bounds it there. The bed and surface rows are
    not asserted: the measured departures there (session 8) are what the note reports."""
    forces = bagnold.steady_state_forces(25.0, depth=0.04, l0=0.002)
    z = np.array(forces["z_m"])
    bulk = (z > 0.010) & (z < 0.030)
    assert bulk.sum() >= 9
    for form in ("laplacian", "stress"):
        assert np.allclose(np.array(forces[form])[bulk], -1.0, atol=0.01), form


@pytest.mark.parametrize("form", ["laplacian", "stress"])
def test_a_bed_that_extrapolates_the_profile_carries_the_layer_weight(form):
    """Summed over the rows, the viscous force on the exact steady state is minus the layer's
    down-slope weight, all of it handed to the bed, if the no-slip bed extrapolates the linear
    profile into its rows (numerics.mirror_cap = 6 passes the ratios 1 + d_j / d_i up to re):
    within 5 %, the weight of one of the layer's 20 rows (the truncated kernel at the bed and at
    the surface errs by a fraction of a row each). With Morris et al.'s cap of 1.5 the bed holds
    back only 0.68-0.80 of the weight (measured), so this is the cap's effect, not a tolerance."""
    forces = bagnold.steady_state_forces(25.0, depth=0.04, l0=0.002, numerics={"mirror_cap": 6.0})
    rows = len(forces["z_m"])
    assert np.sum(forces[form]) == pytest.approx(-rows, rel=0.05)


@pytest.mark.parametrize("re_over_l0, columns", [(3.1, 12), (2.1, 12), (4.0, 13)])
def test_the_layer_is_wide_enough_for_the_kernel_radius(re_over_l0, columns):
    """A larger radius needs a wider period (3 (re + skin), the scene's check): the layer at
    re = 4.0 l0 is 13 columns wide, the others the default 12, and each scene is accepted."""
    assert bagnold.period_columns({"re_over_l0": re_over_l0}) == columns
    scene = bagnold.layer_scene(25.0, 0.04, 0.002, 1.0, numerics={"re_over_l0": re_over_l0})
    assert scene.geometry.width == pytest.approx(columns * 0.002)


def test_a_larger_density_radius_widens_the_layer_as_a_larger_re_does():
    assert bagnold.period_columns({"density_radius_over_l0": 4.0}) == 13
    assert bagnold.period_columns({"re_over_l0": 2.1, "density_radius_over_l0": "same"}) == 12
    scene = bagnold.layer_scene(25.0, 0.04, 0.002, 1.0, numerics={"density_radius_over_l0": 4.0})
    assert scene.geometry.width == pytest.approx(13 * 0.002)


def test_the_binned_profile_is_the_mean_speed_of_each_bin():
    """Particles at known heights and speeds: each l0-tall bin from the bed up holds their mean,
    and a bin without particles is NaN, not 0 (a 0 would read as a stuck row)."""
    l0 = 0.002
    position = np.array([[0.0, 0.0005], [0.001, 0.0015], [0.0, 0.0025], [0.0, 0.0065]])
    velocity = np.array([[1.0, 0.0], [3.0, 0.0], [5.0, 9.0], [7.0, 0.0]])
    profile = bagnold.binned_profile(position, velocity, l0, rows=4)
    assert profile[:2] == pytest.approx([2.0, 5.0])
    assert np.isnan(profile[2])
    assert profile[3] == pytest.approx(7.0)


def test_the_window_of_bagnolds_own_profile_has_no_shape_error_at_any_speed():
    """window_summary on Bagnold's profile scaled by 0.8 (a layer with the right law at a lower
    level of mu(I)): the shape error is 0, since the shape is u / u_mean, and the mean speed is
    0.8 of the flow rule where the profile is sampled at the bin centres of a fine grid (the
    midpoint rule's error on the depth average of H^(3/2) - (H - z)^(3/2) is O((l0 / H)^2),
    0.01 % at 400 bins)."""
    theta, depth, l0 = math.radians(25.0), 0.04, 0.0001
    centres = (np.arange(400) + 0.5) * l0
    profile = 0.8 * bagnold.bagnold_profile(centres, depth, theta)
    speed = float(profile.mean())
    window = bagnold.window_summary([profile, profile], [speed, speed], depth, l0, theta)
    assert window["shape_rms_error"] == pytest.approx(0.0, abs=1e-12)
    assert window["mean_speed_over_flow_rule"] == pytest.approx(0.8, rel=1e-4)


def test_a_wider_period_is_a_scene_choice():
    """columns widens the period (more particles per row average the arrangement's state); the
    default stays period_columns."""
    wide = bagnold.layer_scene(25.0, 0.04, 0.002, 1.0, columns=36)
    assert wide.geometry.width == pytest.approx(36 * 0.002)
    assert bagnold.layer_scene(25.0, 0.04, 0.002, 1.0).geometry.width == pytest.approx(12 * 0.002)


def test_the_flow_rule_magnifies_a_friction_error_by_its_sensitivity():
    """flow_rule_sensitivity is the slope d ln I / d ln mu of the law (checked by a central
    difference over +-0.1 % of the friction), and held_friction inverts the flow rule: the flow
    rule's own speed holds tan(theta), and a speed 1 + S eps (to first order) holds 1 + eps."""
    theta = math.radians(25.0)
    sensitivity = bagnold.flow_rule_sensitivity(theta)
    step = 1e-3
    lower = bagnold.inertial_number(math.atan(math.tan(theta) * (1 - step)))
    upper = bagnold.inertial_number(math.atan(math.tan(theta) * (1 + step)))
    assert math.log(upper / lower) / math.log((1 + step) / (1 - step)) == pytest.approx(sensitivity, rel=1e-5)
    assert sensitivity == pytest.approx(7.24, abs=0.01)
    assert bagnold.held_friction(1.0, theta) == pytest.approx(1.0, rel=1e-12)
    eps = 1e-4
    assert bagnold.held_friction(1 + sensitivity * eps, theta) == pytest.approx(1 + eps, rel=1e-7)


def test_the_force_budget_reads_the_lattice_exactly_and_the_bed_holds_the_weight():
    """The window's force budget on the layer's first 20 ms (still on its lattice, l0 = 2 mm, 20 mm deep):
    Eq. 15 reads the linear shear u = (y, 0) exactly in the rows whose kernel is whole (the
    square lattice's sum of dy^2 W / r^2 is half of n0 by its symmetry), up to the layer's weakly
    compressible strain under its own weight, g H / c0^2 = 8.7e-4, which a load applied at once
    overshoots to at most twice (an elastic column released from rest): 1.7e-3; and the viscous and
    pressure terms on all the particles above the bed plane hold back at most their weight, as
    the layer accelerates from rest (share in [0, 1]) and slides no faster than without friction."""
    result = bagnold.measure(25.0, depth=0.02, l0=0.002, end_time=0.02, sample=0.01, average_from=0.01,
                             numerics={"particle_shifting": "xu"})
    budget = result["window"]["force_budget"]
    read = np.array([np.nan if v is None else v for v in budget["strain_rate_read"]])
    z = np.array(budget["row_centre_m"])
    whole = (z > 3.1 * 0.002 + 0.5 * 0.002) & (z < 0.02 - 3.1 * 0.002 - 0.5 * 0.002)
    assert np.isfinite(read[whole]).all() and whole.any()
    compression = bagnold.G * 0.02 / bagnold.NUMERICS["sound_speed"] ** 2
    assert read[whole] == pytest.approx(1.0, abs=2 * compression)
    bed_plane = budget["viscous_share"][0] + budget["pressure_share"][0]
    assert 0.0 <= bed_plane <= 1.0 + 1e-6


def test_the_every_step_shares_close_the_layers_momentum_budget():
    """Between two samples the layer's mean down-slope velocity changes by g sin(theta) T
    (1 - viscous share - pressure share) at the bed plane, the shares being the window's
    time-weighted means over every step: a step changes the velocity only by gravity, the viscous
    solve and the pressure terms (no wall is crossed in this layer). What is not exact is the
    pressure share, evaluated at the step's end rather than at the corrector's r*: 4e-5 of the
    weight in steady flow (session 22); 1e-3 of the gravity impulse bounds it with room for the
    transient from rest, where grad p changes fastest."""
    theta_deg, start, end = 25.0, 0.04, 0.1
    result = bagnold.measure(theta_deg, depth=0.02, l0=0.002, end_time=end, sample=0.02, average_from=start,
                             numerics={"particle_shifting": "xu"})
    speeds = [h["mean_speed_m_per_s"] for h in result["history"]]
    times = [h["time_s"] for h in result["history"]]
    change = speeds[int(np.argmin(np.abs(np.array(times) - end)))] - speeds[int(np.argmin(np.abs(np.array(times) - start)))]
    budget = result["window"]["force_budget"]
    impulse = bagnold.G * math.sin(math.radians(theta_deg)) * (end - start)
    predicted = impulse * (1.0 - budget["viscous_share"][0] - budget["pressure_share"][0])
    assert change == pytest.approx(predicted, abs=1e-3 * impulse)


def test_the_spacing_diagnostic_takes_a_grain_below_the_bed_line():
    """A grain put back on the bed's line by the wall-crossing correction can sit a hair below
    y = 0; the nearest-neighbour diagnostic must still measure (it once raised in scipy's
    periodic tree): on a 2-row lattice lowered by 1e-9 m the mean spacing is l0."""
    l0, columns = 0.002, 12
    x, y = np.meshgrid((np.arange(columns) + 0.5) * l0, np.array([0.0, l0]) - 1e-9)
    position = np.column_stack([x.ravel(), y.ravel()])
    mean, closest = bagnold._nearest_neighbour_mean(position, columns * l0, l0)
    assert mean == pytest.approx(1.0) and closest == pytest.approx(1.0)
