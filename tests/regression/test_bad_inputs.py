"""Bad input is one line ``wcmps: error: ...`` naming the key or option and what is valid, exit
status 2, and nothing written (README). One table: input -> message -> nothing written. And the
runs that complete outside the weakly-compressible range, or with a fill that is not a whole
number of spacings, say so in run.json and on stderr."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from wcmps import cli

ROOT = Path(__file__).resolve().parents[2]
SILO = (ROOT / "validation" / "cases" / "silo" / "scene.toml").read_text()


def tank(**changes) -> str:
    """A small tank scene; keyword changes replace whole lines ``key = value``."""
    lines = {"walls": '["left", "right", "bottom"]', "width": "0.05", "height": "0.05", "l0": "0.005",
             "end_time": "0.004", "x": "[0.0, 0.05]", "y": "[0.0, 0.03]", **changes}
    return f"""
[scene]
name = "tank"
[geometry]
width = {lines['width']}
height = {lines['height']}
walls = {lines['walls']}
[[block]]
x = {lines['x']}
y = {lines['y']}
[material]
density = 1000.0
rheology = "newtonian"
viscosity = 0.01
[numerics]
l0 = {lines['l0']}
end_time = {lines['end_time']}
output_interval = 0.002
{lines.get('extra', '')}
"""


def silo_with_dem(table: str) -> str:
    return SILO + "\n[dem]\n" + table + "\n"


def read_only_folder(tmp_path: Path) -> Path:
    """A folder this process cannot create entries in (root ignores permissions: /sys)."""
    if os.geteuid() == 0:
        return Path("/sys/wcmps-test-read-only")
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o555)
    return folder


# (id, scene text or None for a valid tank, argv after the scene with {out} and {tmp}, message part)
CASES = [
    ("particles beyond memory", tank(width="2.0", height="2.0", x="[0.0, 2.0]", y="[0.0, 1.0]", l0="1e-5"),
     ["run", "{scene}", "--out", "{out}"], "particles, which need about"),
    ("non-UTF-8 scene", b"\xff\xfe[scene]\n", ["run", "{scene}", "--out", "{out}"], "not UTF-8 text"),
    ("only a top wall", tank(walls='["top"]'), ["run", "{scene}", "--out", "{out}"],
     "leaves the bottom open"),
    ("width off the lattice", tank(width="0.0525", x="[0.0, 0.05]"), ["run", "{scene}", "--out", "{out}"],
     "geometry.width = 0.0525 m is 10.5 spacings"),
    ("top wall off the lattice", tank(walls='["left", "right", "bottom", "top"]', height="0.0526"),
     ["run", "{scene}", "--out", "{out}"], "geometry.height = 0.0526 m is 10.52 spacings"),
    ("read-only out", None, ["run", "{scene}", "--out", "{read_only}/out"], "cannot write --out"),
    ("out is a file", None, ["run", "{scene}", "--out", "{scene}"], "is a file, not a folder"),
    ("empty out", None, ["run", "{scene}", "--out", ""], "--out is empty"),
    ("negative threads", None, ["run", "{scene}", "--out", "{out}", "--threads", "-1"],
     "--threads = -1 must be at least 1"),
    ("dam_break threads", None, ["validate", "dam_break", "--out", "{out}", "--threads", "-1"],
     "--threads = -1 must be at least 1"),
    ("end time nan", None, ["run", "{scene}", "--out", "{out}", "--end-time", "nan"],
     "--end-time = nan must be a finite number > 0"),
    ("wall-time limit -1", None, ["run", "{scene}", "--out", "{out}", "--wall-time-limit", "-1"],
     "--wall-time-limit = -1 must be a finite number > 0"),
    ("wall-time limit nan", None, ["run", "{scene}", "--out", "{out}", "--wall-time-limit", "nan"],
     "--wall-time-limit = nan must be a finite number > 0"),
    ("resume without a checkpoint", None, ["run", "--resume", "{out}"], "has no checkpoint.pkl"),
    ("campaign scheduler not a url", None, ["campaign", "--scene", "{scene}", "--out", "{out}", "--scheduler",
                                            "not a url"], "--scheduler 'not a url' is not a scheduler address"),
    ("campaign out is a file", None, ["campaign", "--scene", "{scene}", "--out", "{scene}"],
     "is a file, not a folder"),
    ("dem ranks 0", SILO, ["dem", "{scene}", "--out", "{out}", "--ranks", "0"],
     "--ranks = 0 must be an integer in [1, 256]"),
    ("dem threads 0", SILO, ["dem", "{scene}", "--out", "{out}", "--threads", "0"],
     "--threads = 0 must be an integer in [1, 256]"),
    ("dem threads and ranks differ", SILO, ["dem", "{scene}", "--out", "{out}", "--threads", "2", "--ranks", "4"],
     "--threads = 2 and --ranks = 4 differ"),
    ("dem grain wider than a third of the orifice", silo_with_dem("grain_diameter = 0.02"),
     ["dem", "{scene}", "--out", "{out}", "--dry-run"], "must be at least 3 grain diameters (0.06 m"),
    ("dem 2e9 grains", silo_with_dem("grain_diameter = 0.0001"), ["dem", "{scene}", "--out", "{out}", "--dry-run"],
     "1.99e+09 grains"),
]


@pytest.mark.parametrize("scene_text, argv, message", [case[1:] for case in CASES], ids=[case[0] for case in CASES])
def test_bad_input_is_one_line_and_nothing_is_written(tmp_path, capsys, scene_text, argv, message):
    scene = tmp_path / "scene.toml"
    text = tank() if scene_text is None else scene_text
    scene.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    names = {"scene": scene, "out": out, "read_only": read_only_folder(tmp_path)}
    before = sorted(os.listdir(tmp_path))
    code = cli.main([part.format(**names) for part in argv])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(lines) == 1, lines
    assert lines[0].startswith("wcmps: error: ") and message in lines[0], lines[0]
    assert sorted(os.listdir(tmp_path)) == before  # nothing written beside the scene
    assert scene.read_bytes() == (text if isinstance(text, bytes) else text.encode())


def test_dem_dry_run_never_writes_over_a_reference(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(SILO)
    reference = tmp_path / "reference"
    reference.mkdir()
    (reference / "run_metadata.json").write_text("{}")
    (reference / "dem_setup.json").write_text('{"the": "reference"}')
    assert cli.main(["dem", str(scene), "--out", str(reference), "--dry-run", "--overwrite"]) == 2
    assert "holds a DEM run (run_metadata.json)" in capsys.readouterr().err
    assert (reference / "dem_setup.json").read_text() == '{"the": "reference"}'
    dry = tmp_path / "dry"
    assert cli.main(["dem", str(scene), "--out", str(dry), "--dry-run"]) == 0
    assert cli.main(["dem", str(scene), "--out", str(dry), "--dry-run"]) == 2
    assert "pass --overwrite" in capsys.readouterr().err
    assert cli.main(["dem", str(scene), "--out", str(dry), "--dry-run", "--overwrite"]) == 0


def test_a_run_outside_the_weakly_compressible_range_says_so(tmp_path, capsys):
    # c0 = 1 m/s under a 3 cm column: the fall reaches ~0.5 m/s and compresses the bottom rows
    scene = tmp_path / "scene.toml"
    scene.write_text(tank(end_time="0.1", extra="sound_speed = 1.0\nmax_compression = 2.0"))
    assert cli.main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet", "--threads", "1"]) == 0
    meta = json.loads((tmp_path / "out" / "run.json").read_text())
    assert meta["sound_speed_over_peak_speed"] < 5 and meta["peak_compression_n_over_n0"] > 1.05
    assert [w.split(" ")[0] for w in meta["warnings"]] == ["c0", "the"]
    err = capsys.readouterr().err
    assert "wcmps: warning: c0 / peak speed" in err and "wcmps: warning: the number density reached" in err


def test_a_sound_run_has_no_warnings(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(tank(end_time="0.1"))
    assert cli.main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet", "--threads", "1"]) == 0
    meta = json.loads((tmp_path / "out" / "run.json").read_text())
    assert meta["warnings"] == [] and meta["fill"]["relative_mass_error"] == 0.0
    assert meta["peak_compression_n_over_n0"] < 1.05 and meta["sound_speed_over_peak_speed"] > 5
    assert "warning" not in capsys.readouterr().err


def test_a_fill_off_the_lattice_states_its_mass_error(tmp_path, capsys):
    # a 0.032 m deep block on a 5 mm lattice holds 6 rows = 0.030 m: 6.25 % less mass
    scene = tmp_path / "scene.toml"
    scene.write_text(tank(y="[0.0, 0.032]"))
    assert cli.main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet", "--threads", "1"]) == 0
    meta = json.loads((tmp_path / "out" / "run.json").read_text())
    assert meta["fill"]["relative_mass_error"] == pytest.approx(0.030 / 0.032 - 1)
    assert "carry -6.25 % of the blocks' mass" in meta["warnings"][0]
    assert "carry -6.25 %" in capsys.readouterr().err


def test_version_and_python_m_wcmps(capsys):
    from wcmps import __version__

    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"wcmps {__version__}"
    done = subprocess.run([sys.executable, "-m", "wcmps", "--version"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == f"wcmps {__version__}"


def test_a_dam_break_validation_whose_run_stops_says_so_in_one_line(tmp_path, capsys):
    """The shipped dam break at a/10 with a sound speed of 1 m/s compresses past max_compression
    = 1.01 within its first steps: the run stops, and `wcmps validate` reports it as a stopped
    run (one line, exit code 3), not as a traceback, and writes no comparison."""
    shipped = Path(__file__).resolve().parents[2] / "validation" / "cases" / "dam_break" / "scene.toml"
    text = shipped.read_text().replace('l0 = 0.00142875', 'l0 = 0.005715').replace(
        'sound_speed = "auto"', 'sound_speed = 1.0\nmax_compression = 1.01')
    scene = tmp_path / "scene.toml"
    scene.write_text(text)
    out = tmp_path / "out"
    code = cli.main(["validate", "dam_break", "--scene", str(scene), "--out", str(out), "--quiet", "--threads", "1"])
    assert code == cli.EXIT_FAILED_RUN
    err = capsys.readouterr().err
    assert "the dam-break run stopped" in err and "Traceback" not in err
    assert not (out / "summary.json").exists()
