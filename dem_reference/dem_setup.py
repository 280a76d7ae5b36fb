"""The DEM scene in SI units: a frozen :class:`DemSetup` and the numbers derived from it.

Coordinates. The continuum solver's plane is x = across the width (0..W), y = vertical (bed at
y = 0). The LIGGGHTS run uses x = across the width, y = depth (front wall at 0, back wall at D)
and z = vertical (bed at z = 0); every file this package writes for users (VTK, CSV) is
converted back to the solver's convention, (x, y_vertical, z_depth).

Density matching. The continuum carries a bulk density (950 kg/m^3 in Table 1), the DEM a solid
density per grain. With ``particle_density = "match_bulk"`` the grain density is
``bulk_density / nominal_packing_fraction`` (950 / 0.60 = 1583 kg/m^3), so that a settled DEM
fill at the nominal packing has the continuum's bulk density and discharge rates in kg/s are
comparable. The packing fraction actually reached is measured after settling and recorded in
the run metadata (:func:`dem_reference.pipeline.run_reference`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wcmps.errors import SceneError

from wcmps.dem_options import MATCH_BULK, DemOptions, is_prime

STANDARD_GRAVITY = 9.81  # m/s^2, the scenes' |g|
# LIGGGHTS needs about 1 kB per grain and the default 250,000-grain silo takes hours on 2
# cores; 1e7 grains (~10 GB, weeks) is beyond any reference this package is meant to make.
MAX_GRAINS = 10_000_000


def rayleigh_time(radius: float, density: float, youngs_modulus: float,
                  poisson_ratio: float) -> float:
    """Rayleigh-wave time of a sphere, in s.

    T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)): the time a
    Rayleigh wave takes to cross a grain (Li, Xu & Thornton 2005, Powder Technol. 160:219,
    after Thornton & Randall). DEM time steps are usually 10-20 % of it.
    """
    shear_modulus = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return (math.pi * radius * math.sqrt(density / shear_modulus)
            / (0.1631 * poisson_ratio + 0.8766))


def effective_modulus(youngs_modulus: float, poisson_ratio: float) -> float:
    """Hertz effective modulus E* of two bodies of the same material, in Pa.

    1/E* = 2 (1 - nu^2) / E (grain-grain and grain-wall alike: LIGGGHTS gives walls a material).
    """
    return youngs_modulus / (2.0 * (1.0 - poisson_ratio ** 2))


def hertz_static_overlap(mass: float, radius: float, youngs_modulus: float,
                         poisson_ratio: float, gravity: float = STANDARD_GRAVITY) -> float:
    """Overlap of a sphere resting on a flat wall under its weight, in m.

    Hertz: m g = (4/3) E* sqrt(R) delta^(3/2)  =>  delta = (3 m g / (4 E* sqrt(R)))^(2/3).
    """
    modulus = effective_modulus(youngs_modulus, poisson_ratio)
    return (3.0 * mass * gravity / (4.0 * modulus * math.sqrt(radius))) ** (2.0 / 3.0)


def next_prime(number: int) -> int:
    """The smallest prime strictly above ``number``."""
    candidate = number + 1
    while not is_prime(candidate):
        candidate += 1
    return candidate


def _whole_multiple(name: str, interval: float, unit_interval: float) -> int:
    """interval / unit_interval as an integer, or a SceneError if it is not one."""
    ratio = interval / unit_interval
    count = round(ratio)
    if count < 1 or abs(ratio - count) > 1e-6 * max(1.0, ratio):
        raise SceneError(f"{name} = {interval!r} s must be a whole multiple of the DEM "
                         f"thermo interval {unit_interval!r} s")
    return count


@dataclass(frozen=True)
class DemSetup:
    """Everything the LIGGGHTS reference run needs, SI units (m, s, kg, Pa, J).

    Defaults are the validation silo (METHOD.md section 8, Table 1) with the ``[dem]``
    defaults of :mod:`wcmps.dem_options`.
    """

    # geometry (m); the orifice is a slot across the full depth, centred at orifice_center
    width: float = 0.15
    depth: float = 0.04
    fill_height: float = 0.29
    orifice_center: float = 0.075
    orifice_width: float = 0.04
    wall_height: float = 0.40
    counting_plane_drop: float = 0.02
    # grains
    grain_diameter: float = 0.002
    particle_density: float = 950.0 / 0.60          # kg/m^3, matched to the bulk density
    bulk_density: float = 950.0                     # kg/m^3, the continuum's (Table 1)
    nominal_packing_fraction: float = 0.60
    insertion_packing_fraction: float = 0.30
    # contacts: Hertz with tangential history, friction = tan(friction angle)
    particle_friction: float = math.tan(0.35)
    wall_friction: float = math.tan(0.17)
    bed_friction: float = math.tan(0.17)
    youngs_modulus: float = 5.0e6
    poisson_ratio: float = 0.25
    restitution: float = 0.5
    rolling_friction: float = 0.0
    # time (s) and energy (J)
    timestep_fraction: float = 0.1
    settle_ke_threshold: float = 1.0e-11
    settle_max_time: float = 1.0
    end_time: float = 1.0
    output_interval: float = 0.05
    thermo_interval: float = 0.001
    restart_interval: float = 0.1
    gravity: float = STANDARD_GRAVITY
    # run
    ranks: int = 2
    seed: int = 15485863
    # coarse-graining (m)
    coarse_grain_width: float = 0.003
    coarse_grain_spacing: float = 0.002

    def __post_init__(self) -> None:
        positive = ("width", "depth", "fill_height", "orifice_width", "wall_height",
                    "grain_diameter", "particle_density", "bulk_density", "youngs_modulus",
                    "end_time", "output_interval", "thermo_interval", "restart_interval",
                    "gravity", "coarse_grain_width", "coarse_grain_spacing")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise SceneError(f"dem setup: {name} = {getattr(self, name)!r} must be > 0")
        half = 0.5 * self.orifice_width
        if self.orifice_center - half < 0.0 or self.orifice_center + half > self.width:
            raise SceneError(f"dem setup: orifice [{self.orifice_center - half:g}, "
                             f"{self.orifice_center + half:g}] m must lie within the bed "
                             f"[0, {self.width:g}] m")
        if self.fill_height > self.wall_height:
            raise SceneError(f"dem setup: fill_height = {self.fill_height!r} m exceeds "
                             f"wall_height = {self.wall_height!r} m")
        if min(self.width, self.depth) < 3.0 * self.grain_diameter:
            raise SceneError("dem setup: width and depth must be at least 3 grain diameters")
        if not is_prime(self.seed) or self.seed <= 10000:
            raise SceneError(f"dem setup: seed = {self.seed!r} must be a prime above 10000")
        if not 0.0 < self.insertion_packing_fraction < self.nominal_packing_fraction < 0.75:
            raise SceneError("dem setup: need 0 < insertion_packing_fraction < "
                             "nominal_packing_fraction < 0.75")
        for name in ("output_interval", "end_time", "restart_interval"):
            _whole_multiple(f"dem setup: {name}", getattr(self, name), self.thermo_interval)
        if self.particle_count > MAX_GRAINS:
            raise SceneError(f"dem setup: {self.particle_count:.3g} grains of dem.grain_diameter = "
                             f"{self.grain_diameter:g} m fill the silo, over the limit of {MAX_GRAINS:.0e}; "
                             "raise dem.grain_diameter")

    @classmethod
    def from_options(cls, options: DemOptions, *, width: float, fill_height: float,
                     orifice_center: float, orifice_width: float, wall_height: float,
                     end_time: float, output_interval: float, grain_diameter: float,
                     bulk_density: float, internal_friction_angle: float,
                     wall_friction_angle: float, bed_friction_angle: float,
                     gravity: float = STANDARD_GRAVITY) -> "DemSetup":
        """Combine scene values (SI; angles in rad) with the checked ``[dem]`` options.

        Friction coefficients are tan(angle): particle-particle from the internal friction
        angle, particle-wall and particle-bed from theirs. The particle density follows the
        density-matching rule of this module's docstring unless ``[dem]`` sets it.
        """
        if options.particle_density == MATCH_BULK:
            particle_density = bulk_density / options.nominal_packing_fraction
        else:
            particle_density = float(options.particle_density)
        return cls(
            width=width, depth=options.depth, fill_height=fill_height,
            orifice_center=orifice_center, orifice_width=orifice_width,
            wall_height=wall_height, counting_plane_drop=options.counting_plane_drop,
            grain_diameter=grain_diameter, particle_density=particle_density,
            bulk_density=bulk_density,
            nominal_packing_fraction=options.nominal_packing_fraction,
            insertion_packing_fraction=options.insertion_packing_fraction,
            particle_friction=math.tan(internal_friction_angle),
            wall_friction=math.tan(wall_friction_angle),
            bed_friction=math.tan(bed_friction_angle),
            youngs_modulus=options.youngs_modulus, poisson_ratio=options.poisson_ratio,
            restitution=options.restitution, rolling_friction=options.rolling_friction,
            timestep_fraction=options.timestep_fraction,
            settle_ke_threshold=options.settle_ke_threshold,
            settle_max_time=options.settle_max_time, end_time=end_time,
            output_interval=output_interval, thermo_interval=options.thermo_interval,
            restart_interval=options.restart_interval, gravity=gravity,
            ranks=options.ranks, seed=options.seed,
            coarse_grain_width=options.coarse_grain_width * grain_diameter,
            coarse_grain_spacing=options.coarse_grain_spacing * grain_diameter,
        )

    # --- grains -----------------------------------------------------------------------------
    @property
    def grain_radius(self) -> float:
        """R = d / 2, in m."""
        return 0.5 * self.grain_diameter

    @property
    def grain_volume(self) -> float:
        """(pi / 6) d^3, in m^3."""
        return math.pi / 6.0 * self.grain_diameter ** 3

    @property
    def particle_mass(self) -> float:
        """Mass of one grain, in kg."""
        return self.particle_density * self.grain_volume

    @property
    def nominal_bulk_density(self) -> float:
        """particle_density * nominal_packing_fraction, in kg/m^3 (= bulk_density when matched)."""
        return self.particle_density * self.nominal_packing_fraction

    @property
    def particle_count(self) -> int:
        """Grains to insert so that the settled fill at the nominal packing is fill_height high."""
        fill_volume = self.width * self.depth * self.fill_height
        return max(1, round(self.nominal_packing_fraction * fill_volume / self.grain_volume))

    # --- time step --------------------------------------------------------------------------
    @property
    def rayleigh_time(self) -> float:
        """Rayleigh time of one grain, in s (see :func:`rayleigh_time`)."""
        return rayleigh_time(self.grain_radius, self.particle_density, self.youngs_modulus,
                             self.poisson_ratio)

    @property
    def steps_per_thermo(self) -> int:
        """Steps between thermo lines: the fewest that keep dt <= timestep_fraction * T_R."""
        largest_step = self.timestep_fraction * self.rayleigh_time
        return max(1, math.ceil(self.thermo_interval / largest_step * (1.0 - 1e-12)))

    @property
    def timestep(self) -> float:
        """dt in s: thermo_interval / steps_per_thermo, so outputs fall on whole steps."""
        return self.thermo_interval / self.steps_per_thermo

    def steps_for(self, interval: float) -> int:
        """Whole steps in ``interval`` s, which must be a multiple of the thermo interval.

        Every run length and output period of the script is such a multiple: LIGGGHTS'
        check/timestep/gran stops the run otherwise.
        """
        thermo_lines = _whole_multiple("interval", interval, self.thermo_interval)
        return thermo_lines * self.steps_per_thermo

    @property
    def steps_per_output(self) -> int:
        return self.steps_for(self.output_interval)

    @property
    def discharge_steps(self) -> int:
        return self.steps_for(self.end_time)

    @property
    def steps_per_restart(self) -> int:
        return self.steps_for(self.restart_interval)

    # --- stages -----------------------------------------------------------------------------
    @property
    def insertion_bottom(self) -> float:
        """Height of the insertion region's floor above the bed, in m (one diameter)."""
        return self.grain_diameter

    @property
    def insertion_height(self) -> float:
        """Height of the insertion region, in m: it holds particle_count grains at the loose
        insertion packing, so the settled bed reaches about fill_height.

        The cross-section counted is (W - d) (D - d): insert/pack keeps whole grains inside the
        region, and near its walls it fits fewer than in the bulk (sized on W D, a small box
        received 97 % of the grains asked for).
        """
        loose_volume = self.particle_count * self.grain_volume / self.insertion_packing_fraction
        section = (self.width - self.grain_diameter) * (self.depth - self.grain_diameter)
        return max(2.0 * self.grain_diameter, loose_volume / section)

    @property
    def insertion_top(self) -> float:
        return self.insertion_bottom + self.insertion_height

    @property
    def settle_check_interval(self) -> float:
        """Simulated time between kinetic-energy checks while settling, in s."""
        return self.thermo_interval * max(1, round(0.01 / self.thermo_interval))

    @property
    def settle_min_time(self) -> float:
        """Settling always lasts at least this long, in s.

        The grains are created at rest, so the kinetic energy is below any threshold before they
        fall: wait the free-fall time from the top of the insertion region to the bed, plus
        two checks, then start testing. Never beyond settle_max_time.
        """
        fall = math.sqrt(2.0 * self.insertion_top / self.gravity)
        wanted = fall + 2.0 * self.settle_check_interval
        checks = math.ceil(wanted / self.settle_check_interval - 1e-9)
        return min(checks * self.settle_check_interval, self.settle_max_time_rounded)

    @property
    def settle_max_time_rounded(self) -> float:
        """settle_max_time rounded up to whole kinetic-energy checks, in s."""
        checks = max(1, math.ceil(self.settle_max_time / self.settle_check_interval - 1e-9))
        return checks * self.settle_check_interval

    # --- run --------------------------------------------------------------------------------
    @property
    def seeds(self) -> tuple[int, int, int]:
        """Three distinct primes above 10000: particle template, distribution, insertion."""
        second = next_prime(self.seed)
        return self.seed, second, next_prime(second)

    @property
    def neighbour_skin(self) -> float:
        """Verlet skin in m: one grain radius (grains move far less than that per rebuild)."""
        return self.grain_radius

    @property
    def box_margin(self) -> float:
        """Clearance between the walls and the simulation box, in m."""
        return 2.0 * self.grain_diameter

    @property
    def box_bounds(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi)) of the LIGGGHTS box, in m (z vertical)."""
        margin = self.box_margin
        top = max(self.wall_height, self.insertion_top) + margin
        return ((-margin, self.width + margin), (-margin, self.depth + margin),
                (-self.counting_plane_drop - margin, top))

    def summary(self) -> dict:
        """The stated parameters and derived numbers, for the run metadata JSON."""
        derived = {
            "particle_count_target": self.particle_count,
            "particle_mass_kg": self.particle_mass,
            "rayleigh_time_s": self.rayleigh_time,
            "timestep_s": self.timestep,
            "timestep_over_rayleigh": self.timestep / self.rayleigh_time,
            "steps_per_output": self.steps_per_output,
            "discharge_steps": self.discharge_steps,
            "insertion_region_m": [self.insertion_bottom, self.insertion_top],
            "settle_min_time_s": self.settle_min_time,
            "settle_max_time_s": self.settle_max_time_rounded,
            "nominal_bulk_density_kg_m3": self.nominal_bulk_density,
        }
        fields = {name: getattr(self, name) for name in self.__dataclass_fields__}
        return {"setup": fields, "derived": derived}
