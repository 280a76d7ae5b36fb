"""Real LIGGGHTS runs of small scenes: the generated input must run and give physics.

Each test takes a few seconds on two cores (the packing one about 15 s).
"""

import json

import meshio
import numpy as np
import pytest

from dem_scenes import tiny_silo
from dem_reference import liggghts_input
from dem_reference.coarse_grain import read_field_series
from dem_reference.dem_setup import hertz_static_overlap
from dem_reference.discharge import read_discharge_csv
from dem_reference.dumps import dump_files, read_dump
from dem_reference.liggghts_log import read_logs
from dem_reference.pipeline import partial_folder, reduce_to_reference, run_reference
from dem_reference.runner import LiggghtsError, build_command, run_liggghts
from wcmps.vtk_io import read_pvd


@pytest.mark.liggghts
def test_tiny_silo_runs_end_to_end_on_two_ranks(tmp_path):
    setup = tiny_silo(ranks=2)
    out = tmp_path / "tiny"
    metadata = run_reference(setup, out, progress=None)
    assert not partial_folder(out).exists()
    assert metadata["liggghts_version"].startswith("LIGGGHTS (Version LIGGGHTS-PUBLIC")
    assert json.loads((out / "run_metadata.json").read_text())["ranks"] == [2]
    inserted = metadata["particle_count_inserted"]
    assert 0.9 * setup.particle_count <= inserted <= setup.particle_count
    assert metadata["settling"]["ke_per_particle"] < setup.settle_ke_threshold

    # particle VTK: solver convention (x across, y up, z depth), discharge times
    entries = read_pvd(out / "particles" / "particles.pvd")
    assert [time for time, _ in entries] == pytest.approx([0.0, 0.05, 0.1])
    settled = meshio.read(entries[0][1])
    assert set(settled.point_data) >= {"velocity", "id", "radius", "mass"}
    assert settled.point_data["velocity"].shape == (inserted, 3)
    radius = setup.grain_radius
    slack = 0.05 * radius  # overlaps with walls are far below 5 % of a radius
    x, y, z = settled.points.T
    assert x.min() > radius - slack and x.max() < setup.width - radius + slack
    assert z.min() > radius - slack and z.max() < setup.depth - radius + slack
    assert y.min() > radius - slack and y.max() < 1.3 * setup.fill_height  # y is vertical
    # the same grains as the dump, with the axes swapped
    frame = read_dump(dump_files(out / "liggghts" / "dumps")[0][1])[0]
    order = np.argsort(settled.point_data["id"])
    assert settled.points[order, 1] == pytest.approx(frame.columns["z"], abs=1e-12)
    flowing = meshio.read(entries[1][1])
    above_slot = (np.abs(flowing.points[:, 0] - setup.orifice_center) < 0.004) \
        & (flowing.points[:, 1] < 0.0)
    assert above_slot.sum() > 5
    assert (flowing.point_data["velocity"][above_slot, 1] < 0).all()  # falling = negative y

    # discharged mass: > 0 and = removed grains x grain mass
    record = read_discharge_csv(out / "discharge.csv")
    removed = inserted - metadata["particle_count_end"]
    assert removed > 0
    assert record.discharged_mass[-1] == pytest.approx(removed * setup.particle_mass, rel=1e-8)
    assert record.mass_in_silo[0] == pytest.approx(inserted * setup.particle_mass, rel=1e-8)
    assert np.all(np.diff(record.discharged_mass) >= 0)
    assert metadata["steady_discharge"]["rate_kg_s"] > 0

    # coarse-grained fields conserve the mass of the settled fill
    fields = read_field_series(out / "fields" / "fields.pvd")
    assert [item.time for item in fields] == pytest.approx([0.0, 0.05, 0.1])
    assert fields[0].total_mass == pytest.approx(inserted * setup.particle_mass, rel=1e-5)
    assert fields[0].grid.x_low == 0.0
    assert fields[0].grid.x_low + fields[0].grid.nx * fields[0].grid.spacing == \
        pytest.approx(setup.width)

    # the small stored reference
    reference = reduce_to_reference(out, tmp_path / "reference", times=[0.0, 0.1])
    kept = read_field_series(reference / "fields" / "fields.pvd")
    assert [item.time for item in kept] == pytest.approx([0.0, 0.1])
    assert kept[1].bulk_density == pytest.approx(fields[2].bulk_density)
    for name in ("discharge.csv", "run_metadata.json", "dem_setup.json", "README.md",
                 "liggghts/in.silo", "liggghts/bed_open.stl"):
        assert (reference / name).is_file()
    assert "--resume" in (reference / "README.md").read_text()
    with pytest.raises(ValueError, match="no field output at t = 0.07"):
        reduce_to_reference(out, tmp_path / "reference2", times=[0.07])


