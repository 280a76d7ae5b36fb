"""``wcmps run`` end to end: the VTK series reads back with its fields, run.json says what ran,
a blow-up stops with a message naming step, time and cause and keeps what was written, and bad
input is one line with nothing written."""

import json
import subprocess
import sys

import meshio
import numpy as np
import pytest

from wcmps import cli
from wcmps.simulate import run_scene
from wcmps.vtk_io import FIELDS, read_pvd
from tests.helpers import tank_scene

ORIFICE = """[geometry.orifice]
center = 0.05
width = 0.03
open_time = 0.02
"""


@pytest.fixture(scope="module")
def draining_run(tmp_path_factory):
    """A small tank whose orifice opens at 0.02 s, run to 0.1 s."""
    out = tmp_path_factory.mktemp("run")
    scene = tank_scene(width=0.1, height=0.12, depth=0.08, l0=0.005, viscosity=0.01, end_time=0.1,
                       output_interval=0.02, orifice=ORIFICE)
    return run_scene(scene, out, show_progress=False), out


def test_vtk_series_reads_back_with_all_fields(draining_run):
    result, out = draining_run
    entries = read_pvd(out / "vtk" / "particles.pvd")
    times = [t for t, _ in entries]
    assert times == pytest.approx([0.0, 0.02, 0.04, 0.06, 0.08, 0.1])
    for t, path in entries:
        mesh = meshio.read(path)
        assert set(FIELDS) <= set(mesh.point_data)
        assert mesh.points.shape[1] == 3 and np.all(mesh.points[:, 2] == 0)
        assert mesh.point_data["velocity"].shape == (mesh.points.shape[0], 3)
        assert np.unique(mesh.point_data["id"]).size == mesh.points.shape[0]
        assert set(np.unique(mesh.point_data["kind"])) <= {0, 1, 2}
    first, last = meshio.read(entries[0][1]), meshio.read(entries[-1][1])
    assert np.count_nonzero(last.point_data["kind"] == 0) < np.count_nonzero(first.point_data["kind"] == 0)


def test_each_snapshot_is_compressed_vtk_with_its_own_time(draining_run):
    """VTK's own reader opens every .vtu, finds the time of the .pvd entry in the file itself
    (field data TimeValue, what ParaView shows for a file opened alone) and the same fluid
    positions meshio reads; the files are zlib-compressed."""
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
    from vtkmodules.util.numpy_support import vtk_to_numpy

    _, out = draining_run
    for t, path in read_pvd(out / "vtk" / "particles.pvd"):
        assert 'compressor="vtkZLibDataCompressor"' in path.read_bytes()[:400].decode("latin-1")
        reader = vtkXMLUnstructuredGridReader()
        reader.SetFileName(str(path))
        reader.Update()
        grid = reader.GetOutput()
        assert vtk_to_numpy(grid.GetFieldData().GetArray("TimeValue"))[0] == pytest.approx(t, abs=1e-12)
        points = vtk_to_numpy(grid.GetPoints().GetData())
        np.testing.assert_array_equal(points, meshio.read(path).points)
        assert grid.GetNumberOfCells() == grid.GetNumberOfPoints()


def test_discharge_log_conserves_mass(draining_run):
    result, out = draining_run
    data = np.genfromtxt(out / "discharge.csv", delimiter=",", names=True)
    total = data["mass_inside_kg_per_m"] + data["discharged_mass_kg_per_m"]
    assert np.allclose(total, total[0], rtol=1e-12)
    assert data["discharged_mass_kg_per_m"][data["time_s"] <= 0.02].max() == 0.0  # closed until 0.02 s
    assert data["discharged_mass_kg_per_m"][-1] > 0.0
    assert result.metadata["removed_through_orifice"] > 0


