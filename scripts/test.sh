#!/usr/bin/env bash
# The test suite, with everything it needs: Python deps in .venv and Debian's liggghts.
# Usage: bash scripts/test.sh [pytest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_env.sh --test
exec .venv/bin/python -m pytest -q "$@"
