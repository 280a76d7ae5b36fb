"""Throughput of the WC-MPS step on a 2-D dam break of about 12,000 fluid particles.

Prints one JSON object: particles (fluid and total), mean neighbours within re (fluid), steps,
wall seconds, particle-steps per second (counting fluid particles, and all particles), threads,
cores, the machine's load average before the run (other jobs compete for the cores), the JIT
time of the first step (separately), and where the time goes (seconds per phase).

    python benchmarks/throughput.py [--steps 2000] [--columns 78] [--threads N]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import defaultdict

import numba
import numpy as np

from wcmps import eos, geometry, neighbours, operators, solver, scene as scene_module
from validation.dam_break import SCENE_FILE, column_of

PHASES = {
    (neighbours, "build"): "neighbour list build",
    (neighbours, "max_displacement"): "neighbour list checks",
    (operators, "viscous_force"): "viscous term (Eqs. 17-18)",
    (operators, "pressure_gradient"): "pressure gradient (Eq. 5)",
    (operators, "number_density"): "number density (Eq. 2)",
    (operators, "strain_rate"): "strain rate (Eq. 15)",
    # the explicit step's viscous term with the predictor's grad p^n, in one pass (the dam break's)
    (operators, "viscous_force_and_pressure_gradient"): "viscous term + predictor's pressure gradient (one pass)",
    (operators, "strain_rate_and_pressure_sums"): "strain rate + p_mech + predictor's pressure gradient (one pass)",
    (eos, "tait_pressure"): "equation of state (Eqs. 9, 19)",
    (eos, "ghost_pressure"): "ghost pressure",
}


def instrument(totals: dict) -> None:
    """Wrap the kernels the solver calls so that their wall time is summed per phase."""
    for (module, name), label in PHASES.items():
        original = getattr(module, name)

        def timed(*args, _original=original, _label=label, **kwargs):
            start = time.perf_counter()
            result = _original(*args, **kwargs)
            totals[_label] += time.perf_counter() - start
            return result

        setattr(module, name, timed)


def mean_neighbours_within_re(state, c) -> float:
    p = state.particles
    nl = neighbours.build(p.position, c.re)
    counts = np.diff(nl.offsets)[p.first_fluid:]
    return float(counts.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--columns", type=int, default=78, help="particles across the column (78 -> 12,168)")
    parser.add_argument("--threads", type=int, default=0)
    args = parser.parse_args()
    if args.threads:
        numba.set_num_threads(args.threads)

    scene = scene_module.load(SCENE_FILE)
    a, _ = column_of(scene)
    scene = scene.with_numerics(l0=a / args.columns, re_over_l0=3.1)
    particles, info = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    load_before = os.getloadavg()

    start = time.perf_counter()
    solver.initialise(state, c)
    solver.step(state, c)
    first_step = time.perf_counter() - start

    totals: dict[str, float] = defaultdict(float)
    instrument(totals)
    start = time.perf_counter()
    for _ in range(args.steps):
        solver.step(state, c)
    wall = time.perf_counter() - start
    accounted = sum(totals.values())
    totals["python and numpy glue (rest)"] = wall - accounted

    fluid = state.particles.fluid_count
    total = state.particles.count
    print(json.dumps({
        "benchmark": "dam break step throughput",
        "fluid_particles": fluid,
        "total_particles": total,
        "re_over_l0": scene.numerics.re_over_l0,
        "mean_neighbours_within_re": mean_neighbours_within_re(state, c),
        "neighbour_skin_over_l0": scene.numerics.neighbour_skin,
        "neighbour_builds": state.neighbour_builds - 1,
        "steps": args.steps,
        "simulated_seconds": state.time,
        "wall_seconds": wall,
        "fluid_particle_steps_per_second": fluid * args.steps / wall,
        "all_particle_steps_per_second": total * args.steps / wall,
        "first_step_seconds_including_jit_or_cache_load": first_step,
        "threads": numba.get_num_threads(),
        "threading_layer": numba.threading_layer(),
        "cores": os.cpu_count(),
        "load_average_before": load_before,
        "seconds_by_phase": dict(sorted(totals.items(), key=lambda kv: -kv[1])),
    }, indent=2))


if __name__ == "__main__":
    main()
