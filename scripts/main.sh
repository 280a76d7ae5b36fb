#!/usr/bin/env bash
# The main job: the default validation case on its embedded defaults, results in results/.
# Usage: bash scripts/main.sh   (a fresh Debian machine needs nothing else)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh
exec .venv/bin/wcmps validate dam_break --out results/dam_break "$@"
