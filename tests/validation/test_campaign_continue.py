"""A campaign stops promptly on SIGINT (queued cases cancelled, the running one interrupted with a
checkpoint, no report) and a rerun continues it: the interrupted case is resumed, finished ones
are reused, --rerun runs them again. A scheduler that never answers, or answers in another
protocol, is one line within the timeout and leaves the older report as it was."""

import csv
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from validation import campaign
from wcmps import cli
from wcmps import scene as scene_module

ROOT = Path(__file__).resolve().parents[2]


def arguments(scene, reference, out, *extra, values=("0.2", "0.4")):
    return ["campaign", "--study", "cfl", "--values", *values, "--scene", str(scene), "--reference",
            str(reference), "--out", str(out), "--end-time", "0.05", "--workers", "1", "--threads", "1",
            "--quiet", *extra]


def cases_table(out):
    with open(out / "report" / "cases.csv", newline="") as stream:
        return {row["case"]: row for row in csv.DictReader(stream)}


def test_an_interrupted_campaign_continues_where_it_stopped(tiny_scene, self_reference, tmp_path, capsys):
    out = tmp_path / "campaign"
    environment = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    process = subprocess.Popen([sys.executable, "-m", "wcmps.cli", *arguments(tiny_scene, self_reference, out)],
                               env=environment, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = out / "cases" / "cfl_0.2.partial" / "vtk" / "particles.pvd"  # its time loop has started
    deadline = time.monotonic() + 120
    while not first.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    signalled = time.monotonic()
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert time.monotonic() - signalled < 30  # promptly: the 0.05 s case would not have finished
    assert process.returncode == 130, stderr
    assert "cfl_0.2: interrupted" in stdout and "cfl_0.4: cancelled" in stdout
    assert "no report written" in stderr
    assert not (out / "report").exists() and not (out / "cases" / "cfl_0.4").exists()
    assert (out / "cases" / "cfl_0.2" / "checkpoint.pkl").is_file()

    assert cli.main(arguments(tiny_scene, self_reference, out)) == 0
    resumed = cases_table(out)
    assert {name: (row["status"], row["run"]) for name, row in resumed.items()} == {
        "cfl_0.2": ("complete", "resumed"), "cfl_0.4": ("complete", "new")}
    assert not (out / "cases" / "cfl_0.2" / "checkpoint.pkl").exists()

    assert cli.main(arguments(tiny_scene, self_reference, out)) == 0
    reused = cases_table(out)
    assert [row["run"] for row in reused.values()] == ["reused", "reused"]
    for name in resumed:  # the same runs, the same scores
        assert reused[name]["nrmse_surface_mean"] == resumed[name]["nrmse_surface_mean"]
        assert reused[name]["steps"] == resumed[name]["steps"]

    assert cli.main(arguments(tiny_scene, self_reference, out, "--rerun", values=("0.4",))) == 0
    assert {name: row["run"] for name, row in cases_table(out).items()} == {"cfl_0.4": "new"}


def test_a_finished_case_is_reused_only_for_the_same_scene_and_end_time(tiny_scene, tiny_run):
    scene = scene_module.load(tiny_scene)
    assert campaign.earlier_run(tiny_run, scene, 0.1) == "complete"
    assert campaign.earlier_run(tiny_run, scene, 0.05) is None
    assert campaign.earlier_run(tiny_run, scene.with_numerics(cfl=0.3), 0.1) is None


class Server:
    """A TCP server on a free port that accepts and then says nothing, or answers in HTTP."""

    def __init__(self, answer: bytes | None):
        self.socket = socket.create_server(("127.0.0.1", 0))
        self.port = self.socket.getsockname()[1]
        self.answer, self.connections = answer, []
        threading.Thread(target=self.serve, daemon=True).start()

    def serve(self):
        while True:
            try:
                connection, _ = self.socket.accept()
            except OSError:
                return
            self.connections.append(connection)
            if self.answer:
                connection.sendall(self.answer)

    def close(self):
        for connection in self.connections:
            connection.close()
        self.socket.close()


@pytest.mark.parametrize("answer, message", [
    (None, "did not answer within 1 s"),
    (b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello" * 20, "did not answer as a Dask scheduler"),
])
def test_a_scheduler_that_does_not_answer_is_one_line_and_keeps_the_report(tiny_scene, self_reference, tmp_path,
                                                                          capsys, monkeypatch, answer, message):
    monkeypatch.setattr(campaign, "SCHEDULER_TIMEOUT", 1.0)
    report = tmp_path / "report"
    report.mkdir()
    (report / "report.md").write_text("an older campaign's report\n")
    server = Server(answer)
    try:
        started = time.monotonic()
        code = cli.main(["campaign", "--scene", str(tiny_scene), "--reference", str(self_reference), "--out",
                         str(tmp_path), "--quiet", "--scheduler", f"tcp://127.0.0.1:{server.port}"])
        assert time.monotonic() - started < 20
    finally:
        server.close()
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("wcmps: error: ") and message in lines[0], lines
    assert (report / "report.md").read_text() == "an older campaign's report\n"
    assert sorted(os.listdir(tmp_path)) == ["report"]
