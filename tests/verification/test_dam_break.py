"""Dam break (column height = 2 x width) against Martin & Moyce (1952), Fig. 3.

The shipped scene (validation/cases/dam_break/scene.toml) at l0 = a/20 (800 particles), run to
T = 4.8. The surge-front position is compared with both digitised series of the experiment
(a = 1.125 in and a = 2.25 in) over the points inside the run and before the front nears the far
wall; the test asserts the mean relative error |Z_sim - Z_exp| / Z_exp.

Tolerance 12 %: the experiment's two column sizes differ from each other by up to 9 % (mean
4 %) at the same T, a scale effect (viscosity, surface tension, bed roughness) the inviscid
scaling T, Z does not remove; and the early points (T < 1.5) include the lag of the lifted gate
that an instantaneous release cannot have (the simulation is 5-10 % ahead there). Measured with
this solver: 5.5 % / 8.0 % at a/20 and 7.4 % / 9.0 % at a/40 (1.125 in / 2.25 in series).
"""

import numpy as np
import pytest

from wcmps import scene as scene_module
from validation import dam_break

TOLERANCE = 0.12


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    scene = scene_module.load(dam_break.SCENE_FILE)
    a, _ = dam_break.column_of(scene)
    scene = scene.with_numerics(l0=a / 20)
    out = tmp_path_factory.mktemp("dam_break")
    return dam_break.validate(scene, out, show_progress=False), out


def test_shipped_data_is_the_shared_data():
    shared = dam_break.CASE_DIR.parents[2].parent / "shared" / "data" / "martin_moyce_1952.csv"
    if not shared.is_file():
        pytest.skip("../shared is not beside this checkout")  # the copy is then the only source
    assert shared.read_text() == dam_break.DATA_FILE.read_text()


@pytest.mark.parametrize("case", ["a_1.125in", "a_2.25in"])
def test_surge_front_matches_experiment(summary, case):
    result, _ = summary
    comparison = result["comparisons"][case]
    assert comparison["points"] >= 6
    assert comparison["mean_relative_error"] < TOLERANCE, comparison


def test_front_advances_and_outputs_exist(summary):
    result, out = summary
    z = np.array(result["comparisons"]["a_2.25in"]["Z_simulation"])
    assert np.all(np.diff(z) > 0)
    for name in ("front.csv", "front.png", "summary.json", "run.json", "vtk/particles.pvd"):
        assert (out / name).is_file(), name


def test_front_ignores_drops_ahead_of_the_body():
    x = np.concatenate([np.arange(0, 0.1, 0.001), [0.15]])  # a body to 0.099 m and a drop at 0.15 m
    position = np.column_stack([x, np.zeros_like(x)])
    density = np.full(x.size, 3.0)
    assert dam_break.front_position(position, density, n0=3.0, l0=0.001) == pytest.approx(0.099)
    density[-2] = 0.1  # the body's last particle is spray: the front moves back one spacing
    assert dam_break.front_position(position, density, n0=3.0, l0=0.001) == pytest.approx(0.098)
