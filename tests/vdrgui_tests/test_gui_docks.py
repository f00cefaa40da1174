"""The docks as a user sees them (pytest-qt, offscreen): nothing cut at 1366x768 or 1024x700 with
any dock raised, the sweep dock does not scroll away when Cancel is clicked, the two strip
charts show the same steps with whole step numbers at t ~ 10^8, the readouts keep their size while
the numbers change, and the docks grow with the window.

Offscreen, fonts and layout differ a little from a real display (xcb): ``vdrgui --report`` and
the screenshots check there."""

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.spec import SweepSpec
from vdrgui import report
from vdrgui.docks.readouts import ReadoutDock
from vdrgui.widgets.clipping import tick_texts
from vdrgui.widgets.fields import DockScrollArea

PARAMS = ModelParameters.create(300, density=0.2, p0=0.5, p=0.3, seed=5)
LONGEST_SEED = str(2**64 - 1)


@pytest.fixture
def window(open_window):
    return open_window(PARAMS)


def _docks(win):
    return (win.params_dock, win.sweep_dock, win.readout_dock, win.inspector_dock)


def _dock_clips(win) -> list[dict]:
    """What the report finds cut inside the docks: from the whole window's report (the entries
    naming a widget in a dock) and from each dock's own (less the dock against the screen)."""
    names = set()
    for dock in _docks(win):
        for w in [dock, *dock.findChildren(QtWidgets.QWidget)]:
            names.add(w.objectName() or report._path(w))
    found = [e for e in report.clipped_widgets(win) if e["objectName"] in names]
    for dock in _docks(win):
        found += [e for e in report.clipped_widgets(dock) if not e["what"].startswith("window larger")]
    return found


def _settle(qtbot, win):
    """Let the layout follow a resize or a raised tab (events only, no fixed wait)."""
    for _ in range(3):
        QtWidgets.QApplication.processEvents()
        QtWidgets.QApplication.sendPostedEvents(None, QtCore.QEvent.Type.LayoutRequest)


def _step_once(qtbot, win):
    """One step, paused: the inspector shows the step's record (its longest texts)."""
    c = win.controller
    t = c.buffer.time
    c.step(1)
    qtbot.waitUntil(
        lambda: c.buffer.state()[3] is not None and c.buffer.state()[3].step == t + 1, timeout=20_000
    )
    win.frames.select_vehicle(0)
    win.frames.refresh()


@pytest.mark.parametrize("size", [(1366, 768), (1024, 700)])
def test_nothing_is_cut_in_the_docks(qtbot, window, size):
    window.resize(*size)
    window.params_dock.inputs.set("seed", LONGEST_SEED)
    window.sweep_dock.inputs.set("seed", LONGEST_SEED)
    window.sweep_dock.inputs.set("kind", "fundamental")  # the longest choice
    for running in (False, True):
        if not running:
            _step_once(qtbot, window)
        else:
            window.controller.run()
            qtbot.waitUntil(lambda: window.controller.running, timeout=20_000)
            qtbot.waitUntil(lambda: window.controller.buffer.time > 50, timeout=20_000)
        for dock in (window.sweep_dock, window.params_dock):
            dock.raise_()
            _settle(qtbot, window)
            qtbot.waitUntil(lambda d=dock: d.isVisible() and not d.visibleRegion().isEmpty(), timeout=2000)
            clips = _dock_clips(window)
            assert clips == [], (size, dock.objectName(), running, clips)
        # Every dock scrolls down if it must, never across.
        for dock in _docks(window):
            if dock.isVisible() and not dock.visibleRegion().isEmpty():
                for area in dock.findChildren(QtWidgets.QScrollArea):  # (fields scroll, controls pinned)
                    assert not area.horizontalScrollBar().isVisible(), dock.objectName()
    window.controller.pause()
    qtbot.waitUntil(lambda: not window.controller.running, timeout=20_000)


def test_the_vehicle_table_fits_its_dock_and_shows_rows(qtbot, window):
    _step_once(qtbot, window)
    for size in ((1024, 700), (1366, 768), (1920, 1080)):
        window.resize(*size)
        _settle(qtbot, window)
        table = window.inspector_dock.table
        header = table.horizontalHeader()
        shown = [i for i in range(header.count()) if not header.isSectionHidden(i)]
        assert len(shown) >= 5  # vehicle, x(t), v(t-1), gap, v(t) at least
        right = max(header.sectionViewportPosition(i) + header.sectionSize(i) for i in shown)
        assert right <= table.viewport().width() + 1, size
        assert not table.horizontalScrollBar().isVisible()
        rows = (table.viewport().height()) // table.verticalHeader().defaultSectionSize()
        assert rows >= 6, (size, rows)
    # A wide dock shows every column.
    assert all(not header.isSectionHidden(i) for i in range(header.count()))


