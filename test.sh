#!/usr/bin/env bash
# One command: set up with the test tools (the [test] extra, and Xvfb for the tests that run the
# app on a real X display) and run the whole test suite (what CI runs).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/scripts/setup.sh" --test >&2
venv="${VDR_VENV:-$here/.venv}"
cd "$here"
export QT_QPA_PLATFORM="${QT_QPA_PLATFORM:-offscreen}"
"$venv/bin/ruff" check engine vdrgui tests benchmarks
"$venv/bin/lint-imports" --no-cache  # the import contracts of pyproject.toml
# On every core (pytest-xdist); the tests that share a module's fixture run on one worker
# (tests/conftest.py). Options given here come after, so `./test.sh -n 0` runs serially.
exec "$venv/bin/python" -m pytest -n auto --dist loadgroup "$@"
