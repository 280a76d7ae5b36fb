"""The campaign report as a paper's supplement needs it: vector figures beside the PNGs, one
height range on every surface panel, WC-MPS and DEM apart by colour and line style, labelled
snapshot axes, tables that fit the window, no machine path, the code versions. On a one-case
campaign of the tiny silo against its own DEM-format reference (conftest.py)."""

import json
import re
import shutil

import matplotlib.colors
import pytest

import wcmps
from validation import campaign, report

from .conftest import END_TIME


@pytest.fixture(scope="module")
def one_case_report(tiny_scene, self_reference, tmp_path_factory):
    """(report folder, campaign OUT folder) of a one-case campaign."""
    out = tmp_path_factory.mktemp("report_campaign")
    cases = [campaign.Case("same", str(tiny_scene), (), END_TIME, "cfl = 0.2")]
    result = campaign.run_campaign(cases, self_reference, out, workers=1, threads=1, progress=False)
    return result.report_dir, out


def _cases(folder):
    return report.read_table(folder / "cases.csv")


def test_every_png_has_a_pdf_beside_it(one_case_report):
    folder, _ = one_case_report
    pngs = sorted(folder.glob("*.png"))
    assert {p.name for p in pngs} >= {"surfaces.png", "velocity.png", "discharge.png", "snapshots.png"}
    for png in pngs:
        pdf = png.with_suffix(".pdf")
        assert pdf.is_file() and pdf.read_bytes()[:5] == b"%PDF-", pdf.name
    assert "(vector: [surfaces.pdf](surfaces.pdf))" in (folder / "report.md").read_text()


def test_shared_limits_hold_every_curve_with_a_margin():
    import numpy as np

    low, high = report.shared_limits([np.array([0.0, 10.0]), np.array([5.0, np.nan, 30.0])])
    assert (low, high) == pytest.approx((-1.5, 31.5))
    assert report.shared_limits([np.array([np.nan])]) == (0.0, 1.0)


def test_the_surface_panels_share_one_height_range(one_case_report, tmp_path):
    folder, _ = one_case_report
    figure = report.plot_surfaces(folder, _cases(folder), tmp_path / "surfaces.png")
    panels = [axis for axis in figure.axes if axis.get_visible()]
    assert len(panels) >= 2
    limits = {axis.get_ylim() for axis in panels}
    assert len(limits) == 1
    (low, high), = limits
    for axis in panels:
        for line in axis.get_lines():
            assert low <= min(line.get_ydata()) and max(line.get_ydata()) <= high
    assert (tmp_path / "surfaces.pdf").is_file()


def test_wcmps_and_dem_differ_in_colour_and_line_style(one_case_report, tmp_path):
    folder, _ = one_case_report
    for plot in (report.plot_surfaces, report.plot_velocities, report.plot_discharge):
        figure = plot(folder, _cases(folder), tmp_path / "figure.png")
        axis = figure.axes[0]
        lines = {line.get_label(): line for line in axis.get_lines()}
        dem, wcmps_line = lines["DEM (LIGGGHTS)"], lines["WC-MPS cfl = 0.2"]
        assert dem.get_linestyle() == "--" and wcmps_line.get_linestyle() == "-"
        assert matplotlib.colors.to_hex(dem.get_color()) == "#000000"
        assert matplotlib.colors.to_hex(wcmps_line.get_color()) == matplotlib.colors.to_hex("tab:blue")
        legend = [text.get_text() for text in axis.get_legend().get_texts()]
        assert "DEM (LIGGGHTS)" in legend and "WC-MPS cfl = 0.2" in legend


def test_the_snapshot_panels_have_labelled_axes_and_readable_ticks(one_case_report, tmp_path):
    folder, _ = one_case_report
    primary = report._primary_case(_cases(folder))
    figure = report.plot_snapshots(folder, primary, tmp_path / "snapshots.png")
    panels = [axis for axis in figure.axes if axis.get_title()]         # the colour bar has no title
    assert len(panels) >= 2
    assert all(axis.get_xlabel() == "x (mm)" for axis in panels)
    assert panels[0].get_ylabel().startswith("z (mm)")
    for axis in panels:
        assert all(label.get_fontsize() >= 8 for label in axis.get_xticklabels())
    assert (tmp_path / "snapshots.pdf").is_file()


