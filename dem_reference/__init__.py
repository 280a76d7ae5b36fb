"""LIGGGHTS DEM reference of the WC-MPS scenes: input generation, runner, dump parser,
coarse-graining and the reduced reference the validation compares against.

Data flow (DESIGN.md step 4): :class:`DemSetup` -> :func:`write_run_directory` (LIGGGHTS
script + STL meshes) -> :func:`run_liggghts` -> dumps -> :func:`write_particle_series` (VTK,
solver convention) and :func:`coarse_grain` (depth-averaged fields, ``.vti``) ->
:func:`reduce_to_reference`. :func:`run_reference` does it all; :func:`main` is ``wcmps dem``.
"""

# Marks this package as wcmps's own (the name "dem_reference" is generic): the command line refuses
# to run with a package of this name that lacks it (wcmps.cli.foreign_package).
WCMPS_LAYER = "dem_reference"

from .coarse_grain import Fields, Grid, coarse_grain, read_field_series, read_fields
from .dem_setup import DemSetup, hertz_static_overlap, rayleigh_time
from .discharge import read_discharge_csv, steady_discharge_rate
from .dumps import read_dump, read_particle_vtu, write_particle_series
from .liggghts_input import write_run_directory
from wcmps.dem_options import DemOptions, parse_dem_options
from .pipeline import main, reduce_to_reference, run_reference
from .runner import LiggghtsError, run_liggghts

__all__ = [
    "DemOptions", "DemSetup", "Fields", "Grid", "LiggghtsError", "coarse_grain",
    "hertz_static_overlap", "main", "parse_dem_options", "rayleigh_time", "read_discharge_csv",
    "read_dump", "read_field_series", "read_fields", "read_particle_vtu", "reduce_to_reference",
    "run_liggghts", "run_reference", "steady_discharge_rate", "write_particle_series",
    "write_run_directory",
]
