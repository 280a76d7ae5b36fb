"""``--log-level`` and OUT/wcmps.log: the terminal shows what the level asks (one-line errors
always), the output folder's log records the run's lines and its summary with time and level,
nothing is written for bad input, and no handler or open file outlives a command."""

import json
import logging
import os
import re
from pathlib import Path

import pytest

from dem_reference.pipeline import _parser as dem_parser
from wcmps import cli, logs
from tests.helpers import tank_scene_text

TINY = tank_scene_text(width=0.05, height=0.05, depth=0.03, viscosity=0.01, end_time=0.004, output_interval=0.002)
# an orifice of 12 mm cut as 10 mm (an info line) and a fill 0.032 m deep on a 5 mm lattice (a warning)
NOTED = tank_scene_text(width=0.05, height=0.05, depth=0.032, viscosity=0.01, end_time=0.004, output_interval=0.002,
                        orifice="[geometry.orifice]\ncenter = 0.025\nwidth = 0.012\n")
STAMP = r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3}"


def run(scene: Path, out: Path, *extra) -> int:
    return cli.main(["run", str(scene), "--out", str(out), "--quiet", "--threads", "1", *map(str, extra)])


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(TINY)
    return path


def test_the_run_log_holds_its_lines_and_its_summary(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert run(scene_file, out) == 0
    printed = capsys.readouterr()
    steps = json.loads((out / "run.json").read_text())["steps"]
    summary = f"{steps} steps to t = 0.004 s in "
    assert printed.out.count("wcmps: ") == 1 and printed.out.startswith(f"wcmps: {summary}")
    assert printed.err == ""  # info level, --quiet, nothing to warn about: the summary is not repeated
    assert not Path(f"{out}.partial").exists()
    lines = (out / "wcmps.log").read_text().splitlines()
    assert all(re.match(rf"{STAMP} (DEBUG|INFO|WARNING|ERROR) wcmps: ", line) for line in lines), lines
    assert re.search(r"DEBUG wcmps: tank \(.*scene\.toml\): \d+ particles \(\d+ fluid, .*to 0\.004 s",
                     lines[0]), lines[0]
    assert f"DEBUG wcmps: run complete at step {steps}, t = 0.004 s" in lines[-2]
    assert lines[-1].endswith(f"INFO wcmps: {printed.out.strip()[len('wcmps: '):]}")


def test_warning_level_hides_the_info_lines_but_the_log_keeps_them(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(NOTED)
    assert run(scene, tmp_path / "info") == 0
    shown = capsys.readouterr().err.splitlines()
    assert [line.split(":")[1].strip() for line in shown] == ["warning", "note"], shown
    assert shown[0].startswith("wcmps: warning: the blocks are not whole numbers")
    assert shown[1].startswith("wcmps: note: the orifice was cut as 10 mm")

    assert run(scene, tmp_path / "warning", "--log-level", "warning") == 0
    assert capsys.readouterr().err.splitlines() == shown[:1]
    log = (tmp_path / "warning" / "wcmps.log").read_text()
    assert "WARNING wcmps: the blocks are not whole numbers" in log and "INFO wcmps: note: the orifice" in log


def test_a_stopped_run_says_so_at_every_level_and_logs_it_where_it_says(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert run(scene_file, out) == 0
    capsys.readouterr()
    # a wall-time limit of 1 us stops the new run after its first step; the complete one stays in OUT
    assert run(scene_file, out, "--overwrite", "--wall-time-limit", "1e-6", "--log-level", "error") == 3
    shown = capsys.readouterr().err.splitlines()
    partial = tmp_path / "out.partial"
    assert len(shown) == 2 and shown[0].startswith("wcmps: run stopped: ") and "wall-time limit" in shown[0]
    assert shown[1] == f"wcmps: output so far is in {partial}"
    log = (partial / "wcmps.log").read_text()
    assert "DEBUG wcmps: run failed at step" in log and "ERROR wcmps: run stopped: " in log
    assert f"ERROR wcmps: output so far is in {partial}" in log
    assert "run stopped" not in (out / "wcmps.log").read_text()  # the complete run's log is its own


def test_debug_level_shows_the_run_lines(scene_file, tmp_path, capsys):
    assert run(scene_file, tmp_path / "out", "--log-level", "debug") == 0
    shown = capsys.readouterr().err.splitlines()
    assert shown[0].startswith("wcmps: debug: tank (") and " particles (" in shown[0]
    assert shown[-1].startswith("wcmps: debug: run complete at step")


@pytest.mark.parametrize("level", ["debug", "error"])
def test_a_bad_scene_is_one_line_at_any_level_and_writes_nothing(tmp_path, capsys, level):
    scene = tmp_path / "scene.toml"
    scene.write_text(TINY.replace("l0 = 0.005", "l0 = -0.005"))
    before = sorted(os.listdir(tmp_path))
    assert run(scene, tmp_path / "out", "--log-level", level) == 2
    shown = capsys.readouterr().err.strip().splitlines()
    assert len(shown) == 1 and shown[0].startswith("wcmps: error: ") and "numerics.l0" in shown[0], shown
    assert sorted(os.listdir(tmp_path)) == before


def open_logs() -> list[str]:
    """The wcmps.log files this process holds open (Linux: /proc/self/fd)."""
    names = []
    for fd in os.listdir("/proc/self/fd"):
        try:
            names.append(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            pass
    return [name for name in names if name.endswith(logs.LOG_FILE)]


def test_no_handler_or_open_log_outlives_a_command(scene_file, tmp_path, capsys):
    logger = logging.getLogger("wcmps")
    assert run(scene_file, tmp_path / "first") == 0
    after_one = list(logger.handlers)
    assert run(scene_file, tmp_path / "second", "--log-level", "debug") == 0
    assert run(tmp_path / "missing.toml", tmp_path / "third") == 2
    assert logger.handlers == after_one
    assert [type(h) for h in logger.handlers].count(logs.TerminalHandler) == 1
    assert not any(isinstance(h, logging.FileHandler) for h in logger.handlers)
    if Path("/proc/self/fd").is_dir():
        assert open_logs() == []
    assert not (tmp_path / "third").exists()


def test_an_exception_in_a_logged_block_is_in_the_file_with_its_traceback(tmp_path):
    logs.configure("error")
    with pytest.raises(ZeroDivisionError):
        with logs.log_to_file(tmp_path):
            logs.logger.info("before")
            1 / 0
    text = (tmp_path / "wcmps.log").read_text()
    assert "INFO wcmps: before" in text and "ERROR wcmps: stopped by ZeroDivisionError: division by zero" in text
    assert "Traceback (most recent call last)" in text
    with logs.log_to_file(tmp_path / "absent") as path:  # no folder: no log, and no folder made
        logs.logger.info("nowhere")
    assert path is None and not (tmp_path / "absent").exists()


def test_every_command_takes_and_describes_log_level(capsys):
    for command in ("run", "validate", "campaign"):
        with pytest.raises(SystemExit):
            cli.main([command, "--help"])
        assert "--log-level LEVEL" in capsys.readouterr().out
    assert "--log-level LEVEL" in dem_parser().format_help()
    with pytest.raises(SystemExit) as stop:
        cli.main(["run", "scene.toml", "--out", "x", "--log-level", "loud"])
    assert stop.value.code == 2 and "invalid choice: 'loud'" in capsys.readouterr().err


def test_dem_takes_log_level(tmp_path, capsys):
    assert cli.main(["dem", "--default-silo", "--out", str(tmp_path / "dry"), "--dry-run", "--log-level",
                     "warning"]) == 0
    assert '"particle_count_target"' in capsys.readouterr().out
    assert cli.main(["dem", "--out", str(tmp_path / "x"), "--log-level", "error"]) == 2
    assert capsys.readouterr().err.strip() == "wcmps: error: give a scene file or --default-silo"