def test_the_html_tables_scroll_inside_the_page_instead_of_widening_it(one_case_report):
    folder, _ = one_case_report
    page = (folder / "report.html").read_text()
    style = re.search(r"<style>(.*?)</style>", page, re.S).group(1)
    table_rule = re.search(r"(?:^|\})table\{([^}]*)\}", style).group(1)
    for rule in ("display:block", "max-width:100%", "overflow-x:auto"):
        assert rule in table_rule
    assert re.search(r"body\{[^}]*max-width:1100px", style)             # under 1280 px with margins
    assert page.count("<table") == 4  # the run table, the metrics, the orifice section and the wall zones


def test_the_report_names_no_machine_path(one_case_report):
    folder, out = one_case_report
    for name in ("report.md", "report.html"):
        text = (folder / name).read_text()
        for forbidden in ("/work", "/tmp", "/home", "/root", str(out), str(report.REPOSITORY)):
            assert forbidden not in text, (name, forbidden)
        # no absolute path at all: a "/" starting a word (HTML's "</" and "data:image/png" are no such)
        assert not re.search(r"(?:^|[\s`'\"(>])/[\w.-]+/", text), name
    reference_name = json.loads((folder / "campaign.json").read_text())["reference"].rsplit("/", 1)[-1]
    assert f"Reference: `{reference_name} (a folder outside the repository)`" in (folder / "report.md").read_text()


def test_paths_are_given_relative_to_the_repository_or_the_campaign_folder(tmp_path):
    stored = campaign.DEFAULT_REFERENCE
    assert report.repository_path(stored) == "validation/cases/silo/reference"
    message = f"see {tmp_path}/cases/same/run.json and {report.REPOSITORY}/validation/cases/silo/scene.toml"
    assert report.without_machine_paths(message, tmp_path) == \
        "see OUT/cases/same/run.json and validation/cases/silo/scene.toml"


def test_the_report_gives_the_versions_of_wcmps_and_liggghts(one_case_report, tmp_path):
    folder, _ = one_case_report
    context = json.loads((folder / "campaign.json").read_text())
    assert context["wcmps_version"] == wcmps.__version__
    text = (folder / "report.md").read_text()
    # the tiny reference's run_metadata.json records no LIGGGHTS version
    assert f"Versions: wcmps {wcmps.__version__}; the reference's LIGGGHTS: not recorded." in text
    assert f"wcmps {wcmps.__version__}" in (folder / "report.html").read_text()
    # a reference that records one (as the stored references do) shows it
    copy = tmp_path / "report"
    shutil.copytree(folder, copy)
    version = json.loads((campaign.DEFAULT_REFERENCE / "run_metadata.json").read_text())["liggghts_version"]
    assert version.startswith("LIGGGHTS (Version")
    (copy / "campaign.json").write_text(json.dumps({**context, "liggghts_version": version}))
    report.render(copy)
    assert f"the reference's LIGGGHTS: {version}." in (copy / "report.md").read_text()


def _rgb(axis):
    """The RGB image drawn in a snapshot panel, (H, W, 3) uint8."""
    import numpy as np

    (image,) = axis.get_images()
    return np.asarray(image.get_array())[:, :, :3]


def test_the_snapshots_are_vtk_renders_of_the_particles_and_the_dem_field(one_case_report, tmp_path):
    import numpy as np

    folder, _ = one_case_report
    assert "as its particles (walls grey)" in (folder / "report.md").read_text()
    primary = report._primary_case(_cases(folder))
    figure = report.plot_snapshots(folder, primary, tmp_path / "snapshots.png")
    assert (tmp_path / "snapshots.png").stat().st_size > 10_000
    panels = [axis for axis in figure.axes if axis.get_title()]
    assert [axis.get_title().split(",")[0] for axis in panels[:2]] == ["WC-MPS", "DEM"]
    wcmps_panel, dem_panel = (_rgb(axis) for axis in panels[:2])
    # something was drawn: many colours, and pixels neither white (background) nor grey (walls)
    colours = np.unique(wcmps_panel.reshape(-1, 3), axis=0)
    assert len(colours) > 50
    spread = wcmps_panel.max(axis=2).astype(int) - wcmps_panel.min(axis=2)
    assert (spread > 60).mean() > 0.05                      # coloured by speed (magma), not grey
    # the DEM field is blank (white) above its free surface: no cell there is drawn
    x_low, x_high, y_low, y_high = panels[1].get_images()[0].get_extent()
    surface = report.obs.read_surfaces(folder / "data" / "reference")[0]
    above = int(dem_panel.shape[0] * (y_high - 1000 * surface.height.max() - 5.0) / (y_high - y_low))
    assert above > 10 and (dem_panel[:above] == 255).all()
    assert (dem_panel[above:] != 255).any(axis=2).mean() > 0.3


