"""Issue 13's last point, measured: the neighbour-pair loop written once with the per-pair body
passed in (as PySPH's equations and JAX-MD's pair functions do), against the hand-written
kernels of ``wcmps.operators``.

The generic sweep below walks the CSR list once per row, evaluates the kernel (Eq. 4) and hands
each pair to a ``body`` that returns the row's accumulators as a tuple; ``finish`` writes the
row. Two bodies: Eq. 2's number density and Eq. 5's gradient of a scalar. Numba compiles one
specialisation of the sweep per (body, finish) pair, so the pair loop is written once.

What it measures (one JSON object): whether each generic kernel gives the hand-written one's
result to the bit, the time per call of each (the best of ``--repeats`` rounds of ``--calls``
calls, alternating), and the compile time of each specialisation with Numba's on-disk cache
asked for (``cache=True``) and whether it was hit: Numba 0.68 does not cache a function that
takes another function as an argument, so every process pays the compilation again.

    python benchmarks/pair_loop_once.py [--threads N] [--calls 200] [--repeats 3]

The particles: the default silo scene's lattice at l0 = 2 mm (12,511 particles, the neighbour
list on the number density's 4.0 l0 and the operators' sub-list on re = 3.1 l0), with a
hydrostatic pressure so that the gradient's pair terms are not zero.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

from wcmps import geometry, operators, scene as scene_module, solver
from wcmps.kernel import pair_dx, weight

SCENE_FILE = Path(__file__).resolve().parents[1] / "validation" / "cases" / "silo" / "scene.toml"


@njit(parallel=True, cache=True)
def pair_sweep(body, finish, position, field, offsets, neighbours, re, scale, start, stop, out, period):
    """The pair loop, once: rows start <= i < stop; body(acc, field, i, j, dx, dy, r2, w) -> acc
    (a 2-tuple of floats), finish(out, i, acc, scale) writes row i of out (N, 2)."""
    for i in prange(start, stop):
        acc = (0.0, 0.0)
        for k in range(offsets[i], offsets[i + 1]):
            j = neighbours[k]
            dx = pair_dx(position, i, j, period)
            dy = position[j, 1] - position[i, 1]
            r2 = dx * dx + dy * dy
            acc = body(acc, field, i, j, dx, dy, r2, weight(math.sqrt(r2), re))
        finish(out, i, acc, scale)


@njit(inline="always", cache=True)
def density_body(acc, field, i, j, dx, dy, r2, w):
    """Eq. 2's pair term: sum_j W_ij."""
    return (acc[0] + w, acc[1])


@njit(inline="always", cache=True)
def density_finish(out, i, acc, scale):
    out[i, 0] = acc[0]


@njit(inline="always", cache=True)
def gradient_body(acc, field, i, j, dx, dy, r2, w):
    """Eq. 5's pair term: (phi_j - phi_i) r_ij W_ij / r_ij^2."""
    if w > 0.0:
        f = (field[j] - field[i]) * w / r2
        return (acc[0] + f * dx, acc[1] + f * dy)
    return acc


@njit(inline="always", cache=True)
def gradient_finish(out, i, acc, scale):
    out[i, 0] = scale * acc[0]
    out[i, 1] = scale * acc[1]


def ms_per_call(call, calls: int) -> float:
    """Mean ms per call over ``calls`` calls."""
    started = time.perf_counter()
    for _ in range(calls):
        call()
    return 1e3 * (time.perf_counter() - started) / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    numba.set_num_threads(args.threads)
    load = os.getloadavg()

    scene = scene_module.load(SCENE_FILE)
    particles, _ = geometry.build(scene)
    c = solver.Constants.from_scene(scene)
    state = solver.new_state(particles)
    nl = solver.ensure_neighbours(state, c, 0.0)
    ops = state.operator_list
    p = state.particles
    p.pressure[:] = scene.material.density * 9.81 * np.maximum(0.29 - p.position[:, 1], 0.0)
    kind = np.zeros(p.count, dtype=np.int64)  # no ghost skipped: the generic sweep does every row
    start, stop = p.first_fluid, p.count
    scale = 2.0 / c.n0

    density_by_hand = np.zeros(p.count)
    gradient_by_hand = np.zeros((p.count, 2))
    generic = np.zeros((p.count, 2))

    def density_hand():
        operators.number_density(p.position, kind, nl.offsets, nl.neighbours, c.re_density, 0, p.count,
                                 density_by_hand)

    def density_generic():
        pair_sweep(density_body, density_finish, p.position, p.pressure, nl.offsets, nl.neighbours, c.re_density,
                   1.0, 0, p.count, generic, 0.0)

    def gradient_hand():
        operators.gradient(p.position, p.pressure, ops.offsets, ops.neighbours, c.re, c.n0, 2, start, stop,
                           gradient_by_hand)

    def gradient_generic():
        pair_sweep(gradient_body, gradient_finish, p.position, p.pressure, ops.offsets, ops.neighbours, c.re, scale,
                   start, stop, generic, 0.0)

    result = {"benchmark": "pair loop written once (body passed in) against the hand-written kernels",
              "particles": p.count, "fluid_particles": stop - start,
              "mean_neighbours_in_list": nl.offsets[-1] / p.count,
              "mean_neighbours_in_operator_list": ops.offsets[-1] / p.count,
              "threads": args.threads, "cores": os.cpu_count(), "load_average_before": list(load)}
    density_hand()
    gradient_hand()
    for name, call in (("density", density_generic), ("gradient", gradient_generic)):
        started = time.perf_counter()
        call()
        result[f"{name}_generic_first_call_s"] = time.perf_counter() - started
    result["generic_cache_hits"] = sum(pair_sweep.stats.cache_hits.values())
    density_generic()
    result["density_bitwise_equal"] = bool(np.array_equal(density_by_hand, generic[:, 0]))
    gradient_generic()
    result["gradient_bitwise_equal"] = bool(np.array_equal(gradient_by_hand[start:stop], generic[start:stop]))
    times = {key: [] for key in ("density_hand_ms", "density_generic_ms", "gradient_hand_ms", "gradient_generic_ms")}
    for _ in range(args.repeats):  # alternating, so a drift of the machine's speed hits both
        times["density_hand_ms"].append(ms_per_call(density_hand, args.calls))
        times["density_generic_ms"].append(ms_per_call(density_generic, args.calls))
        times["gradient_hand_ms"].append(ms_per_call(gradient_hand, args.calls))
        times["gradient_generic_ms"].append(ms_per_call(gradient_generic, args.calls))
    for key, values in times.items():
        result[key] = min(values)
    result["density_generic_over_hand"] = result["density_generic_ms"] / result["density_hand_ms"]
    result["gradient_generic_over_hand"] = result["gradient_generic_ms"] / result["gradient_hand_ms"]
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
