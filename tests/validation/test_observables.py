"""Observables on inputs with known answers, through both paths: gridded fields (the DEM's) and
particle clouds coarse-grained onto the same grid (WC-MPS's); discharge and steady rate;
CSV/VTK round trips; one-line errors for unusable input."""

import csv
import json
import math
from dataclasses import replace

import meshio
import numpy as np
import pandas
import pytest
from scipy.special import erfc

from dem_reference.coarse_grain import Fields, Grid
from validation import ValidationError
from validation import observables as obs

WIDTH, SIGMA, SPACING, RHO = 0.15, 0.003, 0.002, 950.0
GRID = Grid.covering((0.0, WIDTH), (-0.02, 0.2), SPACING)


def tilted(x):
    """A surface rising 1 in 3.3 across the silo: 0.1 m at the axis."""
    return 0.1 + 0.3 * (x - 0.075)


def gridded(density, velocity_y, time=0.0):
    ny, nx = GRID.ny, GRID.nx
    velocity = np.zeros((ny, nx, 3))
    velocity[:, :, 1] = velocity_y
    return Fields(time=time, grid=GRID, depth=0.04, solid_fraction=density / 1583.0, bulk_density=density,
                  velocity=velocity)


def lattice_cloud(l0, top):
    """Particle centres of an l0 lattice over the silo width below the height function ``top``."""
    xs, ys = np.meshgrid((np.arange(round(WIDTH / l0)) + 0.5) * l0, (np.arange(round(0.2 / l0)) + 0.5) * l0)
    keep = ys < top(xs)
    return np.column_stack([xs[keep], ys[keep]])


# ------------------------------------------------------------------ free surface


def test_gridded_surface_of_a_smoothed_tilted_step():
    """A Gaussian-smoothed step has half its value exactly on the step, so h(x) = tilted(x).
    Linear interpolation of the erfc between 2 mm points errs by at most
    (h^2/8) max|f''| / |f'| ~ 0.04 mm for sigma = 3 mm."""
    x, y = np.meshgrid(GRID.x, GRID.y)
    density = RHO * 0.5 * erfc((y - tilted(x)) / (math.sqrt(2.0) * SIGMA))
    fields = gridded(density, 0.0)
    assert obs.settled_bulk_density(fields) == pytest.approx(RHO, rel=1e-6)
    surface = obs.free_surface(fields, 0.5 * RHO)
    assert np.abs(surface.height - tilted(surface.x)).max() < 0.05e-3
    np.testing.assert_array_equal(surface.x, GRID.x)


def test_surface_of_an_empty_column_is_the_bed_and_of_a_full_one_the_grid_top():
    density = np.full((GRID.ny, GRID.nx), RHO)
    density[:, :10] = 0.0                         # empty columns
    density[GRID.y < 0.05, 10:20] = RHO           # a layer (the rest of these columns is full)
    surface = obs.free_surface(gridded(density, 0.0), 0.5 * RHO, bed=0.0)
    assert np.all(surface.height[:10] == 0.0)
    assert np.all(surface.height[10:] == GRID.y[-1])


def test_surface_ignores_material_below_the_bed():
    """The falling jet below the orifice is not part of the fill."""
    density = np.where(GRID.y[:, None] < 0.0, RHO, 0.0) * np.ones((1, GRID.nx))
    surface = obs.free_surface(gridded(density, 0.0), 0.5 * RHO, bed=0.0)
    assert np.all(surface.height == 0.0)


def test_particle_surface_of_a_tilted_fill():
    """Particles (l0 = 1 mm) filling the silo below the tilted line, coarse-grained as WC-MPS
    particles are: the lattice staircase (steps of l0) is averaged over 6 columns by the 3 mm
    kernel, and a tilted half-plane smoothed by an isotropic kernel has its half level on the
    line, so h(x) = tilted(x) to well within l0/10, away from the walls (3 sigma), where the
    mirror image of the slope forms a kink the kernel rounds."""
    l0 = 0.001
    position = lattice_cloud(l0, tilted)
    fields = obs.particles_to_fields(position, np.zeros_like(position), RHO * l0 ** 2, RHO, GRID, SIGMA, 0.0)
    settled = obs.settled_bulk_density(fields)
    assert settled == pytest.approx(RHO, rel=1e-3)      # each particle carries rho0 l0^2 per metre
    surface = obs.free_surface(fields, 0.5 * settled)
    inner = (surface.x > 3 * SIGMA) & (surface.x < WIDTH - 3 * SIGMA)
    assert np.abs(surface.height - tilted(surface.x))[inner].max() < 0.1 * l0


