"""Simple shear on disordered particles: the shear stress the viscous Laplacian delivers against the
shear rate the strain-rate operator measures (issue 9).

The granular viscosity is mu = tau_y / gamma_dot with gamma_dot = 2||E|| from the gradient-type
operator of Eq. 15, but the stress the momentum equation feels is what the Laplacian of Eqs. 7/18
transmits with that mu. If, on the particles' actual positions, the two operators see different
shear rates for the same velocity field, the delivered friction coefficient is off by

    ratio = (stress through a plane from the Laplacian / mu) / (2||E|| from Eq. 15).

For u = (gamma y, 0), mu = 1 Pa s, the Laplacian's shear stress through the plane y = Y is the
total pair force between the particles above and below it, per unit length of plane:

    tau(Y) = V / L sum_{i above, j below} 4d/(lambda n0) mu/2 (u_i - u_j) W_ij,    V = l0^2,

which is mu gamma exactly on the lattice (sum_j W r^2 = lambda n0 by Eq. 8). Configurations:
the square lattice jittered by up to +-a l0 at random (a = 0 ... 0.3), and, with --settled FILE,
positions stored by a run (an .npz with "position" (M, 2) and "l0"). Prints JSON.

    python benchmarks/operator_consistency.py [--re 2.1 3.1 4.0] [--jitter 0 0.1 0.2 0.3]
                                              [--settled positions.npz]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from wcmps import neighbours, operators
from wcmps.kernel import lattice_constants

DIMENSION = 2


def shear_ratios(position: np.ndarray, l0: float, re_over_l0: float, interior: np.ndarray, planes: np.ndarray) -> dict:
    """Strain-rate operator and Laplacian-stress estimates of a unit simple shear u = (y, 0).

    position (N, 2) m; interior (N,) bool: particles whose kernel support lies inside the set;
    planes: y of the planes (m) through which the stress is summed (each at least re inside)."""
    re = re_over_l0 * l0
    lattice = lattice_constants(l0, re, DIMENSION)
    n0, lam = lattice.n0, lattice.laplacian_lambda
    n = position.shape[0]
    velocity = np.column_stack([position[:, 1], np.zeros(n)])
    nl = neighbours.build(position, re)
    fluid = np.ones(n, dtype=bool)
    frame = np.zeros((n, 5))  # no boundary particles: the wall columns are never read
    tensor = np.zeros((n, 3))
    magnitude = np.zeros(n)
    operators.strain_rate(position, velocity, fluid, frame, np.ones((n, 2)), 1.0, nl.offsets, nl.neighbours, re, n0, DIMENSION,
                          0, n, tensor, magnitude)
    density = np.zeros(n)
    operators.number_density(position, np.zeros(n, dtype=np.int64), nl.offsets, nl.neighbours, re, 0, n, density)
    scale = 4.0 * DIMENSION / (lam * n0)
    x_low, x_high = position[interior, 0].min(), position[interior, 0].max()
    length = x_high - x_low
    stresses = []
    for plane in planes:
        total = 0.0
        for i in np.flatnonzero((position[:, 1] > plane) & (position[:, 0] >= x_low) & (position[:, 0] < x_high)):
            for k in range(nl.offsets[i], nl.offsets[i + 1]):
                j = nl.neighbours[k]
                if position[j, 1] > plane:
                    continue
                r = np.hypot(*(position[j] - position[i]))
                if r < re:
                    w = (1 - r / re) ** 3
                    total += scale * 0.5 * w * (velocity[i, 0] - velocity[j, 0])
        stresses.append(l0 * l0 * total / length)
    # per-particle moments behind the two normalisations
    second = np.zeros(n)
    for i in np.flatnonzero(interior):
        d = position[nl.neighbours[nl.offsets[i]:nl.offsets[i + 1]]] - position[i]
        r = np.hypot(d[:, 0], d[:, 1])
        w = np.where(r < re, (1 - np.minimum(r, re) / re) ** 3, 0.0)
        second[i] = (w * r * r).sum()
    rate = 2.0 * magnitude[interior]
    laplacian_stress = float(np.mean(stresses))
    strain = float(rate.mean())
    return {
        "re_over_l0": re_over_l0,
        "strain_rate_operator_gamma": strain,  # 2||E|| / gamma, 1 on the lattice
        "strain_rate_operator_gamma_std": float(rate.std()),
        "laplacian_stress_over_mu_gamma": laplacian_stress,
        "delivered_over_intended": laplacian_stress / strain,
        "mean_n_over_n0": float(density[interior].mean() / n0),
        "mean_sum_w_r2_over_lambda_n0": float(second[interior].mean() / (lam * n0)),
    }


def jittered(count: int, l0: float, jitter: float, seed: int = 3) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(count) * l0, np.arange(count) * l0)
    points = np.column_stack([xs.ravel(), ys.ravel()])
    return points + np.random.default_rng(seed).uniform(-jitter * l0, jitter * l0, points.shape)


def measure_set(position: np.ndarray, l0: float, re_over_l0: float) -> dict:
    re = re_over_l0 * l0
    low, high = position.min(axis=0), position.max(axis=0)
    interior = np.all((position > low + re) & (position < high - re), axis=1)
    planes = np.linspace(low[1] + 2 * re, high[1] - 2 * re, 5)
    return shear_ratios(position, l0, re_over_l0, interior, planes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--re", type=float, nargs="+", default=[2.1, 3.1, 4.0])
    parser.add_argument("--jitter", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3])
    parser.add_argument("--settled", default=None, help=".npz with position (M, 2) and l0 of a settled state")
    args = parser.parse_args()
    l0 = 0.002
    rows = []
    for re_over_l0 in args.re:
        for jitter in args.jitter:
            rows.append({"configuration": f"lattice jittered +-{jitter} l0",
                         **measure_set(jittered(40, l0, jitter), l0, re_over_l0)})
        if args.settled:
            data = np.load(args.settled)
            position = data["position"]
            box = data["box"] if "box" in data else None
            row = shear_ratios_settled(position, float(data["l0"]), re_over_l0, box)
            rows.append({"configuration": f"settled: {args.settled}", **row})
    print(json.dumps(rows, indent=1))


def shear_ratios_settled(position: np.ndarray, l0: float, re_over_l0: float, box) -> dict:
    """A settled deposit: the interior is the particles at least 2 re from the set's outline (by
    number density: those whose own n is within 3 % of n0 and whose neighbours all are)."""
    re = re_over_l0 * l0
    if box is not None:
        (x0, x1), (y0, y1) = box
        keep = (position[:, 0] > x0) & (position[:, 0] < x1) & (position[:, 1] > y0) & (position[:, 1] < y1)
        position = position[keep]
    low, high = position.min(axis=0), position.max(axis=0)
    interior = np.all((position > low + re) & (position < high - re), axis=1)
    planes = np.linspace(low[1] + 2 * re, high[1] - 2 * re, 5)
    return shear_ratios(position, l0, re_over_l0, interior, planes)


if __name__ == "__main__":
    main()