@pytest.mark.liggghts
def test_a_sphere_dropped_on_the_bed_rests_at_its_radius_less_the_hertz_overlap(tmp_path):
    setup = tiny_silo()
    liggghts_input.write_run_directory(setup, tmp_path)
    steps = setup.steps_for(0.2)
    region = ((0.002, 0.006), (0.003, 0.007), (0.003, 0.007))  # over the bed, left of the slot
    commands = (
        liggghts_input.domain_commands(setup) + liggghts_input.neighbour_commands(setup)
        + liggghts_input.material_commands(setup) + liggghts_input.side_wall_commands(setup)
        + liggghts_input.bed_commands(setup, "bed_closed.stl", "bed_closed")
        + liggghts_input.counting_commands()
        + liggghts_input.insertion_commands(setup, count=1, region=region)
        + liggghts_input.integration_commands(setup) + liggghts_input.thermo_commands(setup)
        + [f"dump rest all custom {steps} dumps/drop_*.txt "
           + " ".join(liggghts_input.DUMP_COLUMNS),
           'dump_modify rest format "%d %d %.12g %.12g %.12g %.12g %.12g %.7g %.7g %.7g"',
           f"run {steps}"])
    (tmp_path / "in.drop").write_text("\n".join(commands) + "\n")
    run_liggghts(tmp_path, "in.drop", ranks=1, log_name="log.drop", progress=None)
    frame = read_dump(dump_files(tmp_path / "dumps")[-1][1])[-1]
    height = frame.columns["z"][0]
    radius = setup.grain_radius
    overlap = hertz_static_overlap(setup.particle_mass, radius, setup.youngs_modulus,
                                   setup.poisson_ratio)
    assert 0.5e-6 < overlap < 1e-6  # ~0.07 % of the radius with E = 5 MPa
    # At rest on the bed the Hertz force balances the weight, so the centre sits at R - delta.
    # After 0.2 s (~1,000 contact durations at restitution 0.5) the bounce has died out; the
    # brief's test: the rest height is the radius to within a few overlaps ...
    assert abs(height - radius) < 3.0 * overlap
    assert height < radius
    # ... and sharper: the overlap is delta itself (dump written with 12 digits, ~1e-15 m)
    assert radius - height == pytest.approx(overlap, rel=1e-3)
    assert abs(frame.columns["vz"][0]) < 1e-6


@pytest.mark.liggghts
def test_a_settled_packing_is_in_the_random_packing_range(tmp_path):
    # a 15 x 15 x 15 diameter box, ~3,900 grains, orifice narrower than a grain (stays shut)
    setup = tiny_silo(width=0.03, depth=0.03, fill_height=0.03, orifice_width=0.001,
                      wall_height=0.04, end_time=0.001, output_interval=0.001,
                      settle_max_time=0.4)
    metadata = run_reference(setup, tmp_path / "packing", progress=None, particle_vtk=False)
    settled = metadata["settled"]
    # measured on grain centres in a box 3 diameters from walls, bed and surface (no wall
    # layering) holding ~900 grains. Poured frictional monodisperse spheres (mu = 0.37)
    # pack between random loose (~0.55) and random close (~0.64) packing.
    assert settled["packing_grains"] > 500
    assert 0.55 <= settled["packing_fraction"] <= 0.64
    assert settled["bulk_density_kg_m3"] == pytest.approx(
        settled["packing_fraction"] * setup.particle_density)
    # the fill height the particle count was chosen for, within 10 %
    assert settled["fill_height_m"] == pytest.approx(setup.fill_height, rel=0.1)
    assert metadata["settling"]["time"] < setup.settle_max_time


