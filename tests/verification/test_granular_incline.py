"""A granular layer on an inclined bed stands below the angle its yield criterion implies and flows
above it (issue 9).

Scene (validation.granular_slopes.incline): Table 1 material (exponential Herschel-Bulkley,
Eq. 13: mu0 = 0.5 Pa s, N = 0.4, m = 50 s, phi = 0.35 rad, Mohr-Coulomb tau_y = p sin(phi),
mu_max = 1e4 Pa s), a layer H = 8 l0 = 32 mm deep and 60 l0 long between two end walls on a no-slip
bed, l0 = 4 mm, settled 0.2 s, then gravity tilted by theta; the middle third (>= 2.5 H from the
walls) is read 0.1 s and 0.2 s after the tilt. Solver variant: the consistent one of issue 9
(pair_viscosity = "arithmetic", strain_rate_invariant = "deviatoric", pressure_splitting =
"incremental").

The threshold. On an infinite slope with an isotropic pressure p = rho g z cos(theta) the shear
stress on planes parallel to the bed is tau = rho g z sin(theta), so tau / p = tan(theta) at every
depth; the Mohr-Coulomb yield stress tau_y = p sin(phi) is reached when tan(theta) = sin(phi):
theta_c = atan(sin 0.35) = 18.88 deg (not phi = 20.05 deg: the fluid model has no
normal-stress anisotropy to put the Coulomb plane parallel to the bed). "Within 1 degree" is tested
as rest at theta_c - 1 and flow at theta_c + 1.

Rest, with a bound derived beforehand. Below yield the exponential law is a fluid of very high
viscosity: tau = tau_y (1 - exp(-m gamma_dot)) + mu0 gamma_dot^N, so with tau / tau_y = r =
tan(theta) / sin(phi), the same at every depth, the creep rate is gamma_dot = -ln(1 - r) / m
(the mu0 term is below 0.2 Pa of tau_y ~ 50 Pa), u(z) = gamma_dot z and the mean speed of the
layer is gamma_dot H / 2: 0.92 mm/s at 17.88 deg. The layer is "at rest" when its mean speed is
at most twice that (the factor 2 covers the weakly compressible pressure's deficit near the free
surface, where p_mech is smoothed over re = 3.1 l0, a third of the layer) and is not growing.
Measured: 1.12 mm/s at 18 deg, 0.65 at 16, 0.51 at 14 (analytic 0.96, 0.58, 0.42). The paper's
formulation (harmonic pair viscosity, full ||E||, paper splitting) creeps at 1.75 mm/s at 16 deg
(3 x the analytic value) and flows (9.7 mm/s) at 18 deg: this test fails for it.

Flow. Above theta_c no steady creep exists (r > 1); the layer accelerates, at most at
g (sin(theta) - sin(phi) cos(theta)) = 0.18 m/s^2 at 19.88 deg. Flowing is asserted as a mean
speed still growing by more than 30 % from 0.1 s to 0.2 s after the tilt and above 5 times the
rest bound. Measured at 20 deg: 11.6 and 21.0 mm/s.
"""

import math

import pytest

from validation.granular_slopes import incline

PHI = 0.35
M = 50.0
L0 = 0.004
DEPTH = 8 * L0
THETA_C = math.degrees(math.atan(math.sin(PHI)))
CONSISTENT = {"pair_viscosity": "arithmetic", "strain_rate_invariant": "deviatoric",
              "pressure_splitting": "incremental"}


def creep_speed(theta_deg: float, depth: float) -> float:
    """Mean speed (m/s) of a layer creeping under the exponential law below yield (docstring)."""
    r = math.tan(math.radians(theta_deg)) / math.sin(PHI)
    return -math.log(1.0 - r) / M * depth / 2


def run(theta_deg: float) -> dict:
    result = incline(theta_deg, l0=L0, depth=DEPTH, length=60 * L0, settle=0.2, tilted=0.2,
                     numerics=CONSISTENT, sample=0.1)
    speeds = {round(t, 3): u for t, u, _ in result["history"]}
    return {"at_0.1": speeds[0.1], "at_0.2": speeds[0.2], "collisions": result["wall_collisions"]}


@pytest.mark.slow
def test_layer_stands_below_the_threshold():
    theta = THETA_C - 1.0
    measured = run(theta)
    bound = 2.0 * creep_speed(theta, DEPTH)
    assert measured["at_0.2"] < bound, (measured, bound)
    assert measured["at_0.2"] < 1.1 * measured["at_0.1"], measured
    assert measured["collisions"] == 0


@pytest.mark.slow
def test_layer_flows_above_the_threshold():
    theta = THETA_C + 1.0
    measured = run(theta)
    assert measured["at_0.2"] > 1.3 * measured["at_0.1"], measured
    assert measured["at_0.2"] > 5 * 2.0 * creep_speed(THETA_C - 1.0, DEPTH), measured


# ---------------------------------------------------------------- mu(I)
#
# The same layer with rheology "mu_i" (Jop et al. 2006; mu_s = tan(phi), mu_max = 1e4 Pa s). For the
# isotropic pressure of the infinite slope, ||tau|| / p = tan(theta) and the law has no steady flow
# for tan(theta) < mu_s: theta_s = phi = 20.05 deg. Below it the regularisation (the cap) leaves a
# Newtonian fluid of viscosity mu_max: tau(z) = rho g sin(theta) (H - z) gives the mean creep speed
# rho g sin(theta) H^2 / (3 mu_max), 0.10 mm/s at 19.05 deg; "at rest" is at most twice that, the same
# allowance as above. Above it the layer accelerates. Measured: 0.153 mm/s at 19.05 deg (steady
# to 10 %), and 1.7 then 6.2 mm/s at 0.1 and 0.2 s at 21.05 deg.

THETA_S = math.degrees(PHI)
MU_I = {"rheology": "mu_i", "mu_max": 1e4}


def run_mu_i(theta_deg: float) -> dict:
    result = incline(theta_deg, l0=L0, depth=DEPTH, length=60 * L0, settle=0.2, tilted=0.2, material=MU_I,
                     numerics=CONSISTENT, sample=0.1)
    speeds = {round(t, 3): u for t, u, _ in result["history"]}
    return {"at_0.1": speeds[0.1], "at_0.2": speeds[0.2], "collisions": result["wall_collisions"]}


def cap_creep_speed(theta_deg: float, depth: float, mu_max: float = 1e4, rho: float = 950.0) -> float:
    return rho * 9.81 * math.sin(math.radians(theta_deg)) * depth**2 / (3 * mu_max)


@pytest.mark.slow
def test_mu_i_layer_stands_below_mu_s():
    theta = THETA_S - 1.0
    measured = run_mu_i(theta)
    assert measured["at_0.2"] < 2.0 * cap_creep_speed(theta, DEPTH), measured
    assert measured["at_0.2"] < 1.2 * measured["at_0.1"], measured
    assert measured["collisions"] == 0


@pytest.mark.slow
def test_mu_i_layer_flows_above_mu_s():
    measured = run_mu_i(THETA_S + 1.0)
    assert measured["at_0.2"] > 1.3 * measured["at_0.1"], measured
    assert measured["at_0.2"] > 5 * 2.0 * cap_creep_speed(THETA_S - 1.0, DEPTH), measured