@pytest.mark.parametrize("size", [(1366, 768), (1024, 700)])
def test_cancel_keeps_the_sweep_dock_where_it_was_scrolled(qtbot, window, size):
    window.resize(*size)
    window.sweep_dock.raise_()
    window.activateWindow()  # focus moves as on a desktop
    qtbot.waitUntil(window.isActiveWindow, timeout=5000)
    _settle(qtbot, window)
    area = window.sweep_dock.findChild(DockScrollArea)
    bar, across = area.verticalScrollBar(), area.horizontalScrollBar()
    spec = SweepSpec(
        ModelParameters.create(100, vehicles=0, p0=0.5, p=0.2, seed=3),
        (10, 30, 50, 70, 90),
        Measurement(50, 2_000_000),
    )
    assert window.runs.start(spec, "fundamental", "long")
    job = window.sweep_controller.job
    cancel = window.sweep_dock.cancel_button
    # Start, Cancel and the progress are pinned under the scrolling fields: whole and in view
    # whatever the fields' scroll position (they were below the fold at 1024 x 700).
    bar.setValue(bar.maximum() // 2)
    _settle(qtbot, window)
    assert cancel.visibleRegion().boundingRect().width() == cancel.width()
    assert not window.sweep_dock.progress.visibleRegion().isEmpty()
    before = (bar.value(), across.value())
    with qtbot.waitSignal(job.returned, timeout=60_000):
        qtbot.mouseClick(cancel, QtCore.Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: not cancel.isEnabled(), timeout=20_000)
    _settle(qtbot, window)
    assert "cancelled" in window.sweep_dock.status.text()
    assert (bar.value(), across.value()) == before  # the fields did not jump
    # The focus stays beside the disabled Cancel, on Start, in view.
    assert window.sweep_dock.start_button.hasFocus()
    assert not window.sweep_dock.start_button.visibleRegion().isEmpty()


def _series(last_step: int, n: int = ReadoutDock.WINDOW) -> np.ndarray:
    rng = np.random.default_rng(last_step % 1000)
    s = np.zeros((n, 5))
    s[:, 0] = np.arange(last_step - n + 1, last_step + 1)
    s[:, 2] = 1.5 + 0.5 * rng.random(n)
    s[:, 1] = 0.2 * s[:, 2]
    s[:, 3] = 0.1 + 0.01 * rng.random(n)
    s[:, 4] = 0.03 + 0.01 * rng.random(n)
    return s


def _ranges(dock) -> list[tuple[float, float]]:
    """The steps each strip chart shows: flow, speed."""
    return [tuple(plot.getViewBox().viewRange()[0]) for plot in (dock.flow_plot, dock.speed_plot)]


def _drawn_labels(axis) -> list[str]:
    """The tick labels the axis draws (pyqtgraph's own layout of them)."""
    return [text for _rect, text in tick_texts(axis)]


def test_strip_charts_show_the_same_steps_with_whole_step_labels(qtbot, window):
    dock = window.readout_dock
    dock.show()
    t = 112_102_345
    # Paused: both at once.
    dock.update_values(_series(t), 0.2, 10)
    assert _ranges(dock)[0] == _ranges(dock)[1] == (t - ReadoutDock.WINDOW + 1, t)
    # Running: in turn, each with the newest rows when its turn comes; the second chart of a
    # turn shows what the first did, so after each pair both show the same steps.
    for k in range(1, 6):
        newest = t + k * 200_000
        for j in range(2):
            drawn = dock.update_chart(_series(newest + j * 100_000), one=True)
            assert len(drawn) == 1
        flow, speed = _ranges(dock)
        assert flow == speed == (newest - ReadoutDock.WINDOW + 1, newest), k
    for plot in (dock.flow_plot, dock.speed_plot):
        qtbot.waitUntil(lambda plot=plot: plot.getAxis("bottom").geometry().width() > 100, timeout=2000)
    labels = _drawn_labels(dock.speed_plot.getAxis("bottom"))
    assert len(labels) >= 2, labels
    assert len(set(labels)) == len(labels), labels
    lo, hi = _ranges(dock)[1]
    for text in labels:
        assert text.isdigit(), labels  # whole steps: no 1.12102e+08
        assert lo - 1 <= int(text) <= hi + 1
    # The flow chart above shows the same steps: its ticks unlabelled, its view aligned.
    assert _drawn_labels(dock.flow_plot.getAxis("bottom")) == []
    assert dock.flow_plot.getAxis("left").width() == dock.speed_plot.getAxis("left").width()
    # The y labels do not crowd each other.
    left = _drawn_labels(dock.speed_plot.getAxis("left"))
    assert 2 <= len(left) <= max(2, dock.speed_plot.getViewBox().height() // 14)


def test_numbers_changing_do_not_change_any_size(qtbot, window):
    dock = window.readout_dock
    body = dock.widget().widget()
    dock.update_numbers(_series(1, 1), 0.2, 10)
    _settle(qtbot, window)
    geometry = {k: lab.geometry() for k, lab in dock.labels.items()}
    hint = body.sizeHint()
    for t, segments in ((9, 10), (2000, 10), (112_102_345, 10), (9_999_999_999, 6)):
        s = _series(t, min(t, ReadoutDock.WINDOW))
        s[-1, 1:] = (0.999999, 9.999999, 0.123456, 0.123456)
        dock.update_numbers(s, 0.999999, segments)
        _settle(qtbot, window)
        assert {k: lab.geometry() for k, lab in dock.labels.items()} == geometry, t
        assert body.sizeHint() == hint, t
        for lab in dock.labels.values():  # and the text fits the label
            assert lab.fontMetrics().horizontalAdvance(lab.text()) <= lab.contentsRect().width(), lab.text()
    # The inspector's heading keeps its height from running to paused and back.
    heading = window.inspector_dock.heading
    height = heading.height()
    _step_once(qtbot, window)
    _settle(qtbot, window)
    assert heading.height() == height and "R1–R4" in heading.text()


def test_docks_grow_with_the_window(qtbot, window):
    window.resize(1280, 800)
    _settle(qtbot, window)
    left, right = window.params_dock.width(), window.readout_dock.width()
    share = (left / window.width(), right / window.width())
    window.resize(1920, 1080)
    _settle(qtbot, window)
    qtbot.waitUntil(lambda: window.params_dock.width() > left, timeout=2000)
    grown = (window.params_dock.width() / window.width(), window.readout_dock.width() / window.width())
    assert grown == pytest.approx(share, abs=0.01)
    assert window.params_dock.width() > 1.4 * left and window.readout_dock.width() > 1.4 * right
    # ... and back, where they were.
    window.resize(1280, 800)
    _settle(qtbot, window)
    qtbot.waitUntil(lambda: window.params_dock.width() < 1.2 * left, timeout=2000)
    assert abs(window.params_dock.width() - left) <= 2 and abs(window.readout_dock.width() - right) <= 2
    # A dock resized by hand keeps its new share.
    window.resizeDocks([window.readout_dock], [right + 60], QtCore.Qt.Orientation.Horizontal)
    _settle(qtbot, window)
    qtbot.waitUntil(lambda: window.readout_dock.width() > right + 30, timeout=2000)
    wider = window.readout_dock.width()
    window.resize(1600, 800)
    _settle(qtbot, window)
    qtbot.waitUntil(lambda: window.readout_dock.width() > wider, timeout=2000)
    assert window.readout_dock.width() == pytest.approx(wider * 1600 / 1280, abs=3)


@pytest.mark.parametrize("between", [False, True])
def test_every_case_text_fits_the_inspector_at_once(qtbot, window, between):
    """The case changes with the selected vehicle and with every step while running: each case's
    text fits its label the moment it is set, before any layout pass. The display test at
    1366x768 once caught case 4b a line short: at a width where the shortest case takes one
    line and the longest two (``between``)."""
    from vdrgui.docks.inspector import CASE_TEXT

    _step_once(qtbot, window)
    label = window.inspector_dock.values["case"]
    texts = sorted(CASE_TEXT.values(), key=label.fontMetrics().horizontalAdvance)
    if between:  # the label as wide as the shortest text, and a little more
        window.resize(1366, 740)
        _settle(qtbot, window)
        wanted = label.fontMetrics().horizontalAdvance(texts[0]) + 8
        dock = window.inspector_dock
        window.resizeDocks([dock], [dock.width() + wanted - label.width()], QtCore.Qt.Orientation.Horizontal)
    label.setText(texts[0])  # laid out for the shortest case
    _settle(qtbot, window)
    height = label.height()
    if between:  # one line for the shortest, two for the longest
        fm, room = label.fontMetrics(), label.contentsRect().width()
        assert fm.horizontalAdvance(texts[0]) <= room < fm.horizontalAdvance(texts[-1]), room
    for text in texts:
        label.setText(text)  # no events processed in between
        assert label.heightForWidth(label.width()) <= label.height() == height, (text, label.width())


def test_the_pending_note_compares_the_fields_with_the_one_live_copy(qtbot, window):
    """Noise applies at once: the model answers with its new parameters, the dock shows them and
    notes nothing pending. Anything else waits for Reset, and the dock says so until then."""
    dock, c = window.params_dock, window.controller
    dock.fields["p"].setText("0.25")
    with qtbot.waitSignal(c.noise_changed, timeout=10_000):
        dock.fields["p"].editingFinished.emit()
    assert c.params.p == 0.25 and dock.pending.text() == ""
    cells = c.params.cells + 100
    dock.fields["cells"].setText(str(cells))
    dock.fields["cells"].editingFinished.emit()
    assert dock.pending.text() == "Changes apply on Reset (R)." and c.params.cells == cells - 100
    with qtbot.waitSignal(c.reset_done, timeout=10_000):
        dock.request_reset()
    assert c.params.cells == cells and c.params.p == 0.25 and dock.pending.text() == ""


def test_a_second_noise_edit_before_the_models_answer_is_not_lost(qtbot, window):
    """p = 0.5 then p = 1 again before the model has answered the first (it is busy, say): the
    second is sent too, and the model ends at p = 1 with the field showing 1."""
    dock, c = window.params_dock, window.controller
    p0 = c.params.p
    dock.fields["p"].setText("0.5")
    dock.fields["p"].editingFinished.emit()
    dock.fields["p"].setText(f"{p0:g}")  # no events in between: the answer has not come
    dock.fields["p"].editingFinished.emit()
    qtbot.waitUntil(lambda: c.params.p == p0 and dock._noise_sent is None, timeout=10_000)
    c.step(1)  # a round trip: every command before it has been handled and answered
    qtbot.waitSignal(c.stepped, timeout=10_000).wait()
    assert c.params.p == p0 and dock.value("p") == f"{p0:g}" and dock.pending.text() == ""


def test_an_export_after_a_live_noise_change_records_the_new_noise(qtbot, window, tmp_path):
    import json

    c = window.controller
    with qtbot.waitSignal(c.noise_changed, timeout=10_000):
        c.set_noise(p_by_speed=(0.5,) + (0.125,) * c.params.vmax)
    c.step(3)
    qtbot.waitUntil(lambda: c.buffer.time >= 3, timeout=10_000)
    assert window.files.export_series(tmp_path / "s.csv")
    recorded = json.loads((tmp_path / "s.json").read_text())["parameters"]["p_by_speed"]
    assert recorded == [0.5] + [0.125] * c.params.vmax


def test_a_refused_density_is_kept_when_the_focus_passes_through_n(qtbot, window):
    """"abc" typed in k, then Tab into N and a click on Apply & Reset (N loses the focus): k is
    not taken from N behind the user's back; the reset is refused under k."""
    dock = window.params_dock
    t = window.controller.buffer.time
    dock.fields["density"].setText("abc")
    dock.fields["density"].textEdited.emit("abc")
    dock.fields["density"].editingFinished.emit()
    dock.fields["vehicles"].editingFinished.emit()  # focus passes through N, not edited
    assert dock.value("density") == "abc"
    with qtbot.assertNotEmitted(dock.reset_requested):
        dock.request_reset()
    assert not dock.errors["density"].isHidden() and "got 'abc'" in dock.errors["density"].text()
    assert window.controller.buffer.time == t


def test_the_window_is_built_from_its_tables(window):
    """Every dock and tab is a row of vdrgui.window.docks (objectName, title, side, tabs, the View
    menu: the docks set none of them themselves); a dock added to the window without a row, or a
    row without its dock, fails here."""
    from vdrgui.window.docks import DOCKS, TABS, dock_named

    docks = window.findChildren(QtWidgets.QDockWidget)
    assert sorted(d.objectName() for d in docks) == sorted(row.name for row in DOCKS)
    for row in DOCKS:
        dock = getattr(window, row.attr)
        assert (dock.objectName(), dock.windowTitle()) == (row.name, row.title)
        assert window.dockWidgetArea(dock) == row.area
        if row.tabbed_with is not None:
            assert dock_named(window, row.tabbed_with) in window.tabifiedDockWidgets(dock), row.name
    menu = window.findChild(QtWidgets.QMenu, "menuView")
    listed = [a.text() for a in menu.actions()][: sum(row.in_view_menu for row in DOCKS)]
    assert listed == [row.title for row in DOCKS if row.in_view_menu]
    assert [window.tabs.tabToolTip(i) for i in range(window.tabs.count())] == [row.title for row in TABS]
    assert [window.tabs.isTabVisible(i) for i in range(window.tabs.count())] == [row.shown for row in TABS]
    assert window.tabs.widget(0).canvas is window.canvas


def test_the_main_window_only_composes():
    """MainWindow stays a composer (at most 300 lines, issue 22): what grows goes into a table
    (window/docks.py), the run router (window/runs.py) or a dock's own ``bind``."""
    import ast
    import inspect

    from vdrgui.window import mainwindow

    tree = ast.parse(inspect.getsource(mainwindow))
    (cls,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "MainWindow"]
    assert cls.end_lineno - cls.lineno + 1 <= 300
