#!/usr/bin/env bash
# One command: set up (first time only takes long) and run the main job.
# ./run.sh            computes the data of every figure of the paper into results/ (vdr-tca experiment --all)
# ./run.sh ARGS...    runs `vdr-tca ARGS...` in the project's environment
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/scripts/setup.sh" >&2
venv="${VDR_VENV:-$here/.venv}"
if [ $# -eq 0 ]; then
  exec "$venv/bin/vdr-tca" experiment --all --out "$here/results"
fi
exec "$venv/bin/vdr-tca" "$@"
