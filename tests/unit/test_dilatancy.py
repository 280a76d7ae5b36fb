"""The dilatancy law of ``wcmps.rheology.relax_packing`` (material.dilatancy = "linear").

Along a particle path at constant shear rate and pressure the law is
    df/dt = -k f (f - f_eq),   k = K phi_max gamma_dot,   f_eq = 1 - (a / phi_max) I,
whose exact solution (1/f relaxes exponentially: d(1/f)/dt = k (1 - f_eq / f)) is
    1 / f(t) = 1 / f_eq + (1 / f0 - 1 / f_eq) exp(-k f_eq t).
The solver's step freezes f in the rate, so it is first-order accurate in dt: halving dt halves
the error (asserted as an order between 0.9 and 1.1).
"""

import math

import numpy as np
import pytest

from wcmps import rheology, scene as scene_module
from wcmps.errors import SceneError

PHI_MAX, SLOPE, FLOOR, RATE = 0.6, 0.2, 0.5, 4.0
DIAMETER, SOLID = 0.002, 950.0 / 0.6


def inertial_number(shear: float, pressure: float) -> float:
    return shear * DIAMETER / math.sqrt(pressure / SOLID)


def advance(packing: float, norm_e: float, pressure: float, dt: float, steps: int, confined: bool = True) -> float:
    """f after ``steps`` steps of dt at ||E|| = norm_e (gamma_dot = 2 norm_e) and p_mech = pressure
    (``confined`` false: a particle of the free-surface layer)."""
    f = np.array([packing])
    for _ in range(steps):
        rheology.relax_packing(np.array([norm_e]), np.array([pressure]), np.array([confined]), DIAMETER, SOLID,
                               PHI_MAX, SLOPE, FLOOR, RATE, dt, f)
    return float(f[0])


def exact(packing: float, norm_e: float, pressure: float, time: float) -> float:
    target = 1.0 - SLOPE / PHI_MAX * inertial_number(2.0 * norm_e, pressure)
    k = RATE * PHI_MAX * 2.0 * norm_e
    return 1.0 / (1.0 / target + (1.0 / packing - 1.0 / target) * math.exp(-k * target * time))


def test_a_packing_at_rest_does_not_change():
    assert advance(0.93, 0.0, 500.0, 1e-3, 100) == 0.93


def test_a_sheared_packing_reaches_the_linear_law():
    """After a shear strain of 2 ||E|| t = 20 (50 times 1 / (K phi_max)), f is f_eq to round-off."""
    norm_e, pressure = 5.0, 400.0
    expected = 1.0 - SLOPE / PHI_MAX * inertial_number(10.0, pressure)
    assert 0.9 < expected < 0.99  # I = 0.32: a dilation the law covers
    assert advance(1.0, norm_e, pressure, 1e-3, 2000) == pytest.approx(expected, abs=1e-12)


def test_an_unconfined_particle_dilates_to_the_floor():
    """p_mech = 0 (the free surface): I is infinite and the law's floor phi_min / phi_max holds."""
    assert advance(1.0, 5.0, 0.0, 1e-3, 2000) == pytest.approx(FLOOR / PHI_MAX, abs=1e-12)


def test_a_dilated_packing_in_the_free_surface_layer_compacts_back():
    """Unconfined (the free-surface layer) the target is the packing at rest, whatever I is."""
    assert advance(0.9, 5.0, 0.0, 1e-3, 2000, confined=False) == pytest.approx(1.0, abs=1e-12)
    assert 0.9 < advance(0.9, 5.0, 0.0, 1e-3, 10, confined=False) < 1.0


def test_a_loose_packing_compacts_towards_the_law():
    """A packing below f_eq (a slowed flow) compacts under shear, and never overshoots f_eq."""
    norm_e, pressure = 1.0, 400.0
    target = 1.0 - SLOPE / PHI_MAX * inertial_number(2.0, pressure)
    history = [advance(0.85, norm_e, pressure, 1e-3, steps) for steps in (10, 100, 1000, 5000)]
    assert all(0.85 < f <= target for f in history)
    assert np.all(np.diff(history) > 0)


