#!/usr/bin/env bash
# The main job: the default silo validation (WC-MPS at its default resolution against the stored
# DEM reference), on embedded defaults; the report is results/campaign/report/report.html.
# Usage: bash scripts/main.sh [wcmps campaign options]   (a fresh Debian machine needs nothing else)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
exec .venv/bin/wcmps campaign "$@"
