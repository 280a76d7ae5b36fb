"""The shipped silo scene, coarsened to l0 = 5 mm, discharges for 1 s at a steady rate.

Why a steady rate is the physics to test: in a silo whose fill is higher than about the width
of the orifice, the pressure at the outlet saturates (Janssen) and the mass flow rate does not
depend on the fill height, only on the orifice (Beverloo et al. 1961, Chem. Eng. Sci. 15:260;
the 2-D form Q = C rho_b sqrt(g) (W - k d)^(3/2) per unit depth). Here the fill falls from
0.29 m to about 0.16 m in the second half of the run, still well above the 40 mm orifice, so
the rate in [0.4, 0.7] s and in [0.7, 1.0] s must agree. The tolerance, 15 %, covers the
particle-scale intermittency of the outflow at this resolution: only 8 columns leave through the
orifice, and a single row of 8 particles is 1.4 % of the mass discharged in 0.3 s.

l0 = 5 mm makes the lattice fit both the 150 mm silo (30 columns) and the 40 mm orifice
(8 columns) exactly, and runs in about 20 s on 2 cores; the default l0 = 2 mm run is measured by
``benchmarks/silo_discharge.py``.
"""

from pathlib import Path

import numpy as np
import pytest

from validation import observables
from wcmps import scene as scene_module
from wcmps.simulate import run_scene

SCENE = Path(__file__).resolve().parents[2] / "validation" / "cases" / "silo" / "scene.toml"
L0 = 0.005


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory):
    raw = scene_module._thaw(scene_module.load(SCENE).raw)
    raw["numerics"]["l0"] = L0
    raw["numerics"]["output_interval"] = 0.25
    scene = scene_module.from_dict(raw, source=str(SCENE))
    out = tmp_path_factory.mktemp("silo")
    result = run_scene(scene, out, show_progress=False)
    log = np.genfromtxt(out / "discharge.csv", delimiter=",", names=True)
    return scene, result, log


def mean_rate(log, start: float, stop: float) -> float:
    """Least-squares rate of discharge over [start, stop] s, kg/s per m of depth, by the
    validation layer's own fit (``validation.observables.steady_rate``)."""
    discharge = observables.Discharge(log["time_s"], log["mass_inside_kg_per_m"], log["discharged_mass_kg_per_m"])
    return observables.steady_rate(discharge, (start, stop)).rate


@pytest.mark.slow
def test_silo_runs_one_second_without_blowing_up(coarse_run):
    scene, result, log = coarse_run
    assert result.status == "complete", result.message
    assert result.time >= 1.0 - 1e-9
    assert result.metadata["particles"]["orifice_effective_width"] == pytest.approx(0.04)


@pytest.mark.slow
def test_silo_discharge_rate_is_steady_after_the_start_up(coarse_run):
    _, _, log = coarse_run
    early, late = mean_rate(log, 0.4, 0.7), mean_rate(log, 0.7, 1.0)
    assert early > 0.0
    assert abs(late - early) <= 0.15 * early, (early, late)


@pytest.mark.slow
def test_silo_mass_is_accounted_for(coarse_run):
    """Mass inside + mass discharged = the initial fill at every logged time (kg per m depth):
    particles leave only through the orifice, each with its mass rho0 l0^2."""
    scene, result, log = coarse_run
    fill = result.metadata["particles"]["fluid"] * scene.material.density * L0 ** 2
    total = log["mass_inside_kg_per_m"] + log["discharged_mass_kg_per_m"]
    assert np.allclose(total, fill, rtol=1e-9)
    assert log["discharged_mass_kg_per_m"][-1] > 0.1 * fill
