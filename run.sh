#!/usr/bin/env bash
# One command: set up (the first time takes a minute; later launches only check, in well under a
# second, and install nothing unless something is missing) and launch the desktop app.
# ./run.sh                   opens VDR-TCA Explorer (needs a display)
# ./run.sh --screenshot X.png --run-steps 580   runs offscreen and saves the window (no display needed)
# The command line tool is .venv/bin/vdr-tca after set-up (see README).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/scripts/setup.sh" >&2   # without --test: the app needs no Xvfb
venv="${VDR_VENV:-$here/.venv}"
exec "$venv/bin/vdrgui" "$@"
