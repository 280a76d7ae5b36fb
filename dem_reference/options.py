"""The ``[dem]`` table of a scene file: DEM-only settings, every key typed and ranged.

Geometry, grain size, bulk density, friction angles, end time and output interval come from the
scene's own tables (the continuum run uses the same values); ``[dem]`` holds only what the
continuum model has no counterpart for: contact stiffness and damping, packing, settling,
parallel ranks and seeds. Every key is optional; :data:`DEM_OPTION_KEYS` lists them with their
defaults, units and valid ranges.

An invalid table raises :class:`wcmps.errors.SceneError` with one line naming the key, e.g.
``dem.restitution = 1.5 is out of range [0.05, 1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from wcmps.errors import SceneError

MATCH_BULK = "match_bulk"  # particle_density = bulk_density / nominal_packing_fraction


@dataclass(frozen=True)
class OptionKey:
    """One key of ``[dem]``: kind is "float", "int", "prime" or "float_or_match_bulk"."""

    kind: str
    default: Any
    low: float
    high: float
    unit: str = ""
    doc: str = ""

    def range_text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"[{self.low:g}, {self.high:g}]{unit}"


DEM_OPTION_KEYS: dict[str, OptionKey] = {
    "restitution": OptionKey(
        "float", 0.5, 0.05, 1.0,
        doc="normal coefficient of restitution, all contacts (0.5: dense-flow results barely "
            "depend on it and the fill settles far faster than at 0.9)"),
    "rolling_friction": OptionKey(
        "float", 0.0, 0.0, 1.0,
        doc="coefficient of rolling friction (constant directional torque model 'cdt'); "
            "0 = smooth spheres, no rolling resistance"),
    "youngs_modulus": OptionKey(
        "float", 5.0e6, 1.0e5, 1.0e11, "Pa",
        doc="Young's modulus of grains and walls, reduced from glass (~6e10 Pa) so that the "
            "time step stays practical; overlaps stay below ~0.2 % of the diameter at rest"),
    "poisson_ratio": OptionKey("float", 0.25, 0.0, 0.49, doc="Poisson's ratio"),
    "timestep_fraction": OptionKey(
        "float", 0.1, 0.01, 0.3,
        doc="time step as a fraction of the Rayleigh time (rounded down so that the output "
            "interval is a whole number of steps)"),
    "particle_density": OptionKey(
        "float_or_match_bulk", MATCH_BULK, 100.0, 20000.0, "kg/m^3",
        doc="solid density of a grain, or \"match_bulk\" = bulk_density / "
            "nominal_packing_fraction so that the DEM bulk density equals the continuum's"),
    "nominal_packing_fraction": OptionKey(
        "float", 0.60, 0.45, 0.70,
        doc="solid fraction assumed for the settled fill: sets the particle count for the "
            "fill height and the matched particle density"),
    "insertion_packing_fraction": OptionKey(
        "float", 0.30, 0.05, 0.40,
        doc="solid fraction asked of the loose random insertion (sizes the region the "
            "particles are created in, above the final fill)"),
    "depth": OptionKey("float", 0.04, 0.004, 1.0, "m",
                       doc="distance between the front and back walls"),
    "ranks": OptionKey("int", 2, 1, 256, doc="MPI ranks (results reproduce only at a fixed count)"),
    "settle_ke_threshold": OptionKey(
        "float", 1.0e-11, 1.0e-16, 1.0e-6, "J",
        doc="settling ends when the mean translational kinetic energy per particle drops below "
            "this (1e-11 J is an rms speed of ~1.7 mm/s for a 2 mm, 1583 kg/m^3 grain)"),
    "settle_max_time": OptionKey(
        "float", 1.0, 0.01, 100.0, "s",
        doc="settling stops at this simulated time even if the threshold was not reached"),
    "seed": OptionKey("prime", 15485863, 10001, 2**31 - 1,
                      doc="random seed, a prime above 10000 (further seeds are the next primes)"),
    "restart_interval": OptionKey("float", 0.1, 0.001, 100.0, "s",
                                  doc="simulated time between restart files in the discharge"),
    "thermo_interval": OptionKey(
        "float", 0.001, 1.0e-5, 1.0, "s",
        doc="time between thermo lines (discharged-mass samples and progress updates)"),
    "counting_plane_drop": OptionKey(
        "float", 0.02, 0.004, 1.0, "m",
        doc="distance below the bed of the plane that counts and deletes discharged grains"),
    "coarse_grain_width": OptionKey(
        "float", 1.5, 0.25, 10.0, "grain diameters",
        doc="standard deviation of the Gaussian coarse-graining kernel"),
    "coarse_grain_spacing": OptionKey(
        "float", 1.0, 0.1, 10.0, "grain diameters",
        doc="cell size of the regular grid the fields are coarse-grained onto"),
    "grain_diameter": OptionKey("float", 0.002, 1e-4, 0.05, "m", doc="sphere diameter (Table 1: 2 mm)"),
    "wall_friction_angle": OptionKey(
        "float", 0.17, 0.0, 1.5, "rad", doc="grain-wall friction angle (Table 1), for side, front and back walls"),
    "bed_friction_angle": OptionKey("float", 0.17, 0.0, 1.5, "rad", doc="grain-bed friction angle (Table 1)"),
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


def _check_number(name: str, spec: OptionKey, value: Any, integer: bool) -> float | int:
    """Type- and range-check one number; the message names the key and the valid range."""
    kind_text = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{name} = {value!r} must be {kind_text} in {spec.range_text()}")
    if integer and not float(value).is_integer():
        raise SceneError(f"{name} = {value!r} must be {kind_text} in {spec.range_text()}")
    if not (math.isfinite(value) and spec.low <= value <= spec.high):
        raise SceneError(f"{name} = {value!r} is out of range {spec.range_text()}")
    return int(value) if integer else float(value)


def check_option(key: str, value: Any) -> float | int | str:
    """Check the value of one known ``[dem]`` key and return it converted."""
    spec = DEM_OPTION_KEYS[key]
    name = f"dem.{key}"
    if spec.kind == "float_or_match_bulk":
        if value == MATCH_BULK:
            return MATCH_BULK
        if isinstance(value, str):
            raise SceneError(f"{name} = {value!r} must be \"{MATCH_BULK}\" or a number in "
                             f"{spec.range_text()}")
        return _check_number(name, spec, value, integer=False)
    if spec.kind == "prime":
        number = _check_number(name, spec, value, integer=True)
        if not is_prime(number):
            raise SceneError(f"{name} = {value!r} must be a prime in {spec.range_text()} "
                             "(LIGGGHTS seeds are primes above 10000)")
        return number
    return _check_number(name, spec, value, integer=spec.kind == "int")


def parse_dem_options(table: dict | None) -> DemOptions:
    """Check a ``[dem]`` table (a dict from TOML, or None) and fill in the defaults.

    Raises SceneError (one line naming the key) on an unknown key, a wrong type or a value out
    of range.
    """
    table = {} if table is None else table
    if not isinstance(table, dict):
        raise SceneError("[dem] must be a table of keys")
    unknown = sorted(set(table) - set(DEM_OPTION_KEYS))
    if unknown:
        raise SceneError(f"dem.{unknown[0]} is not a known key; valid keys of [dem]: "
                         + ", ".join(DEM_OPTION_KEYS))
    values = {key: check_option(key, value) for key, value in table.items()}
    # the ranges keep the insertion looser than the settled packing: no cross-check needed
    return DemOptions(**values)


def describe_options() -> list[str]:
    """Lines ``key: doc (range; default)`` for ``--help`` texts and the README."""
    lines = []
    for key, spec in DEM_OPTION_KEYS.items():
        lines.append(f"{key}: {spec.doc} ({spec.range_text()}; default {spec.default!r})")
    return lines
