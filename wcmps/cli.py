"""Command line: ``wcmps run``, ``wcmps validate`` (and the DEM and campaign commands).

Errors a user can fix (a bad scene, a missing file) print one line ``wcmps: error: ...`` and
exit with status 2; a run that blows up prints its message and exits with status 3.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import SceneError, SimulationError

EXIT_USAGE = 2
EXIT_FAILED_RUN = 3


def _run(args: argparse.Namespace) -> int:
    from . import scene as scene_module
    from .simulate import run_scene

    if args.threads:
        import numba
        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    scene = scene_module.load(args.scene)
    if args.end_time is not None and args.end_time <= 0:
        raise SceneError(f"--end-time = {args.end_time:g} s must be > 0")
    result = run_scene(scene, args.out, show_progress=not args.quiet, end_time=args.end_time,
                       wall_time_limit=args.wall_time_limit)
    if result.status != "complete":
        print(f"wcmps: run stopped: {result.message}", file=sys.stderr)
        print(f"wcmps: output so far is in {result.out_dir}", file=sys.stderr)
        return EXIT_FAILED_RUN
    meta = result.metadata
    cut = meta["particles"]["orifice_effective_width"]
    if cut is not None and abs(cut - scene.geometry.orifice.width) > 1e-9:
        print(f"wcmps: note: the orifice was cut as {cut * 1000:.4g} mm (whole lattice columns) for the "
              f"{scene.geometry.orifice.width * 1000:.4g} mm asked", file=sys.stderr)
    print(f"wcmps: {meta['steps']} steps to t = {meta['time_reached_s']:.4g} s in {meta['wall_seconds']:.1f} s "
          f"({meta['particles']['total']} particles); results in {result.out_dir}")
    return 0


def _dem(arguments: list[str]) -> int:
    """``wcmps dem ...`` hands all its arguments to the DEM reference's own parser."""
    from dem_reference.from_scene import setup_from_scene_file
    from dem_reference.pipeline import main as dem_main

    return dem_main(arguments, setup_loader=setup_from_scene_file)


def _validate(args: argparse.Namespace) -> int:
    from validation.dam_break import validate_dam_break_cli
    return validate_dam_break_cli(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wcmps",
        description="WC-MPS simulation of granular flow (and liquids) in 2-D containers and silos, "
                    "with a DEM reference and validation reports.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    from .scene import help_text
    run = sub.add_parser(
        "run", help="run a scene and write a VTK series, discharge.csv and run.json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run the scene SCENE.toml. Output: OUT/vtk/particles.pvd (open in ParaView), "
                    "OUT/discharge.csv, OUT/run.json, OUT/scene.toml.",
        epilog="Scene keys (SI units):\n" + help_text())
    run.add_argument("scene", metavar="SCENE.toml", help="scene file, e.g. validation/cases/dam_break/scene.toml")
    run.add_argument("--out", required=True, type=Path, metavar="DIR", help="output directory (created)")
    run.add_argument("--end-time", type=float, default=None, metavar="S", help="override numerics.end_time")
    run.add_argument("--threads", type=int, default=0, metavar="N", help="Numba threads (default: all cores)")
    run.add_argument("--wall-time-limit", type=float, default=None, metavar="S",
                     help="stop (as a failed run, keeping the output) after S seconds of wall time")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.set_defaults(handler=_run)

    sub.add_parser("dem", add_help=False, help="build and run the LIGGGHTS reference of a silo scene "
                                               "(wcmps dem --help lists its options)")

    validate = sub.add_parser(
        "validate", help="run a validation case and compare it with its reference (dam_break: Martin & Moyce 1952)",
        description="Run a shipped validation case and compare it with its reference data. "
                    "dam_break: surge-front position against Martin & Moyce (1952).")
    validate.add_argument("case", nargs="?", default="dam_break", choices=["dam_break"],
                          help="validation case (default dam_break)")
    validate.add_argument("--out", type=Path, default=Path("results/dam_break"), metavar="DIR",
                          help="output directory (default results/dam_break)")
    validate.add_argument("--scene", type=Path, default=None, metavar="SCENE.toml",
                          help="use this scene instead of the shipped one")
    validate.add_argument("--quiet", action="store_true", help="no progress line")
    validate.set_defaults(handler=_validate)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["dem"]:
        try:
            return _dem(argv[1:])
        except SceneError as exc:
            print(f"wcmps: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.handler(args)
    except SceneError as exc:
        print(f"wcmps: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationError as exc:
        print(f"wcmps: run stopped: {exc}", file=sys.stderr)
        return EXIT_FAILED_RUN
    except KeyboardInterrupt:
        print("wcmps: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
