#!/usr/bin/env bash
# Shared by scripts/main.sh and scripts/test.sh: make .venv with wcmps installed in it.
# On a fresh Debian machine this installs python3-venv first (as root, or with sudo).
# With --test it also installs pytest and Debian's liggghts (the DEM tests run it for real).
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

apt_install() {
  # apt_install PACKAGE... : install Debian packages that are missing
  local missing=()
  for package in "$@"; do dpkg -s "$package" >/dev/null 2>&1 || missing+=("$package"); done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "setup: apt-get install ${missing[*]}" >&2
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

if ! command -v python3 >/dev/null 2>&1 || ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
  apt_install python3 python3-venv python3-pip
fi
python3 - <<'PY'
import sys
if sys.version_info < (3, 11):
    sys.exit(f"setup: wcmps needs Python >= 3.11, found {sys.version.split()[0]}")
PY
# The report's snapshots are rendered off-screen by VTK (pyvista), which loads EGL at run time
# and renders with Mesa's software rasteriser: neither comes with Debian's python3.
apt_install libegl1 libgl1-mesa-dri
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
extras=""
if [ "${1:-}" = "--test" ]; then
  extras="[test]"
  command -v liggghts >/dev/null 2>&1 || apt_install liggghts
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e ".${extras}"
