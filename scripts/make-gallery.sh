#!/usr/bin/env bash
# Regenerate EVERY picture in docs/ from the current code: the paper's figures (vdrgui figure
# --all), the models' figures, the (p0, p) phase diagram (vdr-tca phase + vdrgui phase-figure)
# and the app's screenshots (vdrgui --screenshot with presets; the two that need a click or the
# detectors set are taken in-process below). Offscreen: no display needed.
# Usage: scripts/make-gallery.sh [--quick]   (--quick: figures at --scale 0.05 and a small phase
# grid, to check the script in a minute; the committed pictures are made without it)
# tests/test_setup.py checks that every docs/*.png and docs/figures/* is made here.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VDR_VENV:-$here/.venv}"
py="$venv/bin/python"
quick=0
case "${1:-}" in
  "") ;;
  --quick) quick=1 ;;
  *) echo "usage: scripts/make-gallery.sh [--quick]" >&2; exit 2 ;;
esac
export QT_QPA_PLATFORM=offscreen PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}"
export VDRGUI_SETTINGS="$(mktemp -d)/settings.ini"   # the app's defaults, not this user's settings
docs="$here/docs"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$here"
say() { echo "gallery: $*" >&2; }
t0=$SECONDS

# The figures of the paper and of the models (docs/figures/NAME.png; their SVG, CSV and JSON
# are left out of docs/).
scale=1
if ((quick)); then scale=0.05; fi
say "vdrgui figure --all --scale $scale"
"$py" -m vdrgui figure --all --scale "$scale" --out "$work/figures" >&2
for png in "$work"/figures/*.png; do cp "$png" "$docs/figures/"; done

# The (p0, p) phase diagram of docs/paper.md (docs/figures/vdr-phase.png), as that page says.
say "vdr-tca phase (21 x 21 cells) and vdrgui phase-figure"
grid=(--x p0=0:1:21 --y p=0:1:21 --densities 0.02:1:50 --transient 1000 --steps 5000)
if ((quick)); then grid=(--x p0=0:1:3 --y p=0:1:3 --densities 0.02:1:10 --transient 100 --steps 200); fi
"$py" -m engine.cli phase --cells 1000 "${grid[@]}" --no-distributions \
  --out "$work/vdr-phase.csv" --save "$work/vdr-phase.npz" >&2
cell=0.5,0.05
if ((quick)); then cell=0.5,0.5; fi
"$py" -m vdrgui phase-figure "$work/vdr-phase.npz" --quantity capacity_drop --cell "$cell" \
  --size 1400x560 --out "$work/vdr-phase.png" >&2
cp "$work/vdr-phase.png" "$docs/figures/vdr-phase.png"

# The (alpha, beta) phase diagram of the open random-sequential TASEP (docs/figures/tasep-phase.png).
say "vdr-tca phase --road open (21 x 21 cells) and vdrgui phase-figure"
grid=(--x alpha=0:1:21 --y beta=0:1:21 --transient 4000 --steps 4000)
if ((quick)); then grid=(--x alpha=0:1:3 --y beta=0:1:3 --transient 100 --steps 200); fi
"$py" -m engine.cli phase --road open --model tasep --update random-sequential --p 0 --cells 400 "${grid[@]}" \
  --out "$work/tasep-phase.csv" --save "$work/tasep-phase.npz" >&2
"$py" -m vdrgui phase-figure "$work/tasep-phase.npz" --quantity phase --size 1400x560 \
  --out "$work/tasep-phase.png" >&2
cp "$work/tasep-phase.png" "$docs/figures/tasep-phase.png"

# The app's screenshots that its command line makes.
shot() {  # NAME, then vdrgui's options
  local name="$1"
  shift
  say "vdrgui $* -> docs/$name.png"
  "$py" -m vdrgui "$@" --screenshot "$docs/$name.png" >&2
}
shot live-normal --run-steps 580
shot live-ring --view ring --run-steps 483
shot live-p-ramp --preset tx-p-ramp --run-steps 580
shot live-light --preset light-tx --view ring --run-steps 600 --size 1280x728
shot app-fd-p-family --preset fd-p-family

# The two that need what a user clicks: TCA+'s detectors and tiles on the Local tab, and the
# phase preset with a cell clicked.
say "the Local measurements tab and the phase preset (in-process) -> docs/app-local.png, docs/app-phase*.png"
cat >"$work/shots.py" <<'PY'
import sys
import time
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from vdrgui.app import share_the_interpreter
from vdrgui.window.mainwindow import MainWindow
from vdrgui.plots.style import configure


def wait(until, seconds=600):
    app = QtWidgets.QApplication.instance()
    end = time.monotonic() + seconds
    while not until():
        if time.monotonic() > end:
            raise SystemExit("gallery: timed out")
        app.processEvents()
        time.sleep(0.02)


def save(win, path):
    app = QtWidgets.QApplication.instance()
    win.frames.refresh()
    app.processEvents()
    if not win.grab().save(str(path)):
        raise SystemExit(f"gallery: could not write {path}")


def main(docs):
    app = QtWidgets.QApplication(["vdrgui"])
    configure()
    share_the_interpreter()
    # The Local tab: the default run (Fig. 2), TCA+'s 14 detectors, tiles of 30 cells x 60 steps.
    win = MainWindow(autorun=False, size=(1366, 768))
    win.interactive = False
    win.show()
    wait(lambda: win.controller.params is not None)
    dock = win.detector_dock
    dock.raise_()
    dock.apply_tcaplus()
    dock.inputs.set("tiles", "30x60")
    assert dock.request_apply()
    wait(lambda: win.detectors.spec is not None)
    start = win.controller.buffer.time
    win.controller.step(2342)
    wait(lambda: win.controller.buffer.time >= start + 2342)
    win.tabs.setCurrentWidget(win.local_view)
    for _ in range(20):
        app.processEvents()
    save(win, docs / "app-local.png")
    win.close()

    # The phase preset (the live run going on beside it), its capacity drop map and the cell
    # p0 = 0.8, p = 0.2 clicked, at two window sizes.
    for size, name in (((1280, 760), "app-phase.png"), ((1920, 1040), "app-phase-1920.png")):
        win = MainWindow(autorun=True, size=size)
        win.interactive = False
        win.show()
        wait(lambda: win.controller.params is not None)
        t0 = time.perf_counter()
        assert win.runs.load_phase_preset()
        wait(lambda: not win.sweep_controller.computing)
        if win.phase_view.maps is None or not win.phase_view.maps.done.all():
            raise SystemExit("gallery: the phase preset did not finish")
        print(f"gallery: the phase preset ran in {time.perf_counter() - t0:.1f} s at {size}", file=sys.stderr)
        spec = win.phase_view.spec

        def nearest(values, v):
            return min(range(len(values)), key=lambda i: abs(values[i] - v))

        view = win.phase_view
        view.quantity.setCurrentIndex(view.quantity.findData("capacity_drop"))
        win.phase_view.select_cell((nearest(spec.x.values, 0.8), nearest(spec.y.values, 0.2)))
        wait(lambda: win.phase_view.derived.text() != "", 120)
        for _ in range(20):
            app.processEvents()
        save(win, docs / name)
        win.close()


if __name__ == "__main__":  # the sweeps' worker processes import this file again
    main(Path(sys.argv[1]))
PY
"$py" "$work/shots.py" "$docs" >&2
say "done in $((SECONDS - t0)) s: every picture in docs/ made anew"
