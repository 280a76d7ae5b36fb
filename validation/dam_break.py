"""Dam-break validation against Martin & Moyce (1952): surge-front position against time.

Martin & Moyce, Phil. Trans. R. Soc. A 244:312-324 (1952), doi:10.1098/rsta.1952.0007, Fig. 3,
column height = 2 x width (n^2 = 2). Dimensionless time T = t sqrt(2 g / a) and front position
Z = z / a, with a the initial column width and z the front's distance from the back wall.
The digitised points ship in ``cases/dam_break/martin_moyce_1952.csv`` (copied, with the
citation, from the project's shared data).

Front definition: the leading edge of the connected body of water. Take the fluid particles
with number density at least n0 / 2 (isolated spray has n << n0), sort their x, and walk from
the back wall forward until two consecutive particles are more than GAP_SPACINGS l0 apart: the
last particle before that gap is the front. Detached jets and drops ahead of the body are
thereby ignored, as they are by an observer of the experiment's leading edge.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from wcmps import logs
from wcmps.errors import SimulationError

CASE_DIR = Path(__file__).resolve().parent / "cases" / "dam_break"
DATA_FILE = CASE_DIR / "martin_moyce_1952.csv"
SCENE_FILE = CASE_DIR / "scene.toml"
SPRAY_DENSITY_FRACTION = 0.5  # particles with n < 0.5 n0 are spray, not front
GAP_SPACINGS = 2.0  # an x gap wider than this many l0 separates the body from what flew ahead
WALL_MARGIN = 0.5  # compare only while the front is this many a short of the far wall


@dataclass(frozen=True)
class Experiment:
    case: str
    T: np.ndarray
    Z: np.ndarray


def read_martin_moyce(path: Path = DATA_FILE) -> dict[str, Experiment]:
    """The digitised series of the CSV (comment lines start with '#'), keyed by case name."""
    table = pd.read_csv(path, comment="#", dtype={"case": str})
    return {case: Experiment(case, *(rows[name].to_numpy(dtype=float, copy=True) for name in ("T", "Z")))
            for case, rows in table.groupby("case", sort=False)}


def front_position(position: np.ndarray, number_density: np.ndarray, n0: float, l0: float) -> float:
    """Surge front x (m) of fluid particles (see the module docstring): position (M, 2) m,
    number_density (M,), reference n0, spacing l0 (m)."""
    bulk = number_density >= SPRAY_DENSITY_FRACTION * n0
    if not bulk.any():
        return float("nan")
    x = np.sort(position[bulk, 0])
    gaps = np.flatnonzero(np.diff(x) > GAP_SPACINGS * l0)
    return float(x[gaps[0]] if gaps.size else x[-1])


def front_history(pvd: Path, n0: float, l0: float) -> tuple[np.ndarray, np.ndarray]:
    """(t (s), front x (m)) for every snapshot of a VTK series written by ``wcmps run``."""
    import meshio
    from wcmps.vtk_io import read_pvd

    times, fronts = [], []
    for t, path in read_pvd(pvd):
        mesh = meshio.read(path)
        fluid = mesh.point_data["kind"] == 0
        fronts.append(front_position(mesh.points[fluid, :2], mesh.point_data["number_density"][fluid], n0, l0))
        times.append(t)
    return np.array(times), np.array(fronts)


@dataclass(frozen=True)
class Comparison:
    case: str
    T: np.ndarray  # experiment times used
    Z_experiment: np.ndarray
    Z_simulation: np.ndarray
    relative_error: np.ndarray

    @property
    def mean_relative_error(self) -> float:
        return float(np.mean(self.relative_error))


def compare(times: np.ndarray, fronts: np.ndarray, column_width: float, tank_length: float, gravity: float,
            experiment: Experiment) -> Comparison:
    """Interpolate the simulated front at the experiment's T, over the points that lie inside the
    simulated time and before the front comes within WALL_MARGIN a of the far wall."""
    T_sim = times * np.sqrt(2 * gravity / column_width)
    Z_sim = fronts / column_width
    usable = (experiment.T >= T_sim[0]) & (experiment.T <= T_sim[-1])
    usable &= experiment.Z <= tank_length / column_width - WALL_MARGIN
    T = experiment.T[usable]
    Z_at = np.interp(T, T_sim, Z_sim)
    Z_exp = experiment.Z[usable]
    return Comparison(experiment.case, T, Z_exp, Z_at, np.abs(Z_at - Z_exp) / Z_exp)


def column_of(scene) -> tuple[float, float]:
    """Width a and height of the single material block of a dam-break scene (m)."""
    if len(scene.blocks) != 1:
        raise ValueError("a dam-break scene has exactly one [[block]] (the water column)")
    block = scene.blocks[0]
    return block.x[1] - block.x[0], block.y[1] - block.y[0]


def plot(comparisons: list[Comparison], times, fronts, column_width, gravity, experiments, path: Path) -> None:
    """The front Z(T) of the run against the experiment's points: ``path`` (PNG) and the same
    figure as PDF beside it (vector, for print). times, fronts: (n,) s and m."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    T_sim = times * np.sqrt(2 * gravity / column_width)
    ax.plot(T_sim, fronts / column_width, "-", color="k", label="WC-MPS")
    for marker, exp in zip("os^", experiments.values()):
        ax.plot(exp.T, exp.Z, marker, mfc="none", label=f"Martin & Moyce 1952, {exp.case.replace('_', ' = ')}")
    ax.set_xlabel(r"$T = t\,\sqrt{2g/a}$")
    ax.set_ylabel(r"$Z = z/a$")
    text = ", ".join(f"{c.case}: {100 * c.mean_relative_error:.1f} %" for c in comparisons)
    ax.set_title(f"Dam-break surge front; mean relative error {text}", fontsize=8)
    ax.set_xlim(0, max(T_sim[-1], 1) * 1.05)
    ax.set_ylim(0, np.nanmax(fronts / column_width) * 1.1)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    fig.savefig(Path(path).with_suffix(".pdf"))
    plt.close(fig)


