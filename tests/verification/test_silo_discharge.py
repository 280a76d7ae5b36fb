"""The shipped silo scene, as shipped (l0 = 2 mm), discharges for 1 s at a steady rate.

Why a steady rate is the physics to test: in a silo whose fill is higher than about the width
of the orifice, the pressure at the outlet saturates (Janssen) and the mass flow rate does not
depend on the fill height, only on the orifice (Beverloo et al. 1961, Chem. Eng. Sci. 15:260;
the 2-D form Q = C rho_b sqrt(g) (W - k d)^(3/2) per unit depth). Here the fill falls from
0.29 m to about 0.16 m in the second half of the run, still well above the 40 mm orifice, so
the rate in [0.4, 0.7] s and in [0.7, 1.0] s must agree. The tolerance, 15 %, covers the
intermittency of the outflow over 0.3 s windows (the 0.1 s rates of the 2 mm run scatter by
+-10 % about their mean: benchmarks/measured/session12_2026-12-19.md).

Why 2 mm and not a coarser, cheaper copy: until session 12 this test ran the scene at
l0 = 5 mm (8 particles across the orifice, ~1 minute). With the front/back friction converged
in dt (the scene's drag in the implicit solve) the 5 mm silo is not steady: arches a few
particles wide stall it as the fill drops (25.4 against 21.1 kg/s/m over the two windows),
which the DEM's silo does not do, and which the scene at its own 2 mm does not do either
(+3.5 %). The split step that the 5 mm test passed with did not resolve that arrest. So the
test runs what users run; the 5 mm behaviour is recorded in the README.
"""

from pathlib import Path

import numpy as np
import pytest

from validation import observables
from wcmps import scene as scene_module
from wcmps.simulate import run_scene

SCENE = Path(__file__).resolve().parents[2] / "validation" / "cases" / "silo" / "scene.toml"


@pytest.fixture(scope="module")
def shipped_run(tmp_path_factory):
    raw = scene_module._thaw(scene_module.load(SCENE).raw)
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
def test_silo_runs_one_second_without_blowing_up(shipped_run):
    scene, result, log = shipped_run
    assert result.status == "complete", result.message
    assert result.time >= 1.0 - 1e-9
    # the 40 mm orifice opens 20 whole 2 mm lattice columns, its middle 1 mm off the axis
    assert result.metadata["particles"]["orifice_effective_width"] == pytest.approx(0.04)
    assert result.metadata["particles"]["orifice_effective_center"] == pytest.approx(0.076)


@pytest.mark.slow
def test_silo_discharge_rate_is_steady_after_the_start_up(shipped_run):
    _, _, log = shipped_run
    early, late = mean_rate(log, 0.4, 0.7), mean_rate(log, 0.7, 1.0)
    assert early > 0.0
    assert abs(late - early) <= 0.15 * early, (early, late)


@pytest.mark.slow
def test_silo_mass_is_accounted_for(shipped_run):
    """Mass inside + mass discharged = the initial fill at every logged time (kg per m depth):
    particles leave only through the orifice, each with its mass rho0 l0^2."""
    scene, result, log = shipped_run
    fill = result.metadata["particles"]["fluid"] * scene.material.density * scene.numerics.l0 ** 2
    total = log["mass_inside_kg_per_m"] + log["discharged_mass_kg_per_m"]
    assert np.allclose(total, fill, rtol=1e-9)
    assert log["discharged_mass_kg_per_m"][-1] > 0.1 * fill
