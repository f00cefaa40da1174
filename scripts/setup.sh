#!/usr/bin/env bash
# Set up everything VDR-TCA Explorer needs on a Debian/Ubuntu machine with Python >= 3.11:
# the system libraries Qt needs (installed with apt-get when missing), a virtual environment in
# .venv (or $VDR_VENV) and the package with its dependencies from pyproject.toml.
# Usage: scripts/setup.sh [--test]   (--test also installs the test tools)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VDR_VENV:-$here/.venv}"
python="${PYTHON:-python3}"

# Shared libraries the Qt wheels load, and the Debian packages that provide them.
declare -A libs=(
  [libEGL.so.1]=libegl1 [libGL.so.1]=libgl1 [libxkbcommon.so.0]=libxkbcommon0
  [libfontconfig.so.1]=libfontconfig1 [libglib-2.0.so.0]=libglib2.0-0 [libdbus-1.so.3]=libdbus-1-3
  [libxkbcommon-x11.so.0]=libxkbcommon-x11-0 [libxcb-cursor.so.0]=libxcb-cursor0
  [libxcb-icccm.so.4]=libxcb-icccm4 [libxcb-keysyms.so.1]=libxcb-keysyms1
  [libxcb-image.so.0]=libxcb-image0 [libxcb-randr.so.0]=libxcb-randr0
  [libxcb-render-util.so.0]=libxcb-render-util0 [libxcb-shape.so.0]=libxcb-shape0
  [libxcb-xkb.so.1]=libxcb-xkb1 [libX11-xcb.so.1]=libx11-xcb1
)
missing=()
for lib in "${!libs[@]}"; do
  ldconfig -p 2>/dev/null | grep -q "$lib" || missing+=("${libs[$lib]}")
done
if ((${#missing[@]})); then
  echo "setup: installing system packages: ${missing[*]}" >&2
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
extra=""; [ "${1:-}" = "--test" ] && extra="[test]"
"$venv/bin/python" -m pip install -q --disable-pip-version-check -e "$here$extra" 2>&1 \
  | grep -v -e "^WARNING: Location" -e "^$" || true
"$venv/bin/python" -c "import engine, numba, numpy" # fail here, not later, if the install is broken
