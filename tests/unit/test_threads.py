"""The thread governor (wcmps.threads, Eq. T1): fewer Numba threads while other processes keep
cores busy, back to the given count when they stop; nothing where /proc/stat cannot be read."""

import pytest

from wcmps import threads


class FakeMachine:
    """A 2-core machine whose clocks the test advances: wall seconds, the machine's busy CPU
    seconds, and this process's own CPU seconds."""

    def __init__(self):
        self.wall = 0.0
        self.machine = 100.0
        self.own = 10.0
        self.set_calls = []

    def advance(self, wall, own_cores, other_cores):
        self.wall += wall
        self.own += own_cores * wall
        self.machine += (own_cores + other_cores) * wall

    def governor(self, max_threads=2):
        return threads.ThreadGovernor(max_threads, interval=2.0, machine=lambda: self.machine, own=lambda: self.own,
                                      clock=lambda: self.wall, cores=2, set_threads=self.set_calls.append)


@pytest.mark.parametrize("others, expected", [(0.0, 2), (0.3, 2), (0.7, 1), (1.0, 1), (2.0, 1), (5.0, 1)])
def test_threads_for_leaves_the_cores_others_use(others, expected):
    assert threads.threads_for(2, others, 2) == expected


def test_threads_for_never_exceeds_the_given_count():
    assert threads.threads_for(16, 0.0, 4) == 4
    assert threads.threads_for(16, 13.2, 4) == 3


def test_governor_steps_down_under_load_and_back_up_when_it_ends():
    fake = FakeMachine()
    governor = fake.governor()
    fake.advance(1.0, own_cores=1.3, other_cores=0.7)  # another CPU-bound process shares the cores
    assert governor.poll() == 2 and fake.set_calls == []  # not yet an interval
    fake.advance(1.5, own_cores=1.3, other_cores=0.7)
    assert governor.poll() == 2 and fake.set_calls == []  # one interval: not yet
    fake.advance(2.0, own_cores=1.3, other_cores=0.7)  # still there: one thread
    assert governor.poll() == 1 and fake.set_calls == [1]
    fake.advance(2.0, own_cores=1.0, other_cores=1.0)  # still there: no change
    assert governor.poll() == 1 and fake.set_calls == [1]
    fake.advance(2.0, own_cores=1.0, other_cores=0.0)  # it stopped
    fake.advance(0.0, own_cores=0.0, other_cores=0.0)
    assert governor.poll() == 1
    fake.advance(2.0, own_cores=1.0, other_cores=0.0)
    assert governor.poll() == 2 and fake.set_calls == [1, 2]
    assert governor.summary() == {"adaptive": True, "max_threads": 2, "changes": 2, "fewest_threads": 1,
                                  "active": True}


def test_a_burst_of_one_interval_changes_nothing():
    fake = FakeMachine()
    governor = fake.governor()
    for others in (0.0, 0.9, 0.0, 0.8, 0.1):  # a shell command now and then
        fake.advance(2.0, own_cores=2.0 - others, other_cores=others)
        assert governor.poll() == 2
    assert fake.set_calls == [] and governor.changes == 0


def test_governor_does_nothing_without_proc_stat(tmp_path):
    assert threads.machine_busy_seconds(tmp_path / "no_such_file") is None
    calls = []
    governor = threads.ThreadGovernor(2, interval=0.0, machine=lambda: None, set_threads=calls.append, cores=2)
    assert not governor.active
    assert governor.poll() == 2 and calls == []


def test_machine_busy_seconds_reads_the_cpu_line(tmp_path, monkeypatch):
    stat = tmp_path / "stat"
    # user nice system idle iowait irq softirq steal guest guest_nice (ticks)
    stat.write_text("cpu  400 10 90 1000 50 5 5 70 0 0\ncpu0 200 5 45 500 25 2 3 35 0 0\n")
    monkeypatch.setattr(threads.os, "sysconf", lambda name: 100)
    # idle, iowait and steal (70: the host's other guests) are not this machine's processes
    assert threads.machine_busy_seconds(stat) == pytest.approx((400 + 10 + 90 + 5 + 5) / 100)