def test_particle_surface_of_a_wcmps_snapshot_is_the_fill_top(tiny_run, self_reference):
    """The settled-fill snapshot (t = 0) of the tiny silo, filled to 0.12 m: the surface read
    through the particle path is the block top to within l0/20 = 0.3 mm (the lattice's rows,
    6 mm apart, leave a 0.7 % density ripple under a 3 mm kernel)."""
    reference = obs.load_reference(self_reference)
    run = obs.open_particle_run(tiny_run)
    fields = obs.particle_fields(run, [], reference.grid, reference.kernel_width)[0]
    surface = obs.free_surface(fields, 0.5 * obs.settled_bulk_density(fields))
    assert fields.time == 0.0
    assert np.abs(surface.height - 0.12).max() < 0.006 / 20


# ------------------------------------------------------------------ vertical velocity


def parabola(x, speed=0.3, half_width=0.1):
    return -speed * (1.0 - ((x - 0.075) / half_width) ** 2)


def test_gridded_velocity_profile_of_a_parabola_linear_in_height():
    """v_y = parabola(x) (1 + (y - z)/L): a linear profile in y has its band mean at the band's
    centre, exactly, since rho and rho v are linear between grid points; and z = 20 mm lies
    between grid points (y = 19 and 21 mm), so this also checks the band's ends."""
    x, y = np.meshgrid(GRID.x, GRID.y)
    for level in (0.02, 0.08):
        velocity = parabola(x) * (1.0 + (y - level) / 0.05)
        profile = obs.vertical_velocity_profile(gridded(np.full_like(x, RHO), velocity), level, 0.005)
        np.testing.assert_allclose(profile.vertical_velocity, parabola(GRID.x), rtol=1e-12, atol=1e-15)
        assert profile.level == level and profile.band == 0.005


def test_velocity_profile_is_mass_weighted():
    """Two layers meeting at 20 mm (between the grid points at 19 and 21 mm) in the band
    [15, 25] mm: the lower one at -1 m/s, the upper one three times denser at -3 m/s. Density
    and momentum ramp linearly from 19 to 21 mm, so the trapezoids give mass 4 + 4 + 12 = 20
    and momentum -4 - 10 - 36 = -50 (units rho mm): -2.5 m/s, where an unweighted mean of the
    velocity over the band is -2 m/s."""
    y = GRID.y[:, None] * np.ones((1, GRID.nx))
    upper = (y > 0.020) & (y < 0.030)
    lower = (y < 0.020) & (y > 0.010)
    density = np.where(upper, 3 * RHO, np.where(lower, RHO, 0.0))
    velocity = np.where(upper, -3.0, np.where(lower, -1.0, 0.0))
    profile = obs.vertical_velocity_profile(gridded(density, velocity), 0.02, 0.005)
    np.testing.assert_allclose(profile.vertical_velocity, -2.5, rtol=1e-12)


def test_velocity_profile_is_undefined_where_the_band_is_empty():
    density = np.full((GRID.ny, GRID.nx), RHO)
    density[:, :5] = 0.0
    profile = obs.vertical_velocity_profile(gridded(density, -1.0), 0.08, 0.005)
    assert np.all(np.isnan(profile.vertical_velocity[:5]))
    np.testing.assert_allclose(profile.vertical_velocity[5:], -1.0)


def test_particle_velocity_profile_of_a_parabola():
    """Particles (l0 = 1 mm) with v_y = parabola(x): coarse-graining convolves the profile with
    the kernel (a Gaussian of sigma, integrated over 2 mm cells), which adds
    (sigma^2 + h^2/12) / R^2 to a parabola's 1 - ((x - xc)/R)^2 (0.1 % of v here). The
    extracted profile is that smoothed parabola to 1e-4 of v, away from the walls (3 sigma)."""
    l0 = 0.001
    position = lattice_cloud(l0, lambda x: np.full_like(x, 0.15))
    velocity = np.column_stack([np.zeros(len(position)), parabola(position[:, 0])])
    fields = obs.particles_to_fields(position, velocity, RHO * l0 ** 2, RHO, GRID, SIGMA, 0.5)
    inner = (GRID.x > 3 * SIGMA) & (GRID.x < WIDTH - 3 * SIGMA)
    smoothing = (SIGMA ** 2 + SPACING ** 2 / 12) / 0.1 ** 2
    for level in (0.02, 0.08):
        profile = obs.vertical_velocity_profile(fields, level, 0.005)
        smoothed = parabola(GRID.x) + 0.3 * smoothing   # less downward: the kernel averages in the slower sides
        assert np.abs(profile.vertical_velocity - smoothed)[inner].max() < 1e-4 * 0.3
        # and the smoothing is really there: the raw parabola is off by ~0.1 % of v
        assert np.abs(profile.vertical_velocity - parabola(GRID.x))[inner].min() > 0.5 * smoothing * 0.3


