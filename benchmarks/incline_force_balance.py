"""Where the flowing mu(I) incline's resistance comes from (issue 9): prints JSON.

Two measurements on validation.bagnold's periodic layer (the silo's material, 40 mm at 25 deg):

* ``noise``: the exact steady state (lattice, Bagnold's velocity, lithostatic pressure) with
  random velocity noise of a fraction of u_max and position jitter of a fraction of l0; the bulk
  rows' mean down-slope Eq. 18 force over the weight rho g sin(theta) (-1 = balance), 3 seeds.
* ``flowing``: the layer run from rest to --end-time; from --from on, every 5 ms, the bulk
  rows' viscous force over the weight with the state's own pressure and with the lithostatic
  one, the pressure over the lithostatic, the mean vertical pressure gradient over
  rho g cos(theta), and the velocity fluctuation about the row means; means and spreads.

    python benchmarks/incline_force_balance.py noise
    python benchmarks/incline_force_balance.py flowing [--from 4.0] [--end-time 4.4]
        [--numerics JSON]   default: shifting A = 0.5 and mirror_cap 6 (session 8's best)
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from validation.bagnold import G, bagnold_profile, layer_scene
from wcmps import geometry, operators, solver
from wcmps.particles import FLUID

THETA_DEG, DEPTH, L0 = 25.0, 0.04, 0.002
BEST = {"particle_shifting": "fickian", "shifting_coefficient": 0.5, "mirror_cap": 6.0}


def _viscous_force(state, c, nl, pressure: np.ndarray) -> np.ndarray:
    """Eq. 18's force (N, 2) with the viscosity updated from ``pressure`` (Pa, (N,)); the state's
    pressure and viscosity are restored."""
    p = state.particles
    saved_pressure, saved_viscosity = p.pressure.copy(), p.viscosity.copy()
    p.pressure[:] = pressure
    is_fluid = p.kind == FLUID
    stick = solver.wall_stick(state, c, nl, is_fluid)
    solver.update_viscosity(state, c, nl, False, is_fluid, stick)
    force = np.zeros((p.count, 2))
    operators.viscous_force(p.position, p.velocity, p.viscosity, is_fluid, p.wall_frame, stick, c.no_slip_beta_max,
                            nl.offsets, nl.neighbours, c.re, c.n0, c.laplacian_lambda, 2, p.first_fluid, p.count,
                            c.pair_viscosity == "arithmetic", force, c.period)
    p.pressure[:], p.viscosity[:] = saved_pressure, saved_viscosity
    return force


def _lithostatic(scene, y: np.ndarray) -> np.ndarray:
    return scene.material.density * G * math.cos(math.radians(THETA_DEG)) * np.maximum(DEPTH - y, 0.0)


def _bulk(y: np.ndarray) -> np.ndarray:
    """Fluid rows farther than 3 l0 from the bed and from the surface."""
    return (y > 3 * L0) & (y < DEPTH - 3 * L0)


def noisy_exact_state(noise: float, jitter: float, seed: int, numerics: dict) -> float:
    """Bulk Eq. 18 force / weight on the exact state with the given noise (fraction of u_max)
    and jitter (fraction of l0)."""
    theta = math.radians(THETA_DEG)
    scene = layer_scene(THETA_DEG, DEPTH, L0, 1.0, numerics)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    p = state.particles
    rng = np.random.default_rng(seed)
    fluid = slice(p.first_fluid, p.count)
    count = p.count - p.first_fluid
    lattice_y = p.position[fluid, 1].copy()
    p.position[fluid] += rng.uniform(-jitter, jitter, (count, 2)) * L0
    profile = bagnold_profile(np.clip(p.position[fluid, 1], 0.0, DEPTH), DEPTH, theta)
    p.velocity[fluid, 0] = profile + noise * profile.max() * rng.standard_normal(count)
    p.velocity[fluid, 1] = noise * profile.max() * rng.standard_normal(count)
    nl = solver.ensure_neighbours(state, c, 0.0)
    force = _viscous_force(state, c, nl, _lithostatic(scene, p.position[:, 1]))
    weight = scene.material.density * G * math.sin(theta)
    return float(force[fluid][_bulk(lattice_y), 0].mean() / weight)


def noise_table(numerics: dict) -> list[dict]:
    rows = []
    for noise in (0.0, 0.01, 0.02, 0.05):
        for jitter in (0.0, 0.1):
            ratios = [noisy_exact_state(noise, jitter, seed, numerics) for seed in range(3)]
            rows.append({"velocity_noise_of_u_max": noise, "jitter_of_l0": jitter,
                         "bulk_viscous_force_over_weight": round(float(np.mean(ratios)), 4)})
    return rows


def flowing(start: float, end: float, numerics: dict) -> dict:
    """Run the layer to ``end`` and average the force balance over [start, end] every 5 ms."""
    theta = math.radians(THETA_DEG)
    scene = layer_scene(THETA_DEG, DEPTH, L0, end, numerics)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    rho = scene.material.density
    down, normal = rho * G * math.sin(theta), rho * G * math.cos(theta)
    samples = []

    def record(st, _c):
        if st.time < start:
            return
        p = st.particles
        fluid = slice(p.first_fluid, p.count)
        y = p.position[fluid, 1]
        bulk = _bulk(y)
        lithostatic = _lithostatic(scene, p.position[:, 1])
        own = _viscous_force(st, c, st.neighbour_list, p.pressure.copy())
        with_lithostatic = _viscous_force(st, c, st.neighbour_list, lithostatic)
        gradient = np.zeros((p.count, 2))
        solver.pressure_gradient(p, c, st.neighbour_list, gradient)
        rows = np.clip((y / L0).astype(int), 0, int(DEPTH / L0))
        row_mean = np.bincount(rows, p.velocity[fluid, 0]) / np.maximum(np.bincount(rows), 1)
        fluctuation = p.velocity[fluid, 0] - row_mean[rows]
        samples.append({
            "mean_speed_m_per_s": float(p.velocity[fluid, 0].mean()),
            "bulk_viscous_force_over_weight": float(own[fluid][bulk, 0].mean() / down),
            "same_with_lithostatic_pressure": float(with_lithostatic[fluid][bulk, 0].mean() / down),
            "bulk_pressure_over_lithostatic": float(p.pressure[fluid][bulk].mean() / lithostatic[fluid][bulk].mean()),
            "vertical_pressure_gradient_over_weight": float(-gradient[fluid, 1].mean() / normal),
            "velocity_fluctuation_rms_of_u_max": float(np.sqrt((fluctuation**2).mean()) / row_mean.max()),
        })

    solver.run(state, c, end, [solver.Schedule(record, interval=0.005)])
    keys = samples[0].keys()
    return {"window_s": [start, end], "samples": len(samples),
            "mean": {k: round(float(np.mean([s[k] for s in samples])), 4) for k in keys},
            "std": {k: round(float(np.std([s[k] for s in samples])), 4) for k in keys}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("measurement", choices=["noise", "flowing"])
    parser.add_argument("--from", dest="start", type=float, default=4.0, help="s, start of the averaging window")
    parser.add_argument("--end-time", type=float, default=4.4, help="s")
    parser.add_argument("--numerics", type=json.loads, default=BEST, help="scene numerics overrides (JSON)")
    args = parser.parse_args()
    if args.measurement == "noise":
        print(json.dumps({"measurement": "noise", "numerics": args.numerics, "rows": noise_table(args.numerics)}))
    else:
        print(json.dumps({"measurement": "flowing", "numerics": args.numerics,
                          **flowing(args.start, args.end_time, args.numerics)}))


if __name__ == "__main__":
    main()