def test_the_step_converges_to_the_exact_path_at_first_order():
    norm_e, pressure, end = 5.0, 400.0, 0.05  # a shear strain of 0.5: the middle of the approach
    errors = [abs(advance(1.0, norm_e, pressure, end / steps, steps) - exact(1.0, norm_e, pressure, end))
              for steps in (50, 100, 200)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.9) & (orders < 1.1)), (errors, orders)
    assert errors[-1] < 1e-4


def silo_material(**changes) -> dict:
    material = {"density": 950.0, "rheology": "mu_i", "friction_angle": 0.35, "mu_max": 1e4,
                "solid_density": 950.0 / 0.6, "dilatancy": "linear"}
    material.update(changes)
    return material


def block_scene(material: dict):
    return scene_module.from_dict({
        "scene": {"name": "dilatancy"},
        "geometry": {"width": 0.05, "height": 0.05, "walls": ["left", "right", "bottom"]},
        "block": [{"x": [0.0, 0.05], "y": [0.0, 0.02]}],
        "material": material,
        "numerics": {"l0": 0.005, "end_time": 0.01, "output_interval": 0.01},
    })


def test_the_scene_states_the_law_and_its_constants():
    law = rheology.dilatancy_of(950.0, block_scene(silo_material()).material.parameters)
    assert law == rheology.Dilatancy(diameter=0.002, solid_density=950.0 / 0.6, phi_max=pytest.approx(0.6),
                                     slope=0.2, floor=0.5, rate=4.0)
    assert rheology.dilatancy_of(950.0, block_scene(silo_material(dilatancy="none")).material.parameters) is None


@pytest.mark.parametrize("changes, message", [
    ({"dilatancy_floor": 0.6}, "material.dilatancy_floor = 0.6 must lie below the packing at rest"),
    ({"solid_density": 900.0}, "material.dilatancy_floor = 0.5 must lie below the packing at rest"),
    ({"dilatancy": "reynolds"}, "material.dilatancy"),
    ({"dilatancy_slope": -0.1}, "material.dilatancy_slope"),
])
def test_a_bad_law_is_refused_with_its_key(changes, message):
    with pytest.raises(SceneError, match=message.replace(".", r"\.")):
        block_scene(silo_material(**changes))


def test_the_free_surface_layer_is_the_surface_rows_and_those_within_re():
    """A 21 x 21 lattice block in free space: every particle within re of one whose n is at most
    beta n0 (the truncated rows at the block's edges) is in the layer, and none farther in; a
    packing of 0.95 does not move the layer's edge (n <= beta packing n0 on both sides)."""
    from wcmps import neighbours, operators
    from wcmps.kernel import lattice_constants
    from tests.helpers import lattice

    l0, side = 0.002, 21
    re = 3.1 * l0
    position = lattice(side, side, l0)
    nl = neighbours.build(position, 1.2 * re)  # a skin beyond re, as the solver's list has
    count = position.shape[0]
    kind = np.zeros(count, np.int8)
    n0 = lattice_constants(l0, re).n0
    number_density = np.zeros(count)
    operators.number_density(position, kind, nl.offsets, nl.neighbours, re, 0, count, number_density)
    for packing in (1.0, 0.95):
        layer = np.zeros(count, bool)
        operators.free_surface_layer(position, number_density * packing, np.full(count, packing), kind, n0, 0.97,
                                     nl.offsets, nl.neighbours, re, 0, count, layer)
        surface = number_density <= 0.97 * n0
        assert surface.any() and not surface.all()
        gaps = np.linalg.norm(position[:, None, :] - position[None, surface, :], axis=2).min(axis=1)
        assert np.array_equal(layer, gaps < re)


def test_the_law_refuses_a_sub_stepped_viscous_solve():
    """The law relaxes the packing from p_mech every step; with numerics.viscous_substeps > 1 the
    steps between solves compute no p_mech, so the solver refuses the pair before it runs."""
    from wcmps import solver
    scene = block_scene(silo_material()).with_numerics(viscosity_treatment="implicit", viscous_substeps=2)
    with pytest.raises(SceneError, match=r"numerics\.viscous_substeps = 2 .* material\.dilatancy"):
        solver.Constants.from_scene(scene)
    assert solver.Constants.from_scene(scene.with_numerics(viscous_substeps=1)).viscous_substeps == 1