def test_time_mean_velocity_profile_weighs_each_snapshot_by_its_mass():
    """Two snapshots, the second holding twice the mass in the band: the time mean is the
    band momentum over the band mass summed over both, (1 x 0.2 + 2 x 0.5) / 3 = 0.4 m/s down,
    not the plain mean 0.35; a column empty in both is NaN; a single snapshot gives its own
    instantaneous profile."""
    x, y = np.meshgrid(GRID.x, GRID.y)
    empty = np.abs(x - 0.01) < 0.002
    first = gridded(np.where(empty, 0.0, RHO), -0.2, 0.4)
    second = gridded(np.where(empty, 0.0, 2.0 * RHO), -0.5, 0.5)
    mean = obs.mean_velocity_profile([first, second], level=0.08, band=0.005)
    assert (mean.start, mean.end, mean.snapshots) == (0.4, 0.5, 2)
    filled = ~np.isnan(mean.vertical_velocity)
    np.testing.assert_allclose(mean.vertical_velocity[filled], -0.4, rtol=1e-12)
    assert np.isnan(mean.vertical_velocity[np.abs(GRID.x - 0.01) < 0.002]).all()
    single = obs.mean_velocity_profile([second], level=0.08, band=0.005)
    np.testing.assert_array_equal(single.vertical_velocity,
                                  obs.vertical_velocity_profile(second, 0.08, 0.005).vertical_velocity)


def test_velocity_band_outside_the_grid_is_refused():
    with pytest.raises(ValidationError, match="outside"):
        obs.vertical_velocity_profile(gridded(np.full((GRID.ny, GRID.nx), RHO), 0.0), 0.198, 0.005)


# ------------------------------------------------------------------ discharge


def discharge_with_rate(rate=12.0, mass0=40.0, end=1.0):
    """M(t) = M0 - rate t^2 / (2 t1) up to t1 = 0.1 s (the flow starting), then linear at
    ``rate``; sampled every 0.01 s."""
    t = np.round(np.arange(0.0, end + 1e-9, 0.01), 10)
    t1 = 0.1
    out = np.where(t < t1, rate * t ** 2 / (2 * t1), rate * (t - t1 / 2))
    return obs.Discharge(time=t, mass_inside=mass0 - out, discharged=out)


def test_steady_rate_is_the_slope_after_the_transient():
    discharge = discharge_with_rate()
    steady = obs.steady_rate(discharge, obs.steady_window(float(discharge.time[-1])))
    assert steady.rate == pytest.approx(12.0, rel=1e-9)
    assert steady.window == (0.2, 1.0) and steady.samples == 81
    assert steady.residual < 1e-9
    # the central-difference rate is the true one wherever M(t) is linear on both sides
    linear = discharge.time > 0.11
    np.testing.assert_allclose(discharge.rate[linear], 12.0, rtol=1e-9)


def test_rate_standard_error_of_a_steady_and_of_a_surging_discharge():
    """Batch means: a straight M(t) has no error; four spans of 0.2 s at 10, 12, 14 and 16 kg/s/m
    give batch slopes of exactly those, so s = std(10, 12, 14, 16) / sqrt(4) = 1.291."""
    steady = obs.steady_rate(discharge_with_rate(), (0.2, 1.0))
    assert steady.standard_error < 1e-9
    time = np.round(np.arange(0.0, 1.0 + 1e-9, 0.01), 10)
    rate = np.select([time <= 0.4, time <= 0.6, time <= 0.8], [10.0, 12.0, 14.0], 16.0)
    inside = 40.0 - np.concatenate([[0.0], np.cumsum(rate[1:] * 0.01)])
    surging = obs.steady_rate(obs.Discharge(time, inside, inside[0] - inside), (0.2, 1.0))
    assert surging.standard_error == pytest.approx(np.std([10.0, 12.0, 14.0, 16.0], ddof=1) / 2.0, rel=1e-9)


def test_rate_standard_error_is_the_scatter_of_the_rate_over_realisations():
    """1000 discharges whose rate has independent noise (sd 5 kg/s/m per 10 ms sample): the
    rms of the batch-means errors must be the standard deviation of the fitted rates over the
    realisations, within 10 % (the Monte Carlo scatter of either is ~2-3 %; measured -3.4 %)."""
    rng = np.random.default_rng(1)
    time = np.round(np.arange(0.0, 1.0 + 1e-9, 0.01), 10)
    rates, errors = [], []
    for _ in range(1000):
        rate = 20.0 + 5.0 * rng.standard_normal(time.size)
        inside = 40.0 - np.concatenate([[0.0], np.cumsum(rate[1:] * 0.01)])
        fit = obs.steady_rate(obs.Discharge(time, inside, inside[0] - inside), (0.2, 1.0))
        rates.append(fit.rate)
        errors.append(fit.standard_error)
    assert math.sqrt(np.mean(np.square(errors))) == pytest.approx(np.std(rates), rel=0.1)


