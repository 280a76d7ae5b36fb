"""A finished campaign's results as pandas DataFrames, for scripts and notebooks.

    from validation.tables import load_campaign
    tables = load_campaign("results/campaign")
    tables.cases        # one row per case: settings, run statistics, mean NRMSE per observable
    tables.metrics      # one row per (case, observable, time, level): NRMSE, reading, points
    tables.surface      # free-surface profiles h(x) of every case and of the reference
    tables.vertical_velocity, tables.discharge, tables.steady_rate   # likewise
    tables.wall_zone    # the wall-zone and channel speeds against time (empty without them)

The profile tables have a ``source`` column: a case name, or ``reference`` for the DEM. Everything
is read from the report's own CSVs (OUT/report/), the files the report was built from, so the
frames hold exactly the numbers the report shows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from . import ValidationError

PROFILES = ("surface", "vertical_velocity", "discharge", "steady_rate", "wall_zone")


@dataclass
class CampaignTables:
    cases: object  # pandas.DataFrame
    metrics: object
    surface: object
    vertical_velocity: object
    discharge: object
    steady_rate: object
    wall_zone: object


def load_campaign(out: str | Path) -> CampaignTables:
    """The tables of the campaign in ``out`` (its OUT folder, or the report folder itself).
    ValidationError (one line) when there is no complete report there."""
    import pandas as pd

    folder = Path(out)
    report = folder / "report" if (folder / "report").is_dir() else folder
    if not (report / "cases.csv").is_file() or not (report / "metrics.csv").is_file():
        raise ValidationError(f"{out} holds no complete campaign report (cases.csv and metrics.csv under "
                              "OUT/report/); run `wcmps campaign --out DIR` first")
    profiles = {}
    for name in PROFILES:
        frames = [pd.read_csv(path).assign(source=path.parent.name)
                  for path in sorted((report / "data").glob(f"*/{name}.csv"))]
        profiles[name] = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    return CampaignTables(cases=pd.read_csv(report / "cases.csv"), metrics=pd.read_csv(report / "metrics.csv"),
                          **profiles)
