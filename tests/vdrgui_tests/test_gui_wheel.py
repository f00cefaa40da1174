"""The mouse wheel changes no drop-down, spin box or slider the user has not focused, anywhere in
the window (vdrgui.widgets.fields.guard_the_wheel): scrolling a dock past a drop-down changed its value,
and the next sweep ran with it. Offscreen, with wheel events sent to every such widget; the same
on a real display, with the X server's wheel, is in test_display.py."""

from PySide6 import QtCore, QtGui, QtWidgets

from vdrgui.widgets.fields import wheel_input
from vdrgui.window.dialogs import VideoOptions


def _value(w):
    if isinstance(w, QtWidgets.QComboBox):
        return w.currentIndex()
    return w.value() if not isinstance(w, QtWidgets.QAbstractSpinBox) else w.text()


def _wheel(w, notches: int) -> QtGui.QWheelEvent:
    """A wheel event over the middle of ``w`` (``notches`` down when negative), as delivered."""
    centre = QtCore.QPointF(w.width() / 2, w.height() / 2)
    event = QtGui.QWheelEvent(
        centre,
        QtCore.QPointF(w.mapToGlobal(centre.toPoint())),
        QtCore.QPoint(0, 0),
        QtCore.QPoint(0, 120 * notches),
        QtCore.Qt.MouseButton.NoButton,
        QtCore.Qt.KeyboardModifier.NoModifier,
        QtCore.Qt.ScrollPhase.NoScrollPhase,
        False,
    )
    QtWidgets.QApplication.sendEvent(w, event)
    return event


def _inputs(root):
    found = [w for w in root.findChildren(QtWidgets.QWidget) if wheel_input(w)]
    for w in found:
        w.ensurePolished()
    return found


def _changes_under_the_wheel(w) -> bool:
    before = _value(w)
    for notches in (-1, 1, 1):  # down, then up twice: a value at either end moves one way
        _wheel(w, notches)
        if _value(w) != before:
            return True
    return False


def test_no_unfocused_input_of_the_window_takes_the_wheel(qtbot, window):
    inputs = _inputs(window)
    names = {w.objectName() for w in inputs}
    # The drop-downs of the report, and the kinds the window has (a sanity check of the search).
    assert {"sweep_init", "sweep_time_gap", "compute_compute", "phaseQuantity", "rateCombo"} <= names, names
    assert any(isinstance(w, QtWidgets.QAbstractSpinBox) for w in inputs)
    taken = []
    for w in inputs:
        w.clearFocus()
        if w.focusPolicy() & QtCore.Qt.FocusPolicy.WheelFocus == QtCore.Qt.FocusPolicy.WheelFocus:
            taken.append(f"{w.objectName() or type(w).__name__}: focused by the wheel")
        if w.isEnabled() and _changes_under_the_wheel(w):
            taken.append(f"{w.objectName() or type(w).__name__}: changed")
    assert taken == []


def test_the_wheel_still_changes_the_input_the_user_focused(qtbot, window):
    window.sweep_dock.raise_()
    window.activateWindow()
    combo = window.sweep_dock.fields["init"]
    combo.setFocus()
    qtbot.waitUntil(combo.hasFocus)
    assert _changes_under_the_wheel(combo)


def test_a_wheel_not_taken_goes_on_to_the_scroll_area(qtbot, window):
    """The wheel over an unfocused drop-down is left for its parent: the dock scrolls."""
    window.sweep_dock.raise_()
    combo = window.sweep_dock.fields["init"]
    combo.clearFocus()
    assert not _wheel(combo, -1).isAccepted()


def test_a_dialog_made_later_has_the_guard_too(qtbot, window):
    dialog = VideoOptions(window, 0)
    qtbot.addWidget(dialog)
    inputs = _inputs(dialog)
    assert len(inputs) >= 4
    assert [w.objectName() for w in inputs if _changes_under_the_wheel(w)] == []


def test_rows_made_later_for_another_model_have_the_guard_too(qtbot, window):
    """KKW's own rows (its variant drop-down among them) are made when the Model changes."""
    dock = window.params_dock
    dock.raise_()
    box = dock.fields["model"]
    box.setCurrentIndex(box.findData("kkw"))
    assert "variant" in dock.fields
    qtbot.waitUntil(dock.fields["variant"].isVisible)
    inputs = _inputs(dock)
    assert dock.fields["variant"] in inputs
    for w in inputs:
        w.clearFocus()
    assert [w.objectName() for w in inputs if w.isEnabled() and _changes_under_the_wheel(w)] == []