def test_steady_window_of_a_short_run_is_its_second_half():
    assert obs.steady_window(0.3) == (0.15, 0.3)
    assert obs.steady_window(1.0) == (0.2, 1.0)
    assert obs.steady_window(1.0, start=0.3, end=0.8) == (0.3, 0.8)


def test_steady_rate_needs_samples():
    with pytest.raises(ValidationError, match="at least 3"):
        obs.steady_rate(discharge_with_rate(), (0.5, 0.51))


def test_dem_discharge_is_converted_to_per_metre(tmp_path):
    from dem_reference.discharge import DischargeRecord, write_discharge_csv

    reference = discharge_with_rate()
    write_discharge_csv(tmp_path / "discharge.csv", DischargeRecord(
        reference.time, reference.discharged * 0.04, reference.mass_inside * 0.04))
    read = obs.read_dem_discharge(tmp_path / "discharge.csv", 0.04)
    np.testing.assert_allclose(read.mass_inside, reference.mass_inside, rtol=1e-9)
    np.testing.assert_allclose(read.discharged, reference.discharged, rtol=1e-9, atol=1e-12)


def columns_as_written(path):
    """A CSV's columns as Python's float() reads each cell: what a reader must return bit for bit."""
    with open(path, newline="") as stream:
        rows = list(csv.DictReader(stream))
    return {name: np.array([float(row[name]) for row in rows]) for name in rows[0]}


def test_the_stored_dem_discharges_read_bit_for_bit_as_written():
    """Every stored reference's discharge.csv: the reader returns exactly the numbers in the file
    (a per-metre depth of 1 m divides by one, and the times increase, so nothing is dropped)."""
    from validation.campaign import CASE_DIR

    paths = sorted(CASE_DIR.glob("reference*/discharge.csv"))
    assert len(paths) >= 2  # reference and reference_depth20 ship with the code
    for path in paths:
        written = columns_as_written(path)
        assert np.all(np.diff(written["time_s"]) > 0.0)
        read = obs.read_dem_discharge(path, 1.0)
        assert np.array_equal(read.time, written["time_s"]), path
        assert np.array_equal(read.mass_inside, written["mass_in_silo_kg"]), path
        assert np.array_equal(read.discharged, written["discharged_mass_kg"]), path


def test_a_discharge_csv_lacking_a_column_or_rows_is_one_clear_line(tmp_path):
    names = "time_s,mass_inside_kg_per_m,discharged_mass_kg_per_m"
    (tmp_path / "no_column.csv").write_text("time_s,mass_inside_kg_per_m\n0,1\n")
    (tmp_path / "no_rows.csv").write_text(names + "\n")
    (tmp_path / "blank.csv").write_text("")
    needs = "(needs time_s, mass_inside_kg_per_m, discharged_mass_kg_per_m)"
    for name, column in (("no_column", "discharged_mass_kg_per_m"), ("no_rows", "time_s"), ("blank", "time_s")):
        with pytest.raises(ValidationError) as error:
            obs.read_particle_discharge(tmp_path / f"{name}.csv")
        assert str(error.value) == f"{tmp_path / name}.csv has no rows or no column {column!r} {needs}"
    with pytest.raises(ValidationError) as error:
        obs.read_particle_discharge(tmp_path / "absent.csv")
    assert str(error.value) == f"{tmp_path / 'absent.csv'} is missing"


# ------------------------------------------------------------------ orifice section


def jet(level_density=0.82, speed=0.5):
    """A fill whose bulk density is linear in height (RHO * (0.8 + 10 y), so level_density RHO
    at y = 2 mm) and whose grid columns with centres inside |x - 75 mm| < 19 mm (19 columns,
    38 mm: 57 to 93 mm) move down at ``speed`` m/s, the rest at rest."""
    x, y = np.meshgrid(GRID.x, GRID.y)
    density = RHO * (0.8 + 10.0 * y)
    velocity_y = np.where(np.abs(x - 0.075) < 0.019, -speed, 0.0)
    return gridded(density, velocity_y, 0.5)


