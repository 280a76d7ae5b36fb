"""Steady mu(I) flow down a rough incline: Bagnold's profile and Pouliquen's flow rule (issue 9).

For mu(I) (Jop, Forterre & Pouliquen 2006) a layer of depth H on a rough bed inclined at theta,
with mu_s < tan(theta) < mu_2, flows steadily with |tau| / p = tan(theta) at every depth, so I is
the same everywhere and u(z) is proportional to H^(3/2) - (H - z)^(3/2) (Bagnold's profile); its
depth average is the flow rule u_mean = (2/5) I sqrt(phi_s g cos(theta)) H^(3/2) / d, the form of
Pouliquen's. ``validation.bagnold`` has both, and the periodic layer of the silo's material and
numerics (Xu's shift, re = 3.1 l0, mu(I) with Table 1's phi and Jop et al.'s glass-bead mu_2, I0).

Scene: theta = 25 deg, H = 40 mm in 30 rows (l0 = 1.33 mm), run from rest for 9 s; the window
6-9 s (31 samples, 0.1 s apart) averages the speed and the binned profile (the Xu-shifted layer's
speed wanders by a few % from one second to the next).

Sound speed: c0 = 10 m/s, ten times the flow rule's surface speed (0.98 m/s), the rule of
METHOD.md section 4. The silo's 15 m/s (set by its 1.4-1.8 m/s orifice) fails the shape here
(6.5 %, session 22): the clipped weakly compressible pressure's noise rectifies into a positive
mean where the weight's pressure is smaller than it, so the top 10 mm carry 1.5-3.5 times the
lithostatic p_mech and move as a block; at 7.5 m/s that band is gone (1.4-1.7 %), so the plug
grows with c0 (benchmarks/measured/session23_2026-12-24.md). This test does not hide that: it
checks the rheology at the method's own rule for this scene.

Tolerances, both declared before the runs (session 22 for c0 = 15 m/s, session 23 for 10 m/s):
- speed within 15 % of the flow rule: the operators' consistency on the flowing layer is about
  2 % of friction (Eq. 15's reading of a shear and Eq. 18's transmission, measured in session
  22), and the flow rule magnifies a friction error by d ln I / d ln mu = 7.24 at 25 deg;
- shape RMS of u / u_mean against Bagnold's within 5 %: the bed is known to l0 / 2, which shifts
  u / u_mean by about 2.5 l0 / (2 H) = 4.2 %.

Measured (2026-12-24, one thread): speed 1.035 of the flow rule (1.02-1.05 over the window),
shape RMS 1.6 %, p_mech 1.03-1.13 of lithostatic below the top 6 rows (1.2-1.4 in rows 25-28);
146,812 steps, 326 s.
"""

import pytest

from validation import bagnold

THETA_DEG = 25.0
DEPTH = 0.04  # m
ROWS = 30
NUMERICS = {"particle_shifting": "xu", "re_over_l0": 3.1,
            "sound_speed": 10.0}  # m/s, 10 x the flow rule's surface speed (module docstring)


@pytest.mark.slow
def test_steady_mu_i_flow_has_bagnolds_profile_and_the_flow_rules_speed():
    result = bagnold.measure(THETA_DEG, DEPTH, DEPTH / ROWS, end_time=9.0, sample=0.1, numerics=NUMERICS,
                             average_from=6.0, budget=False)  # the window's speed and shape only
    assert result["failure"] is None, result["failure"]
    window = result["window"]
    assert window["samples"] >= 30, window["samples"]
    assert abs(window["mean_speed_over_flow_rule"] - 1.0) < 0.15, window["mean_speed_over_flow_rule"]
    assert window["shape_rms_error"] < 0.05, window["shape_rms_error"]
