"""The status bar (pytest-qt, offscreen): no message is ever cut, a long one ends in "…" and is
whole in the bar's tooltip, whatever shows it (the program, a menu's status tip), also after the
window is resized; ``vdrgui --report`` counts a cut message."""

import pytest
from PySide6 import QtGui, QtWidgets

from vdrgui import report

#: As long as the message after Back 5000 on a short history, and longer.
LONG = (
    "the ring's history holds the last 1,000 steps of the 5,000 asked for: went back 1,000 steps "
    "to t = 12,345, the oldest step kept; the history's memory can be raised with --history-mb "
    "(64 MB now), which keeps more steps to go back through at the cost of memory"
)


def _cut(win):
    return [c for c in report.clipped_widgets(win) if c["what"].startswith("status message")]


@pytest.mark.parametrize("size", [(1366, 768), (1024, 700)])
def test_a_long_message_is_never_cut_and_whole_in_the_tooltip(qtbot, window, size):
    window.resize(*size)
    qtbot.wait(50)
    bar = window.statusBar()
    bar.showMessage(LONG, 10_000)
    shown = bar.currentMessage()
    assert shown.endswith("…") and LONG.startswith(shown[:-1])
    assert bar.fontMetrics().horizontalAdvance(shown) <= bar.message_room()
    assert bar.toolTip() == LONG and bar.full_message() == LONG
    assert _cut(window) == []
    window.resize(size[0] - 300, size[1])  # less room: elided again, still whole in the tooltip
    qtbot.waitUntil(lambda: bar.fontMetrics().horizontalAdvance(bar.currentMessage()) <= bar.message_room())
    assert bar.currentMessage() != shown and bar.toolTip() == LONG and _cut(window) == []
    bar.showMessage("short")
    assert bar.currentMessage() == "short" and bar.toolTip() == ""


def test_a_timed_message_ends_on_time_also_after_a_resize(qtbot, window):
    bar = window.statusBar()
    bar.showMessage(LONG, 300)
    window.resize(window.width() - 100, window.height())
    qtbot.waitUntil(lambda: bar.currentMessage() == "", timeout=2000)
    assert bar.toolTip() == ""


def test_a_status_tip_shown_by_qt_is_made_to_fit_too(qtbot, window):
    bar = window.statusBar()
    QtWidgets.QApplication.sendEvent(window, QtGui.QStatusTipEvent(LONG))
    assert bar.currentMessage().endswith("…") and bar.toolTip() == LONG and _cut(window) == []


def test_the_report_counts_a_cut_message(qtbot):
    """The report's check itself: a plain status bar cuts a long message, and it is counted."""
    win = QtWidgets.QMainWindow()
    qtbot.addWidget(win)
    win.statusBar()
    win.resize(400, 200)
    win.show()
    qtbot.waitExposed(win)
    win.statusBar().showMessage(LONG)
    cut = _cut(win)
    assert len(cut) == 1 and cut[0]["what"] == "status message cut" and cut[0]["text"] == LONG
