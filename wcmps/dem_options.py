"""The ``[dem]`` table of a scene file: DEM-only settings, every key typed and ranged.

Geometry, grain size, bulk density, friction angles, end time and output interval come from the
scene's own tables (the continuum run uses the same values); ``[dem]`` holds only what the
continuum model has no counterpart for: contact stiffness and damping, packing, settling,
parallel ranks and seeds. Every key is optional; :data:`DEM_OPTION_KEYS` lists them with their
defaults, units and valid ranges, declared and checked with the scene's own mechanism
(:mod:`wcmps.schema`).

An invalid table raises :class:`wcmps.errors.SceneError` with one line naming the key, e.g.
``dem.restitution = 1.5 is out of range [0.05, 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass

from wcmps.schema import Key, Rule, check_table, describe

MATCH_BULK = "match_bulk"  # particle_density = bulk_density / nominal_packing_fraction


def is_prime(number: int) -> bool:
    """True if ``number`` is prime (trial division; seeds are below 2**31)."""
    if number < 2:
        return False
    if number % 2 == 0:
        return number == 2
    divisor = 3
    while divisor * divisor <= number:
        if number % divisor == 0:
            return False
        divisor += 2
    return True


LIGGGHTS_SEED = Rule(is_prime, "a prime", "LIGGGHTS seeds are primes above 10000")


DEM_OPTION_KEYS: dict[str, Key] = {
    "restitution": Key(
        "float", 0.5, low=0.05, high=1.0,
        doc="normal coefficient of restitution, all contacts (0.5: dense-flow results barely "
            "depend on it and the fill settles far faster than at 0.9)"),
    "rolling_friction": Key(
        "float", 0.0, low=0.0, high=1.0,
        doc="coefficient of rolling friction (constant directional torque model 'cdt'); "
            "0 = smooth spheres, no rolling resistance"),
    "youngs_modulus": Key(
        "float", 5.0e6, low=1.0e5, high=1.0e11, unit="Pa",
        doc="Young's modulus of grains and walls, reduced from glass (~6e10 Pa) so that the "
            "time step stays practical; overlaps stay below ~0.2 % of the diameter at rest"),
    "poisson_ratio": Key("float", 0.25, low=0.0, high=0.49, doc="Poisson's ratio"),
    "timestep_fraction": Key(
        "float", 0.1, low=0.01, high=0.3,
        doc="time step as a fraction of the Rayleigh time (rounded down so that the output "
            "interval is a whole number of steps)"),
    "particle_density": Key(
        "float_or_word", MATCH_BULK, low=100.0, high=20000.0, unit="kg/m^3", word=MATCH_BULK,
        doc="solid density of a grain, or \"match_bulk\" = bulk_density / "
            "nominal_packing_fraction so that the DEM bulk density equals the continuum's"),
    "nominal_packing_fraction": Key(
        "float", 0.60, low=0.45, high=0.70,
        doc="solid fraction assumed for the settled fill: sets the particle count for the "
            "fill height and the matched particle density"),
    "insertion_packing_fraction": Key(
        "float", 0.30, low=0.05, high=0.40,
        doc="solid fraction asked of the loose random insertion (sizes the region the "
            "particles are created in, above the final fill)"),
    "depth": Key("float", 0.04, low=0.004, high=1.0, unit="m",
                 doc="distance between the front and back walls"),
    "ranks": Key("int", 2, low=1, high=256, doc="MPI ranks (results reproduce only at a fixed count)"),
    "settle_ke_threshold": Key(
        "float", 1.0e-11, low=1.0e-16, high=1.0e-6, unit="J",
        doc="settling ends when the mean translational kinetic energy per particle drops below "
            "this (1e-11 J is an rms speed of ~1.7 mm/s for a 2 mm, 1583 kg/m^3 grain)"),
    "settle_max_time": Key(
        "float", 1.0, low=0.01, high=100.0, unit="s",
        doc="settling stops at this simulated time even if the threshold was not reached"),
    "seed": Key("int", 15485863, low=10001, high=2**31 - 1, rule=LIGGGHTS_SEED,
                doc="random seed, a prime above 10000 (further seeds are the next primes)"),
    "restart_interval": Key("float", 0.1, low=0.001, high=100.0, unit="s",
                            doc="simulated time between restart files in the discharge"),
    "thermo_interval": Key(
        "float", 0.001, low=1.0e-5, high=1.0, unit="s",
        doc="time between thermo lines (discharged-mass samples and progress updates)"),
    "counting_plane_drop": Key(
        "float", 0.02, low=0.004, high=1.0, unit="m",
        doc="distance below the bed of the plane that counts and deletes discharged grains"),
    "coarse_grain_width": Key(
        "float", 1.5, low=0.25, high=10.0, unit="grain diameters",
        doc="standard deviation of the Gaussian coarse-graining kernel"),
    "coarse_grain_spacing": Key(
        "float", 1.0, low=0.1, high=10.0, unit="grain diameters",
        doc="cell size of the regular grid the fields are coarse-grained onto"),
    "grain_diameter": Key("float", 0.002, low=1e-4, high=0.05, unit="m", doc="sphere diameter (Table 1: 2 mm)"),
    "wall_friction_angle": Key(
        "float", 0.17, low=0.0, high=1.5, unit="rad",
        doc="grain-wall friction angle (Table 1), for side, front and back walls"),
    "bed_friction_angle": Key("float", 0.17, low=0.0, high=1.5, unit="rad",
                              doc="grain-bed friction angle (Table 1)"),
}


@dataclass(frozen=True)
class DemOptions:
    """Checked ``[dem]`` values; see :data:`DEM_OPTION_KEYS` for units and meaning.

    ``particle_density`` is either a float in kg/m^3 or the string :data:`MATCH_BULK`.
    """

    restitution: float = DEM_OPTION_KEYS["restitution"].default
    rolling_friction: float = DEM_OPTION_KEYS["rolling_friction"].default
    youngs_modulus: float = DEM_OPTION_KEYS["youngs_modulus"].default
    poisson_ratio: float = DEM_OPTION_KEYS["poisson_ratio"].default
    timestep_fraction: float = DEM_OPTION_KEYS["timestep_fraction"].default
    particle_density: float | str = DEM_OPTION_KEYS["particle_density"].default
    nominal_packing_fraction: float = DEM_OPTION_KEYS["nominal_packing_fraction"].default
    insertion_packing_fraction: float = DEM_OPTION_KEYS["insertion_packing_fraction"].default
    depth: float = DEM_OPTION_KEYS["depth"].default
    ranks: int = DEM_OPTION_KEYS["ranks"].default
    settle_ke_threshold: float = DEM_OPTION_KEYS["settle_ke_threshold"].default
    settle_max_time: float = DEM_OPTION_KEYS["settle_max_time"].default
    seed: int = DEM_OPTION_KEYS["seed"].default
    restart_interval: float = DEM_OPTION_KEYS["restart_interval"].default
    thermo_interval: float = DEM_OPTION_KEYS["thermo_interval"].default
    counting_plane_drop: float = DEM_OPTION_KEYS["counting_plane_drop"].default
    coarse_grain_width: float = DEM_OPTION_KEYS["coarse_grain_width"].default
    coarse_grain_spacing: float = DEM_OPTION_KEYS["coarse_grain_spacing"].default
    grain_diameter: float = DEM_OPTION_KEYS["grain_diameter"].default
    wall_friction_angle: float = DEM_OPTION_KEYS["wall_friction_angle"].default
    bed_friction_angle: float = DEM_OPTION_KEYS["bed_friction_angle"].default


def parse_dem_options(table: dict | None) -> DemOptions:
    """Check a ``[dem]`` table (a dict from TOML, or None) and fill in the defaults.

    Raises SceneError (one line naming the key) on an unknown key, a wrong type or a value out
    of range.
    """
    values = check_table("dem", {} if table is None else table, DEM_OPTION_KEYS)
    # the ranges keep the insertion looser than the settled packing: no cross-check needed
    return DemOptions(**values)


def describe_options() -> list[str]:
    """Lines ``key: doc (range; default)`` for ``--help`` texts and the README."""
    return describe(DEM_OPTION_KEYS)
