"""The coarse-grained ``.vti`` files through VTK's own XML writer and reader (pyvista).

The stored DEM references were written by an earlier hand-made VTK XML writer (base64, zlib
blocks, UInt64 headers); VTK's reader must give exactly the arrays that writer's decoder gave.
Their SHA-256 below were taken from that decoder's output before it was removed.
"""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from dem_reference.coarse_grain import Fields, read_field_series, read_fields, write_fields
from wcmps.vtk_io import read_pvd

CASE = Path(__file__).resolve().parents[2] / "validation" / "cases" / "silo"
# reference folder -> (ny, nx) of its grid, DEM cell depth (m)
REFERENCES = {"reference": ((163, 75), 0.04), "reference_depth20": ((166, 75), 0.02)}
OLD_DECODER_SHA256 = {
    "reference/fields/fields_00008.vti": {
        "solid_fraction": "1a5ef763d446af56cbfae1a6e93e85219dede017572240cdf13b1aafe5f9bf0e",
        "bulk_density": "79eadbbfb33018fce1dc62f09a37fe00adcab695c960a2009047fd7edaa0c2a4",
        "velocity": "fb54fc972aaca96421f59f2c7d42bc47a6f9b1ed9e8c0d6ebd17f6c8f0ec337e"},
    "reference_depth20/fields/fields_00005.vti": {
        "solid_fraction": "94518b2e89286a6c532f517c8b68dcd9b551068d55928946d9ccaae99d8921c3",
        "bulk_density": "f0647a39bf7ffef8708a6c53c59bf6eaf0108278f07c3dcfbf5b8a58414d11c0",
        "velocity": "cc11d5bc19c031d7c2a46a17a0ec7ab9e89ddb9de2b7e61b7db9fe5301dbc566"},
}


@pytest.mark.parametrize("name", sorted(OLD_DECODER_SHA256))
def test_vtk_reads_a_stored_file_bit_identically_to_the_old_decoder(name):
    import pyvista

    image = pyvista.read(CASE / name)
    for field, digest in OLD_DECODER_SHA256[name].items():
        values = np.asarray(image.point_data[field])
        assert values.dtype == np.float32
        assert hashlib.sha256(values.tobytes()).hexdigest() == digest, field


@pytest.mark.parametrize("folder", sorted(REFERENCES))
def test_a_stored_reference_reads_with_its_shape_fields_and_times(folder):
    (ny, nx), depth = REFERENCES[folder]
    pvd = CASE / folder / "fields" / "fields.pvd"
    series = read_field_series(pvd)
    times = [t for t, _ in read_pvd(pvd)]
    assert len(series) >= 11 and times[0] == 0.0
    for fields, time in zip(series, times):
        assert fields.time == pytest.approx(time, abs=1e-12)        # each file's TimeValue
        assert fields.depth == depth
        assert (fields.grid.nx, fields.grid.ny, fields.grid.spacing) == (nx, ny, pytest.approx(0.002))
        assert fields.bulk_density.shape == fields.solid_fraction.shape == (ny, nx)
        assert fields.velocity.shape == (ny, nx, 3)
        assert np.isfinite(fields.velocity).all()
        # the settled silo holds grains, and the air above the heap none
        assert fields.bulk_density.max() > 500.0 and (fields.bulk_density == 0).any()


def test_empty_cells_are_nan_in_a_new_file_and_read_as_before(tmp_path):
    """A stored file (0 velocity in empty cells) written anew marks empty cells NaN for
    ParaView, and reads back to the very same arrays as the stored file."""
    import pyvista

    stored = read_fields(CASE / "reference" / "fields" / "fields_00008.vti")
    write_fields(tmp_path / "new.vti", stored)
    image = pyvista.read(tmp_path / "new.vti")
    empty = np.asarray(image.point_data["bulk_density"]) == 0
    velocity = np.asarray(image.point_data["velocity"])
    assert 0 < empty.sum() < empty.size
    assert np.isnan(velocity[empty]).all() and np.isfinite(velocity[~empty]).all()
    again = read_fields(tmp_path / "new.vti")
    assert again.grid == stored.grid and again.time == stored.time and again.depth == stored.depth
    for name in ("solid_fraction", "bulk_density", "velocity"):
        assert getattr(again, name).tobytes() == getattr(stored, name).tobytes(), name


def test_a_new_file_is_zlib_compressed_vtk_xml_with_its_time(tmp_path):
    grid = read_fields(CASE / "reference" / "fields" / "fields_00000.vti").grid
    shape = (grid.ny, grid.nx)
    fields = Fields(time=0.35, grid=grid, depth=0.04, solid_fraction=np.full(shape, 0.6),
                    bulk_density=np.full(shape, 950.0), velocity=np.zeros(shape + (3,)))
    write_fields(tmp_path / "uniform.vti", fields)
    head = (tmp_path / "uniform.vti").read_bytes()[:400].decode("ascii", "replace")
    assert 'type="ImageData"' in head and 'compressor="vtkZLibDataCompressor"' in head
    # a uniform field compresses to a small fraction of its 5 x 4 bytes per point
    assert (tmp_path / "uniform.vti").stat().st_size < 5 * 4 * grid.nx * grid.ny / 10
    assert read_fields(tmp_path / "uniform.vti").time == 0.35
    assert not list(tmp_path.glob(".*"))                            # no temporary left
