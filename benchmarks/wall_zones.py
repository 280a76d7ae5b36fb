"""Where the dead zones end: the wall-zone speed over the channel's against height, for the DEM
reference and for every case of finished campaigns (issue 10).

    python benchmarks/wall_zones.py OUT [OUT ...] [--levels 0.02 0.04 0.06 0.08 0.1 0.12]
                                    [--window 0.4 0.7]

For each campaign folder OUT it reads the fields both codes were reduced to (OUT/report/data/*/
fields.pvd, the snapshots at the report's times) and prints one JSON object per source (the
reference once, then each case): at each height, the wall-zone and channel speeds of
``validation.observables.wall_zone_speed`` (15 mm beside either side wall, the columns above the
orifice, a 5 mm band) averaged over the snapshots in the window, and their ratio. A ratio near 1
is a plug sliding down its walls, near 0 a dead zone; the height where it crosses 0.5 is where
the dead zones beside the walls end. The DEM's cross it between 60 and 80 mm.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dem_reference.coarse_grain import read_field_series  # noqa: E402
from validation import observables as obs  # noqa: E402

LEVELS = (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.12, 0.15)  # m above the bed


def profile(series: list, orifice: tuple[float, float], levels, window: tuple[float, float]) -> dict:
    """Height (m) -> mean wall-zone speed, channel speed (m/s) and their ratio over the snapshots
    of ``series`` (Fields) inside ``window`` (s)."""
    times = []
    rows = []
    for level in levels:
        speeds = obs.within([obs.wall_zone_speed(f, level, obs.DEFAULT_BAND, obs.WALL_ZONE_WIDTH, orifice)
                             for f in series], window)
        times = [s.time for s in speeds]
        wall, channel = obs.mean_wall_zone(speeds)
        rows.append({"level_m": level, "wall_speed_m_per_s": round(wall, 5),
                     "channel_speed_m_per_s": round(channel, 5), "ratio": round(wall / channel, 3)})
    return {"times_s": times, "profile": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="+", type=Path, help="finished campaign folders")
    parser.add_argument("--levels", type=float, nargs="+", default=list(LEVELS), help="heights above the bed, m")
    parser.add_argument("--window", type=float, nargs=2, default=list(obs.VELOCITY_WINDOW), help="s")
    args = parser.parse_args()
    seen_reference = False
    for out in args.out:
        data = out / "report" / "data"
        plan = json.loads((out / "report" / "campaign.json").read_text())["plan"]
        orifice = tuple(plan["orifice"])
        for source in sorted(p.name for p in data.iterdir() if (p / "fields.pvd").is_file()):
            if source == "reference" and seen_reference:
                continue
            seen_reference |= source == "reference"
            series = read_field_series(data / source / "fields.pvd")
            result = profile(series, orifice, args.levels, tuple(args.window))
            print(json.dumps({"campaign": str(out), "source": source, **result}), flush=True)


if __name__ == "__main__":
    main()
