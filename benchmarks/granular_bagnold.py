"""Steady mu(I) flow down a rough incline against Bagnold's profile and Pouliquen's flow rule
(issue 9): one JSON object per variant, with the history of the mean speed and of the particle
arrangement (mean nearest-neighbour distance in l0).

    python benchmarks/granular_bagnold.py [--angle 25] [--depth 0.04] [--l0 0.002] [--end-time 7]
        [--average-from 6] [--sample 0.25] [--columns 36]
        [--variant NAME=JSON ...]   e.g. shifted='{"numerics": {"particle_shifting": "fickian"}}'

--average-from adds "window": the mean speed and the binned profile averaged over the samples
from that time on (the shifted layer's speed wanders by several % from second to second).

The scene and the analytic answer are validation.bagnold (a periodic layer, the silo's material).
"""

from __future__ import annotations

import argparse
import json

from validation.bagnold import measure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angle", type=float, default=25.0, help="incline, deg")
    parser.add_argument("--depth", type=float, default=0.04, help="layer depth H, m")
    parser.add_argument("--l0", type=float, default=0.002)
    parser.add_argument("--end-time", type=float, default=7.0, help="s from rest")
    parser.add_argument("--average-from", type=float, default=None,
                        help="s: also average the speed and the profile over the samples from then on")
    parser.add_argument("--columns", type=int, default=None,
                        help="period in spacings (default: validation.bagnold.period_columns, 12-13)")
    parser.add_argument("--sample", type=float, default=0.25, help="s between samples")
    parser.add_argument("--variant", action="append", default=[],
                        help='NAME=JSON with "material" and/or "numerics" overrides; default: the silo\'s numerics')
    args = parser.parse_args()
    # the silo scene's numerics are validation.bagnold.NUMERICS plus Xu's shift
    variants = dict(v.split("=", 1) for v in args.variant) or {
        "silo_numerics": json.dumps({"numerics": {"particle_shifting": "xu"}})}
    for name, text in variants.items():
        overrides = json.loads(text)
        result = measure(args.angle, args.depth, args.l0, args.end_time, numerics=overrides.get("numerics"),
                         material=overrides.get("material"), sample=args.sample,
                         average_from=args.average_from, columns=args.columns)
        result["variant"] = name
        result["overrides"] = overrides
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
