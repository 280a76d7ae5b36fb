"""A granular layer in a closed box stays at rest, and a fill over a closed orifice does not drain.

Box 60 mm wide, fill 60 mm (20 x 20 particles, l0 = 3 mm), Table 1 grains with the silo's
exponential Herschel-Bulkley law (mu0 = 0.5 Pa s, N = 0.4, m = 50 s, phi = 0.35 rad), implicit
viscosity, a 15 mm orifice in the bed kept closed by its plug for the whole 0.5 s.

Bound: a particle that lost its support would reach sqrt(2 g l0) = 0.24 m/s within one spacing;
"at rest" is taken as a maximum speed below 1 % of that, 2.4 mm/s, at 0.5 s, and not growing
between 0.25 s and 0.5 s. Measured: 0.2-0.3 mm/s, nearly the same for mu_max = 1e3 and 1e4 Pa s,
so it is not creep at the cap (the unyielded viscosity is set by m tau_y ~ 1e3-1e4 Pa s) but the
residual jitter of the weakly compressible pressure.
"""

import numpy as np
import pytest

from wcmps import geometry, scene as scene_module, solver

RHO, G, H = 950.0, 9.81, 0.06  # kg/m^3, m/s^2, m


def box(mu_max: float):
    return scene_module.loads(f"""
[scene]
name = "box"
[geometry]
width = 0.06
height = 0.08
[geometry.orifice]
center = 0.03
width = 0.015
open_time = 100.0
[[block]]
x = [0.0, 0.06]
y = [0.0, {H}]
[material]
density = {RHO}
rheology = "herschel_bulkley_exp"
mu0 = 0.5
power_index = 0.4
m = 50.0
friction_angle = 0.35
mu_max = {mu_max}
[numerics]
l0 = 0.003
end_time = 0.5
output_interval = 0.1
viscosity_treatment = "implicit"
""")


def max_speed(state):
    p = state.particles
    return float(np.sqrt((p.velocity[p.first_fluid:] ** 2).sum(axis=1)).max())


def run_box(mu_max: float):
    scene = box(mu_max)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    speeds = []
    solver.run(state, c, 0.5, [solver.Schedule(lambda s, c: speeds.append((s.time, max_speed(s))), interval=0.05)])
    return state, dict(speeds)


@pytest.fixture(scope="module")
def stiff():
    return run_box(1e4)


def test_layer_stays_at_rest(stiff):
    state, speeds = stiff
    times = sorted(speeds)
    bound = 0.01 * np.sqrt(2 * G * 0.003)
    assert speeds[times[-1]] < bound
    assert speeds[times[-1]] <= 1.5 * speeds[min(times, key=lambda t: abs(t - 0.25))]
    assert state.wall_collisions == 0


def test_closed_orifice_does_not_drain(stiff):
    state, _ = stiff
    assert state.removed_count == 0
    assert state.particles.fluid_count == 400
    assert state.particles.plug.any()  # the plug is still in place
    assert state.particles.position[state.particles.first_fluid:, 1].min() > 0.0


