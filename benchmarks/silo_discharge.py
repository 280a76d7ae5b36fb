"""Wall time of the silo discharge (validation/cases/silo/scene.toml) for a viscosity treatment.

Prints JSON: treatment, simulated discharge time, settling time, steps, wall seconds, particles,
particle-steps per second, mean neighbours in the list and in the operators' sub-list (pairs
within re + skin; the same list where re is the larger radius), the two radii (re and the number
density's), implicit CG iterations, threads, cores, load average before the run.
A full 1 s discharge takes long; --end-time runs a shorter one (the cost per step is what
matters, and it is reported).

    python benchmarks/silo_discharge.py [--treatment implicit|explicit] [--end-time 1.0]
                                        [--settle-max 0.5] [--mu-max PA_S]
                                        [--set TABLE.KEY=VALUE ...] [--out DIR]
                                        [--threads N] [--adaptive-threads] [--with-load]

--with-load runs one other CPU-bound process (a Python busy loop) for the whole run, as a
LIGGGHTS job or a second campaign would: issue 13's busy machine. --adaptive-threads lets the
run's thread count follow the cores that process leaves free (wcmps.threads), as `wcmps run`
does when --threads is not given.

--baseline REV first runs the same benchmark, with the same options, on the code of git revision
REV (exported to a scratch folder, its own copy of this script), then on the current code, one
after the other in this invocation, and prints both with the ratio of their wall times after the
first step (the first step includes the JIT compile, which the exported copy pays afresh). With
--baseline, --out is ignored: each of the two runs writes to a scratch folder of its own.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numba

from wcmps import scene as scene_module
from validation import observables
from wcmps.simulate import run_scene

SCENE = Path(__file__).resolve().parents[1] / "validation" / "cases" / "silo" / "scene.toml"


def override(raw: dict, assignment: str) -> None:
    """Apply ``table.key=value`` (value parsed as TOML) to the raw scene dictionary."""
    path, _, text = assignment.partition("=")
    *tables, key = path.strip().split(".")
    target = raw
    for table in tables:
        target = target.setdefault(table, {})
    target[key] = tomllib.loads(f"v = {text.strip()}")["v"]


def measured_rate(discharge_csv: Path) -> float | None:
    """The validation layer's steady rate (kg/s per m) over [0.2 s, end], or None for a run
    shorter than 0.4 s."""
    discharge = observables.read_particle_discharge(discharge_csv)
    if discharge.time[-1] < 2 * observables.STEADY_START:
        return None
    window = observables.steady_window(float(discharge.time[-1]))
    return observables.steady_rate(discharge, window).rate


@contextlib.contextmanager
def busy_process(enabled: bool):
    """One other CPU-bound process (a Python busy loop) while the block runs, if enabled."""
    if not enabled:
        yield None
        return
    process = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        yield process
    finally:
        process.kill()
        process.wait()


WARM_UP = ["--end-time", "0.002", "--settle-max", "0.002"]  # a few steps: compiles every kernel of a step


def run_benchmark(code: Path, arguments: list[str]) -> dict:
    """This benchmark's JSON from the copy of it in ``code`` (a source tree), run with ``arguments``
    by this interpreter, with that tree first on the import path; a few steps first, so that
    both codes run from a warm JIT cache."""
    environment = dict(os.environ, PYTHONPATH=str(code))
    script = str(code / "benchmarks" / "silo_discharge.py")
    for extra in (WARM_UP, []):
        completed = subprocess.run([sys.executable, script, *arguments, *extra], env=environment,
                                   capture_output=True, text=True, check=False)
        if completed.returncode != 0:
            raise SystemExit(f"the benchmark in {code} failed:\n{completed.stderr[-2000:]}")
    return json.loads(completed.stdout)


def after_first_step(figures: dict) -> float:
    """Wall seconds of a run less its first step (JIT compile or cache load)."""
    return figures["wall_seconds"] - (figures.get("first_step_seconds") or 0.0)


def without_options(arguments: list[str], names: tuple[str, ...]) -> list[str]:
    """arguments less each option of ``names`` and its value (``--out DIR`` or ``--out=DIR``):
    the baseline and the current run each write to a scratch folder of their own, since one
    --out cannot hold two runs (the second would refuse the folder the first filled)."""
    kept, skip = [], False
    for argument in arguments:
        if skip:
            skip = False
        elif argument in names:
            skip = True
        elif not argument.startswith(tuple(name + "=" for name in names)):
            kept.append(argument)
    return kept


def compare_with(revision: str, arguments: list[str]) -> None:
    """Run the benchmark on ``revision`` (git archive into a scratch folder), then on this tree;
    print both and the wall-time ratio."""
    here = Path(__file__).resolve().parents[1]
    commit = subprocess.run(["git", "-C", str(here), "rev-parse", revision], capture_output=True, text=True,
                            check=True).stdout.strip()
    with tempfile.TemporaryDirectory() as scratch:
        archive = subprocess.run(["git", "-C", str(here), "archive", commit], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", scratch], input=archive.stdout, check=True)
        baseline = run_benchmark(Path(scratch), arguments)
    current = run_benchmark(here, arguments)
    print(json.dumps({
        "benchmark": "silo discharge, baseline against current",
        "baseline_commit": commit,
        "baseline": baseline,
        "current": current,
        "wall_seconds_after_first_step": {"baseline": after_first_step(baseline), "current": after_first_step(current)},
        "speed_up": after_first_step(baseline) / after_first_step(current),
    }, indent=2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--treatment", choices=["implicit", "explicit"], default="implicit")
    parser.add_argument("--end-time", type=float, default=1.0)
    parser.add_argument("--settle-max", type=float, default=None, help="override settling.max_time")
    parser.add_argument("--mu-max", type=float, default=None, help="override material.mu_max")
    parser.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                        help="override any scene key, e.g. --set numerics.cfl=0.2 (repeatable; VALUE is TOML)")
    parser.add_argument("--out", type=Path, default=None, help="keep the run's output here")
    parser.add_argument("--threads", type=int, default=None, help="Numba threads (default: Numba's, all cores)")
    parser.add_argument("--adaptive-threads", action="store_true",
                        help="the thread count follows the free cores (wcmps.threads), at most --threads")
    parser.add_argument("--with-load", action="store_true",
                        help="run one other CPU-bound process alongside (a busy machine)")
    parser.add_argument("--baseline", metavar="REV", default=None,
                        help="also run this benchmark on git revision REV first, and print the ratio")
    args = parser.parse_args()
    if args.baseline:
        compare_with(args.baseline, without_options(sys.argv[1:], ("--baseline", "--out")))
        return
    if args.threads:
        numba.set_num_threads(args.threads)

    raw = scene_module._thaw(scene_module.load(SCENE).raw)
    raw["numerics"]["viscosity_treatment"] = args.treatment
    raw["numerics"]["end_time"] = args.end_time
    raw["numerics"]["output_interval"] = min(raw["numerics"]["output_interval"], args.end_time)
    if args.settle_max is not None:
        raw["settling"]["max_time"] = args.settle_max
        raw["settling"]["min_time"] = min(raw["settling"]["min_time"], args.settle_max)
    if args.mu_max is not None:
        raw["material"]["mu_max"] = args.mu_max
    for assignment in args.set:
        override(raw, assignment)
    scene = scene_module.from_dict(raw, source=str(SCENE))
    load = os.getloadavg()
    threads_given = numba.get_num_threads()
    with tempfile.TemporaryDirectory() as scratch, busy_process(args.with_load):
        out = args.out or Path(scratch)
        result = run_scene(scene, out, show_progress=False, adaptive_threads=args.adaptive_threads)
        rate = measured_rate(out / "discharge.csv")
    meta = result.metadata
    print(json.dumps({
        "benchmark": "silo discharge",
        "treatment": args.treatment,
        "mu_max_Pa_s": scene.material.parameters["mu_max"],
        "status": result.status,
        "message": result.message,
        "discharge_time_s": meta["time_reached_s"],
        "settling": {k: v for k, v in (meta["settling"] or {}).items() if k != "history"},
        "steps": meta["steps"],
        "wall_seconds": meta["wall_seconds"],
        "first_step_seconds": meta.get("first_step_seconds_including_jit"),
        "particles_at_start": meta["particles"]["total"],
        "particle_steps_per_second": meta["particle_steps_per_second_after_first"],
        "mean_neighbours_in_list": meta["mean_neighbours_in_list"],
        "mean_neighbours_in_operator_list": meta.get("mean_neighbours_in_operator_list"),
        "numerics_radii_over_l0": {"re": scene.numerics.re_over_l0,
                                   "number_density": scene.numerics.density_radius_over_l0},
        "cores": os.cpu_count(),
        "dt_bound_counts": meta["dt_bound_counts"],
        "implicit_viscous_solves": meta["implicit_viscous_solves"],
        "removed_through_orifice": meta["removed_through_orifice"],
        "steady_rate_kg_per_s_per_m": rate,
        "steady_rate_window_s": [0.2, meta["time_reached_s"]],
        "peak_speed_m_per_s": meta["peak_speed_m_per_s"],
        "sound_speed_m_per_s": meta["sound_speed_m_per_s"],
        "overrides": args.set,
        "threads": threads_given,
        "thread_governor": meta.get("thread_governor"),
        "with_load": args.with_load,
        "load_average_before": load,
    }, indent=2))


if __name__ == "__main__":
    main()