def test_orifice_section_of_a_jet():
    """Known answer: the flux is density x speed x the moving columns' 38 mm; the density is
    the mean over the cells wholly inside the 40 mm orifice (the same 19 cells here), read at
    the level by linear interpolation (exact for a density linear in y); the outflow speed is
    flux / (density x 40 mm)."""
    section = obs.orifice_section(jet(), center=0.075, width=0.04, level=0.002)
    assert section.bulk_density == pytest.approx(0.82 * RHO, rel=1e-12)
    assert section.mass_flux == pytest.approx(0.82 * RHO * 0.5 * 0.038, rel=1e-12)
    assert section.outflow_speed == pytest.approx(0.5 * 0.038 / 0.04, rel=1e-12)
    assert section.span == pytest.approx((0.056, 0.094), abs=1e-12)
    assert section.mass_flux == pytest.approx(section.bulk_density * section.outflow_speed * 0.04, rel=1e-12)


def test_orifice_section_outside_the_grid_or_narrower_than_a_cell_is_one_line():
    with pytest.raises(ValidationError, match="lies outside the fields' grid"):
        obs.orifice_section(jet(), center=0.075, width=0.04, level=0.5)
    with pytest.raises(ValidationError, match="no grid cell lies wholly inside the orifice 75 \\+- 0.5 mm"):
        obs.orifice_section(jet(), center=0.075, width=0.001, level=0.002)


def test_the_stored_dem_reference_carries_its_discharge_rate_through_the_orifice_plane():
    """Mass conservation on the shipped reference: in a steady discharge the flux through any
    plane below the free surface is the rate at which the silo loses mass. The coarse-graining
    kernel smooths the jet sideways and vertically but keeps its integral, so the plane flux at
    0, 2, 6 and 10 mm above the bed must agree to 1 % (the material between the planes changes
    only as fast as the steady flow lets it), and its mean over the stored times in the
    steady window must equal the reference's fitted rate to 3 % (the snapshots scatter by
    about 3 % each, and about 9 are averaged: 3 standard errors)."""
    from validation.campaign import DEFAULT_REFERENCE

    reference = obs.load_reference(DEFAULT_REFERENCE)
    window = obs.steady_window(float(reference.discharge.time[-1]))
    rate = obs.steady_rate(reference.discharge, window).rate
    steady = [fields for fields in reference.fields if window[0] - 1e-9 <= fields.time <= window[1] + 1e-9]
    assert len(steady) >= 8
    center, width = reference.setup["orifice_center"], reference.setup["orifice_width"]
    fluxes = np.array([[obs.orifice_section(fields, center, width, level).mass_flux for fields in steady]
                       for level in (0.0, 0.002, 0.006, 0.010)])
    means = fluxes.mean(axis=1)
    assert np.ptp(means) < 0.01 * means.mean()
    assert means[1] == pytest.approx(rate, rel=0.03)





def small_observables():
    x, y = np.meshgrid(GRID.x, GRID.y)
    fields = [gridded(RHO * 0.5 * erfc((y - tilted(x) + 0.01 * t) / (math.sqrt(2) * SIGMA)), parabola(x), t)
              for t in (0.0, 0.4, 0.5)]
    plan = obs.Plan(surface_times=(0.4, 0.5), velocity_time=0.5)
    return obs.observe(fields, discharge_with_rate(), plan, "synthetic"), plan


def test_observables_round_trip_through_csv_and_vtk(tmp_path):
    observed, plan = small_observables()
    folder = obs.write_observables(tmp_path / "obs", observed, snapshots=True)
    surfaces = obs.read_surfaces(folder)
    assert [s.time for s in surfaces] == [0.4, 0.5]
    for written, read in zip(observed.surfaces, surfaces):
        np.testing.assert_allclose(read.height, written.height, rtol=1e-8)
        assert read.threshold == pytest.approx(0.5 * RHO, rel=1e-8)
    velocities = obs.read_velocities(folder)
    assert [(v.time, v.level) for v in velocities] == [(0.5, 0.02), (0.5, 0.08)]
    np.testing.assert_allclose(velocities[0].vertical_velocity, observed.velocities[0].vertical_velocity, rtol=1e-8)
    steady, settled = obs.read_steady(folder)
    assert steady.rate == pytest.approx(12.0, rel=1e-8) and settled == pytest.approx(RHO, rel=1e-8)
    np.testing.assert_allclose(obs.read_discharge(folder).mass_inside, observed.discharge.mass_inside, rtol=1e-8)
    # the profiles of a series come back in the order written, one per time (and level)
    np.testing.assert_allclose(surfaces[1].x, observed.surfaces[1].x, rtol=1e-8)
    surface_rows = pandas.read_csv(folder / "surface.csv")
    assert list(surface_rows.columns) == list(obs.SURFACE_COLUMNS) and len(surface_rows) == 2 * GRID.nx
    # the VTK polylines: n points, n - 1 segments, the same values
    line = meshio.read(folder / "surface_00001.vtu")
    assert line.cells[0].type == "line" and len(line.cells[0].data) == GRID.nx - 1
    np.testing.assert_allclose(line.points[:, 1], observed.surfaces[1].height, rtol=1e-12)
    np.testing.assert_allclose(line.point_data["height"], observed.surfaces[1].height, rtol=1e-12)
    velocity_line = meshio.read(folder / "vertical_velocity_z80mm.vtu")
    np.testing.assert_allclose(velocity_line.points[:, 1], 0.08)
    np.testing.assert_allclose(velocity_line.point_data["velocity"][:, 1], observed.velocities[1].vertical_velocity)
    # the discharge is a time series: CSV only, no (t, M) curve posing as geometry
    assert not (folder / "discharge.vtu").exists()
    assert len(pandas.read_csv(folder / "discharge.csv")) == observed.discharge.time.size
    from wcmps.vtk_io import read_pvd
    assert [t for t, _ in read_pvd(folder / "surface.pvd")] == [0.4, 0.5]


