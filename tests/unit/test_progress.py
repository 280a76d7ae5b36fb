"""The progress bar (wcmps.progress, drawn by tqdm): in a log (not a terminal) a line of its own
at most every log_every seconds, whatever the number of updates; on a terminal one line redrawn
in place and ended on close; the line says the simulated time and the step; no estimate of what
is left before it rests on warmup seconds, and a stall that has left the window does not count."""

import io

import pytest

from tests.helpers import Terminal, sized_terminal
from wcmps import progress as progress_module
from wcmps.progress import Progress


class Clock:
    """A wall clock the test moves (Progress reads time.perf_counter)."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(progress_module.time, "perf_counter", clock)
    return clock


def updates(bar: Progress, clock: Clock, count: int, seconds_per_step: float, dt: float = 1e-4, first: int = 1):
    for step in range(first, first + count):
        clock.now += seconds_per_step
        bar.update(step * dt, step, 1234, dt, "cfl")


def test_a_log_gets_a_line_every_log_every_seconds_not_one_per_update(clock):
    stream = io.StringIO()
    bar = Progress(1.0, label="tank ", stream=stream, log_every=10.0)
    updates(bar, clock, 5000, 0.01)  # 50 s of wall time, 5000 updates
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    # the first update, then one per 10 s (at 10, 20, 30, 40 s... of 50 s), and the last on close
    assert 5 <= len(lines) <= 7, lines
    assert lines[0].startswith("tank ") and "t = 0.0001/1 s" in lines[0] and "step 1," in lines[0]
    assert "t = 0.5000/1 s" in lines[-1] and "step 5000," in lines[-1]
    assert "1234 particles, dt 1.00e-04 s (cfl)" in lines[-1]
    assert "100 steps/s" in lines[-1]


def test_forced_updates_are_drawn(clock):
    stream = io.StringIO()
    bar = Progress(0.01, stream=stream, log_every=10.0)
    for step in range(1, 4):
        clock.now += 0.001
        bar.update(step * 1e-3, step, 10, 1e-3, "viscous", force=True)
    bar.close()
    assert [line.split("step ")[1].split(",")[0] for line in stream.getvalue().splitlines()] == ["1", "2", "3"]


def test_a_terminal_line_is_redrawn_in_place_and_ended_on_close(clock):
    stream = Terminal()
    bar = Progress(1.0, label="silo ", stream=stream, refresh=0.25)
    updates(bar, clock, 400, 0.01)  # 4 s: a redraw every 0.25 s
    bar.close()
    text = stream.getvalue()
    assert text.endswith("\n") and text.count("\n") == 1
    draws = [part for part in text.split("\r") if part.strip()]
    assert 15 <= len(draws) <= 19, len(draws)
    assert draws[-1].startswith("silo ") and "t = 0.0400/1 s" in draws[-1] and "step 400," in draws[-1]


@pytest.mark.parametrize("rows", [40, 0])  # 0: a terminal that reports no height (an unsized pty)
def test_a_terminal_line_fits_the_terminal_width(clock, rows):
    stream, read = sized_terminal(61, rows)
    try:
        bar = Progress(1.0, label="silo ", stream=stream)
        updates(bar, clock, 100, 0.01)
        bar.close()
        draws = [part.strip() for part in read().split("\r") if part.strip()]
    finally:
        stream.close()
    assert len(draws) >= 3
    # tqdm fits the line to the width (one column spare): the bar shrinks, then the postfix is cut
    assert all(draw.startswith("silo ") and len(draw) <= 60 for draw in draws), draws
    assert "t = 0.0100/1 s" in draws[-1]


def test_no_estimate_before_warmup_and_a_sane_one_after_a_compiling_start(clock):
    stream = io.StringIO()
    bar = Progress(1.0, stream=stream, refresh=0.25, log_every=1.0, warmup=5.0, window=30.0)
    clock.now += 60.0  # the first step compiles for a minute
    bar.update(1e-4, 1, 100, 1e-4, "cfl")
    clock.now += 30.0  # and so does the second
    bar.update(2e-4, 2, 100, 1e-4, "cfl")
    updates(bar, clock, 2000, 0.01, first=3)  # then 100 steps/s: 0.01 simulated s per wall s
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "<" not in lines[0] and "<" not in lines[1]
    assert lines[0].split(" [")[1].startswith("01:0")  # the elapsed time counts the compiling step
    # at 0.01 simulated s per wall s, 0.8 s left is 80 s: the 30 s stall has left the window
    last = lines[-1]
    assert "t = 0.2002/1 s" in last
    minutes, seconds = last.split("<")[1].split(",")[0].split(":")
    assert 75 <= 60 * int(minutes) + int(seconds) <= 85, last


def test_disabled_progress_writes_nothing(clock):
    stream = io.StringIO()
    bar = Progress(1.0, stream=stream, enabled=False)
    updates(bar, clock, 100, 0.5)
    bar.close()
    assert stream.getvalue() == ""
