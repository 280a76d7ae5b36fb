"""Validation: each case compares a WC-MPS run with its reference (experiment or DEM).

Modules: ``dam_break`` (Martin & Moyce 1952), ``hb_channel`` (analytic Herschel-Bulkley flow),
and for the silo against the LIGGGHTS DEM reference ``observables`` (free surface, vertical
velocity profiles and discharge, from both codes' VTK series by the same functions), ``metrics``
(NRMSE, METHOD.md Eq. 22), ``report`` (Markdown + self-contained HTML with plots) and
``campaign`` (cases and studies, run on local processes or a Dask cluster).
"""

# Marks this package as wcmps's own (the name "validation" is generic): the command line refuses
# to run with a package of this name that lacks it (wcmps.cli.foreign_package).
WCMPS_LAYER = "validation"


class ValidationError(ValueError):
    """Input a validation cannot use (a missing reference, a VTK series without a field it
    needs, a time outside a run): the message is one line meant for the user."""