def test_orifice_sections_round_trip_through_csv(tmp_path):
    fields = [jet(speed=0.1 * k) for k in (1, 2, 3)]
    fields = [Fields(time=t, grid=f.grid, depth=f.depth, solid_fraction=f.solid_fraction, bulk_density=f.bulk_density,
                     velocity=f.velocity) for t, f in zip((0.0, 0.4, 0.5), fields)]
    plan = obs.Plan(surface_times=(0.4, 0.5), velocity_time=0.5, orifice=(0.075, 0.04))
    observed = obs.observe(fields, discharge_with_rate(), plan, "synthetic")
    assert [s.time for s in observed.orifice_sections] == [0.4, 0.5]
    assert observed.orifice_sections[1].outflow_speed == pytest.approx(0.3 * 0.038 / 0.04, rel=1e-12)
    folder = obs.write_observables(tmp_path / "obs", observed)
    for read, written in zip(obs.read_orifice_sections(folder), observed.orifice_sections, strict=True):
        assert read.time == written.time and read.span == pytest.approx(written.span, rel=1e-8)
        assert (read.level, read.bulk_density, read.outflow_speed, read.mass_flux) == pytest.approx(
            (written.level, written.bulk_density, written.outflow_speed, written.mass_flux), rel=1e-8)
    # a plan without an orifice writes no section, and reading one back gives none
    plain = obs.write_observables(tmp_path / "plain", obs.observe(fields, discharge_with_rate(),
                                                                  obs.Plan(surface_times=(0.4,), velocity_time=0.5),
                                                                  "synthetic"))
    assert not (plain / obs.ORIFICE_CSV).exists() and obs.read_orifice_sections(plain) == []


def test_orifice_profile_of_two_jets_is_their_mass_weighted_mean():
    """Known answer: two snapshots of the jet, one at 0.2 and one at 0.4 m/s down, at the same
    density: the mean density is that density, the mass-weighted mean speed 0.3 m/s in the
    moving columns and 0 elsewhere; the plane flux is their mean flux; the middle half is the
    cells wholly within 10 mm of the centre (9 columns of 2 mm: 66-84 mm)."""
    fields = [jet(speed=0.2), jet(speed=0.4)]
    fields = [Fields(time=t, grid=f.grid, depth=f.depth, solid_fraction=f.solid_fraction, bulk_density=f.bulk_density,
                     velocity=f.velocity) for t, f in zip((0.4, 0.5), fields)]
    profile = obs.orifice_profile(fields, center=0.075, width=0.04, level=0.002)
    assert (profile.start, profile.end, profile.snapshots) == (0.4, 0.5, 2)
    np.testing.assert_allclose(profile.bulk_density, 0.82 * RHO, rtol=1e-12)
    moving = np.abs(GRID.x - 0.075) < 0.019
    np.testing.assert_allclose(profile.vertical_velocity[moving], -0.3, rtol=1e-12)
    np.testing.assert_allclose(profile.vertical_velocity[~moving], 0.0, atol=1e-15)
    whole = np.ones(GRID.nx, dtype=bool)
    assert profile.flux(whole) == pytest.approx(0.82 * RHO * 0.3 * 0.038, rel=1e-12)
    central = profile.central_columns()
    assert central.sum() == 9 and GRID.x[central].min() == pytest.approx(0.067, abs=1e-9)
    assert profile.flux(central) == pytest.approx(0.82 * RHO * 0.3 * 0.018, rel=1e-12)
    with pytest.raises(ValidationError, match="the orifice profile at 500 mm lies outside the fields' grid"):
        obs.orifice_profile(fields, center=0.075, width=0.04, level=0.5)
    with pytest.raises(ValidationError, match="needs at least one snapshot"):
        obs.orifice_profile([], center=0.075, width=0.04, level=0.002)


