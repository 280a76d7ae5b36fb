"""Wall conditions and front/back-wall friction on a rigid block (validation/sliding_block.py
describes the block and the analytic answers)."""

import math

import numpy as np
import pytest

from validation.sliding_block import (COULOMB_BED, DELTA, G, acceleration, decelerate, predicted_deceleration,
                                      slide)
from wcmps import boundaries


@pytest.fixture(scope="module")
def free_slip_30():
    return slide(30.0, '"free_slip"')


@pytest.fixture(scope="module")
def coulomb_30():
    return slide(30.0, COULOMB_BED)


def test_free_slip_block_accelerates_at_g_sin_theta(free_slip_30):
    """Nothing holds it along the bed. Tolerance 1 %: the pressure jitter of the weakly
    compressible block and its slow spreading (measured: 0.13 %)."""
    t, u, state = free_slip_30
    assert acceleration(t, u) == pytest.approx(G * math.sin(math.radians(30.0)), rel=0.01)
    assert state.wall_collisions == 0


def test_no_slip_block_only_creeps():
    """No slip at the bed: the block can only shear, at about tau / mu = rho g H sin(theta) / mu
    = 0.1 1/s, i.e. its mean speed stays of order 1 mm/s. Bound: 1 % of the free-slip speed
    g sin(theta) t = 0.98 m/s after 0.2 s (measured 0.7 mm/s)."""
    t, u, _ = slide(30.0, '"no_slip"')
    assert abs(u[-1]) < 0.01 * G * math.sin(math.radians(30.0)) * t[-1]


# The normal stress a Coulomb wall's friction uses is the material's pressure at the face (the
# wall pushes only through pressure; boundaries.coulomb_stick). This free-standing viscous block
# carries part of its weight by its own deviatoric stress (a free-standing viscous body has
# p = rho g h / 2 in its middle), so the pressure on the bed, and with it the friction, is a share
# s of tan(delta) times the weight: measured s = 0.72 (benchmarks/wall_friction.py). The block's
# threshold is then atan(s tan(delta)) = 7.1 deg, not delta = 9.74 deg. The tests below assert what
# holds for any s in [0.6, 1]: at rest at 5 deg (below atan(0.6 tan(delta)) = 5.9 deg), sliding at
# 30 deg with a friction force between 0.6 and 1.0 of tan(delta) g cos(theta). The cap stays on
# the pressure: adding each particle's own viscous normal stress (p - 2 mu dev(E)_nn at the face)
# over-reads this block's weight by 10-20 % (session 27, benchmarks/measured/session27_2026-12-24.md,
# section 5), so neither estimate closes the block's force balance.

def test_coulomb_block_rests_below_the_friction_angle():
    """theta = 5 degrees: the friction holds it. "At rest": no acceleration (|a| below 1 % of
    g sin(theta), the free-slip value) and a speed under 2 % of the free-slip speed after 0.2 s,
    3.4 mm/s: what is left of the tilt's start-up jolt and the block's slow spreading."""
    t, u, _ = slide(5.0, COULOMB_BED)
    free = G * math.sin(math.radians(5.0))
    assert abs(acceleration(t, u)) < 0.01 * free
    assert abs(u[-1]) < 0.02 * free * t[-1]


def test_coulomb_block_slides_above_the_friction_angle(coulomb_30, free_slip_30):
    """theta = 30 degrees > delta: it slides, slower than on a free-slip bed, with a friction force
    (g sin(theta) - a) of 0.6-1.0 times tan(delta) g cos(theta) (see above)."""
    t, u, state = coulomb_30
    a = acceleration(t, u)
    a_free = acceleration(*free_slip_30[:2])
    friction = a_free - a
    expected = G * math.tan(DELTA) * math.cos(math.radians(30.0))
    assert 0.6 * expected < friction < 1.0 * expected
    assert state.wall_collisions == 0


@pytest.mark.parametrize("scheme", [{"wall_friction_sweeps": 3}, {"wall_friction": "split_step"}],
                         ids=["three_sweeps", "split_step"])
def test_other_wall_friction_schemes_keep_the_coulomb_block_answers(coulomb_30, scheme):
    """The lagged drag re-evaluated within the step (3 sweeps) and the split step (free slip in
    the solve, then the exact Coulomb update) must give the block what the lagged drag gives it:
    a block sliding steadily is the lagged scheme's fixed point already, and the split step
    takes the same cap off its speed. Same acceleration within 5 % of the friction force
    tan(delta) g cos(theta) (measured: 0.01 % for 3 sweeps, 0.9 % for the split step, which
    sees the pressure after the step's corrector), and at rest at 5 degrees as the lagged one."""
    t, u, _ = slide(30.0, COULOMB_BED, numerics=scheme)
    lagged = acceleration(*coulomb_30[:2])
    friction = G * math.tan(DELTA) * math.cos(math.radians(30.0))
    assert abs(acceleration(t, u) - lagged) < 0.05 * friction
    t, u, _ = slide(5.0, COULOMB_BED, numerics=scheme)
    free = G * math.sin(math.radians(5.0))
    assert abs(acceleration(t, u)) < 0.01 * free
    assert abs(u[-1]) < 0.02 * free * t[-1]


