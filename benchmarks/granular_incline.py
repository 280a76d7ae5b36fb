"""Granular layer on an inclined bed: mean down-slope speed of the middle third after tilting,
for each solver variant and angle (issue 9). Prints one JSON object per run.

    python benchmarks/granular_incline.py --angles 10 14 18 [--l0 0.004] [--tilted 0.2]
        [--variant NAME=JSON ...]   e.g. arithmetic='{"numerics": {"pair_viscosity": "arithmetic"}}'

The scene and the measurement are validation.granular_slopes.incline (layer 8 l0 deep, 60 l0 long).
"""

from __future__ import annotations

import argparse
import json

from validation.granular_slopes import incline


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angles", type=float, nargs="+", required=True)
    parser.add_argument("--l0", type=float, default=0.004)
    parser.add_argument("--tilted", type=float, default=0.2, help="time after tilting, s")
    parser.add_argument("--variant", action="append", default=[],
                        help='NAME=JSON with "material" and/or "numerics" overrides; default: the paper')
    args = parser.parse_args()
    variants = dict(v.split("=", 1) for v in args.variant) or {"paper": "{}"}
    for name, text in variants.items():
        overrides = json.loads(text)
        for angle in args.angles:
            result = incline(angle, l0=args.l0, depth=8 * args.l0, length=60 * args.l0, tilted=args.tilted,
                             material=overrides.get("material"), numerics=overrides.get("numerics"))
            result["variant"] = name
            result["overrides"] = overrides
            print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
