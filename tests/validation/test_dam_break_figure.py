"""The dam-break comparison figure has a PDF (vector) beside its PNG, and a rerun into the same
folder accepts it as the validation's own file."""

import numpy as np

from validation import dam_break
from wcmps.output import KNOWN_ENTRIES


def test_the_front_figure_is_written_as_png_and_pdf(tmp_path):
    experiments = dam_break.read_martin_moyce()
    width, gravity = 0.057, 9.81
    times = np.linspace(0.0, 0.3, 31)
    fronts = width * (1.0 + 2.0 * times / 0.3)          # a front running from a to 3 a
    comparisons = [dam_break.compare(times, fronts, width, 0.4, gravity, e) for e in experiments.values()]
    dam_break.plot(comparisons, times, fronts, width, gravity, experiments, tmp_path / "front.png")
    assert (tmp_path / "front.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "front.pdf").read_bytes()[:5] == b"%PDF-"
    assert {"front.png", "front.pdf"} <= KNOWN_ENTRIES["run"]
