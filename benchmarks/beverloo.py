"""The silo's discharge rate against its orifice width: does the model follow Beverloo's law?

A published result that no scene was fitted to. For a flat-bottomed silo whose fill is well above
the orifice, the mass flow rate per unit depth through a slot of width W is (Beverloo, Leniger &
van de Velde 1961, Chem. Eng. Sci. 15:260, in its 2-D form; e.g. Janda, Zuriguel & Maza 2012,
Phys. Rev. Lett. 108:248001, for a quasi-2-D silo of beads)

    Q = C rho_b sqrt(g) (W - k d)^(3/2)                                             (kg/s/m)

The exponent 3/2 is dimensional (a free-fall arch of size ~W: speed ~ sqrt(g W) through a width
W); k d (k ~ 1-3) is the empty annulus a grain's size leaves at the orifice's edges. So
Q^(2/3) is a straight line in W whose intercept on the W axis is k d. This script runs the
shipped silo scene (validation/cases/silo/scene.toml) at several orifice widths, fits the rate
over [0.2 s, end] by the validation layer's own least squares (with its batch-means error), and
fits (a) the power law Q ~ W^b with b free and (b) the Beverloo line Q^(2/3) = a (W - k d).

    python benchmarks/beverloo.py [--widths 0.03 0.04 0.05 0.06] [--l0 0.0025]
                                  [--end-time 1.0] [--workers 2] [--threads 1]
                                  [--set TABLE.KEY=VALUE ...] [--out DIR]

Prints JSON: one record per width (effective width cut on the lattice, particles, steps, wall
time, rate and its standard error) and the two fits. Widths should be whole multiples of 2 l0 so
that the orifice, centred on the silo's axis, cuts whole lattice columns (the effective width is
what the fits use, as run.json reports it).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

SCENE = Path(__file__).resolve().parents[1] / "validation" / "cases" / "silo" / "scene.toml"


def run_width(width: float, l0: float, end_time: float, threads: int, overrides: list[str],
              out: str | None) -> dict:
    """One silo run at orifice width ``width`` (m), in out/width_<mm>mm when ``out`` is given
    (a finished run there is reused, not repeated); its ``run_record``."""
    import numba

    from silo_discharge import override  # this folder is on the path of a script and of its workers
    from wcmps import scene as scene_module
    from wcmps.simulate import run_scene

    with tempfile.TemporaryDirectory() as scratch:
        run_dir = Path(out) / f"width_{width * 1000:g}mm" if out else Path(scratch) / "run"
        if _finished(run_dir):
            return run_record(run_dir, width)
        numba.set_num_threads(threads)
        raw = scene_module._thaw(scene_module.load(SCENE).raw)
        raw["geometry"]["orifice"]["width"] = width
        raw["numerics"]["l0"] = l0
        raw["numerics"]["end_time"] = end_time
        # discharge.csv is logged at the output interval: keep the scene's 0.05 s, so that each of
        # the four batches of the rate's standard error holds enough samples
        raw["numerics"]["output_interval"] = min(raw["numerics"]["output_interval"], end_time)
        for assignment in overrides:
            override(raw, assignment)
        run_scene(scene_module.from_dict(raw, source=str(SCENE)), run_dir, show_progress=False)
        return run_record(run_dir, width)


def _finished(run_dir: Path) -> bool:
    path = run_dir / "run.json"
    return path.is_file() and json.loads(path.read_text()).get("status") == "complete"


def run_record(run_dir: Path, width: float) -> dict:
    """What one run at orifice width ``width`` (m) gave (its run.json and discharge.csv): the
    effective width cut on the lattice, the cost, and the steady rate over [0.2 s, end] with its
    batch-means standard error (``validation.observables``)."""
    from validation import observables

    meta = json.loads((run_dir / "run.json").read_text())
    discharge = observables.read_particle_discharge(run_dir / "discharge.csv")
    window = observables.steady_window(float(discharge.time[-1]))
    steady = observables.steady_rate(discharge, window)
    return {"width_m": width, "effective_width_m": meta["particles"]["orifice_effective_width"],
            "status": meta["status"], "particles": meta["particles"]["total"], "steps": meta["steps"],
            "wall_seconds": meta["wall_seconds"], "threads": meta["threads"],
            "mean_neighbours": meta.get("mean_neighbours_in_list"), "l0_m": meta["numerics"]["l0"],
            "rate_kg_per_s_per_m": steady.rate, "rate_standard_error": steady.standard_error,
            "rate_window_s": list(window)}


def power_law_fit(width: np.ndarray, rate: np.ndarray) -> dict:
    """Q = A W^b by least squares in log-log: the exponent b (Beverloo: 3/2 for k d << W)."""
    exponent, log_prefactor = np.polyfit(np.log(width), np.log(rate), 1)
    return {"exponent": float(exponent), "prefactor": float(math.exp(log_prefactor))}


def beverloo_fit(width: np.ndarray, rate: np.ndarray, bulk_density: float, grain: float) -> dict:
    """Q^(2/3) = a (W - k d) by least squares: k d is the line's zero, C = a^(3/2) / (rho_b sqrt g).
    Also the rms relative misfit of the fitted law's Q, which says whether 3/2 describes the data."""
    slope, intercept = np.polyfit(width, rate ** (2.0 / 3.0), 1)
    offset = -intercept / slope
    predicted = np.clip(slope * (width - offset), 0.0, None) ** 1.5
    return {"k_d_m": float(offset), "k": float(offset / grain),
            "C": float(slope ** 1.5 / (bulk_density * math.sqrt(9.81))),
            "rms_relative_misfit": float(np.sqrt(np.mean((predicted / rate - 1.0) ** 2)))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--widths", type=float, nargs="+", default=[0.03, 0.04, 0.05, 0.06], metavar="W",
                        help="orifice widths (m; default 0.03 0.04 0.05 0.06)")
    parser.add_argument("--l0", type=float, default=0.0025, help="particle spacing (m; default 0.0025)")
    parser.add_argument("--end-time", type=float, default=1.0, help="discharge time after settling (s)")
    parser.add_argument("--workers", type=int, default=2, help="runs at a time (default 2)")
    parser.add_argument("--threads", type=int, default=1, help="Numba threads per run (default 1)")
    parser.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                        help="override any scene key (repeatable; VALUE is TOML)")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep each run's output under DIR/width_<mm>mm; a finished run there is reused")
    args = parser.parse_args()
    for name in ("l0", "end_time"):
        if getattr(args, name) <= 0:
            parser.error(f"--{name.replace('_', '-')} must be positive")
    if args.workers < 1 or args.threads < 1:
        parser.error("--workers and --threads must be at least 1")
    if len(args.widths) < 3:
        parser.error("--widths needs at least 3 widths for a fit with a misfit")

    load = os.getloadavg()
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(run_width, w, args.l0, args.end_time, args.threads, args.set,
                               str(args.out) if args.out else None) for w in args.widths]
        runs = [future.result() for future in futures]
    from wcmps import scene as scene_module
    material = scene_module.load(SCENE).raw["material"]
    complete = [r for r in runs if r["status"] == "complete"]
    width = np.array([r["effective_width_m"] for r in complete])
    rate = np.array([r["rate_kg_per_s_per_m"] for r in complete])
    fits = {}
    if len(complete) >= 3 and np.all(rate > 0):
        fits = {"power_law": power_law_fit(width, rate),
                "beverloo": beverloo_fit(width, rate, material["density"], material["grain_diameter"])}
    print(json.dumps({"benchmark": "beverloo", "l0_m": args.l0, "end_time_s": args.end_time,
                      "overrides": args.set, "workers": args.workers, "threads_per_run": args.threads,
                      "load_average_before": load, "wall_seconds": time.perf_counter() - started,
                      "runs": runs, "fits": fits}, indent=2))


if __name__ == "__main__":
    main()
