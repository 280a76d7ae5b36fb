"""Dump parsing on written text: column order, several frames, axes, malformed files."""

import numpy as np
import pytest

from dem_reference.dumps import (DumpFormatError, parse_dump_text, read_particle_vtu,
                                 snapshot_from_frame, snapshot_to_mesh, write_particle_series)

# two grains; columns deliberately not in the order the generated script writes them
FRAME_0 = """ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS ff ff ff
-0.004 0.034
-0.004 0.014
-0.024 0.05
ITEM: ATOMS vz x mass id vy z type radius y vx
-0.5 0.010 6.6e-06 7 0.25 0.020 1 0.001 0.004 0.125
0.0 0.011 6.7e-06 3 0.0 0.001 1 0.0011 0.005 0.0
"""
FRAME_1 = """ITEM: TIMESTEP
5200
ITEM: NUMBER OF ATOMS
1
ITEM: BOX BOUNDS ff ff ff
-0.004 0.034
-0.004 0.014
-0.024 0.05
ITEM: ATOMS id type x y z vx vy vz radius mass
7 1 0.0101 0.0041 0.0150 0.1 0.2 -0.6 0.001 6.6e-06
"""


def test_columns_are_found_by_name_whatever_their_order():
    frames = parse_dump_text(FRAME_0 + FRAME_1)
    assert [frame.timestep for frame in frames] == [0, 5200]
    first = frames[0]
    assert first.count == 2
    assert first.columns["id"].tolist() == [7, 3]
    assert first.columns["id"].dtype == np.int64
    assert first.columns["x"].tolist() == [0.010, 0.011]
    assert first.columns["vz"].tolist() == [-0.5, 0.0]
    assert first.box.tolist() == [[-0.004, 0.034], [-0.004, 0.014], [-0.024, 0.05]]
    assert frames[1].columns["vz"].tolist() == [-0.6]


def test_snapshot_uses_the_solver_convention():
    frame = parse_dump_text(FRAME_0)[0]
    snapshot = snapshot_from_frame(frame, time=0.0)
    # LIGGGHTS (x, y_depth, z_up) -> solver (x, y_up, z_depth)
    assert snapshot.position[0].tolist() == [0.010, 0.020, 0.004]
    assert snapshot.velocity[0].tolist() == [0.125, -0.5, 0.25]
    assert snapshot.radius.tolist() == [0.001, 0.0011]
    assert snapshot.mass.tolist() == [6.6e-06, 6.7e-06]


def test_scaled_coordinates_are_unscaled_with_the_box():
    text = FRAME_1.replace("id type x y z", "id type xs ys zs").replace(
        "0.0101 0.0041 0.0150", "0.5 0.25 0.0")
    snapshot = snapshot_from_frame(parse_dump_text(text)[0], time=0.0)
    assert snapshot.position[0] == pytest.approx([0.015, -0.024, 0.0005])


@pytest.mark.parametrize("text, words", [
    (FRAME_0.replace("ITEM: NUMBER OF ATOMS", "ITEM: ATOM COUNT"), "NUMBER OF ATOMS"),
    (FRAME_0.rsplit("\n", 2)[0], "1 of 2 atom rows"),
    (FRAME_0.replace("0.0 0.011 6.7e-06 3", "0.0 0.011 3"), "columns"),
])
def test_malformed_dumps_are_refused_with_the_place(text, words):
    with pytest.raises(DumpFormatError, match=words):
        parse_dump_text(text, source="bad.txt")


def test_missing_velocity_column_is_named():
    text = FRAME_1.replace(" vz radius", " radius").replace(" -0.6 0.001", " 0.001")
    with pytest.raises(DumpFormatError, match="'vz'"):
        snapshot_from_frame(parse_dump_text(text)[0], time=0.0)


def test_vtk_series_round_trips_with_discharge_times(tmp_path):
    dumps = tmp_path / "dumps"
    dumps.mkdir()
    (dumps / "particles_0000000000.txt").write_text(FRAME_0)
    (dumps / "particles_0000005200.txt").write_text(FRAME_1)
    pvd = write_particle_series(dumps, timestep=0.05 / 5200, out_folder=tmp_path / "vtk")
    text = pvd.read_text()
    assert 'timestep="0"' in text and 'timestep="0.05"' in text
    back = read_particle_vtu(tmp_path / "vtk" / "particles_00001.vtu")
    assert back.position.tolist() == [[0.0101, 0.0150, 0.0041]]
    assert back.velocity.tolist() == [[0.1, -0.6, 0.2]]
    assert back.id.tolist() == [7]


def test_an_empty_snapshot_is_a_valid_mesh():
    frame = parse_dump_text(FRAME_1.replace("NUMBER OF ATOMS\n1", "NUMBER OF ATOMS\n0")
                            .rsplit("\n", 2)[0] + "\n")[0]
    mesh = snapshot_to_mesh(snapshot_from_frame(frame, time=1.0))
    assert mesh.points.shape == (0, 3)