def test_orifice_profile_round_trips_through_csv_and_needs_a_window(tmp_path):
    fields = [jet(speed=0.1 * k) for k in (1, 2, 3)]
    fields = [Fields(time=t, grid=f.grid, depth=f.depth, solid_fraction=f.solid_fraction, bulk_density=f.bulk_density,
                     velocity=f.velocity) for t, f in zip((0.0, 0.4, 0.5), fields)]
    plan = obs.Plan(surface_times=(0.4, 0.5), velocity_time=0.5, orifice=(0.075, 0.04), velocity_window_times=(0.4, 0.5))
    observed = obs.observe(fields, discharge_with_rate(), plan, "synthetic")
    written = observed.orifice_profile
    assert (written.start, written.end, written.snapshots) == (0.4, 0.5, 2)
    folder = obs.write_observables(tmp_path / "obs", observed)
    read = obs.read_orifice_profile(folder)
    assert (read.start, read.end, read.snapshots, read.level, read.center, read.width) == pytest.approx(
        (written.start, written.end, written.snapshots, written.level, written.center, written.width), rel=1e-8)
    np.testing.assert_allclose(read.bulk_density, written.bulk_density, rtol=1e-8)
    np.testing.assert_allclose(read.vertical_velocity, written.vertical_velocity, rtol=1e-8, atol=1e-15)
    # no window (or no orifice): no profile written, none read back
    bare = obs.observe(fields, discharge_with_rate(), obs.Plan(surface_times=(0.4, 0.5), velocity_time=0.5,
                                                               orifice=(0.075, 0.04)), "synthetic")
    assert bare.orifice_profile is None
    plain = obs.write_observables(tmp_path / "plain", bare)
    assert not (plain / obs.ORIFICE_PROFILE_CSV).exists() and obs.read_orifice_profile(plain) is None


# ------------------------------------------------------------------ wall-zone speed


def test_wall_zone_speed_of_a_funnel_a_plug_and_a_denser_side():
    """Known answers on the 2 mm grid (cell centres 1, 3, ... 149 mm): the columns wholly within
    15 mm of a side wall are the 7 with centres 1-13 mm and the 7 with 137-149 mm; those wholly
    inside the 40 mm orifice at 75 mm are the 19 with centres 57-93 mm, the jet's columns. The
    speed is mass-weighted: a left wall zone twice as dense as the right one weighs twice."""
    funnel = obs.wall_zone_speed(jet(speed=0.3), level=0.08, band=0.005, width=0.015, orifice=(0.075, 0.04))
    assert (funnel.wall_speed, funnel.channel_speed, funnel.ratio) == pytest.approx((0.0, -0.3, 0.0), abs=1e-12)
    x, y = np.meshgrid(GRID.x, GRID.y)
    plug = obs.wall_zone_speed(gridded(np.full_like(x, RHO), np.full_like(x, -0.1)), 0.08, 0.005, 0.015,
                               (0.075, 0.04))
    assert plug.ratio == pytest.approx(1.0, rel=1e-12) and plug.wall_speed == pytest.approx(-0.1, rel=1e-12)
    density = np.where(x < 0.075, 2.0 * RHO, RHO)
    sides = np.where(x < 0.075, -0.1, -0.2)
    sides[np.abs(x - 0.075) < 0.02] = -0.3
    uneven = obs.wall_zone_speed(gridded(density, sides), 0.08, 0.005, 0.015, (0.075, 0.04))
    assert uneven.wall_speed == pytest.approx(-(2 * 0.1 + 0.2) / 3, rel=1e-12)
    assert uneven.channel_speed == pytest.approx(-0.3, rel=1e-12)
    with pytest.raises(ValidationError, match="no grid column lies wholly within 1 mm of a side wall"):
        obs.wall_zone_speed(jet(), 0.08, 0.005, 0.001, (0.075, 0.04))


def test_stall_time_is_when_the_sides_stop_for_good():
    def series(ratios):
        return [obs.WallZoneSpeed(time=0.1 * (k + 1), level=0.08, band=0.005, width=0.015, wall_speed=-r,
                                  channel_speed=-1.0) for k, r in enumerate(ratios)]

    assert obs.stall_time(series([0.8, 0.2, 0.5, 0.2, 0.1]), 0.25) == pytest.approx(0.4)  # 0.2 at 0.2 s recovered
    assert math.isnan(obs.stall_time(series([0.8, 0.7, 0.9]), 0.25))
    assert obs.stall_time(series([0.8, 0.7, 0.1]), 0.25) == pytest.approx(0.3)  # a run that ends stalled


