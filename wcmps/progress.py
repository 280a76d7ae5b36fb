"""A progress line on stderr: simulated time, steps per second, particles, dt and its bound.

On a terminal it redraws one line a few times a second; in a log (not a tty) it prints a line
every ``log_every`` seconds so CI logs stay short.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import TextIO


@dataclass
class Progress:
    end_time: float
    label: str = ""
    stream: TextIO = sys.stderr
    refresh: float = 0.25
    log_every: float = 10.0
    enabled: bool = True
    _start: float = field(default_factory=time.perf_counter)
    _last: float = 0.0
    _last_step: int = 0
    _last_wall: float = field(default_factory=time.perf_counter)
    _rate: float = 0.0

    def update(self, t: float, step: int, particles: int, dt: float, bound: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        tty = self.stream.isatty()
        interval = self.refresh if tty else self.log_every
        if not force and now - self._last < interval:
            return
        if now > self._last_wall and step > self._last_step:
            self._rate = (step - self._last_step) / (now - self._last_wall)
        self._last_step, self._last_wall, self._last = step, now, now
        fraction = min(t / self.end_time, 1.0) if self.end_time > 0 else 1.0
        width = 24
        filled = int(round(fraction * width))
        bar = "#" * filled + "-" * (width - filled)
        remaining = ""
        if self._rate > 0 and 0 < fraction < 1 and dt > 0:
            steps_left = (self.end_time - t) / dt
            remaining = f"  ~{steps_left / self._rate:.0f} s left"
        text = (f"{self.label}[{bar}] t = {t:.4f}/{self.end_time:g} s  step {step}  "
                f"{self._rate:.0f} steps/s  {particles} particles  dt {dt:.2e} s ({bound}){remaining}")
        if tty:
            self.stream.write("\r" + text + "\033[K")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.stream.isatty():
            self.stream.write("\n")
            self.stream.flush()
