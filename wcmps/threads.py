"""Numba threads that follow the cores actually free (issue 13: a busy machine).

A time step runs a few dozen short parallel regions, each ending at a barrier. When another
CPU-bound process shares the cores, the operating system deschedules one of our threads for a
whole time slice, and every region waits for it at its barrier: on 2 cores with one other such
process a 2-thread run made 2-7 steps/s where one thread makes ~50. The governor measures every
few seconds how much CPU the *other* processes took (the machine's busy time from /proc/stat
less this process's own CPU time) and sets the thread count to the cores they leave free:

    threads = clamp(cores - round(others), 1, max_threads),                              (T1)

others in cores (CPU seconds per wall second), cores the CPUs this process may run on; a new
count is applied when two successive intervals ask for it, so a one-off burst changes nothing.
A run whose thread count was fixed by the user (``--threads N``) has no governor: its thread
count, hence its reduction order and its bits, stay what was asked.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Callable

log = logging.getLogger(__name__)

PROC_STAT = Path("/proc/stat")
POLL_INTERVAL_S = 2.0  # long enough to average over the scheduler's slices, short against a run


def threads_for(cores: int, others: float, max_threads: int) -> int:
    """Eq. T1: the thread count for ``cores`` usable CPUs when other processes keep ``others``
    of them busy (CPU s per wall s), at most ``max_threads``, at least 1."""
    return max(1, min(max_threads, cores - int(round(others))))


def machine_busy_seconds(path: Path = PROC_STAT) -> float | None:
    """CPU seconds the machine's processes have used since boot, all CPUs: the first line of
    /proc/stat, its user, nice, system, irq and softirq columns; or None where there is no
    /proc/stat. Not steal: the time a virtual machine's host gave to other guests is no process
    of this machine, and counting it (about 0.3 of a core on this project's machine while a run
    held both cores) made a run on an otherwise idle machine drop a thread and take it back
    every few seconds. Guest time is already inside user."""
    try:
        fields = path.read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    if len(fields) < 8 or fields[0] != "cpu":
        return None
    user, nice, system, _idle, _iowait, irq, softirq = (int(value) for value in fields[1:8])
    return (user + nice + system + irq + softirq) / os.sysconf("SC_CLK_TCK")


def own_busy_seconds() -> float:
    """CPU seconds this process (all its threads) has used."""
    times = os.times()
    return times.user + times.system


def usable_cores() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class ThreadGovernor:
    """Sets Numba's thread count by Eq. T1, measured over each ``interval`` s of wall time and
    applied when two intervals in a row ask for it (``poll`` from the time-step loop, between
    parallel regions). ``changes`` counts the changes made; ``lowest`` is the fewest threads
    used. The readers are arguments so that a test can drive it."""

    def __init__(self, max_threads: int, interval: float = POLL_INTERVAL_S,
                 machine: Callable[[], float | None] = machine_busy_seconds,
                 own: Callable[[], float] = own_busy_seconds, clock: Callable[[], float] = time.perf_counter,
                 cores: int | None = None, set_threads: Callable[[int], None] | None = None):
        import numba

        self.max_threads = max_threads
        self.interval = interval
        self.machine, self.own, self.clock = machine, own, clock
        self.cores = cores or usable_cores()
        self.set_threads = set_threads or numba.set_num_threads
        self.threads = max_threads
        self.changes = 0
        self.lowest = max_threads
        self._last = self._sample()
        self._wanted_before = max_threads

    def _sample(self) -> tuple[float, float | None, float]:
        return self.clock(), self.machine(), self.own()

    @property
    def active(self) -> bool:
        """False where the machine's busy time cannot be read (then it never changes anything)."""
        return self._last[1] is not None

    def poll(self) -> int:
        """Re-measure once ``interval`` has passed and apply Eq. T1; returns the thread count."""
        now = self.clock()
        if not self.active or now - self._last[0] < self.interval:
            return self.threads
        then_wall, then_machine, then_own = self._last
        self._last = self._sample()
        wall = self._last[0] - then_wall
        others = max(0.0, (self._last[1] - then_machine) - (self._last[2] - then_own)) / wall
        wanted = threads_for(self.cores, others, self.max_threads)
        # a change needs two polls in a row that want it: a one-off burst (a shell command,
        # a file copy) should not cost a run its thread for a poll interval and back
        confirmed = wanted == self._wanted_before
        self._wanted_before = wanted
        if wanted != self.threads and confirmed:
            log.info("other processes use %.1f of %d cores: %d thread(s) instead of %d", others, self.cores,
                     wanted, self.threads)
            self.set_threads(wanted)
            self.threads = wanted
            self.changes += 1
            self.lowest = min(self.lowest, wanted)
        return self.threads

    def summary(self) -> dict:
        """For run.json."""
        return {"adaptive": True, "max_threads": self.max_threads, "changes": self.changes,
                "fewest_threads": self.lowest, "active": self.active}