def test_run_json_records_the_run(draining_run):
    result, out = draining_run
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "complete"
    assert meta["time_reached_s"] == pytest.approx(0.1)
    assert meta["steps"] == result.steps > 0
    assert sum(meta["dt_bound_counts"].values()) == meta["steps"]
    assert meta["neighbour_list_overruns"] == 0
    assert meta["particles"]["plug"] > 0
    # Mean Verlet-list length over the builds (the last list is dropped when particles leave):
    # the list radius re + skin = 3.4 l0 holds at most pi 3.4^2 - 1 ~ 35 lattice neighbours in the
    # bulk; walls (ghost rows included) keep it near that, the free surface lowers it.
    assert 15.0 < meta["mean_neighbours_in_list"] < 36.5
    # one radius: the operators walk the list itself
    assert meta["mean_neighbours_in_operator_list"] == meta["mean_neighbours_in_list"]
    for key in ("wcmps_version", "wall_seconds", "lattice", "numerics", "threads"):
        assert key in meta


def test_blow_up_stops_with_step_time_and_cause(tmp_path):
    # c0 = 0.3 m/s is far below 10 x the free-fall speed (~1.3 m/s): the column compresses
    # beyond max_compression and the run must stop, saying so, keeping its snapshots.
    scene = tank_scene(end_time=0.5, output_interval=0.05, extra_numerics="sound_speed = 0.3")
    result = run_scene(scene, tmp_path, show_progress=False)
    assert result.status == "failed"
    assert "at step" in result.message and "t = " in result.message and "max_compression" in result.message
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["status"] == "failed" and meta["message"] == result.message
    assert len(read_pvd(tmp_path / "vtk" / "particles.pvd")) >= 2  # t = 0 and the failed state


def test_cli_bad_scene_is_one_line_and_writes_nothing(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text("""
[scene]
name = "x"
[geometry]
width = 0.1
height = 0.1
[[block]]
x = [0.0, 0.1]
y = [0.0, 0.05]
[material]
density = 1000.0
rheology = "newtonian"
viscosity = 0.001
[numerics]
l0 = -0.005
end_time = 1.0
output_interval = 0.1
""")
    out = tmp_path / "out"
    code = cli.main(["run", str(scene), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "numerics.l0" in err[0] and "(0, inf)" in err[0]
    assert not out.exists()


def test_cli_missing_scene_file(tmp_path, capsys):
    code = cli.main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


def test_console_script_help_lists_scene_keys():
    text = subprocess.run([sys.executable, "-m", "wcmps.cli", "run", "--help"], capture_output=True,
                          text=True, check=True).stdout
    for key in ("l0:", "re_over_l0", "sound_speed", "[geometry.orifice]"):
        assert key in text


def test_explicit_run_that_cannot_finish_is_refused_up_front(tmp_path):
    # mu = 1e6 Pa s explicit: dt <= 0.5 rho0 lambda / (4 mu) ~ 6e-9 s, 1.7e8 steps for 1 s
    from wcmps.errors import SceneError
    scene = tank_scene(viscosity=1e6, end_time=1.0)
    out = tmp_path / "out"
    with pytest.raises(SceneError) as info:
        run_scene(scene, out, show_progress=False)
    message = str(info.value)
    assert "viscous bound" in message and "numerics.max_steps" in message and "implicit" in message
    assert not out.exists()


def test_wall_time_limit_stops_and_keeps_output(tmp_path):
    scene = tank_scene(end_time=5.0, output_interval=0.01)
    result = run_scene(scene, tmp_path, show_progress=False, wall_time_limit=0.5)
    assert result.status == "failed" and "wall-time limit" in result.message
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "failed"
    assert len(read_pvd(tmp_path / "vtk" / "particles.pvd")) >= 1


def test_cli_says_when_the_orifice_is_rounded(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text("""
[scene]
name = "rounded"
[geometry]
width = 0.05
height = 0.05
[geometry.orifice]
center = 0.025
width = 0.012
[[block]]
x = [0.0, 0.05]
y = [0.0, 0.02]
[material]
density = 1000.0
rheology = "newtonian"
viscosity = 0.01
[numerics]
l0 = 0.005
end_time = 0.002
output_interval = 0.002
""")
    # 10 columns of 5 mm centred on 25 mm: the centres strictly inside (19, 31) mm are 22.5 and 27.5
    assert cli.main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert "cut as 10 mm" in capsys.readouterr().err
