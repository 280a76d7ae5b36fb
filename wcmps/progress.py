"""A progress bar on stderr, drawn by tqdm: the simulated time against the end time (the bar's
total, in simulated seconds), the wall time so far and what is left, and as its postfix the
step, steps per second, particles, dt and the bound that set it::

    silo  42%|████▏     | t = 0.4200/1 s [05:10<07:02, step 4711, 16 steps/s, 12511 particles, dt 9.80e-05 s (cfl)]

``Progress`` decides when to draw (every ``refresh`` s on a terminal, every ``log_every`` s
elsewhere, or when forced) and tqdm draws: on a terminal it redraws the one line, as wide as the
terminal (``dynamic_ncols``). Anywhere else (a CI log, a file, a pipe) a tqdm redraw is a
carriage return, not a line, and a log would hold one endless line: there the same text is
written as a line of its own, one every ``log_every`` s, so that the log stays short.

What is left is the simulated time left over the rate of simulated seconds per wall second in
the last ``window`` s, shown once that rate rests on ``warmup`` s. The first steps compile the
kernels (tens of seconds for a step or two, a snapshot writer's first call): the bar opens
after the first step, so that step is in the elapsed time but never in the rate, and a later
stall leaves the window after ``window`` s, so the estimate is never the hours such a stall
would suggest for long.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import TextIO

from tqdm import tqdm

from .logs import is_terminal

BAR_FORMAT = "{desc}{percentage:3.0f}%|{bar}| t = {n:.4f}/{total:g} s [{elapsed}{left}{postfix}]"


class _Bar(tqdm):
    """tqdm with our estimate of what is left (``left``, set before each draw), and, with
    ``lines``, every draw written as a line of its own (a stream that is not a terminal)."""

    monitor_interval = 0  # no monitor thread: Progress says when to draw

    def __init__(self, *args, lines: bool, **kwargs):
        self.left, self._lines = "", lines
        super().__init__(*args, **kwargs)

    @property
    def format_dict(self):
        return {**super().format_dict, "left": self.left}

    def display(self, msg=None, pos=None):
        if not self._lines:
            if self.nrows is not None and self.nrows < 1:
                # a terminal that reports no height (0 rows: a pty nobody sized) would hide the bar
                self.nrows = None
            return super().display(msg, pos)
        if msg is not None:  # tqdm clearing the line: nothing to clear in a log
            return False
        self.fp.write(str(self) + "\n")
        self.fp.flush()
        return True

    def clear(self, nolock=False):
        if not self._lines:
            super().clear(nolock)


@dataclass
class Progress:
    end_time: float
    label: str = ""
    stream: TextIO | None = None  # None: sys.stderr when the bar opens
    refresh: float = 0.25
    log_every: float = 10.0
    enabled: bool = True
    warmup: float = 5.0   # s of wall time the estimate of what is left rests on, at least
    window: float = 30.0  # s of wall time it rests on, at most
    _start: float = field(default=0.0, init=False, repr=False)
    _last: float = field(default=0.0, init=False, repr=False)  # wall s of the last draw
    _last_step: int = field(default=0, init=False, repr=False)
    _bar: _Bar | None = field(default=None, init=False, repr=False)
    _samples: deque = field(default_factory=deque, init=False, repr=False)  # (wall s, simulated s), one per refresh
    _pending: tuple | None = field(default=None, init=False, repr=False)  # the last update, if it was not drawn

    def __post_init__(self):
        self._start = time.perf_counter()

    def update(self, t: float, step: int, particles: int, dt: float, bound: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._bar is not None and not force:
            if now - self._samples[-1][0] < self.refresh:
                self._pending = (t, step, particles, dt, bound)
                return
            self._sample(now, t)
            if self._bar._lines and now - self._last < self.log_every:
                self._pending = (t, step, particles, dt, bound)
                return
        else:
            self._sample(now, t)
        self._draw(now, t, step, particles, dt, bound)

    def _sample(self, now: float, t: float) -> None:
        samples = self._samples
        samples.append((now, t))
        while len(samples) > 2 and samples[0][0] < now - self.window:
            samples.popleft()

    def _left(self, t: float) -> str:
        """``<MM:SS`` left at the recent rate, or nothing while that rests on under warmup s."""
        (first_wall, first_t), (wall, last_t) = self._samples[0], self._samples[-1]
        if len(self._samples) < 3 or wall - first_wall < self.warmup or last_t <= first_t:
            return ""
        rate = (last_t - first_t) / (wall - first_wall)
        return "<" + tqdm.format_interval(max(self.end_time - t, 0.0) / rate)

    def _draw(self, now: float, t: float, step: int, particles: int, dt: float, bound: str) -> None:
        steps_per_second = "?"
        if self._bar is not None and now > self._last:
            steps_per_second = f"{(step - self._last_step) / (now - self._last):.0f}"
        postfix = f"step {step}, {steps_per_second} steps/s, {particles} particles, dt {dt:.2e} s ({bound})"
        n = min(t, self.end_time)  # the last step may end past end_time
        if self._bar is None:
            stream = self.stream if self.stream is not None else sys.stderr
            terminal = is_terminal(stream)
            self._bar = _Bar(total=self.end_time, initial=n, desc=self.label, file=stream, bar_format=BAR_FORMAT,
                             postfix=postfix, dynamic_ncols=terminal, mininterval=0, miniters=0, leave=terminal,
                             lines=not terminal, delay=1e-9)  # delay: no draw before start_t is set
            # the elapsed time counts from the run's start, the first (compiling) step included
            self._bar.start_t = self._bar.last_print_t - (now - self._start)
            self._bar.refresh()
        else:
            self._bar.left = self._left(t)
            self._bar.set_postfix_str(postfix, refresh=False)
            self._bar.update(n - self._bar.n)  # mininterval 0: tqdm draws now
        self._last, self._last_step = now, step
        self._pending = None

    def close(self) -> None:
        """Draw the last update if it was not, and end the bar (a terminal keeps its line)."""
        if self._bar is None:
            return
        if self._pending is not None:
            self._draw(time.perf_counter(), *self._pending)
        self._bar.left = ""
        self._bar.close()
        self._bar = None


def open_line(stream: TextIO, bar_format: str, elapsed: float = 0.0, **options) -> tqdm:
    """A tqdm line on ``stream``, drawn now, that draws again only when told (``refresh()``;
    no monitor thread, no time or count threshold): on a terminal one line redrawn in place,
    as wide as the terminal and kept on close; anywhere else every draw a line of its own and
    nothing on close. ``elapsed`` (s): wall time already spent, which tqdm's ``{elapsed}``
    counts from. ``options`` go to tqdm (desc, postfix, total, ...). For progress other than
    a simulated time against an end time (which :class:`Progress` draws), e.g. a DEM run's."""
    terminal = is_terminal(stream)
    bar = _Bar(file=stream, bar_format=bar_format, dynamic_ncols=terminal, mininterval=0, miniters=0,
               leave=terminal, lines=not terminal, delay=1e-9, **options)  # delay: no draw in tqdm's __init__
    bar.start_t -= elapsed
    bar.delay = 0.0  # from now on a draw is a draw (and close ends the line)
    bar.refresh()
    return bar
