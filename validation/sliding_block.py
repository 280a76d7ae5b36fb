"""A rigid block on a bed: the analytic answers of a sliding body, for the wall conditions
(no_slip, free_slip, coulomb) and the front/back-wall friction of a quasi-2-D cell.

The block: 100 x 20 mm (50 x 10 particles, l0 = 2 mm) of a Newtonian material at 1e3 Pa s, so
stiff that it deforms by under 1 % in the 0.2 s of a measurement (its spreading rate under its
own weight is about rho g H / (4 mu) = 0.05 1/s), on a long bed (walls = ["bottom"], free
ends). It first settles for 0.1 s on a level bed, then the bed is tilted to theta by turning
gravity, g = 9.81 (sin theta, -cos theta). Its mean velocity along the bed is sampled every
10 ms and the acceleration fitted over 0.05-0.2 s (after the tilt's start-up transient).

Expected (rigid block, friction coefficient tan(delta)):
    free_slip  a = g sin(theta)
    coulomb    a = g (sin(theta) - tan(delta) cos(theta)) for theta > delta; at rest for theta < delta
    no_slip    it creeps only by shear
    front/back walls T apart, level free-slip bed, set sliding at v0 = 0.2 m/s: decelerates at
               2 tan(delta) <p_mech> / (rho T) (tan(delta) g H / T for a hydrostatic block), stops
               at v0^2 / (2 a), never moves backwards.

``tests/verification/test_wall_conditions.py`` checks these; ``benchmarks/wall_friction.py``
prints them as JSON.
"""

from __future__ import annotations

import json
import math

import numpy as np

from wcmps import geometry, operators, scene as scene_module, solver

G = 9.81
RHO = 1000.0
DELTA = 0.17  # rad, Table 1's wall friction angle (9.74 degrees)
L0, LENGTH, HEIGHT = 0.002, 0.1, 0.02
COULOMB_BED = f'{{ condition = "coulomb", friction_angle = {DELTA} }}'


def block_scene(theta_deg: float, bed: str, front_back: str = "", viscosity: float = 1e3,
                numerics: dict | None = None):
    """The block on a bed tilted by theta_deg; ``bed`` is the bottom's condition as TOML;
    ``numerics``: further [numerics] keys (e.g. the wall-friction scheme)."""
    theta = math.radians(theta_deg)
    return scene_module.loads(f"""
[scene]
name = "block"
[geometry]
width = 0.6
height = 0.1
walls = ["bottom"]
[geometry.wall_conditions]
bottom = {bed}
{front_back}
[[block]]
x = [0.02, {0.02 + LENGTH}]
y = [0.0, {HEIGHT}]
[material]
density = {RHO}
rheology = "newtonian"
viscosity = {viscosity}
[numerics]
l0 = {L0}
sound_speed = 10.0
cfl = 0.5
gravity = [{G * math.sin(theta)}, {-G * math.cos(theta)}]
end_time = 0.2
output_interval = 0.01
viscosity_treatment = "implicit"
{_toml_lines(numerics)}
""")


def _toml_lines(table: dict | None) -> str:
    return "\n".join(f"{key} = {json.dumps(value)}" for key, value in (table or {}).items())


def mean_velocity(state) -> np.ndarray:
    p = state.particles
    return p.velocity[p.first_fluid:].mean(axis=0)


def settled(bed: str, front_back: str = "", numerics: dict | None = None):
    """A state of the block after 0.1 s on a level bed (no front/back friction yet), clock at 0."""
    particles, _ = geometry.build(block_scene(0.0, bed, front_back, numerics=numerics))
    state = solver.new_state(particles)
    solver.run(state, solver.Constants.from_scene(block_scene(0.0, bed, numerics=numerics)), 0.1, [])
    state.time = 0.0
    return state