def test_wall_zone_speeds_round_trip_through_csv_and_need_an_orifice(tmp_path):
    fields = [Fields(time=t, grid=f.grid, depth=f.depth, solid_fraction=f.solid_fraction, bulk_density=f.bulk_density,
                     velocity=f.velocity) for t, f in zip((0.0, 0.1, 0.4, 0.5), [jet(speed=0.1 * k) for k in (1, 2, 3, 4)])]
    plan = obs.Plan(surface_times=(0.4, 0.5), velocity_time=0.5, orifice=(0.075, 0.04), wall_zone_times=(0.1, 0.5))
    assert plan.field_times == (0.1, 0.4, 0.5) and plan.times == (0.4, 0.5)
    observed = obs.observe(fields, discharge_with_rate(), plan, "synthetic")
    assert [w.time for w in observed.wall_zones] == [0.1, 0.5]
    assert observed.wall_zones[1].channel_speed == pytest.approx(-0.4, rel=1e-12)
    folder = obs.write_observables(tmp_path / "obs", observed)
    for read, written in zip(obs.read_wall_zones(folder), observed.wall_zones, strict=True):
        assert (read.time, read.level, read.band, read.width, read.wall_speed, read.channel_speed) == pytest.approx(
            (written.time, written.level, written.band, written.width, written.wall_speed, written.channel_speed),
            rel=1e-8, abs=1e-15)
    # without an orifice there is no channel to compare with: no series, no file
    plain = obs.observe(fields, discharge_with_rate(), replace(plan, orifice=None), "synthetic")
    assert plain.wall_zones == []
    assert obs.read_wall_zones(obs.write_observables(tmp_path / "plain", plain)) == []


def test_a_time_outside_the_series_is_one_clear_line():
    x, y = np.meshgrid(GRID.x, GRID.y)
    fields = [gridded(np.where(y < 0.1, RHO, 0.0), 0.0, t) for t in (0.0, 0.1)]
    with pytest.raises(ValidationError) as error:
        obs.observe(fields, discharge_with_rate(), obs.Plan(surface_times=(0.4,), velocity_time=0.1), "run X")
    assert str(error.value) == "run X has no snapshot at t = 0.4 s (its snapshots span 0 to 0.1 s)"


def test_a_wcmps_series_without_the_kind_field_is_refused(tiny_run, tmp_path):
    """A copy of a run whose snapshots lost the ``kind`` field."""
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(tiny_run, copy)
    for path in (copy / "vtk").glob("*.vtu"):
        mesh = meshio.read(path)
        del mesh.point_data["kind"]
        meshio.write(path, mesh)
    reference_grid = Grid.covering((0.0, WIDTH), (-0.02, 0.14), SPACING)
    with pytest.raises(ValidationError, match=r"has no point field 'kind' \(the observables need kind, velocity\)"):
        obs.observe_particle_run(copy, reference_grid, SIGMA, obs.Plan(surface_times=(0.05,), velocity_time=0.05))


def test_a_missing_or_incomplete_reference_is_refused(tmp_path, self_reference):
    with pytest.raises(ValidationError, match="does not exist"):
        obs.load_reference(tmp_path / "nowhere")
    (tmp_path / "partial").mkdir()
    (tmp_path / "partial" / "dem_setup.json").write_text(json.dumps({"depth": 0.04, "coarse_grain_width": 0.003}))
    with pytest.raises(ValidationError, match=r"incomplete: fields/fields.pvd is missing"):
        obs.load_reference(tmp_path / "partial")


def test_the_stored_dem_reference_reads_as_the_silo_it_models():
    """The shipped reference (validation/cases/silo/reference): its settled fill has the
    continuum's bulk density (the DEM grain density is matched to 950 kg/m^3 at the nominal
    packing; the measured packing differs by ~1 %, so 3 %), a free surface at the 0.29 m fill
    height within 1.5 grain diameters (the poured fill settles to 0.291 m, run_metadata.json,
    and its top is rough by a grain), and 0.15 m x 0.29 m x 950 kg/m^3 = 41.3 kg per metre of
    depth inside, within 3 %."""
    from validation.campaign import DEFAULT_REFERENCE

    # the reference is committed with the code: its absence must fail this test
    reference = obs.load_reference(DEFAULT_REFERENCE)
    assert [round(t, 6) for t in reference.times][:1] == [0.0] and reference.times[-1] >= 0.7
    settled = obs.settled_bulk_density(reference.fields[0])
    assert settled == pytest.approx(950.0, rel=0.03)
    surface = obs.free_surface(reference.fields[0], 0.5 * settled)
    assert np.abs(surface.height - 0.29).max() < 0.003
    assert reference.discharge.mass_inside[0] == pytest.approx(0.15 * 0.29 * 950.0, rel=0.03)
    assert reference.discharge.time[0] == 0.0
