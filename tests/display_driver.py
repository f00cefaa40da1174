"""Drives the app on a real display for test_display.py: ``python tests/display_driver.py TASK``
prints one JSON object. Run under Xvfb with QT_QPA_PLATFORM=xcb (the test starts both).

Tasks: ``rates`` (the measured rate after each sequence of Speed changes), ``views`` (the
clipped widgets with each dock raised and each tab shown, after a small sweep, with detectors) and
``wheel`` (the Sweep dock scrolled with the X server's mouse wheel, through xdotool, with the
pointer over its drop-downs: what scrolled and what changed), ``notes`` (the Sweep dock's note
under a family over models: cut or whole) and ``open_road`` (the Parameters dock set to an open
road with the X server's mouse and keyboard, Reset, the run, a change of speed, a bad alpha: what
runs, the rate, the refusal, what is cut with each dock raised).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

from PySide6 import QtWidgets

from engine.measure.detectors import DetectorSpec, parse_positions
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.spec import Curve, SweepSpec
from vdrgui.report import clipped_widgets, window_report
from vdrgui.window.docks import DOCKS, LEFT, RIGHT, dock_named, docks_at
from vdrgui.window.mainwindow import MainWindow

app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(["vdrgui-test"])


def wait(seconds: float, until=None):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        app.processEvents()
        if until is not None and until():
            return True
        time.sleep(0.002)
    return until is None


def settled_clipping(win, least: float = 0.1, most: float = 3.0) -> list:
    """What the report finds cut once the window has settled after a change (a dock raised, a tab
    chosen): the events processed for at least ``least`` seconds, then until two readings 50 ms
    apart agree (at most ``most`` seconds). Waits as long as the layout moves, no longer."""
    wait(least)
    seen = clipped_widgets(win)
    end = time.perf_counter() + most
    while time.perf_counter() < end:
        wait(0.05)
        again = clipped_widgets(win)
        if again == seen:
            return seen
        seen = again
    return seen


def open_window(autorun=True) -> MainWindow:
    win = MainWindow(autorun=autorun)
    win.show()
    if not wait(60, lambda: win.controller.params is not None and win.controller.is_ready):
        raise SystemExit("the engine did not start within 60 s")
    return win


def measure(win, seconds=3.0) -> float:
    t0, c0 = win.controller.buffer.time, time.perf_counter()
    wait(seconds)
    return (win.controller.buffer.time - t0) / (time.perf_counter() - c0)


def select(win, rate):
    if rate == "paused":
        win.controller.pause()
    else:
        if rate == "fast":
            win.set_rate(None)
        else:
            win.set_rate(rate)
        if not win.controller.running:
            win.controller.run()


def rates() -> dict:
    sequences = [[30], [60], ["fast", 30], [30, "fast", 60], ["paused", 60]]
    win = open_window()
    out = []
    for seq in sequences:
        for rate in seq:
            select(win, rate)
            wait(0.5)  # a user's pause between two choices
        wait(0.5)  # the chunk in flight when the rate last changed
        out.append({"sequence": seq, "selected": seq[-1], "measured": measure(win)})
    win.close()
    return {"rates": out}


def views() -> dict:
    win = open_window(autorun=True)
    base = ModelParameters.create(200, vehicles=0, p0=0, p=1, seed=1)
    spec = SweepSpec(
        base,
        tuple(range(10, 200, 10)),
        Measurement(100, 400),
        curves=(Curve("p = 1", (("p", 1.0),)), Curve("p = 0.5", (("p", 0.5),))),
    )
    win.runs.start(spec, "fundamental", "check")
    wait(120, lambda: not win.sweep_controller.computing)
    # Detectors and tiles, so that the Detectors dock's table and the Local tab have readings.
    cells = win.controller.params.cells
    win.detectors.apply(DetectorSpec(parse_positions("evenly:14", cells), 30, (30, 30)))
    if not wait(60, lambda: win.controller.local.latest() is not None):
        raise SystemExit("no complete detector window within 60 s")
    wait(0.5)  # the table's and the Local tab's next refresh (4 Hz)
    seen = {}
    for dock in docks_at(win, LEFT):
        dock.raise_()
        for i in range(win.tabs.count()):
            win.tabs.setCurrentIndex(i)
            seen[f"{dock.objectName()} + {win.tabs.tabText(i)}"] = settled_clipping(win)
    right_tabs = [row for row in DOCKS if row.area == RIGHT and row.tabbed_with]
    for dock in [getattr(win, row.attr) for row in right_tabs] + [dock_named(win, row.tabbed_with) for row in right_tabs]:
        dock.raise_()  # the right side's tabs
        seen[dock.objectName()] = settled_clipping(win)
    report = window_report(win)
    win.close()
    return {"window": report["window"], "available": report["available"], "clipped": seen}


def wheel() -> dict:
    from vdrgui.widgets.fields import DockScrollArea, wheel_input

    win = open_window(autorun=False)
    dock = win.sweep_dock
    dock.raise_()
    win.canvas.setFocus()  # no input of the dock focused, as after a click elsewhere
    wait(0.5)
    area = dock.findChild(DockScrollArea)
    bar = area.verticalScrollBar()
    inputs = [w for w in dock.findChildren(QtWidgets.QWidget) if wheel_input(w)]

    def values():
        return {w.objectName(): w.currentText() if isinstance(w, QtWidgets.QComboBox) else w.text() for w in inputs}

    before, passes = values(), []
    # The pointer on a drop-down (Initial condition, then the lowest one in view: the Kernel since
    # the open road's rows) with the dock at its top, then the wheel down to the end (the dock's
    # other drop-downs pass under the pointer) and back up.
    port = area.viewport()
    in_view = [
        name for name, w in dock.fields.items()
        if isinstance(w, QtWidgets.QComboBox) and port.rect().contains(w.mapTo(port, w.rect().bottomLeft()))
    ]  # fmt: skip
    for name in ("init", in_view[-1]):
        bar.setValue(0)
        wait(0.3)
        combo = dock.fields[name]
        centre = combo.mapToGlobal(combo.rect().center())
        subprocess.run(["xdotool", "mousemove", str(centre.x()), str(centre.y())], check=True)
        wait(0.3)
        seen = {"start": name, "top": bar.value(), "under": [QtWidgets.QApplication.widgetAt(centre).objectName()]}
        for button in ("5", "4"):  # X's wheel down, then up
            for _ in range(12):
                at = bar.value()
                subprocess.run(["xdotool", "click", button], check=True)
                wait(0.15, lambda at=at: bar.value() != at)  # until the dock scrolled (not at its end)
                seen["under"].append(QtWidgets.QApplication.widgetAt(centre).objectName())
            seen["bottom" if button == "5" else "end"] = bar.value()
        passes.append(seen)
    wait(0.3)  # any wheel event still on its way reaches the dock before the values are read
    after = values()
    win.close()
    return {
        "passes": passes,
        "maximum": bar.maximum(),
        "changed": {k: (before[k], after[k]) for k in before if before[k] != after[k]},
        "values": after,
    }


def notes() -> dict:
    """The Sweep dock's note under Families for a family over models, scrolled into view: what
    the report finds cut in the dock, and the note's height against its text's."""
    win = open_window(autorun=False)
    dock = win.sweep_dock
    dock.raise_()
    field = dock.fields["families"]
    field.setText("model=stca,vdr-tca,bjh")
    field.textEdited.emit(field.text())
    wait(0.5)
    note = dock.families_note
    dock.scroll.ensureWidgetVisible(note)
    wait(0.5)
    out = {
        "text": note.text(),
        "height": note.height(),
        "needed": note.heightForWidth(note.width()),
        "clipped": [c for c in clipped_widgets(win) if c["objectName"].startswith("sweep")],
    }
    win.close()
    return out


def _xdo(*args):
    subprocess.run(["xdotool", *map(str, args)], check=True)
    wait(0.15)


def _click(widget):
    centre = widget.mapToGlobal(widget.rect().center())
    _xdo("mousemove", centre.x(), centre.y())
    _xdo("click", 1)


def _type(widget, text):
    _click(widget)
    _xdo("key", "ctrl+a")
    _xdo("type", "--delay", "20", text)
    _xdo("key", "Tab")


def open_road() -> dict:
    """An open road chosen and run as a user does it (issue 24): the Road choice with the
    keyboard, alpha, beta and the start's vehicles typed, Apply & Reset clicked; then the speed
    changed while it runs, a bad alpha and Reset."""
    win = open_window(autorun=True)
    dock = win.params_dock
    dock.raise_()
    out = {}
    for name in ("road", "vehicles", "alpha", "beta"):
        if name == "vehicles":  # the open road's rows appear once the Road is chosen
            _type(dock.fields["vehicles"], "0")
            continue
        dock.scroll.ensureWidgetVisible(dock.fields[name])
        wait(0.3)
        if name == "road":
            _click(dock.fields["road"])
            _xdo("key", "Down")
            _xdo("key", "Return")
            wait(0.3)
            out["rows_shown"] = all(dock.fields[n].isVisibleTo(dock) for n in ("alpha", "beta", "entry_speed", "on_ramp"))
        else:
            _type(dock.fields[name], {"alpha": "0.3", "beta": "0.9"}[name])
    out["clipped_dock"] = settled_clipping(win)
    _click(dock.reset_button)
    wait(30, lambda: win.controller.buffer.road.open)
    if not win.controller.running:
        win.controller.run()
    out["road"] = win.controller.buffer.road.to_dict()
    _click(win.rate)  # the Speed box while it runs: the next speed
    _xdo("key", "Down")
    _xdo("key", "Return")
    out["selected"] = win.rate.currentData()
    wait(1.0)
    t0, c0 = win.controller.buffer.time, time.perf_counter()
    wait(3.0)
    out["measured"] = (win.controller.buffer.time - t0) / (time.perf_counter() - c0)
    buf = win.controller.buffer
    out["crossed"], out["on_road"] = list(buf.crossed), int(buf.positions.size)
    seen = {}
    for dock_ in [win.readout_dock, win.ring_dock, win.inspector_dock, win.detector_dock, dock]:
        dock_.raise_()
        seen[dock_.objectName()] = settled_clipping(win)
    out["clipped"] = seen
    out["ring_title"] = win.ring_dock.windowTitle()
    dock.scroll.ensureWidgetVisible(dock.fields["alpha"])
    wait(0.3)
    _type(dock.fields["alpha"], "1.5")
    reset_time = buf.reset_time
    _click(dock.reset_button)
    wait(1.0)
    out["alpha_refused"] = dock.errors["alpha"].text() if not dock.errors["alpha"].isHidden() else ""
    out["reset_after_refusal"] = buf.reset_time != reset_time
    out["clipped_refusal"] = settled_clipping(win)
    win.close()
    return out


if __name__ == "__main__":
    task = sys.argv[1]
    tasks = {"rates": rates, "views": views, "wheel": wheel, "notes": notes, "open_road": open_road}
    print(json.dumps(tasks[task]()))
