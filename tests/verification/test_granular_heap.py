"""A heap formed by the material itself comes to rest at the angle its yield criterion implies
(issue 9).

Scene (validation.granular_slopes.drained_heap): a flat-bottomed silo 0.3 m wide, filled 48 mm
deep with the Table 1 material (exponential Herschel-Bulkley, Eq. 13, Mohr-Coulomb with
phi = 0.35 rad), l0 = 6 mm (50 columns; the 30 mm central orifice is 5 of them), settled 0.2 s on
the closed orifice, then drained for 1.8 s; the outflow stops at about 1.6 s. What stays on
the bed forms two heaps rising from the orifice's edges to the walls; their free surface (the
highest particle of each 2 l0 column, the two halves folded onto one) is fitted by a straight line
between 2 re from the wall and 2 re from the orifice's edge (closer than re the operators see the
wall or the gap, which are the "top" and the "toe"). Solver variant: the consistent one of issue 9.

Expected angle. A free surface at rest inclined at theta carries, just beneath it, the infinite-
slope stress state: tau / p = tan(theta) with an isotropic pressure p; Mohr-Coulomb
(tau_y = p sin(phi)) lets the surface stand up to tan(theta) = sin(phi), theta = 18.88 deg, and
material steeper than that flows out until it is not: the drained surface lies at that angle.

Tolerance: 2 degrees (the issue's), against the resolution of the fit: the window is about 75 mm
long and a surface point is known to about l0/2 = 3 mm (the highest particle of a column 2 l0
wide), so one end of the line is uncertain by atan(2 * 3 / 75) = 4.6 deg and a least-squares line
through ~6 such points by about 4.6 / sqrt(6 / 2) = 2.6 deg if the errors were independent, less
where they are correlated along the surface; 2 deg is the tightest bound that resolution allows.

"At rest", at 2.0 s: every grain of the fitted part of the heaps (farther than 2 re from the gap)
slower than 1 % of sqrt(2 g l0) (the bound of test_granular_rest.py), no grain leaving in the last
0.1 s, and the fitted slope at 1.8 s and 2.0 s within 0.5 deg (a quarter of the tolerance).

Measured (2026-12-16, consistent variant): the outflow stops at 1.6 s with 214 of 400 grains left;
while grains still dribble from the toe (to 1.5 s) the window's slope jumps between 16.3 and
18.9 deg as surface grains leave; at rest it is 17.66 deg at 1.6 s, 17.45 at 2.0 s, 17.24 at 2.5 s:
1.4 deg below theta_c and creeping down by about 0.5 deg/s, of the order of the creep of the exponential
regularisation (Eq. 13) at tau / tau_y = tan(17.4 deg) / sin(phi) = 0.92 (0.05 1/s). Max speed in the window
1.8 mm/s at 2.0 s. The paper's formulation: 16.2 deg at 1.5 s (the earlier scene end).
"""

import math

import pytest

from validation.granular_slopes import drained_heap

THETA_C = math.degrees(math.atan(math.sin(0.35)))
CONSISTENT = {"pair_viscosity": "arithmetic", "strain_rate_invariant": "deviatoric",
              "pressure_splitting": "incremental"}


@pytest.mark.slow
def test_drained_heap_stands_at_the_mohr_coulomb_angle():
    result = drained_heap(l0=0.006, width=0.3, fill=0.048, orifice=0.03, settle=0.2, drain=1.8, numerics=CONSISTENT)
    assert_heap_at_rest_at(result, THETA_C, earlier=1.8, end=2.0)


def assert_heap_at_rest_at(result: dict, angle_deg: float, earlier: float, end: float) -> None:
    """The criteria of the module docstring: enough surface points, every fitted grain slower
    than 1 % of sqrt(2 g l0) at the end, none leaving in the last sample, the slope at ``earlier``
    and ``end`` (s) within 0.5 deg, and the end slope within 2 deg of ``angle_deg``."""
    assert result["fit_points"] >= 5, result["fit_points"]
    assert result["history"][-1][1] < 0.01 * math.sqrt(2 * 9.81 * result["l0_m"]), result["history"][-1]
    assert result["history"][-1][2] == result["history"][-2][2]  # none leaving any more
    slopes = {round(h[0], 3): h[3] for h in result["history"]}
    assert abs(slopes[end] - slopes[earlier]) < 0.5, slopes  # the surface has stopped moving
    assert abs(result["slope_deg"] - angle_deg) < 2.0, result["slope_deg"]


# mu(I) (Jop, Forterre & Pouliquen 2006): at rest |tau| <= mu_s p, mu_s = tan(phi), so a free
# surface stands up to tan(theta) = mu_s: theta = phi = 20.05 deg (the same infinite-slope argument
# as above, with mu_s in place of sin(phi)). The same heap and tolerance; rho_s = 950 / 0.6, the
# silo scene's. It needs longer to stop dribbling: drained 2.2 s. Measured (2026-12-18): no grain
# leaving after 1.9 s, max speed 0.33 mm/s at 2.4 s, 18.34 deg (6 points) at 2.4 s, 18.35 at 2.0 s:
# 1.7 deg below phi, and still (0.01 deg in 0.4 s).
PHI_DEG = math.degrees(0.35)


@pytest.mark.slow
def test_mu_i_drained_heap_stands_at_the_static_friction_angle():
    material = {"rheology": "mu_i", "solid_density": 950.0 / 0.6}
    result = drained_heap(l0=0.006, width=0.3, fill=0.048, orifice=0.03, settle=0.2, drain=2.2, material=material,
                          numerics=CONSISTENT)
    assert_heap_at_rest_at(result, PHI_DEG, earlier=2.2, end=2.4)
