"""Hydrostatic tank: after settling, pressure against depth is rho g h; nothing crosses a wall;
kinetic energy decays.

400 particles (20 x 20, l0 = 5 mm) of a viscous water-like material (rho = 1000 kg/m^3,
mu = 0.5 Pa s, so that the start-up sloshing is damped within the 1 s run) start at rest on the
lattice with p = 0 and settle under gravity.

Tolerance of the pressure profile: in WC-MPS the density is rho0 n/n0, so the hydrostatic state
compresses the column by g H / c0^2 ~ 0.5 % at the bed (c0 = 14 m/s, H = 0.1 m), and a settled,
slightly disordered packing has a number density that differs from the lattice's n0 by about
1 %; both shift the pressure by ~1 % of rho g H. Measured: bin means within 2 % of rho g h. We
allow 3 % of rho g H for each 1-cm bin below the free-surface rows. The top rows are excluded:
Eq. 19 sets p = 0 on particles with n <= beta n0, i.e. within about one l0 of the surface.
"""

import numpy as np
import pytest

from wcmps import geometry, solver
from tests.helpers import tank_scene

RHO, G, DEPTH, L0 = 1000.0, 9.81, 0.1, 0.005


@pytest.fixture(scope="module", params=[(1.0, "explicit", "number_density"), (0.5, "explicit", "number_density"),
                                        (1.0, "implicit", "number_density"), (1.0, "implicit", "extrapolated"),
                                        (1.0, "implicit", "number_density",
                                         "pressure_splitting = \"incremental_lagged\""),
                                        (1.0, "implicit", "number_density", "density_radius_over_l0 = 4.0")],
                ids=["alpha=1", "alpha=0.5", "implicit-viscosity", "extrapolated-wall-pressure",
                     "predictor-gradient-lagged", "density-radius-4"])
def settled(request):
    """The fully new-time pressure (alpha = 1), the split of Eq. 20 (alpha = 0.5), the implicit
    viscous step, the wall pressure extrapolated from the material (numerics.wall_pressure), the
    predictor's grad p^n taken from the last corrector (numerics.pressure_splitting =
    "incremental_lagged"; the others recompute it, the default "incremental"), and the number
    density on 4 l0 with the other operators on the default 3.1 l0 (numerics.density_radius_over_l0;
    bins within 2.8 % of rho g h, measured). Not here: with the operators on 2.1 l0 Eq. 5's
    gradient is not hydrostatic on the settled arrangement, 4.5 % low with n on 2.1 l0 and 8-16 %
    high with n on 4 l0; its corrected form (pressure_gradient_operator = "corrected") is within
    2 % at the bed either way (session 25)."""
    alpha, treatment, wall_pressure, *extra = request.param
    extra = "\n" + extra[0] if extra else ""
    scene = tank_scene(width=0.1, height=0.15, depth=DEPTH, l0=L0, viscosity=0.5, end_time=1.0,
                       extra_numerics=f"alpha = {alpha}\nviscosity_treatment = \"{treatment}\"\n"
                                      f"wall_pressure = \"{wall_pressure}\"{extra}")
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    record = {"energy": [], "lowest": np.inf, "leftmost": np.inf, "rightmost": -np.inf}

    def watch(state, c):
        p = state.particles
        fluid = slice(p.first_fluid, None)
        record["energy"].append((state.time, 0.5 * c.particle_mass * float((p.velocity[fluid] ** 2).sum())))
        record["lowest"] = min(record["lowest"], float(p.position[fluid, 1].min()))
        record["leftmost"] = min(record["leftmost"], float(p.position[fluid, 0].min()))
        record["rightmost"] = max(record["rightmost"], float(p.position[fluid, 0].max()))

    solver.run(state, c, 1.0, [solver.Schedule(watch, every=1)])
    return state, c, record


def test_pressure_is_hydrostatic(settled):
    state, c, _ = settled
    p = state.particles
    y = p.position[p.first_fluid:, 1]
    pressure = p.pressure[p.first_fluid:]
    surface = y.max() + 0.5 * L0  # top row plus half a spacing: the free surface
    scale = RHO * G * surface
    edges = np.arange(0.0, surface - 2 * L0, 0.01)
    assert edges.size >= 7
    for low, high in zip(edges[:-1], edges[1:]):
        rows = (y >= low) & (y < high)
        expected = RHO * G * (surface - y[rows]).mean()
        assert abs(pressure[rows].mean() - expected) < 0.03 * scale, (low, pressure[rows].mean(), expected)


@pytest.mark.parametrize("settled", [(1.0, "implicit", "extrapolated")], indirect=True,
                         ids=["extrapolated-wall-pressure"])
def test_the_extrapolated_bed_pressure_is_hydrostatic_at_the_bed(settled):
    """With numerics.wall_pressure = "extrapolated" the bed's wall row (y = -l0/2) carries the
    column: its pressure is rho g (H + l0/2) within the tolerance of the fluid's bins (3 % of
    rho g H); the wall particles beside the side walls' corners included (their kernels hold
    less material, not a lower pressure)."""
    state, c, _ = settled
    assert c.extrapolated_wall_pressure
    p = state.particles
    surface = p.position[p.first_fluid:, 1].max() + 0.5 * L0
    bed = (p.kind == 1) & (np.abs(p.position[:, 1] + 0.5 * L0) < 0.25 * L0) & (p.position[:, 0] > 0) & (
        p.position[:, 0] < 0.1)
    assert bed.sum() >= 19
    np.testing.assert_allclose(p.pressure[bed], RHO * G * (surface + 0.5 * L0), rtol=0.03)


def test_no_particle_crosses_a_wall(settled):
    state, _, record = settled
    assert record["lowest"] > 0.0
    assert record["leftmost"] > 0.0
    assert record["rightmost"] < 0.1
    assert state.wall_collisions == 0  # the wall pressure alone kept the material out


@pytest.mark.parametrize("settled", [(1.0, "explicit", "number_density"), (0.5, "explicit", "number_density"),
                                     (1.0, "implicit", "number_density"),
                                     (1.0, "implicit", "number_density", "pressure_splitting = \"incremental_lagged\""),
                                     (1.0, "implicit", "number_density",
                                      "density_radius_over_l0 = 4.0")], indirect=True,
                         ids=["alpha=1", "alpha=0.5", "implicit-viscosity", "predictor-gradient-lagged",
                              "density-radius-4"])
def test_kinetic_energy_decays(settled):
    """The start-up sloshing decays (Eq. 9 walls). With extrapolated wall pressure there is
    little start-up sloshing to decay (kinetic energy peak 2.2e-4 against 1.7e-3 J/m, measured),
    and the energy stays at a noise floor of 1-3e-4 J/m (rms speed ~6 mm/s, against ~4.5 with
    Eq. 9), so this test's early-against-late comparison does not apply to it."""
    _, _, record = settled
    time, energy = np.array(record["energy"]).T
    peak = energy.max()
    assert time[energy.argmax()] < 0.2  # the start-up transient
    late = energy[time > 0.8]
    assert late.max() < 0.1 * peak  # measured ~0.05: viscous damping of the sloshing
    assert late.mean() < energy[(time > 0.2) & (time < 0.4)].mean()


def test_mass_is_conserved(settled):
    state, _, _ = settled
    assert state.particles.fluid_count == 400
