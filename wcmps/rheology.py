"""Viscosity models (METHOD.md section 5), chosen by name from the scene.

Each model is a :class:`Model`: its parameter schema (the extra keys of ``[material]``), a
consistency check, and ``bind(parameters)`` returning a per-particle function

    viscosity(strain_rate, mech_pressure, out) -> None

that fills ``out[i]`` (Pa s) for every fluid particle i from the strain-rate magnitude
``strain_rate[i] = ||E||`` (1/s, Eq. 11) and the smoothed mechanical pressure
``mech_pressure[i]`` (Pa, Eq. 16). All arrays have shape (n_fluid,).

``needs_strain_rate`` / ``needs_mech_pressure`` tell the solver which per-step loops the model
requires, so that a Newtonian run does not pay for a strain-rate pass it does not use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np
from numba import njit, prange

from .schema import Key

ViscosityFunction = Callable[[np.ndarray, np.ndarray, np.ndarray], None]


@dataclass(frozen=True)
class Model:
    name: str
    schema: dict[str, Key]
    bind: Callable[[Mapping[str, Any]], ViscosityFunction]
    needs_strain_rate: bool
    needs_mech_pressure: bool
    check: Callable[[Mapping[str, Any]], None] = lambda parameters: None


# ---------------------------------------------------------------- Newtonian

@njit(parallel=True, cache=True)
def _fill_constant(value, out):
    for i in prange(out.shape[0]):
        out[i] = value


def _bind_newtonian(parameters: Mapping[str, Any]) -> ViscosityFunction:
    mu = float(parameters["viscosity"])

    def viscosity(strain_rate, mech_pressure, out):
        _fill_constant(mu, out)

    return viscosity


NEWTONIAN = Model(
    name="newtonian",
    schema={"viscosity": Key("float", low=0.0, high=1e9, unit="Pa s", doc="dynamic viscosity mu")},
    bind=_bind_newtonian,
    needs_strain_rate=False,
    needs_mech_pressure=False,
)

MODELS: dict[str, Model] = {NEWTONIAN.name: NEWTONIAN}