FRONT_FORMATS = {"time_s": "{:.6f}", "front_m": "{:.6f}", "T": "{:.4f}", "Z": "{:.4f}"}


def write_front_csv(path: Path, times: np.ndarray, fronts: np.ndarray, column_width: float, gravity: float) -> None:
    """front.csv: time (s), front x (m) (n,) and their dimensionless T, Z, each in its FRONT_FORMATS format."""
    times, fronts = np.asarray(times, dtype=float), np.asarray(fronts, dtype=float)
    frame = pd.DataFrame({"time_s": times, "front_m": fronts, "T": times * np.sqrt(2 * gravity / column_width),
                          "Z": fronts / column_width})
    text = frame.apply(lambda column: column.map(FRONT_FORMATS[column.name].format))
    # "\r\n": the csv module's line end, so that the file is byte for byte what it was
    text.to_csv(path, index=False, lineterminator="\r\n")


def validate(scene, out_dir: Path, show_progress: bool = True) -> dict:
    """Run the dam-break ``scene``, extract the front from its VTK series, compare with the
    experiment and write OUT/front.csv, OUT/front.png (and .pdf) and OUT/summary.json. Returns the
    summary."""
    from wcmps.kernel import lattice_constants
    from wcmps.simulate import run_scene

    out_dir = Path(out_dir)
    column_width, _ = column_of(scene)
    experiments = read_martin_moyce()
    # the validation owns its folder (default results/dam_break): a rerun replaces its earlier run
    result = run_scene(scene, out_dir, show_progress=show_progress, overwrite=True)
    if result.status != "complete":
        # SimulationError: the CLI reports it in one line with the failed-run exit code
        raise SimulationError(f"the dam-break run stopped: {result.message}")
    n0 = lattice_constants(scene.numerics.l0, scene.numerics.re_density).n0  # the n0 of the n written
    times, fronts = front_history(out_dir / "vtk" / "particles.pvd", n0, scene.numerics.l0)
    gravity = float(np.hypot(*scene.numerics.gravity))
    comparisons = [compare(times, fronts, column_width, scene.geometry.width, gravity, e) for e in experiments.values()]

    write_front_csv(out_dir / "front.csv", times, fronts, column_width, gravity)
    plot(comparisons, times, fronts, column_width, gravity, experiments, out_dir / "front.png")
    summary = {
        "case": "dam_break",
        "reference": "Martin & Moyce (1952), Phil. Trans. R. Soc. A 244:312, Fig. 3 (n^2 = 2)",
        "front_definition": (f"leading edge of the body: fluid particles with n >= {SPRAY_DENSITY_FRACTION} n0, "
                             f"up to the first x gap wider than {GAP_SPACINGS:g} l0"),
        "column_width_m": column_width,
        "particles": result.metadata["particles"],
        "wall_seconds": result.wall_seconds,
        "steps": result.steps,
        "comparisons": {
            c.case: {"points": int(c.T.size), "mean_relative_error": c.mean_relative_error,
                     "max_relative_error": float(c.relative_error.max()) if c.T.size else None,
                     "T": c.T.tolist(), "Z_experiment": c.Z_experiment.tolist(),
                     "Z_simulation": c.Z_simulation.tolist()}
            for c in comparisons},
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def validate_dam_break_cli(args) -> int:
    from wcmps import scene as scene_module

    scene = scene_module.load(args.scene or SCENE_FILE)
    summary = validate(scene, Path(args.out), show_progress=not args.quiet)
    with logs.log_to_file(args.out):  # after the run's own lines in OUT/wcmps.log
        logs.result(f"dam break: {summary['particles']['fluid']} fluid particles, {summary['steps']} steps, "
                    f"{summary['wall_seconds']:.1f} s wall time")
        for case, c in summary["comparisons"].items():
            logs.result(f"surge front vs Martin & Moyce {case}: mean relative error "
                        f"{100 * c['mean_relative_error']:.1f} % over {c['points']} points "
                        f"(max {100 * (c['max_relative_error'] or 0):.1f} %)", prefix="  ")
        logs.result(f"results: {args.out}/summary.json, front.png (.pdf), front.csv, vtk/particles.pvd, wcmps.log",
                    prefix="  ")
    return 0
