"""Herschel-Bulkley flow between two plates under a body force, against the analytic profile.

A channel 2h = 40 mm high and 200 mm long, open at both ends, walls top and bottom (no slip), a
body force g_x along it; material rho = 1000 kg/m^3, constant yield stress tau_y = C (cohesion,
phi = 0), consistency K (--K), index n, exponential regularisation m. The profile is read in the
middle half of the channel, in bins of one spacing across it, after the start-up transient
(the slowest viscous mode decays in rho (2h)^2 / (pi^2 K) = 0.016 s for K = 10 Pa s^n).

With ``periodic`` the channel has no ends (geometry.periodic, a period of 12 spacings): the
infinite channel the analytic profile describes. The open channel's middle is not quite that:
its plug is one rigid body 200 mm long whose speed the end regions share (measured at l0 = 2 mm,
n = 1: plug speed 0.110 m/s open, 0.0975 m/s periodic, 0.1125 analytic; RMS error 3.4 % open
against 8.9 % periodic, and 3.1 % periodic at l0 = 1 mm: the periodic error converges).

Analytic (G = rho g_x, plug half-width y0 = tau_y / G, r = |y - h|):
    u(r) = n/(n+1) (G/K)^(1/n) [(h - y0)^((n+1)/n) - (r - y0)^((n+1)/n)]   for y0 <= r <= h,
    u(r) = u(y0)                                                             in the plug.

``measure()`` returns the RMS and maximum error of the binned profile relative to u_max, the
mean shear rate inside the plug (zero for an ideal plug) and the profile;
``benchmarks/hb_channel.py`` prints it as JSON and tests/verification/test_hb_channel.py checks it.
"""

from __future__ import annotations

import time

import numpy as np

from validation.bagnold import PERIOD_COLUMNS, period_columns  # the scene check's shortest period
from wcmps import geometry, scene as scene_module, solver

RHO, GX, H, TAU_Y, LENGTH = 1000.0, 10.0, 0.02, 50.0, 0.2


def channel_scene(n: float, m: float, K: float, l0: float, end_time: float, periodic: bool = False,
                  columns: int = PERIOD_COLUMNS):
    """The channel, open at both ends and LENGTH long, or (periodic) an infinite channel of
    period ``columns`` l0 (geometry.periodic): the flow the analytic profile is for, with no
    ends (8x fewer particles at l0 = 2 mm)."""
    length = columns * l0 if periodic else LENGTH
    return scene_module.loads(f"""
[scene]
name = "hb_channel"
[geometry]
width = {length}
height = {2 * H}
walls = ["bottom", "top"]
periodic = {str(periodic).lower()}
[[block]]
x = [0.0, {length}]
y = [0.0, {2 * H}]
[material]
density = {RHO}
rheology = "herschel_bulkley_exp"
mu0 = {K}
power_index = {n}
m = {m}
friction_angle = 0.0
cohesion = {TAU_Y}
mu_max = 1e6
[numerics]
l0 = {l0}
gravity = [{GX}, 0.0]
end_time = {end_time}
output_interval = {end_time}
viscosity_treatment = "implicit"
""")


def analytic(r: np.ndarray, n: float, K: float) -> np.ndarray:
    """u (m/s) at distance r (m) from the centre line."""
    g = RHO * GX
    y0 = TAU_Y / g
    e = (n + 1) / n
    scale = n / (n + 1) * (g / K) ** (1 / n)
    return scale * ((H - y0) ** e - np.clip(r - y0, 0.0, None) ** e)


def measure(n: float = 1.0, m: float = 1000.0, K: float = 10.0, l0: float = 0.002, end_time: float = 0.15,
            periodic: bool = False, numerics: dict | None = None) -> dict:
    """Run the channel and compare the binned profile (middle half of the length, or all of a
    periodic channel) with the analytic one. Returns the figures and the profile (SI units);
    ``largest_spread_in_bin_over_u_max``: the largest standard deviation of u within one bin,
    relative to u_max (a periodic channel is invariant along x, so it is round-off there).
    ``numerics``: keys of [numerics] to change, e.g. {"viscous_substeps": 4}."""
    # a larger kernel (numerics.re_over_l0, density_radius_over_l0) needs a longer period
    scene = channel_scene(n, m, K, l0, end_time, periodic, period_columns(numerics))
    if numerics:
        scene = scene.with_numerics(**numerics)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    start = time.perf_counter()
    solver.run(state, c, end_time, [])
    wall = time.perf_counter() - start

    p = state.particles
    x, y = p.position[p.first_fluid:, 0], p.position[p.first_fluid:, 1]
    u = p.velocity[p.first_fluid:, 0]
    middle = np.ones(x.size, dtype=bool) if periodic else np.abs(x - LENGTH / 2) < LENGTH / 4
    edges = np.arange(0.0, 2 * H + 1e-12, l0)
    centres = 0.5 * (edges[:-1] + edges[1:])
    in_bins = [middle & (y >= a) & (y < b) for a, b in zip(edges[:-1], edges[1:])]
    simulated = np.array([u[in_bin].mean() for in_bin in in_bins])
    spread = max(float(u[in_bin].std()) for in_bin in in_bins)
    exact = analytic(np.abs(centres - H), n, K)
    u_max = float(analytic(np.zeros(1), n, K)[0])
    y0 = TAU_Y / (RHO * GX)
    plug = np.abs(centres - H) < y0 - l0
    return {
        "n": n, "m_s": m, "l0_m": l0, "K": K, "tau_y_Pa": TAU_Y, "G_Pa_per_m": RHO * GX,
        "plug_half_width_m": y0, "u_max_m_per_s": u_max,
        "rms_error_over_u_max": float(np.sqrt(np.mean((simulated - exact) ** 2)) / u_max),
        "max_error_over_u_max": float(np.abs(simulated - exact).max() / u_max),
        "largest_spread_in_bin_over_u_max": spread / u_max,
        "mean_shear_rate_in_plug_per_s": float(np.abs(np.gradient(simulated, centres))[plug].mean()),
        "shear_rate_at_wall_analytic_per_s": ((RHO * GX * H - TAU_Y) / K) ** (1 / n),
        "wall_collisions": state.wall_collisions,
        "steps": state.step, "wall_seconds": wall,
        "implicit_viscous_solves": state.implicit_solves.as_dict(),
        "profile": {"y_m": centres.round(6).tolist(), "simulated_m_per_s": simulated.round(6).tolist(),
                    "analytic_m_per_s": exact.round(6).tolist()},
    }
