"""``wcmps run`` never loses or mixes output: the input scene survives any --out, an earlier run is
replaced only with --overwrite and only by a complete run, other files are never touched, and a
second writer into the same folder is refused."""

import json
import os

import pytest

from wcmps import cli
from wcmps.output import OutputFolder
from wcmps.vtk_io import read_pvd

SCENE = """
[scene]
name = "tank"
[geometry]
width = 0.05
height = 0.05
[[block]]
x = [0.0, 0.05]
y = [0.0, 0.03]
[material]
density = 1000.0
rheology = "newtonian"
viscosity = 0.01
[numerics]
l0 = 0.005
end_time = 0.004
output_interval = 0.002
"""


def run(*arguments):
    return cli.main(["run", *map(str, arguments), "--quiet", "--threads", "1"])


def error_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("wcmps: error: ")
    return lines[0]


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(SCENE)
    return path


def test_out_dot_in_the_scene_folder_keeps_the_scene(scene_file, monkeypatch, capsys):
    monkeypatch.chdir(scene_file.parent)
    assert run("scene.toml", "--out", ".") == 2
    assert "not a wcmps run (scene.toml)" in error_line(capsys)
    assert scene_file.read_text() == SCENE
    assert sorted(os.listdir(scene_file.parent)) == ["scene.toml"]


def test_rerunning_the_scene_of_a_run_into_that_run_keeps_the_scene(scene_file, tmp_path, capsys):
    base = tmp_path / "base"
    assert run(scene_file, "--out", base) == 0
    copied = base / "scene.toml"
    assert copied.read_text() == SCENE
    assert run(copied, "--out", base) == 2
    assert "pass --overwrite" in error_line(capsys)
    assert run(copied, "--out", base, "--overwrite") == 0
    assert copied.read_text() == SCENE
    assert json.loads((base / "run.json").read_text())["status"] == "complete"


def test_overwrite_replaces_the_whole_earlier_run(scene_file, tmp_path):
    out = tmp_path / "out"
    assert run(scene_file, "--out", out) == 0
    (out / "observables").mkdir()  # what a campaign adds: describes the earlier run only
    before = json.loads((out / "run.json").read_text())
    assert run(scene_file, "--out", out, "--overwrite", "--end-time", "0.002") == 0
    after = json.loads((out / "run.json").read_text())
    assert before["end_time_s"] == 0.004 and after["end_time_s"] == 0.002
    assert not (out / "observables").exists()
    assert [t for t, _ in read_pvd(out / "vtk" / "particles.pvd")] == [0.0, 0.002]
    assert not (tmp_path / "out.partial").exists()


def test_foreign_files_are_never_replaced(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert run(scene_file, "--out", out) == 0
    (out / "notes.txt").write_text("mine")
    assert run(scene_file, "--out", out, "--overwrite") == 2
    assert "(notes.txt)" in error_line(capsys)
    assert (out / "notes.txt").read_text() == "mine"


def test_a_failed_run_does_not_replace_a_complete_one(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert run(scene_file, "--out", out) == 0
    complete = (out / "run.json").read_text()
    # a wall-time limit of 1 us stops the new run after its first step, as a failure
    assert run(scene_file, "--out", out, "--overwrite", "--wall-time-limit", "1e-6") == 3
    assert (out / "run.json").read_text() == complete
    kept = json.loads((tmp_path / "out.partial" / "run.json").read_text())
    assert kept["status"] == "failed" and "wall-time limit" in kept["message"]
    assert f"output so far is in {tmp_path / 'out.partial'}" in capsys.readouterr().err


def test_a_second_writer_is_refused(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    first = OutputFolder(out, "run")
    first.open()  # holds the lock as a running `wcmps run` does
    try:
        assert run(scene_file, "--out", out) == 2
        assert f"being written by another wcmps process (pid {os.getpid()})" in error_line(capsys)
        assert run(scene_file, "--out", out, "--overwrite") == 2
        assert "another wcmps process" in error_line(capsys)
    finally:
        first.release()
    assert not (out / "run.json").exists()
    assert run(scene_file, "--out", out, "--overwrite") == 0  # the lock went with its holder


def test_an_unfinished_run_is_resumed_or_overwritten_not_mixed(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    (tmp_path / "out.partial").mkdir()
    (tmp_path / "out.partial" / "discharge.csv").write_text("left by a killed run\n")
    assert run(scene_file, "--out", out) == 2
    assert "holds an unfinished run: continue it with --resume" in error_line(capsys)
    assert run(scene_file, "--out", out, "--overwrite") == 0
    assert "killed" not in (out / "discharge.csv").read_text()
