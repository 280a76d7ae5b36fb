"""The DEM run's progress line (dem_reference.runner.Progress, drawn by tqdm), fed a made-up
LIGGGHTS screen output through the runner's own parser (LogState), no liggghts needed: in a log
a line of its own at most every 10 s, never a carriage return; on a terminal one line per
stage redrawn in place, kept when the stage ends, cut to the terminal's width; log records
printed above the line; and the runner's loop itself, on a stand-in liggghts program."""

import io
import logging
import os
import sys

from dem_reference.liggghts_log import LogState
from dem_reference.runner import Progress, run_liggghts
from tests.helpers import Terminal, sized_terminal
from wcmps.logs import TerminalHandler

STAGES = (("insert", 300), ("settle", 300), ("discharge", 600))  # thermo rows per stage


def screen_lines(stages=STAGES) -> list[str]:
    """LIGGGHTS screen output: banner, then per stage its marker and thermo rows (100 steps,
    1 ms of stage time apart, 1000 particles, 1e-6 J), and the end marker."""
    lines = ["LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, Debian package)"]
    step = 0
    for stage, rows in stages:
        lines += [f"WCMPS_STAGE {stage}",
                  "Step Atoms stage_ti kinetic rotation total_ma silo_mas discharg discharg"]
        for row in range(rows):
            step += 100
            lines.append(f"{step} 1000 {row * 1e-3:.6f} 1e-06 0 1 1 0 0")
        lines.append(f"Loop time of 1 on 1 procs for {100 * rows} steps with 1000 atoms")
    return lines + ["WCMPS_STAGE done atoms 1000 mass 1"]


def follow(meter: Progress, lines: list[str], seconds_per_line: float) -> LogState:
    """Feed ``lines`` to the parser and the meter as the runner does, a line every
    ``seconds_per_line`` of wall time, and finish."""
    state, now = LogState(), 1000.0
    for line in lines:
        now += seconds_per_line
        state.feed(line)
        meter.update(state, now)
    meter.finish(now)
    return state


def test_a_log_gets_a_line_every_ten_seconds_and_each_stage_its_last_row():
    stream = io.StringIO()
    follow(Progress(stream, started=1000.0), screen_lines(), 0.05)  # 1200 rows in ~60 s
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert all(line.startswith("[dem] ") for line in lines)
    # per stage its first row, one every 10 s (15 s, 15 s and 30 s of rows) and its last row
    assert 10 <= len(lines) <= 13, lines
    for stage, rows in STAGES:
        mine = [line for line in lines if line.startswith(f"[dem] {stage} ")]
        assert "t =   0.0000 s" in mine[0] and f"t = {(rows - 1) * 1e-3:8.4f} s" in mine[-1], mine
    assert "2000 steps/s, 1000 particles, KE/particle 1.00e-09 J" in lines[-1]


def test_a_terminal_keeps_one_line_per_stage_redrawn_in_place():
    stream = Terminal()
    follow(Progress(stream, started=1000.0), screen_lines(), 0.05)
    text = stream.getvalue()
    kept = text.split("\n")
    assert text.endswith("\n") and len(kept) == len(STAGES) + 1
    for (stage, rows), line in zip(STAGES, kept):
        draws = [draw for draw in line.split("\r") if draw.strip()]
        assert draws[-1].startswith(f"[dem] {stage} ") and f"t = {(rows - 1) * 1e-3:8.4f} s" in draws[-1]
    # redrawn at most every 0.5 s: ~120 draws for 60 s, not one per row (1200)
    assert 100 <= text.count("\r") <= 200


def test_a_terminal_line_fits_the_terminal_width():
    stream, read = sized_terminal(61, 24)
    try:
        follow(Progress(stream, started=1000.0), screen_lines(), 0.05)
        draws = [part.strip() for part in read().replace("\n", "\r").split("\r") if part.strip()]
    finally:
        stream.close()
    assert len(draws) >= 10
    assert all(draw.startswith("[dem] ") and len(draw) <= 60 for draw in draws), draws


def test_a_log_record_on_the_terminal_is_printed_above_the_line(monkeypatch):
    stream = Terminal()
    monkeypatch.setattr(sys, "stderr", stream)
    meter, state, now = Progress(stream, started=0.0), LogState(), 0.0
    for line in screen_lines((("settle", 20),))[:-1]:
        now += 0.1
        state.feed(line)
        meter.update(state, now)
    TerminalHandler().emit(logging.LogRecord("wcmps.dem", logging.INFO, __file__, 1, "a note", None, None))
    meter.finish(now)
    before, after = stream.getvalue().split("dem: a note\n")
    assert "[dem] settle" in before
    assert after.strip("\r ").startswith("[dem] settle") and "t =   0.0190 s" in after   # drawn again below


def test_the_runner_follows_a_stand_in_liggghts(tmp_path, monkeypatch):
    """run_liggghts on a program named liggghts that prints the made-up output: the screen copy,
    the parsed state and the progress lines come from the same loop a real run goes through."""
    program = tmp_path / "bin" / "liggghts"
    program.parent.mkdir()
    output = "\n".join(screen_lines((("insert", 5), ("discharge", 5))))
    program.write_text(f"#!{sys.executable}\nprint({output!r})\n")
    program.chmod(0o755)
    monkeypatch.setenv("PATH", f"{program.parent}{os.pathsep}{os.environ['PATH']}")
    stream = io.StringIO()
    result = run_liggghts(tmp_path, "in.fake", progress=stream)
    assert result.version.startswith("LIGGGHTS (Version")
    assert result.state.table("discharge")["step"].tolist() == [600, 700, 800, 900, 1000]
    assert (tmp_path / "screen.txt").read_text().splitlines() == output.splitlines()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("[dem] insert    t =   0.0000 s") and lines[-1].startswith("[dem] discharge t =   0.0040 s")
    assert "\r" not in stream.getvalue()


def test_no_stream_means_no_progress():
    meter = Progress(None)
    follow(meter, screen_lines(), 0.05)
    assert meter.bar is None
