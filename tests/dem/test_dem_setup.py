"""Derived numbers of DemSetup: Rayleigh time, time step, particle count, checks."""

import math

import pytest

from wcmps.errors import SceneError

from dem_reference.dem_setup import DemSetup, hertz_static_overlap, rayleigh_time


def test_rayleigh_time_matches_the_figure_in_the_notes():
    # LIGGGHTS_NOTES.md: E = 5 MPa, nu = 0.25, 2 mm spheres of 2500 kg/m^3 -> 1.21e-4 s
    assert rayleigh_time(0.001, 2500.0, 5e6, 0.25) == pytest.approx(1.21e-4, rel=5e-3)


def test_rayleigh_time_scales_as_radius_times_sqrt_density_over_modulus():
    base = rayleigh_time(0.001, 1000.0, 1e7, 0.3)
    assert rayleigh_time(0.002, 4000.0, 1e7, 0.3) == pytest.approx(4.0 * base)
    assert rayleigh_time(0.001, 1000.0, 4e7, 0.3) == pytest.approx(0.5 * base)


def test_timestep_is_below_the_fraction_and_outputs_fall_on_whole_steps():
    setup = DemSetup()
    assert setup.timestep <= setup.timestep_fraction * setup.rayleigh_time
    # rounding down to whole steps per thermo interval costs at most one step in ~100
    assert setup.timestep > 0.98 * setup.timestep_fraction * setup.rayleigh_time
    assert setup.steps_per_output * setup.timestep == pytest.approx(setup.output_interval)
    assert setup.discharge_steps * setup.timestep == pytest.approx(setup.end_time)
    assert setup.steps_per_output % setup.steps_per_thermo == 0


def test_particle_count_fills_the_height_at_the_nominal_packing():
    setup = DemSetup()
    grains_volume = setup.particle_count * math.pi / 6.0 * setup.grain_diameter ** 3
    height = grains_volume / (setup.nominal_packing_fraction * setup.width * setup.depth)
    assert height == pytest.approx(setup.fill_height, rel=1e-4)
    assert 240_000 < setup.particle_count < 260_000  # the ~250,000 grains of the brief


def test_insertion_region_is_taller_than_the_fill_by_the_packing_ratio():
    setup = DemSetup()
    ratio = setup.nominal_packing_fraction / setup.insertion_packing_fraction
    assert setup.insertion_height == pytest.approx(ratio * setup.fill_height, rel=0.1)
    assert setup.insertion_top > setup.fill_height
    assert setup.settle_min_time >= math.sqrt(2.0 * setup.insertion_top / setup.gravity)


def test_hertz_overlap_balances_the_weight():
    mass, radius, modulus, poisson = 6.6e-6, 0.001, 5e6, 0.25
    overlap = hertz_static_overlap(mass, radius, modulus, poisson)
    effective = modulus / (2.0 * (1.0 - poisson ** 2))
    force = 4.0 / 3.0 * effective * math.sqrt(radius) * overlap ** 1.5
    assert force == pytest.approx(mass * 9.81, rel=1e-12)


@pytest.mark.parametrize("changes, text", [
    ({"orifice_center": 0.14}, "orifice"),
    ({"fill_height": 0.5}, "fill_height"),
    ({"seed": 10007 * 3}, "seed"),
    ({"output_interval": 0.0505}, "output_interval"),
])
def test_inconsistent_setups_are_refused(changes, text):
    with pytest.raises(SceneError, match=text):
        DemSetup(**changes)
