"""A wheel installed with pip (not editable) runs ``wcmps campaign`` on its packaged data.

The wheel is built from a copy of the sources (the checkout gets no build/ or egg-info) without
build isolation, so no network is needed: the test environment has setuptools >= 77 (the
``test`` extra). It is installed with ``pip install --target`` into a folder of its own and run
from a folder outside the repository with only that folder on PYTHONPATH, so ``wcmps``,
``validation`` and ``dem_reference`` can only come from the wheel, and so can the stored DEM
reference (``validation/cases/silo/reference``, package data) the campaign reads by default.

The campaign is the cheapest the stored reference allows: a 6 mm silo of a Newtonian liquid
(explicit viscosity: fewer kernels to compile than the granular law's implicit solve) discharging
for 0.1 s, the reference's first snapshot after the opening; most of its minute or two is Numba
compiling the installed copy's kernels afresh.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

import wcmps

REPOSITORY = Path(wcmps.__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "wcmps", "dem_reference", "validation")

# the silo of validation/cases/silo (150 mm wide, 40 mm orifice) at l0 = 6 mm, 0.12 m of liquid
LIQUID_SILO = """
[scene]
name = "liquid_silo"
[geometry]
width = 0.15
height = 0.14
walls = ["left", "right", "bottom"]
[geometry.orifice]
wall = "bottom"
center = 0.075
width = 0.04
open_time = 0.0
[[block]]
x = [0.0, 0.15]
y = [0.0, 0.12]
[material]
density = 950.0
rheology = "newtonian"
viscosity = 0.01
[numerics]
l0 = 0.006
re_over_l0 = 3.1
cfl = 0.2
viscosity_treatment = "explicit"
end_time = 0.1
output_interval = 0.05
"""

WHERE_FROM = ("import json, wcmps, validation, dem_reference\n"
              "from validation import campaign\n"
              "print(json.dumps({'wcmps': wcmps.__file__, 'validation': validation.__file__,\n"
              "                  'dem_reference': dem_reference.__file__,\n"
              "                  'reference': str(campaign.DEFAULT_REFERENCE)}))\n")


def build_wheel(tmp_path: Path) -> Path:
    version = metadata.version("setuptools")
    assert int(version.split(".")[0]) >= 77, (
        f"setuptools {version} cannot build wcmps (project.license needs >= 77): install the test "
        "extra, pip install -e '.[test]'")
    source = tmp_path / "source"
    source.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build", "dist")
    for name in SOURCES:
        if (REPOSITORY / name).is_dir():
            shutil.copytree(REPOSITORY / name, source / name, ignore=ignore)
        else:
            shutil.copy2(REPOSITORY / name, source / name)
    wheels = tmp_path / "wheels"
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps",
                            "--no-build-isolation", "--no-index", "-w", str(wheels)],
                           capture_output=True, text=True, timeout=600)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    (wheel,) = wheels.glob("wcmps-*.whl")
    return wheel


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site folder the wheel is installed in, environment that sees only it, a cwd outside the
    repository, the wheel's file names)."""
    tmp_path = tmp_path_factory.mktemp("wheel")
    wheel = build_wheel(tmp_path)
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--target",
                           str(site), str(wheel)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    names = set(zipfile.ZipFile(wheel).namelist())
    environment = {key: value for key, value in os.environ.items() if not key.startswith(("PYTHON", "NUMBA_"))}
    environment.update(PYTHONPATH=str(site), NUMBA_NUM_THREADS="1", NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    return site, environment, cwd, names


def run_installed(installed, *arguments) -> subprocess.CompletedProcess:
    site, environment, cwd, _ = installed
    return subprocess.run([sys.executable, *arguments], capture_output=True, text=True, env=environment,
                          cwd=cwd, timeout=1200)


def test_the_wheel_holds_the_stored_references_and_scenes(installed):
    names = installed[3]
    reference = "validation/cases/silo/reference/"
    for name in ("dem_setup.json", "run_metadata.json", "discharge.csv", "fields/fields.pvd",
                 "fields/fields_00000.vti"):
        assert reference + name in names
    assert "validation/cases/silo/scene.toml" in names
    assert "validation/cases/dam_break/martin_moyce_1952.csv" in names
    assert "validation/cases/silo/reference_depth20/dem_setup.json" in names


def test_the_installed_packages_are_the_wheels(installed):
    site = installed[0]
    process = run_installed(installed, "-c", WHERE_FROM)
    assert process.returncode == 0, process.stderr
    where = json.loads(process.stdout)
    for name, path in where.items():
        assert Path(path).resolve().is_relative_to(site.resolve()), (name, path)
    assert (Path(where["reference"]) / "fields" / "fields.pvd").is_file()


def test_the_installed_wheel_gives_its_version(installed):
    process = run_installed(installed, "-m", "wcmps", "--version")
    assert (process.returncode, process.stdout.strip()) == (0, f"wcmps {wcmps.__version__}")


@pytest.mark.slow
def test_the_installed_wheel_runs_a_campaign_against_its_stored_reference(installed):
    site, _, cwd, _ = installed
    (cwd / "liquid_silo.toml").write_text(LIQUID_SILO)
    process = run_installed(installed, "-m", "wcmps", "campaign", "--scene", "liquid_silo.toml", "--out", "out",
                            "--end-time", "0.1", "--times", "0.1", "--velocity-time", "0.1", "--workers", "1",
                            "--threads", "1", "--quiet")
    assert process.returncode == 0, process.stdout[-3000:] + process.stderr[-3000:]
    report = cwd / "out" / "report"
    assert (report / "report.md").is_file() and (report / "report.html").is_file()
    with open(report / "metrics.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    # every observable scored against the reference: the surface and the 20 and 80 mm velocity
    # profiles at 0.1 s, the discharged mass and the steady rate (the numbers are poor: a liquid)
    assert [(row["case"], row["observable"], row["time_s"], row["level_m"]) for row in rows] == [
        ("silo", "surface", "0.1", "nan"), ("silo", "vertical_velocity", "0.1", "0.02"),
        ("silo", "vertical_velocity", "0.1", "0.08"), ("silo", "discharged_mass", "nan", "nan"),
        ("silo", "steady_rate", "nan", "nan")]
    assert all(0 < float(row["nrmse"]) < 10 for row in rows)
    context = json.loads((report / "campaign.json").read_text())
    assert context["reference"] == "validation/cases/silo/reference"  # the wheel's, by its package path
    assert context["command"].startswith("wcmps campaign --scene liquid_silo.toml")
    for name in ("campaign.json", "report.md"):
        text = (report / name).read_text()
        assert str(site) not in text and str(cwd) not in text and str(REPOSITORY) not in text, name
