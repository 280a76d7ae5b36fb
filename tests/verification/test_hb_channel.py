"""Herschel-Bulkley plane channel under a body force against the analytic profile, plug included
(validation/hb_channel.py has the set-up and the solution written out).

Constant yield stress tau_y = 50 Pa (cohesion, phi = 0), G = 1e4 Pa/m: plug half-width
y0 = tau_y / G = 5 mm of h = 20 mm; 20 particles across (l0 = 2 mm); m = 1000 s; implicit
viscosity; Morris no-slip walls.

Tolerance: the RMS error of the binned profile is at most 8 % of u_max. With 20 particles across,
the no-slip plane is located to within about l0/4 (the extrapolation is capped at beta = 1.5),
and a wall shift of l0/4 moves the whole profile by (l0/4) gamma_dot_wall = 0.5 mm x 15 1/s =
0.0075 m/s, 6.7 % of u_max = 0.1125 m/s for n = 1. Measured: 4.8 % (n = 1), 2.4 % (n = 0.5).
With zero-velocity wall rows instead (numerics.wall_velocity = "zero") it is 15 %: the test
would see the wall condition break. The plug must be flat: its mean shear rate is below 2 % of
the analytic wall shear rate (measured ~1 %, for m = 10, 100 and 1000 s alike).
"""

import numpy as np
import pytest

from validation.hb_channel import measure


@pytest.mark.parametrize("n, K", [(1.0, 10.0), (0.5, 33.0)], ids=["Bingham n=1", "shear-thinning n=0.5"])
def test_velocity_profile_matches_analytic(n, K):
    result = measure(n=n, m=1000.0, K=K)
    assert result["rms_error_over_u_max"] < 0.08, result["rms_error_over_u_max"]
    assert result["mean_shear_rate_in_plug_per_s"] < 0.02 * result["shear_rate_at_wall_analytic_per_s"]
    assert result["wall_collisions"] == 0


def test_periodic_channel_converges_to_the_analytic_profile():
    """The channel with no ends (geometry.periodic, a period of 12 spacings), at l0 = 2 and 1 mm.

    Along a periodic channel nothing may vary: within each bin across it the velocity spread is
    round-off (below 1e-6 u_max; a seam that lost or doubled pairs makes the particles next to
    it differ at the per-cent level). The error must fall at least as fast as first order in l0
    (ratio <= 0.6 for a halving; the wall is located to about l0/4 and the strain rate is smeared
    over re ~ 3 l0 at the plug edge, both first order; measured 8.9 % -> 3.1 %, ratio 0.35), and at
    1 mm it must be within 5 % of u_max (the open channel's 8 % bound scaled by the halving of l0,
    rounded up)."""
    coarse = measure(n=1.0, m=1000.0, K=10.0, l0=0.002, periodic=True)
    fine = measure(n=1.0, m=1000.0, K=10.0, l0=0.001, periodic=True)
    for result in (coarse, fine):
        assert result["largest_spread_in_bin_over_u_max"] < 1e-6, result["largest_spread_in_bin_over_u_max"]
        assert result["wall_collisions"] == 0
    ratio = fine["rms_error_over_u_max"] / coarse["rms_error_over_u_max"]
    assert ratio <= 0.6, (coarse["rms_error_over_u_max"], fine["rms_error_over_u_max"])
    assert fine["rms_error_over_u_max"] < 0.05, fine["rms_error_over_u_max"]


def test_sub_stepped_viscous_solve_reaches_the_same_steady_profile():
    """numerics.viscous_substeps = 4 (one implicit solve every 4 steps, its acceleration held in
    between): a steady flow is a fixed point of the lagged scheme too (the held acceleration is
    then the one that balances the body force), so the profile must meet the same bounds as every
    step's solve, and the two binned profiles must agree to 1 % of u_max (the start-up transient,
    0.15 s against a viscous time h^2 rho / mu ~ 0.04 s, has died out to that level by the end)."""
    every_step = measure(n=1.0, m=1000.0, K=10.0)
    sub_stepped = measure(n=1.0, m=1000.0, K=10.0, numerics={"viscous_substeps": 4})
    assert sub_stepped["rms_error_over_u_max"] < 0.08, sub_stepped["rms_error_over_u_max"]
    assert sub_stepped["mean_shear_rate_in_plug_per_s"] < 0.02 * sub_stepped["shear_rate_at_wall_analytic_per_s"]
    difference = np.abs(np.array(sub_stepped["profile"]["simulated_m_per_s"]) - np.array(every_step["profile"]["simulated_m_per_s"]))
    assert difference.max() < 0.01 * every_step["u_max_m_per_s"], difference.max() / every_step["u_max_m_per_s"]
