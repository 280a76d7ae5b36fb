"""Stability at the extremes: one-at-a-time sweep around the silo defaults (issue 3).

Each case is the shipped silo scene with one setting changed, run as its own ``wcmps run``
process with a wall-time limit (so nothing can hang), and reported as a JSON list and a Markdown
table: did it run to the end, the steady discharge rate, the wall time, and, if it stopped or was
refused up front, the message.

    python benchmarks/stability.py [--end-time 1.0] [--settle-max S] [--wall-time-limit 1800]
                                   [--only m,N,...] [--out results/stability]

Sweeps (METHOD.md defaults in brackets): m {1, 10, 50, 500, 5000} s [50]; N {0.2, 0.4, 1.0}
[0.4]; mu_max {1e2, 1e4, 1e6} Pa s [1e4]; orifice {4, 10, 20, 40, 80} mm [40]; l0 {4, 3, 2,
1.5} mm [2]; CFL {0.05, 0.2, 0.5, 1.0} [0.2]; viscosity treatment {explicit, implicit}.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "validation" / "cases" / "silo" / "scene.toml"

SWEEPS = {
    "m": ("material", "m", [1.0, 10.0, 50.0, 500.0, 5000.0]),
    "N": ("material", "power_index", [0.2, 0.4, 1.0]),
    "mu_max": ("material", "mu_max", [1e2, 1e4, 1e6]),
    "orifice": ("geometry.orifice", "width", [0.004, 0.010, 0.020, 0.040, 0.080]),
    "l0": ("numerics", "l0", [0.004, 0.003, 0.002, 0.0015]),
    "cfl": ("numerics", "cfl", [0.05, 0.2, 0.5, 1.0]),
    "treatment": ("numerics", "viscosity_treatment", ["explicit", "implicit"]),
}


def to_toml(data: dict, prefix: str = "") -> str:
    """A minimal TOML writer for scene dictionaries (tables, arrays of tables, scalars, lists)."""
    lines, tables = [], []
    for key, value in data.items():
        if isinstance(value, dict):
            tables.append((key, value))
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                lines.append(f"\n[[{prefix}{key}]]")
                lines.extend(f"{k} = {json.dumps(v)}" for k, v in item.items())
        else:
            lines.append(f"{key} = {json.dumps(value)}")
    text = "\n".join(lines)
    for key, value in tables:
        text += f"\n\n[{prefix}{key}]\n" + to_toml(value, prefix=f"{prefix}{key}.")
    return text


def case_scene(group: str, key: str, value, end_time: float, settle_max: float | None) -> dict:
    raw = tomllib.loads(SCENE.read_text())
    target = raw
    for part in group.split("."):
        target = target[part]
    target[key] = value
    raw["numerics"]["end_time"] = end_time
    raw["numerics"]["output_interval"] = min(raw["numerics"]["output_interval"], end_time)
    if settle_max is not None:
        raw["settling"]["max_time"] = settle_max
        raw["settling"]["min_time"] = min(raw["settling"]["min_time"], settle_max)
    return raw


def default_value(group: str, key: str):
    """The shipped scene's value of ``group.key`` (the scene schema's default if it leaves it out)."""
    from wcmps import scene as scene_module

    target = scene_module._thaw(scene_module.load(SCENE).raw)
    for part in group.split("."):
        target = target.get(part, {})
    if key in target:
        return target[key]
    schema = {"numerics": scene_module.NUMERICS_SCHEMA}.get(group, {})
    return schema[key].default if key in schema else None


def steady_rate(discharge_csv: Path) -> float | None:
    """Mean discharge rate (kg/s per m) over the second half of the run, from discharge.csv."""
    if not discharge_csv.is_file():
        return None
    data = pd.read_csv(discharge_csv)
    if len(data) < 4:
        return None
    t, m = data["time_s"].to_numpy(dtype=float), data["discharged_mass_kg_per_m"].to_numpy(dtype=float)
    late = t >= t[-1] / 2
    if late.sum() < 2 or t[late][-1] == t[late][0]:
        return None
    return float((m[late][-1] - m[late][0]) / (t[late][-1] - t[late][0]))


def first_message(stderr: str) -> str:
    """The line that says why a run stopped or was refused (not the 'output is in' line)."""
    lines = [line for line in stderr.strip().splitlines() if line.startswith("wcmps:")]
    for line in lines:
        if "run stopped" in line or "error" in line:
            return line
    return lines[-1] if lines else stderr.strip()[-300:]


def run_case(name: str, value, raw: dict, out: Path, wall_time_limit: float) -> dict:
    folder = out / f"{name}={value}"
    folder.mkdir(parents=True, exist_ok=True)
    scene_file = folder / "scene.toml"
    scene_file.write_text(to_toml(raw))
    start = time.perf_counter()
    process = subprocess.run([sys.executable, "-m", "wcmps.cli", "run", str(scene_file), "--out", str(folder / "run"),
                              "--quiet", "--wall-time-limit", str(wall_time_limit)],
                             capture_output=True, text=True, cwd=ROOT, timeout=wall_time_limit + 600)
    wall = time.perf_counter() - start
    meta_path = folder / "run" / "run.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    refused = process.returncode == 2
    return {
        "sweep": name, "value": value,
        "outcome": "refused" if refused else meta.get("status", "no output"),
        "message": first_message(process.stderr) if process.returncode else "",
        "discharge_rate_kg_per_s_per_m": None if refused else steady_rate(folder / "run" / "discharge.csv"),
        "time_reached_s": meta.get("time_reached_s"),
        "wall_seconds": wall,
        "steps": meta.get("steps"),
        "particle_steps_per_second": meta.get("particle_steps_per_second_after_first"),
        "particles": (meta.get("particles") or {}).get("total"),
        "dt_bound_counts": meta.get("dt_bound_counts"),
        "mean_cg_iterations": (meta.get("implicit_viscous_solves") or {}).get("mean_iterations"),
        "peak_speed_m_per_s": meta.get("peak_speed_m_per_s"),
        "wall_collisions": meta.get("wall_collisions"),
    }


TABLE_COLUMNS = {  # heading: (result key, format; None: the value as it is)
    "sweep": ("sweep", None), "value": ("value", None), "outcome": ("outcome", None),
    "rate (kg/s/m)": ("discharge_rate_kg_per_s_per_m", ".3g"), "t reached (s)": ("time_reached_s", ".3g"),
    "wall (s)": ("wall_seconds", ".0f"), "steps": ("steps", "d"), "CG its/step": ("mean_cg_iterations", ".1f"),
    "message": ("message", None),
}


def _cell(value, spec: str | None) -> str:
    """A table cell: empty for a missing value, else the value in format ``spec``."""
    if value is None:
        return ""
    return str(value) if spec is None else format(value, spec)


def table(results: list[dict]) -> str:
    """The results as a Markdown table, one row per case (TABLE_COLUMNS)."""
    frame = pd.DataFrame([[_cell(r[key], spec) for key, spec in TABLE_COLUMNS.values()] for r in results],
                         columns=list(TABLE_COLUMNS))
    # the cells are formatted already: tabulate must not read "1.0" back as a number and reformat it
    return frame.to_markdown(index=False, disable_numparse=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--end-time", type=float, default=1.0)
    parser.add_argument("--settle-max", type=float, default=None)
    parser.add_argument("--wall-time-limit", type=float, default=1800.0)
    parser.add_argument("--only", default="", help="comma-separated sweeps, e.g. m,cfl")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "stability")
    args = parser.parse_args()
    names = [n for n in args.only.split(",") if n] or list(SWEEPS)
    unknown = [n for n in names if n not in SWEEPS]
    if unknown:
        parser.error(f"unknown sweep {unknown[0]!r}; valid: {', '.join(SWEEPS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    results, default_result = [], None
    for name in names:
        group, key, values = SWEEPS[name]
        for value in values:
            if value == default_value(group, key):
                # Every sweep passes through the defaults: run that case once and list it in each.
                if default_result is None:
                    raw = case_scene(group, key, value, args.end_time, args.settle_max)
                    default_result = run_case("default", "", raw, args.out, args.wall_time_limit)
                results.append(default_result | {"sweep": name, "value": f"{value} (default)"})
            else:
                raw = case_scene(group, key, value, args.end_time, args.settle_max)
                results.append(run_case(name, value, raw, args.out, args.wall_time_limit))
            print(json.dumps(results[-1]), file=sys.stderr, flush=True)
            # Written after every case, so an interrupted sweep keeps what it measured.
            (args.out / "stability.json").write_text(json.dumps(results, indent=2))
            (args.out / "stability.md").write_text(table(results) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
