#!/usr/bin/env bash
# Build the documentation site into docs/_build/html (open docs/_build/html/index.html): every page,
# the command line's reference and one page per model generated from the code, the API reference
# from the docstrings, and the gallery's notebooks executed at full size (a few minutes on two
# cores). Warnings are errors, as in the test suite (tests/docs_tests/test_site.py, which builds
# with VDR_DOCS_QUICK=1: the notebooks at tiny sizes).
# Usage: scripts/build-docs.sh [--quick] [OUT]   (--quick: VDR_DOCS_QUICK=1; OUT: the folder of the HTML)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
quick=0
if [[ "${1:-}" == "--quick" ]]; then quick=1; shift; fi
out="${1:-$here/docs/_build/html}"
"$here/scripts/setup.sh" --extras docs >&2
venv="${VDR_VENV:-$here/.venv}"
export QT_QPA_PLATFORM=offscreen VDR_DOCS_QUICK="$quick"
export VDRGUI_SETTINGS="$(mktemp -d)/settings.ini"   # the app's defaults, not this user's settings
t0=$SECONDS
"$venv/bin/python" -m sphinx -W --keep-going -b html -j 1 "$here/docs" "$out"
echo "build-docs: $out/index.html in $((SECONDS - t0)) s" >&2
