"""Small scenes shared by the DEM reference tests (a module with a unique name, so that it
cannot be confused with another folder's helpers)."""

from dem_reference.dem_setup import DemSetup


def tiny_silo(**changes) -> DemSetup:
    """A few hundred grains: a 30 x 10 mm silo filled 20 mm high, a 14 mm (7 d) slot."""
    values = dict(width=0.03, depth=0.01, fill_height=0.02, orifice_center=0.015,
                  orifice_width=0.014, wall_height=0.03, end_time=0.1, output_interval=0.05,
                  settle_max_time=0.3, ranks=1)
    values.update(changes)
    return DemSetup(**values)