def slide(theta_deg: float, bed: str, end: float = 0.2, numerics: dict | None = None):
    """Settle, tilt, run ``end`` s. Returns (times (K,), mean velocity along the bed (K,), state)."""
    state = settled(bed, numerics=numerics)
    samples = []
    tilted = solver.Constants.from_scene(block_scene(theta_deg, bed, numerics=numerics))
    solver.run(state, tilted, end, [solver.Schedule(lambda s, c: samples.append((s.time, mean_velocity(s)[0])),
                                                    interval=0.01)])
    t, u = np.array(samples).T
    return t, u, state


def acceleration(t: np.ndarray, u: np.ndarray) -> float:
    """Least-squares slope of u(t) over t >= 0.05 s, m/s^2."""
    late = t >= 0.05 - 1e-9
    return float(np.polyfit(t[late], u[late], 1)[0])


def decelerate(depth: float = 0.04, v0: float = 0.2, end: float = 0.6, numerics: dict | None = None):
    """The settled block set sliding at v0 on a level free-slip bed between front and back walls
    ``depth`` apart; ``numerics``: further [numerics] keys of the sliding stage (e.g. the
    front/back friction scheme). Returns (times, mean velocity, mean p_mech of the block (Pa)),
    each (K,)."""
    front_back = f"[geometry.front_back_walls]\ndepth = {depth}\nfriction_angle = {DELTA}"
    scene = block_scene(0.0, '"free_slip"', front_back=front_back, numerics=numerics)
    state = settled('"free_slip"', front_back)
    p = state.particles
    p.velocity[p.first_fluid:, 0] += v0
    samples = []

    def record(s, c):
        nl = solver.ensure_neighbours(s, c, 0.0)
        q = s.particles
        mech = np.zeros(q.count)
        operators.mech_pressure(q.position, q.pressure, nl.offsets, nl.neighbours, c.re, q.first_fluid, q.count, mech)
        samples.append((s.time, mean_velocity(s)[0], float(mech[q.first_fluid:].mean())))

    solver.run(state, solver.Constants.from_scene(scene), end, [solver.Schedule(record, interval=0.01)])
    t, u, mech = np.array(samples).T
    return t, u, mech


def predicted_deceleration(mech: np.ndarray, depth: float) -> np.ndarray:
    """2 tan(delta) p_mech / (rho T), m/s^2."""
    return 2 * math.tan(DELTA) * mech / (RHO * depth)


def measure() -> dict:
    """Every figure of the module docstring, for the benchmark."""
    result = {"block_m": [LENGTH, HEIGHT], "l0_m": L0, "viscosity_Pa_s": 1e3, "friction_angle_rad": DELTA,
              "slides": []}
    for theta, bed in ((30.0, '"free_slip"'), (30.0, COULOMB_BED), (20.0, COULOMB_BED), (12.0, COULOMB_BED),
                       (8.0, COULOMB_BED), (5.0, COULOMB_BED), (30.0, '"no_slip"')):
        t, u, _ = slide(theta, bed)
        th = math.radians(theta)
        expected = {"free_slip": G * math.sin(th), "no_slip": 0.0}.get(
            bed.strip('"'), max(G * (math.sin(th) - math.tan(DELTA) * math.cos(th)), 0.0))
        result["slides"].append({"theta_deg": theta, "bed": bed.strip('"') if '"' == bed[0] else "coulomb",
                                 "acceleration_m_s2": acceleration(t, u), "expected_m_s2": expected,
                                 "speed_at_0.2s_m_s": float(u[-1])})
    depth = 0.04
    t, u, mech = decelerate(depth)
    moving = u > 0.02
    predicted = predicted_deceleration(mech, depth)
    result["front_back"] = {
        "depth_m": depth, "v0_m_s": 0.2,
        "measured_deceleration_m_s2": float(-np.polyfit(t[moving], u[moving], 1)[0]),
        "predicted_from_p_mech_m_s2": float(predicted[moving].mean()),
        "hydrostatic_m_s2": math.tan(DELTA) * G * HEIGHT / depth,
        "stop_time_s": float(t[np.argmax(u < 1e-3)]), "min_velocity_m_s": float(u.min())}
    return result
