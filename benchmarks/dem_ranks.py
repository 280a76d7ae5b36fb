"""DEM wall time per simulated second of discharge on 1 and 2 MPI ranks (issue 4's report).

Restarts a finished (or interrupted) ``wcmps dem`` run from one of its discharge restart files
and runs a fixed number of steps with each rank count, without dumps or restart files, in a
scratch copy of the run's ``liggghts`` folder. Prints JSON: particles, time step, steps/s and
wall seconds per simulated second for each rank count, and their ratio, measured in the same run.

    python benchmarks/dem_ranks.py RUN_DIR [--steps 1040] [--ranks 1 2] [--restart NAME]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

from dem_reference.runner import run_liggghts


def timing_script(resume_script: str, steps: int) -> str:
    """The run's own resume script with its dump, restart and run lines replaced by one
    ``run steps``: the same contact model, walls and outflow deletion, no output to write."""
    kept = [line for line in resume_script.splitlines()
            if not re.match(r"\s*(dump|dump_modify|restart|run|print)\b", line)]
    return "\n".join(kept + [f"run {steps}"]) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path, help="a wcmps dem output folder (or OUT.partial)")
    parser.add_argument("--steps", type=int, default=1040)
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--restart", default="discharge_a.restart")
    args = parser.parse_args()

    source = args.run_dir / "liggghts"
    script = timing_script((source / "in.resume").read_text(), args.steps)
    timestep = float(re.search(r"^timestep\s+(\S+)", script, re.M).group(1))
    results = []
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        for name in os.listdir(source):
            if name.endswith(".stl") or name == args.restart:
                shutil.copy2(source / name, scratch / name)
        (scratch / "in.timing").write_text(script)
        for ranks in args.ranks:
            run = run_liggghts(scratch, "in.timing", ranks=ranks, variables={"restart_file": args.restart},
                               log_name=f"log.{ranks}", screen_name=f"screen.{ranks}", progress=None)
            steps_per_second = args.steps / run.wall_time
            atoms = (run.state.last_row or {}).get("atoms")
            results.append({"ranks": ranks, "particles": None if atoms is None else int(atoms), "steps": args.steps,
                            "wall_seconds": run.wall_time, "steps_per_second": steps_per_second,
                            "wall_seconds_per_simulated_second": 1.0 / (steps_per_second * timestep)})
    print(json.dumps({"benchmark": "DEM rank scaling", "timestep_s": timestep, "load_average": os.getloadavg(),
                      "cores": os.cpu_count(), "results": results,
                      "speed_up_2_over_1": (results[0]["wall_seconds"] / results[1]["wall_seconds"]
                                            if len(results) == 2 else None)}, indent=2))


if __name__ == "__main__":
    main()
