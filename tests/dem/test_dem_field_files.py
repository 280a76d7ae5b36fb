"""The stored DEM references' ``.vti`` files, written by the hand-made VTK XML writer, read the
same through VTK's own reader (pyvista)."""

from pathlib import Path

import numpy as np
import pytest

from dem_reference.vtk_files import read_image_data

CASE = Path(__file__).resolve().parents[2] / "validation" / "cases" / "silo"
STORED = sorted(CASE.glob("reference*/fields/fields_*.vti"))


def test_there_are_stored_field_files():
    assert len(STORED) >= 14


@pytest.mark.parametrize("path", STORED, ids=lambda p: f"{p.parents[1].name}/{p.name}")
def test_vtk_reads_a_stored_file_bit_identically_to_the_old_decoder(path):
    import pyvista

    grid, point_data, field_data = read_image_data(path)
    image = pyvista.read(path)
    assert tuple(image.dimensions) == grid["shape"]
    assert tuple(image.origin) == grid["origin"] and tuple(image.spacing) == grid["spacing"]
    assert sorted(image.point_data.keys()) == sorted(point_data)
    for name, values in point_data.items():
        read = np.asarray(image.point_data[name])
        assert read.dtype == values.dtype and read.shape == values.shape
        assert read.tobytes() == values.tobytes(), name
    for name, value in field_data.items():
        assert float(image.field_data[name][0]) == value, name
