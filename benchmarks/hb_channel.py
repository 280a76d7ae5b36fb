"""Herschel-Bulkley channel flow against its analytic profile (validation/hb_channel.py); prints JSON.

    python benchmarks/hb_channel.py [--n 1.0] [--m 1000] [--K 10] [--l0 0.002] [--end-time 0.15]
"""

from __future__ import annotations

import argparse
import json

from validation.hb_channel import measure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=float, default=1.0)
    parser.add_argument("--m", type=float, default=1000.0)
    parser.add_argument("--K", type=float, default=10.0, help="consistency, Pa s^n (u_max ~ 0.1 m/s: 10 for n = 1, 33 for n = 0.5)")
    parser.add_argument("--l0", type=float, default=0.002)
    parser.add_argument("--end-time", type=float, default=0.15)
    args = parser.parse_args()
    print(json.dumps({"benchmark": "Herschel-Bulkley channel",
                      **measure(args.n, args.m, args.K, args.l0, args.end_time)}, indent=2))


if __name__ == "__main__":
    main()
