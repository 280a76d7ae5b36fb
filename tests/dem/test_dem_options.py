"""The [dem] table: defaults, and one-line SceneErrors naming the key and the valid range."""

import math

import pytest

from wcmps.errors import SceneError

from dem_reference.dem_setup import DemSetup
from wcmps.dem_options import DEM_OPTION_KEYS, MATCH_BULK, DemOptions, parse_dem_options


def test_missing_table_gives_the_stated_defaults():
    options = parse_dem_options(None)
    assert options == DemOptions()
    assert options.restitution == 0.5
    assert options.rolling_friction == 0.0
    assert options.youngs_modulus == 5.0e6
    assert options.particle_density == MATCH_BULK
    assert parse_dem_options({}) == options


def test_values_are_taken_and_converted():
    options = parse_dem_options({"restitution": 0.9, "ranks": 4, "particle_density": 2500,
                                 "seed": 32452843, "depth": 0.02})
    assert options.restitution == 0.9
    assert options.ranks == 4 and isinstance(options.ranks, int)
    assert options.particle_density == 2500.0
    assert options.depth == 0.02


def test_unknown_key_names_it_and_lists_the_valid_keys():
    with pytest.raises(SceneError) as caught:
        parse_dem_options({"restitution": 0.5, "stiffness": 1e6})
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("dem.stiffness is not a known key")
    for key in DEM_OPTION_KEYS:
        assert key in message


def test_out_of_range_value_names_key_and_range():
    with pytest.raises(SceneError) as caught:
        parse_dem_options({"restitution": 1.5})
    assert str(caught.value) == "dem.restitution = 1.5 is out of range [0.05, 1]"


@pytest.mark.parametrize("key, value, expected", [
    ("restitution", "high", "dem.restitution = 'high' must be a number in [0.05, 1]"),
    ("ranks", 2.5, "dem.ranks = 2.5 must be an integer in [1, 256]"),
    ("ranks", True, "dem.ranks = True must be an integer in [1, 256]"),
    ("particle_density", "glass",
     "dem.particle_density = 'glass' must be \"match_bulk\" or a number in [100, 20000] kg/m^3"),
    ("youngs_modulus", 1e3, "dem.youngs_modulus = 1000.0 is out of range [100000, 1e+11] Pa"),
    ("settle_ke_threshold", math.nan, "dem.settle_ke_threshold = nan is out of range"),
])
def test_wrong_type_or_range_is_one_line_naming_the_key(key, value, expected):
    with pytest.raises(SceneError) as caught:
        parse_dem_options({key: value})
    assert "\n" not in str(caught.value)
    assert str(caught.value).startswith(expected)


def test_seed_must_be_a_prime_above_10000():
    with pytest.raises(SceneError, match=r"dem.seed = 15485864 must be a prime"):
        parse_dem_options({"seed": 15485864})
    with pytest.raises(SceneError, match=r"dem.seed = 7919 is out of range"):
        parse_dem_options({"seed": 7919})  # prime, but LIGGGHTS wants > 10000


def test_from_options_matches_the_bulk_density_and_takes_tan_of_the_angles():
    setup = DemSetup.from_options(
        parse_dem_options({}), width=0.15, fill_height=0.29, orifice_center=0.075,
        orifice_width=0.04, wall_height=0.4, end_time=1.0, output_interval=0.05,
        grain_diameter=0.002, bulk_density=950.0, internal_friction_angle=0.35,
        wall_friction_angle=0.17, bed_friction_angle=0.2)
    assert setup.particle_density == pytest.approx(950.0 / 0.60)
    assert setup.nominal_bulk_density == pytest.approx(950.0)
    assert setup.particle_friction == pytest.approx(math.tan(0.35))
    assert setup.wall_friction == pytest.approx(math.tan(0.17))
    assert setup.bed_friction == pytest.approx(math.tan(0.2))
    assert setup.coarse_grain_width == pytest.approx(1.5 * 0.002)
    explicit = DemSetup.from_options(
        parse_dem_options({"particle_density": 2500.0}), width=0.15, fill_height=0.29,
        orifice_center=0.075, orifice_width=0.04, wall_height=0.4, end_time=1.0,
        output_interval=0.05, grain_diameter=0.002, bulk_density=950.0,
        internal_friction_angle=0.35, wall_friction_angle=0.17, bed_friction_angle=0.17)
    assert explicit.particle_density == 2500.0


def test_the_keys_are_declared_with_the_scene_schema_and_are_the_fields_of_dem_options():
    import dataclasses

    from wcmps.dem_options import describe_options
    from wcmps.schema import Key

    assert all(isinstance(spec, Key) for spec in DEM_OPTION_KEYS.values())
    assert [field.name for field in dataclasses.fields(DemOptions)] == list(DEM_OPTION_KEYS)
    lines = describe_options()
    assert lines[0].startswith("restitution: normal coefficient of restitution") and "([0.05, 1]; default 0.5)" in lines[0]
    assert any(line.startswith("seed: ") and "[10001, 2.14748e+09]" in line for line in lines)


def test_a_prime_seed_out_of_range_and_a_non_integer_seed_are_refused_by_the_same_rules():
    assert parse_dem_options({"seed": 10007}).seed == 10007                       # the first prime above 10000
    with pytest.raises(SceneError, match=r"^dem.seed = 2147483659 is out of range \[10001, 2.14748e\+09\]$"):
        parse_dem_options({"seed": 2147483659})                                    # a prime above 2**31 - 1
    with pytest.raises(SceneError, match=r"^dem.seed = 10007.5 must be an integer in \[10001, 2.14748e\+09\]$"):
        parse_dem_options({"seed": 10007.5})
    with pytest.raises(SceneError) as caught:
        parse_dem_options({"seed": 15485864})
    assert str(caught.value) == ("dem.seed = 15485864 must be a prime in [10001, 2.14748e+09] "
                                 "(LIGGGHTS seeds are primes above 10000)")