# ------------------------------------------------------------------ front and back walls

def test_front_back_update_is_exact_coulomb():
    """The split step takes dt b off the speed, stops a particle it can stop, never reverses one."""
    position = np.zeros((3, 2))
    velocity = np.array([[0.3, 0.4], [0.01, 0.0], [0.0, 0.0]])  # speeds 0.5, 0.01, 0
    pressure = np.array([100.0, 100.0, 100.0])
    coefficient, dt = 1e-2, 0.02  # b = 1 m/s^2, dt b = 0.02 m/s
    boundaries.front_back_friction(position, velocity, pressure, coefficient, dt, 0, 3)
    assert np.allclose(velocity[0], np.array([0.3, 0.4]) * (0.48 / 0.5), rtol=1e-12)
    assert np.all(velocity[1] == 0.0) and np.all(velocity[2] == 0.0)
    assert np.allclose(position[0], dt * (velocity[0] - np.array([0.3, 0.4])), rtol=1e-12)


def test_front_back_drag_is_the_coulomb_force_over_the_lagged_speed():
    """D_i = rho0 b_i / |u_i| (b = coefficient p_mech), the speed floored at dt b / K so that
    dt D / rho0 never passes K; no drag without pressure (p_mech clipped at 0)."""
    velocity = np.array([[0.3, 0.4], [1e-6, 0.0], [0.0, 0.0], [0.1, 0.0]])
    pressure = np.array([100.0, 100.0, 100.0, -50.0])
    coefficient, rho0, dt, cap = 1e-2, 1000.0, 1e-3, 100.0  # b = 1 m/s^2 where p = 100 Pa
    drag = np.zeros(4)
    boundaries.front_back_drag(velocity, pressure, coefficient, rho0, dt, cap, 0, 4, drag)
    assert drag[0] == pytest.approx(rho0 * 1.0 / 0.5, rel=1e-12)  # moving: b / |u|
    assert drag[1] * dt / rho0 == pytest.approx(cap, rel=1e-12)  # 1e-6 m/s < dt b / K = 1e-5: floored
    assert drag[2] * dt / rho0 == pytest.approx(cap, rel=1e-12)  # at rest: the floor too
    assert drag[3] == 0.0  # tension: no normal stress on the walls


@pytest.mark.parametrize("scheme", [{"front_back_friction": "split_step"}, {"front_back_friction": "implicit_drag"},
                                    {"front_back_friction": "implicit_drag", "front_back_sweeps": 3},
                                    {"front_back_friction": "implicit_drag", "front_back_sweeps": 3,
                                     "front_back_sweep_tolerance": 1e-3}],
                         ids=["split_step", "implicit_drag", "implicit_drag_3_sweeps", "implicit_drag_3_loose_sweeps"])
def test_front_back_friction_decelerates_a_block_and_stops_it(scheme):
    """A block set sliding at v0 = 0.2 m/s on a level free-slip bed between front and back walls
    T = 40 mm apart with friction angle 0.17 rad. The term is -(2 tan(delta) / T) p_mech u/|u|:
    its deceleration is a = 2 tan(delta) <p_mech> / (rho T), <p_mech> the block's mean smoothed
    pressure, so the momentum it takes away in each interval must equal that impulse (tolerance
    3 %: the pressure is sampled every 10 ms, the friction acts every step); the block stops at
    v0 / a (10 %: the 10 ms sampling against a stop time of about 0.45 s) and never moves
    backwards. For hydrostatic pressure a = tan(delta) g H / T = 0.84 m/s^2; the block's own
    pressure is lower (a free-standing viscous body), so is its deceleration: the ratio is in the
    issue note (benchmarks/wall_friction.py). Both schemes: the split step after the step, and
    the drag in the implicit solve (whose grains, moving together, must lose the same impulse),
    also with its first two of three solves stopped at a relative residual of 1e-3: they only set
    the next drag, and the last solve still meets implicit_tolerance."""
    depth = 0.04
    t, u, mech = decelerate(depth, numerics=scheme)
    assert u.min() >= -1e-4  # never backwards (noise of the pressure field aside)
    moving = u > 0.02
    predicted = predicted_deceleration(mech, depth)
    decel = -np.diff(u) / np.diff(t)
    mean_prediction = 0.5 * (predicted[1:] + predicted[:-1])
    window = moving[1:] & moving[:-1]
    assert np.sum(decel[window]) == pytest.approx(np.sum(mean_prediction[window]), rel=0.03)
    stop_time = t[np.argmax(u < 1e-3)]
    a = float(np.mean(mean_prediction[window]))
    assert u[-1] < 1e-3
    assert stop_time == pytest.approx(0.2 / a, rel=0.1)
