"""A heap formed by the material itself: a column released against the left wall onto a floor;
the slope of its free surface at rest, away from toe and top (issue 9). One JSON object per run.

    python benchmarks/granular_heap.py [--l0 0.005] [--end-time 1.5] [--variant NAME=JSON ...]

The scene and the fit are validation.granular_slopes.heap / surface_slope.
"""

from __future__ import annotations

import argparse
import json

from validation.granular_slopes import heap


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--l0", type=float, default=0.005)
    parser.add_argument("--column-width", type=float, default=0.04)
    parser.add_argument("--column-height", type=float, default=0.08)
    parser.add_argument("--box-width", type=float, default=0.4)
    parser.add_argument("--end-time", type=float, default=1.5)
    parser.add_argument("--re", type=float, default=None, help="re / l0 (default: the scene default)")
    parser.add_argument("--prestressed", action="store_true", help="start with the hydrostatic pressure")
    parser.add_argument("--variant", action="append", default=[],
                        help='NAME=JSON with "material" and/or "numerics" overrides; default: the paper')
    args = parser.parse_args()
    variants = dict(v.split("=", 1) for v in args.variant) or {"paper": "{}"}
    for name, text in variants.items():
        overrides = json.loads(text)
        numerics = dict(overrides.get("numerics", {}))
        if args.re is not None:
            numerics["re_over_l0"] = args.re
        result = heap(l0=args.l0, column_width=args.column_width, column_height=args.column_height,
                      prestressed=args.prestressed,
                      box_width=args.box_width, end_time=args.end_time, material=overrides.get("material"),
                      numerics=numerics)
        result["variant"] = name
        result["overrides"] = overrides
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
