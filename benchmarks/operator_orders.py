"""The MPS operators' errors and their order in l0 on disordered particle sets, per kernel radius
(issue 11; ``validation.operator_orders`` defines the fields, the errors and the orders).

For each particle set (the square lattice, the lattice jittered by +-0.1 and +-0.2 l0, and the two
windows of the stored 2 mm silo snapshot) and each re / l0, prints as JSON records:
- the relative RMS error of every operator at lambda_w = 20 l0 (the silo's 40 mm orifice at
  l0 = 2 mm: the scale of its flow);
- the observed order over lambda_w = 64 -> 128 l0 (as tests/verification/test_operator_orders.py);
- the mean and RMS of (d/n0) M - I, the factor Eqs. 5 and 15 scale a gradient by;
- the friction a simple shear delivers over the one its law asks for, across vertical and
  horizontal planes (``operator_orders.shear_transmission``).

    python benchmarks/operator_orders.py [--re 2.1 2.5 3.1 4.0] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from validation import operator_orders

L0 = 0.002
SNAPSHOT = Path(__file__).resolve().parents[1] / "tests" / "data" / "silo_2mm_snapshot_0.5s.csv"


def particle_sets() -> dict:
    """name -> (position (N, 2) m, l0 m): the lattices and the snapshot's windows."""
    xs, ys = np.meshgrid(np.arange(100) * L0, np.arange(100) * L0)
    square = np.column_stack([xs.ravel(), ys.ravel()])
    sets = {"lattice": square}
    for jitter in (0.1, 0.2):
        sets[f"jittered {jitter} l0"] = square + np.random.default_rng(7).uniform(-jitter * L0, jitter * L0, square.shape)
    snapshot = pd.read_csv(SNAPSHOT)
    for window, rows in snapshot.groupby("window"):
        sets[f"silo 2 mm, 0.5 s, {window}"] = np.ascontiguousarray(rows[["x_m", "y_m"]].to_numpy(dtype=float))
    return sets


def measure(position: np.ndarray, re_over_l0: float) -> dict:
    """One set at one radius: errors at 20 l0, orders at 128 l0, the moment factor, the shears."""
    # the same evaluated rows at every radius: those free of the edge for the largest kernel, 4 l0
    rows = operator_orders.evaluated_rows(position, L0, 4.0)
    errors = operator_orders.error_table(position, L0, re_over_l0, (20, 64, 128), rows)
    orders = operator_orders.observed_orders(errors.loc[[64, 128]])
    record = {"re_over_l0": re_over_l0, "evaluated": int(rows.size)}
    record.update({f"error_20l0_{name}": float(value) for name, value in errors.loc[20].items()})
    record.update({f"order_{name}": float(value) for name, value in orders.loc[128].items()})
    record.update({f"moment_{key}": value
                   for key, value in operator_orders.moment_anisotropy(position, L0, re_over_l0, rows).items()})
    for planes in ("vertical", "horizontal"):
        record.update({f"shear_{planes}_{key}": value for key, value in
                       operator_orders.shear_transmission(position, L0, re_over_l0, rows, planes).items()})
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--re", type=float, nargs="+", default=[2.1, 2.5, 3.1, 4.0], help="re / l0 values")
    parser.add_argument("--out", default=None, help="also write the records to this JSON file")
    args = parser.parse_args()
    records = []
    for name, position in particle_sets().items():
        for re_over_l0 in args.re:
            records.append({"set": name, **measure(position, re_over_l0)})
    text = json.dumps(records, indent=1)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
