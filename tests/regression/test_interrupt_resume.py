"""A stopped ``wcmps run`` can be continued: SIGINT leaves run.json with status "interrupted", the
time reached and a checkpoint; a run killed outright (kill -9) after a checkpoint resumes from it;
either way the resumed run ends in a final snapshot bit for bit equal to the uninterrupted run's
(one thread). A resume with another scene or code is refused with one line."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import meshio
import numba
import numpy as np
import pytest

from wcmps import checkpoint, cli
from wcmps import scene as scene_module
from wcmps.simulate import resume_run, run_scene
from wcmps.vtk_io import read_pvd

ROOT = Path(__file__).resolve().parents[2]

# A draining tank (orifice opens at 0.02 s: the particle count changes, the neighbour list is
# rebuilt, the discharge log grows): ~700 particles, ~1,400 steps, a few seconds on one thread.
SCENE = """
[scene]
name = "drain"
[geometry]
width = 0.1
height = 0.15
[geometry.orifice]
center = 0.05
width = 0.03
open_time = 0.02
[[block]]
x = [0.0, 0.1]
y = [0.0, 0.08]
[material]
density = 1000.0
rheology = "newtonian"
viscosity = 0.01
[numerics]
l0 = 0.005
end_time = 0.1
output_interval = 0.02
"""


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "drain.toml"
    path.write_text(SCENE)
    return path


@pytest.fixture
def one_thread():
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(threads)


@pytest.fixture(scope="module")
def uninterrupted(scene_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted") / "run"
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        result = run_scene(scene_module.load(scene_file), out, show_progress=False, checkpoint_interval=None)
    finally:
        numba.set_num_threads(threads)
    assert result.status == "complete"
    return out


def start(scene_file, out, *extra):
    """`wcmps run` in a child process on one thread, checkpointing every 0.2 s of wall time."""
    environment = {**os.environ, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "wcmps.cli", "run", str(scene_file), "--out", str(out),
                             "--quiet", "--threads", "1", "--checkpoint-interval", "0.2", *extra],
                            env=environment, stderr=subprocess.PIPE, text=True)


def wait_for(path: Path, process, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert process.poll() is None, f"the run ended before {path} appeared: {process.stderr.read()}"
        assert time.monotonic() < deadline, f"{path} did not appear"
        time.sleep(0.02)


def final_snapshot(folder: Path):
    return meshio.read(read_pvd(folder / "vtk" / "particles.pvd")[-1][1])


def assert_same_run(folder: Path, reference: Path):
    ours, theirs = final_snapshot(folder), final_snapshot(reference)
    np.testing.assert_array_equal(ours.points, theirs.points)
    assert set(ours.point_data) == set(theirs.point_data)
    for name, values in theirs.point_data.items():
        np.testing.assert_array_equal(ours.point_data[name], values, err_msg=name)
    assert [t for t, _ in read_pvd(folder / "vtk" / "particles.pvd")] == \
        [t for t, _ in read_pvd(reference / "vtk" / "particles.pvd")]
    assert (folder / "discharge.csv").read_text() == (reference / "discharge.csv").read_text()
    ours, theirs = json.loads((folder / "run.json").read_text()), json.loads((reference / "run.json").read_text())
    assert ours["status"] == "complete" and ours["steps"] == theirs["steps"]
    assert ours["removed_through_orifice"] == theirs["removed_through_orifice"] > 0


def test_kill_minus_nine_then_resume_is_the_uninterrupted_run(scene_file, uninterrupted, tmp_path, one_thread):
    out = tmp_path / "run"
    process = start(scene_file, out)
    wait_for(out.with_name("run.partial") / checkpoint.CHECKPOINT_FILE, process)
    time.sleep(0.3)  # a little past the first checkpoint: the killed run got further than it
    process.kill()
    process.wait()
    assert process.returncode == -signal.SIGKILL
    stopped = checkpoint.load(out.with_name("run.partial"))
    assert 0 < stopped["state"].time < 0.1
    result = resume_run(out, show_progress=False)
    assert result.status == "complete" and result.out_dir == out
    assert not (out / checkpoint.CHECKPOINT_FILE).exists() and not out.with_name("run.partial").exists()
    assert json.loads((out / "run.json").read_text())["resumed"][0]["resumed_at_time_s"] == stopped["state"].time
    assert_same_run(out, uninterrupted)


def test_sigint_writes_an_interrupted_run_json_and_resume_finishes_it(scene_file, uninterrupted, tmp_path,
                                                                      one_thread, capsys):
    out = tmp_path / "run"
    process = start(scene_file, out)
    wait_for(out.with_name("run.partial") / checkpoint.CHECKPOINT_FILE, process)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted by SIGINT" in stderr and f"wcmps run --resume {out}" in stderr
    meta = json.loads((out / "run.json").read_text())  # a new folder: the stopped run is moved in
    assert meta["status"] == "interrupted" and meta["checkpoint"] == checkpoint.CHECKPOINT_FILE
    assert 0 < meta["time_reached_s"] < 0.1
    assert f"t = {meta['time_reached_s']:.6g} s" in meta["message"]
    assert cli.main(["run", str(scene_file), "--resume", str(out), "--quiet", "--threads", "1"]) == 0
    assert_same_run(out, uninterrupted)


def test_resume_refuses_another_scene_or_code(scene_file, tmp_path, one_thread, capsys, monkeypatch):
    out = tmp_path / "run"
    process = start(scene_file, out)
    wait_for(out.with_name("run.partial") / checkpoint.CHECKPOINT_FILE, process)
    process.send_signal(signal.SIGTERM)
    process.communicate(timeout=60)
    assert process.returncode == 130
    assert json.loads((out / "run.json").read_text())["message"].startswith("interrupted by SIGTERM")
    saved = (out / checkpoint.CHECKPOINT_FILE).read_bytes()
    other = tmp_path / "other.toml"
    other.write_text(SCENE.replace("viscosity = 0.01", "viscosity = 0.02"))
    assert cli.main(["run", str(other), "--resume", str(out), "--quiet"]) == 2
    error = capsys.readouterr().err.strip()
    assert "\n" not in error and "differs from the scene" in error and "material.viscosity" in error
    monkeypatch.setattr(checkpoint, "code_version", lambda: "0.0.0+changed")
    assert cli.main(["run", "--resume", str(out), "--quiet"]) == 2
    error = capsys.readouterr().err.strip()
    assert "\n" not in error and "a resumed run would differ" in error
    assert (out / checkpoint.CHECKPOINT_FILE).read_bytes() == saved
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"


SETTLING = SCENE.replace("open_time = 0.02\n", "") + """
[settling]
min_time = 0.05
max_time = 0.1
kinetic_energy = 1e-9
"""


class InterruptAfter:
    """Stands in for checkpoint.Interrupts: SIGINT 'arrives' after ``steps`` steps (the driver
    asks once per step)."""

    def __init__(self, steps):
        self.steps, self.asked = steps, 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    @property
    def requested(self):
        self.asked += 1
        return "SIGINT" if self.asked >= self.steps else None


def test_a_run_interrupted_while_settling_resumes_identically(tmp_path, monkeypatch, one_thread):
    scene = scene_module.loads(SETTLING)
    reference = run_scene(scene, tmp_path / "reference", show_progress=False, checkpoint_interval=None)
    assert reference.status == "complete" and reference.metadata["settling"]["steps"] > 400
    monkeypatch.setattr(checkpoint, "Interrupts", lambda: InterruptAfter(300))
    stopped = run_scene(scene, tmp_path / "run", show_progress=False, checkpoint_interval=None)
    assert stopped.status == "interrupted" and stopped.steps == 300
    assert stopped.metadata["stage"] == "settling" and stopped.metadata["settling"] is None
    monkeypatch.undo()
    resumed = resume_run(tmp_path / "run", show_progress=False)
    assert resumed.metadata["settling"] == reference.metadata["settling"]
    assert_same_run(tmp_path / "run", tmp_path / "reference")