def test_a_report_without_particle_snapshots_shows_the_wcmps_field_and_says_so(one_case_report, tmp_path):
    folder, _ = one_case_report
    copy = tmp_path / "report"                                # no OUT/cases/<case>/vtk beside it
    shutil.copytree(folder, copy)
    primary = report._primary_case(_cases(copy))
    for path in (copy / "data" / primary["case"]).glob("particles*"):
        path.unlink()
    report.render(copy)
    text = (copy / "report.md").read_text()
    assert f"as its coarse-grained field: no particle snapshots were found (OUT/cases/{primary['case']}/vtk/" in text
    assert (copy / "snapshots.png").is_file() and (copy / "snapshots.pdf").is_file()
    figure = report.plot_snapshots(copy, primary, tmp_path / "snapshots.png")
    titles = [axis.get_title() for axis in figure.axes if axis.get_title()]
    assert titles[0].startswith("WC-MPS field, t = ") and titles[1].startswith("DEM, t = ")
    assert len({tuple(pixel) for pixel in _rgb(figure.axes[0]).reshape(-1, 3)}) > 50


def test_a_render_maps_the_domain_onto_the_image():
    import numpy as np
    import pyvista

    point = pyvista.PolyData(np.array([[0.025, 0.15, 0.0]]))
    meshes = [(point, {"color": "red", "point_size": 5, "lighting": False})]
    report._use_offscreen_rendering()
    image, extent = report.render_view(meshes, (0.0, 0.1, 0.0, 0.2), pixels_per_metre=1000.0)
    assert image.shape == (200, 100, 3) and extent == pytest.approx((0.0, 0.1, 0.0, 0.2))
    red = np.argwhere((image[:, :, 0] > 200) & (image[:, :, 1] < 80))
    assert len(red) > 0
    row, column = red.mean(axis=0)
    assert row == pytest.approx(200 - 150, abs=1.0) and column == pytest.approx(25, abs=1.0)


def test_a_table_written_by_the_campaign_reads_back_cell_for_cell(tmp_path):
    """campaign's writer and the report's reader: a quoted comma, a quoted line break, a quote,
    empty cells (a missing key, None) and NaN come back as the strings written; a header-only
    file has no rows, an absent or empty one neither."""
    rows = [{"case": "a", "setting": "l0 = 2 mm, cfl = 0.2", "message": 'stopped, "here"\nat t = 0.1', "l0_m": 0.002,
             "wall_seconds": float("nan"), "run": None, "not a column": 1},
            {"case": "b", "status": "complete", "steps": 12}]
    campaign._write_table(tmp_path / "cases.csv", campaign.CASE_COLUMNS, rows)
    read = report.read_table(tmp_path / "cases.csv")
    assert [list(row) for row in read] == [list(campaign.CASE_COLUMNS)] * 2
    assert read[0]["setting"] == "l0 = 2 mm, cfl = 0.2" and read[0]["message"] == 'stopped, "here"\nat t = 0.1'
    assert (read[0]["l0_m"], read[0]["wall_seconds"], read[0]["run"], read[0]["status"]) == ("0.002", "nan", "", "")
    assert (read[1]["case"], read[1]["status"], read[1]["steps"], read[1]["message"]) == ("b", "complete", "12", "")
    campaign._write_table(tmp_path / "metrics.csv", campaign.METRIC_COLUMNS, [])
    assert (tmp_path / "metrics.csv").read_text() == ",".join(campaign.METRIC_COLUMNS) + "\n"
    assert report.read_table(tmp_path / "metrics.csv") == []
    (tmp_path / "empty.csv").write_text("")
    assert report.read_table(tmp_path / "empty.csv") == [] and report.read_table(tmp_path / "absent.csv") == []