@pytest.mark.liggghts
def test_a_liggghts_error_is_one_line_with_the_failing_command(tmp_path):
    (tmp_path / "in.bad").write_text("atom_style granular\nunits si\nfrobnicate 3\n")
    with pytest.raises(LiggghtsError) as caught:
        run_liggghts(tmp_path, "in.bad", progress=None)
    message = str(caught.value)
    assert "\n" not in message
    assert "ERROR" in message and "frobnicate 3" in message
    assert "log.liggghts" in message


@pytest.mark.liggghts
def test_a_failed_run_leaves_no_output_that_looks_complete(tmp_path):
    out = tmp_path / "cut"
    with pytest.raises(LiggghtsError, match="wall-time limit"):
        run_reference(tiny_silo(), out, progress=None, wall_time_limit=0.5)
    assert not out.exists()
    assert not (partial_folder(out) / "run_metadata.json").exists()
    runs = json.loads((partial_folder(out) / "liggghts_runs.json").read_text())
    assert "wall-time limit" in runs[-1]["failed"]
    with pytest.raises(FileExistsError, match="resume"):
        run_reference(tiny_silo(), out, progress=None)


@pytest.mark.liggghts
@pytest.mark.parametrize("keep, script", [
    (liggghts_input.SETTLED_RESTART, "in.resume"),          # died early in the discharge
    (liggghts_input.SETTLE_RESTARTS[0], "in.resume_settle"),  # died while settling
])
def test_a_run_resumes_from_its_newest_restart(tmp_path, keep, script):
    setup = tiny_silo(end_time=0.05)
    out = tmp_path / "resumed"
    first = run_reference(setup, out, progress=None, particle_vtk=False)
    # pretend the run died just after writing `keep`: drop later restarts and the results
    out.rename(partial_folder(out))
    run_dir = partial_folder(out) / "liggghts"
    later = [liggghts_input.SETTLED_RESTART, *liggghts_input.PERIODIC_RESTARTS,
             liggghts_input.SETTLE_RESTARTS[1]]
    for name in later:
        if name != keep:
            (run_dir / name).unlink(missing_ok=True)
    assert (run_dir / keep).exists()
    (partial_folder(out) / "run_metadata.json").unlink()
    second = run_reference(setup, out, progress=None, particle_vtk=False, resume=True)
    assert [run["script"] for run in second["runs"]] == ["in.silo", script]
    assert second["runs"][1]["restart_file"] == keep
    assert read_logs([out / "liggghts" / "log.resume.1.liggghts"]).done is not None
    # the same grains start the discharge; the outcome is close (contact history with the
    # walls is rebuilt on restart), not bitwise equal
    assert second["settled"]["particle_count"] == first["settled"]["particle_count"]
    removed_first = first["particle_count_inserted"] - first["particle_count_end"]
    removed_second = second["particle_count_inserted"] - second["particle_count_end"]
    assert removed_second == pytest.approx(removed_first, rel=0.3, abs=5)
    assert second["settling"]["ke_per_particle"] < setup.settle_ke_threshold


def test_a_missing_binary_says_how_to_install_it(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(LiggghtsError) as caught:
        build_command("in.silo", 1, "log.liggghts")
    message = str(caught.value)
    assert "\n" not in message
    assert "'liggghts' was not found" in message and "apt-get install" in message
