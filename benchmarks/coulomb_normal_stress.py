"""What normal force a Coulomb bed's friction cap reads, on the rigid block of
``validation/sliding_block.py`` (issue 10).

The cap of ``boundaries.coulomb_stick`` and ``coulomb_velocity_update`` is tan(delta) N_i per
fluid particle i near the wall, N_i = P_face,i a_i (N/m^3): the material pressure at the face
(smoothed and carried to it along its normal) times the particle's share of the wall. Summed over
the block, sum_i N_i l0^2 should be the bed's normal force, the block's weight times cos(theta),
for the friction force to be tan(delta) times it (the analytic block of the test). Printed per
tilt and time after the tilt: that sum over the weight with the pressure alone (the cap as it is)
and with each particle's own viscous normal stress subtracted, P_face - 2 mu dev(E)_nn, dev(E)_nn
= (E_yy - E_xx) / 2 from Eq. 15 (the full normal stress of a continuum, sigma_nn = p - tau_nn).

    python benchmarks/coulomb_normal_stress.py [--angles 0 5 30] [--times 0.05 0.1 0.15 0.2]

One JSON object; one thread (the block is 500 particles).
"""

from __future__ import annotations

import argparse
import json
import math

import numba
import numpy as np
from numba import njit

from validation import sliding_block as block
from wcmps import boundaries, operators, solver


@njit(cache=True)
def bed_sums(position, pressure, is_fluid, wall_frame, offsets, neighbours, re, start, stop):
    """Per fluid particle (N, 2): the bed's weight sum sum_j W_ij over Coulomb bed neighbours and
    the pressure at the bed's face (Pa), as ``boundaries._wall_sums`` gives them to the cap."""
    out = np.zeros((stop, 2))
    for i in range(start, stop):
        sums = boundaries._wall_sums(position, pressure, is_fluid, wall_frame, 1.0, offsets, neighbours, re, i, 0.0)
        out[i, 0] = sums[2]
        out[i, 1] = sums[6]
    return out


def normal_force_shares(state, c) -> tuple[float, float]:
    """(pressure only, pressure minus 2 mu dev(E)_nn): sum_i N_i l0^2 over the weight times cos(theta)."""
    p = state.particles
    nl = solver.ensure_neighbours(state, c, 0.0)
    is_fluid = np.zeros(p.count, dtype=np.bool_)
    is_fluid[p.first_fluid:] = True
    stick = solver.wall_stick(state, c, nl, is_fluid)
    tensor, magnitude = np.zeros((p.count, 3)), np.zeros(p.count)
    operators.strain_rate(p.position, p.velocity, is_fluid, p.wall_frame, stick, c.no_slip_beta_max, nl.offsets,
                          nl.neighbours, c.re, c.n0, 2, p.first_fluid, p.count, tensor, magnitude)
    sums = bed_sums(p.position, p.pressure, is_fluid, p.wall_frame, nl.offsets, nl.neighbours, c.re,
                    p.first_fluid, p.count)
    fluid = slice(p.first_fluid, p.count)
    weight_sum, face_pressure = sums[fluid, 0], sums[fluid, 1]
    viscous_normal = 2.0 * p.viscosity[fluid] * 0.5 * (tensor[fluid, 1] - tensor[fluid, 0])
    area = c.wall_area_norm * block.L0 ** 2
    gravity = np.asarray(c.gravity, dtype=float)
    weight = block.RHO * block.L0 ** 2 * (p.count - p.first_fluid) * abs(gravity[1])  # g cos(theta) per particle
    pressure_only = float(np.sum(face_pressure * weight_sum) * area / weight)
    full = float(np.sum(np.maximum(face_pressure - viscous_normal, 0.0) * weight_sum) * area / weight)
    return pressure_only, full


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--angles", type=float, nargs="+", default=[0.0, 5.0, 30.0])
    parser.add_argument("--times", type=float, nargs="+", default=[0.05, 0.1, 0.15, 0.2])
    args = parser.parse_args()
    numba.set_num_threads(1)
    rows = []
    for theta in args.angles:
        state = block.settled(block.COULOMB_BED)
        c = solver.Constants.from_scene(block.block_scene(theta, block.COULOMB_BED))
        for time in sorted(args.times):
            solver.run(state, c, time, [])
            pressure_only, full = normal_force_shares(state, c)
            rows.append({"theta_deg": theta, "time_after_tilt_s": time, "pressure_only": pressure_only,
                         "pressure_minus_viscous_normal_stress": full,
                         "mean_pressure_over_hydrostatic": float(
                             state.particles.pressure[state.particles.first_fluid:].mean()
                             / (0.5 * block.RHO * block.G * math.cos(math.radians(theta)) * block.HEIGHT))})
    print(json.dumps({"benchmark": "normal force read by the Coulomb bed's cap, over the block's weight x cos(theta)",
                      "block_m": [block.LENGTH, block.HEIGHT], "l0_m": block.L0, "friction_angle_rad": block.DELTA,
                      "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
