"""The polish of issue 21 (P3) on the app's surfaces: progress and time left, every refused
field at once, the layout's rules, the phase view's texts, the live view's labels and help."""

import pytest
from PySide6 import QtCore, QtWidgets

from vdrgui.phase_dock import PhaseDock
from vdrgui.sweep_dock import SweepDock


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def sweep_dock(qtbot):
    dock = SweepDock()
    qtbot.addWidget(dock)
    dock.clock = Clock()
    return dock


# -- progress ------------------------------------------------------------------------------------
def test_no_time_left_until_the_rate_is_measured_then_the_rate_since_the_first_report(sweep_dock):
    dock, clock = sweep_dock, sweep_dock.clock
    dock.running(True)
    clock.t += 6.0  # the worker process starts, its kernels load: nothing done meanwhile
    dock.show_progress(1, 100)
    assert "left" not in dock.status.text()
    clock.t += 1.0
    dock.show_progress(11, 100)  # 10 % in 1 s: too soon to tell
    assert "left" not in dock.status.text()
    clock.t += 1.0
    dock.show_progress(21, 100)  # 20 % in the 2 s since the first report: 10 % a second
    # Counting from Start (8 s for 21 %) said about 30 s left; the work goes at 10 %/s: 8 s.
    assert dock.status.text().startswith("21 % of the work — 8 s elapsed, about 8 s left")


def test_the_bar_never_goes_back_and_the_final_time_is_the_one_counted(sweep_dock):
    dock, clock = sweep_dock, sweep_dock.clock
    dock.running(True)
    clock.t += 3.0
    dock.show_progress(80, 1000)
    assert dock.progress.value() == 80
    dock.show_progress(40, 1000)  # (a report out of order)
    assert dock.progress.value() == 80
    clock.t += 20.0
    dock.show_progress(999, 1000)
    assert "23 s elapsed" in dock.status.text()
    dock.show_finished(100, 100)  # the engine's own clock (20.0 s) started after the process
    assert dock.status.text().startswith("done: 100 runs in 23.0 s")
    dock.running(True)
    clock.t += 1.0
    dock.show_progress(80, 1000)  # 8 % of the work, 4 % of the runs whole
    dock.show_finished(4, 100)
    assert dock.progress.value() == 80
    assert dock.status.text().startswith("cancelled at 8 % of the work: 4 of 100 runs kept (4 %)")
