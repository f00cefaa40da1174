"""The polish of issue 21 (P3) on the app's surfaces: progress and time left, every refused
field at once, the layout's rules, the phase view's texts, the live view's labels and help."""

import pytest
from PySide6 import QtCore, QtWidgets

from vdrgui.docks import forms
from vdrgui.docks.phase import PhaseDock
from vdrgui.docks.sweep import SweepDock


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


# -- every refused field at once -------------------------------------------------------------------
def _type(qtbot, field, text):
    field.setFocus()
    field.selectAll()
    qtbot.keyClicks(field, text)


@pytest.mark.parametrize("make", [SweepDock, PhaseDock], ids=["sweep", "phase"])
def test_every_bad_field_of_a_run_dock_is_refused_at_once_and_each_clears_when_fixed(qtbot, make):
    dock = make()
    qtbot.addWidget(dock)
    dock.show()
    started = []
    dock.start_requested.connect(lambda *a: started.append(a))
    _type(qtbot, dock.fields["densities"], "abc")
    _type(qtbot, dock.fields["p"], "1.5")
    _type(qtbot, dock.fields["steps"], "-3")
    dock.request_start()
    assert not started
    shown = {n for n, e in dock.errors.items() if not e.isHidden()}
    assert shown == {"densities", "p", "steps"}
    assert "[0, 1]" in dock.errors["p"].text()
    assert dock.status.text() == "not started: 3 fields need correcting"
    # Fixing p takes its refusal away as it is typed (not at the next Start); the others stay.
    _type(qtbot, dock.fields["p"], "0.5")
    qtbot.waitUntil(lambda: dock.errors["p"].isHidden(), timeout=2000)
    assert not dock.errors["densities"].isHidden() and not dock.errors["steps"].isHidden()
    _type(qtbot, dock.fields["densities"], "0.1:0.5:3")
    _type(qtbot, dock.fields["steps"], "100")
    qtbot.waitUntil(lambda: not dock.inputs.has_errors(), timeout=2000)
    dock.request_start()
    assert len(started) == 1


def test_a_refused_reset_says_so_in_the_status_bar_with_every_bad_field(qtbot, window):
    dock = window.params_dock
    _type(qtbot, dock.fields["density"], "abc")
    _type(qtbot, dock.fields["p"], "1.5")
    window.acts["actionReset"].trigger()
    shown = {n for n, e in dock.errors.items() if not e.isHidden()}
    assert {"density", "p"} <= shown
    assert window.statusBar().full_message().startswith("Reset refused: 2 fields need correcting")


# -- layout ----------------------------------------------------------------------------------------
def _arrangement(win):
    out = {}
    for dock in win.findChildren(QtWidgets.QDockWidget):
        out[dock.objectName()] = (
            win.dockWidgetArea(dock),
            dock.isFloating(),
            dock.isHidden(),
            sorted(d.objectName() for d in win.tabifiedDockWidgets(dock)),
        )
    out["toolbar"] = (win.toolBarArea(win.toolbar), win.toolbar.isHidden())
    return out


@pytest.mark.qt_log_ignore("This plugin does not support raise")  # (offscreen: a floating dock)
def test_view_reset_layout_brings_back_the_first_launch_layout(qtbot, window):
    first = _arrangement(window)
    sizes = (window.params_dock.width(), window.readout_dock.height())
    assert window.tabPosition(QtCore.Qt.DockWidgetArea.LeftDockWidgetArea) == QtWidgets.QTabWidget.TabPosition.North
    window.params_dock.setFloating(True)
    window.removeDockWidget(window.sweep_dock)
    window.addDockWidget(QtCore.Qt.DockWidgetArea.RightDockWidgetArea, window.sweep_dock)
    window.ring_dock.hide()
    window.readout_dock.setFloating(True)
    window.toolbar.hide()
    window.addToolBar(QtCore.Qt.ToolBarArea.LeftToolBarArea, window.toolbar)
    assert _arrangement(window) != first
    entries = [a.objectName() for a in window.findChild(QtWidgets.QMenu, "menuView").actions()]
    assert "actionResetLayout" in entries
    window.acts["actionResetLayout"].trigger()
    qtbot.wait(50)
    assert _arrangement(window) == first
    assert not window.params_dock.visibleRegion().isEmpty()  # Parameters in front, as at launch
    assert abs(window.params_dock.width() - sizes[0]) <= 2 and abs(window.readout_dock.height() - sizes[1]) <= 2


def test_the_detector_table_shows_every_column_and_whole_values_for_a_fast_model(qtbot, open_window):
    """A KKW's speeds reach 60.00 cells/step: the columns sized for the VDR-TCA's cut them to
    "59..."; and on a small screen's dock q and v̄t were hidden."""
    from engine import models
    from vdrgui.report import clipped_widgets

    win = open_window(models.get("kkw").create(4500, vehicles=50, seed=1))
    win.resize(1280, 740)  # the first window on a 1366 × 768 screen,
    win.reset_layout()  # its docks sized as on a first launch there
    dock = win.detector_dock
    dock.raise_()
    dock.apply_tcaplus()
    c = win.controller
    c.set_rate(None)
    c.run()
    qtbot.waitUntil(lambda: c.local.latest() is not None, timeout=30_000)  # (shown below)
    c.pause()
    for real in (False, True):
        win.acts["actionRealUnits"].setChecked(real)
        dock.show_readings()
        assert dock.hidden_columns == []
        speeds = [dock.table.item(r, 3).text() for r in range(3)]
        assert all(s and s != "–" for s in speeds)
        cut = [e for e in clipped_widgets(win) if e["objectName"] == "detectorTable"]
        assert cut == [], cut


# -- the phase view and the curves' labels ------------------------------------------------------------
def _two_branches():
    from engine.measure.measurement import Measurement
    from engine.models import ModelParameters
    from engine.sweep.spec import Curve, SweepSpec

    base = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.1, seed=1)
    curves = (Curve("free", (("init", "homogeneous"),)), Curve("jam", (("init", "jam"),)))
    return SweepSpec(base, (10, 20, 30, 40, 50, 60), Measurement(10, 10), curves=curves)


@pytest.mark.parametrize("drop, drawn", [(0.004, 0), (0.2, 3)])
def test_hysteresis_arrows_are_left_out_where_the_drop_is_shorter_than_they_are(qtbot, drop, drawn):
    import numpy as np
    import pyqtgraph as pg

    from engine.sweep import derived
    from vdrgui.plots.panels import FundamentalPanel

    spec = _two_branches()
    k = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    free = np.array([0.1, 0.2, 0.3, 0.5, 0.45, 0.4])  # capacity 0.5 at k = 0.4
    jam = np.array([0.1, 0.18, 0.28, 0.5 - drop, 0.5 - drop, 0.4])
    flow = np.vstack([free, jam])
    done = np.ones((2, 6, 1), bool)
    result = type("Result", (), {"spec": spec, "densities": k, "completed": done, "mean": lambda _s, _n: flow})()
    view = pg.GraphicsLayoutWidget()
    qtbot.addWidget(view)
    view.resize(500, 400)
    panel = FundamentalPanel("flow", view.addPlot())
    view.show()
    (loop,) = [v for v in derived.values(result, "kq") if v.name == "hysteresis"]
    panel._hysteresis(result, done.any(axis=2), [loop])
    arrows = [i for i in panel.plot.items if isinstance(i, pg.ArrowItem)]
    assert len(arrows) == drawn


def test_a_density_sweeps_curve_labels_leave_n_out():
    from engine.measure.measurement import Measurement
    from engine.models import ModelParameters
    from engine.sweep.derived import curve_labels
    from engine.sweep.spec import Curve, SweepSpec

    base = ModelParameters.create(300, vehicles=0, seed=1)
    spec = SweepSpec(base, (10, 20), Measurement(10, 10), curves=(Curve("", ()),))
    (label,) = curve_labels(spec)
    assert label.startswith("K=300, vmax=5") and "N=" not in label
    assert "N=0" in base.label()  # (a live run's parameters say their N)


# -- the live view --------------------------------------------------------------------------------
def _x_range(plot):
    return plot.getViewBox().viewRange()[0]


def test_the_strip_charts_start_again_after_a_reset_while_paused(qtbot, window):
    c = window.controller
    with qtbot.waitSignal(c.stepped, timeout=20_000, check_params_cb=lambda t: t >= 400):
        c.step(400)
    qtbot.waitUntil(lambda: _x_range(window.readout_dock.speed_plot)[1] >= 399, timeout=5000)
    with qtbot.waitSignal(c.reset_done, timeout=20_000):
        window.params_dock.request_reset()
    assert not c.running
    for plot in (window.readout_dock.flow_plot, window.readout_dock.speed_plot):
        qtbot.waitUntil(lambda p=plot: _x_range(p)[1] < 399, timeout=5000)


def test_the_inspector_names_the_selected_vehicle_while_it_runs(qtbot, window):
    c, insp = window.controller, window.inspector_dock
    c.run()
    window.frames.select_vehicle(0)
    qtbot.waitUntil(lambda: c.buffer.time > 5, timeout=10_000)
    qtbot.wait(200)  # a few frames
    assert insp.selected == 0 and window.canvas.isVisible()
    qtbot.waitUntil(lambda: insp.values["vehicle"].text() == "0", timeout=3000)
    c.pause()


def test_the_rate_text_says_what_runs_and_what_the_engine_could_do():
    from vdrgui.window.frames import rate_text

    steps = [(10.0, 1000), (10.5, 1030), (11.0, 1060)]  # 60 steps/s
    text = rate_text(steps, {"steps": 31_140, "busy_s": 10.0}, 38)
    assert text == "60 steps/s (the engine could do 3,114) · 38 fps"


def test_the_status_bar_shows_the_rate_run_while_running(qtbot, window):
    c = window.controller
    window.set_rate(30)
    c.run()
    qtbot.waitUntil(lambda: "could do" in window.status_rate.text(), timeout=10_000)
    qtbot.wait(1500)
    run = int(window.status_rate.text().split()[0].replace(",", ""))
    c.pause()
    assert 20 <= run <= 40  # the Speed box's 30 steps/s, not the engine's busy rate


@pytest.mark.parametrize("model_id, offered", [("tasep", False), ("ca184", False), ("tt", True), ("vdr-tca", True)])
def test_an_initial_speed_is_offered_only_to_a_model_whose_rule_reads_speeds(qtbot, model_id, offered):
    """TASEP's and rule 184's vehicles have no speed to start from (their rules read none: the
    registry fixes v0); the Takayasu-Takayasu slow-to-start at vmax = 1 does read it."""
    from vdrgui.docks.parameters import ParameterDock

    for form in ("live", "sweep", "phase"):
        assert any(f.name == "v0" for _, f in forms.form_fields(form, model_id)) == offered
    dock = ParameterDock()
    qtbot.addWidget(dock)
    dock.show_model(model_id)
    assert ("v0" in dock.fields) == offered
    params = dock.build()[0]
    assert params.v0 == "vmax"


def test_the_shortcuts_dialog_says_what_a_focused_field_takes_and_ctrl_click(qtbot, window):
    from vdrgui.window import menus

    rows = menus.shortcut_rows(window)
    focus = [what for keys, what in rows if "R" in keys.split(", ") and "Space" in keys]
    assert focus and "text field has the keyboard focus" in focus[0]
    assert any(keys == "Ctrl+click" and "detector" in what for keys, what in rows)
    # And it is true: a key R in a focused field types, it does not reset.
    field = window.params_dock.fields["seed"]
    field.setFocus()
    resets = []
    window.controller.reset_done.connect(resets.append)
    qtbot.keyClick(field, QtCore.Qt.Key.Key_R)
    qtbot.wait(300)
    assert resets == [] and "r" in field.text().lower()


def test_the_report_finds_a_choice_cut_once_chosen_and_a_cut_table_cell(qtbot):
    from vdrgui.report import clipped_widgets

    window = QtWidgets.QWidget()
    qtbot.addWidget(window)
    lay = QtWidgets.QVBoxLayout(window)
    combo = QtWidgets.QComboBox(objectName="narrowCombo")
    combo.addItems(["Capacity", "Capacity drop [veh/step]"])
    combo.setSizeAdjustPolicy(QtWidgets.QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
    combo.setMinimumContentsLength(8)
    combo.setFixedWidth(combo.minimumSizeHint().width())
    table = QtWidgets.QTableWidget(2, 1, objectName="narrowTable")
    table.setItem(0, 0, QtWidgets.QTableWidgetItem("59.70"))
    table.setItem(1, 0, QtWidgets.QTableWidgetItem("1"))
    table.horizontalHeader().resizeSection(0, table.fontMetrics().horizontalAdvance("59") + 2)
    lay.addWidget(combo)
    lay.addWidget(table)
    window.show()
    qtbot.waitExposed(window)
    found = {(e["objectName"], e["text"], e["what"]) for e in clipped_widgets(window)}
    assert ("narrowCombo", "Capacity drop [veh/step]", "choice cut when chosen") in found
    assert ("narrowTable", "59.70", "table cell") in found
    assert not any(e[1] in ("Capacity", "1") for e in found)


def test_the_phase_maps_choice_shows_every_quantity_whole(qtbot):
    from vdrgui.report import clipped_widgets
    from vdrgui.views.phase import PhaseView

    view = PhaseView()
    qtbot.addWidget(view)
    view.content.show()
    view.resize(620, 500)  # the centre of the first window on a 1366 × 768 screen
    view.show()
    qtbot.waitExposed(view)
    cut = [e for e in clipped_widgets(view) if e["objectName"] == "phaseQuantity"]
    assert cut == [], cut


def _rows_above(dock_inputs):
    """The names of the shown rows whose label is above its field (not beside it)."""
    above = []
    for name, label in dock_inputs.labels.items():
        box = dock_inputs.boxes[name]
        if label.isVisible() and box.isVisible() and label.geometry().right() >= box.geometry().left():
            above.append(name)
    return above


@pytest.mark.parametrize("model_id", ["kkw", "vdr-tca", "tasep"])
def test_every_form_puts_each_label_beside_its_field(qtbot, open_window, model_id):
    from engine import models

    win = open_window(models.get(model_id).create(None, vehicles=20) if model_id != "vdr-tca" else
                      models.get(model_id).create(300, vehicles=20))  # fmt: skip
    win.resize(1280, 740)  # the first window on a 1366 × 768 screen,
    win.reset_layout()  # its docks sized as on a first launch there
    win.sweep_dock.show_model(model_id)
    win.phase_dock.show_model(model_id)
    for dock, inputs in (
        (win.params_dock, win.params_dock.inputs),
        (win.sweep_dock, win.sweep_dock.inputs),
        (win.sweep_dock, win.sweep_dock.compute.form),
        (win.phase_dock, win.phase_dock.inputs),
        (win.detector_dock, win.detector_dock.inputs),
    ):
        dock.raise_()
        qtbot.wait(20)
        assert _rows_above(inputs) == [], dock.objectName()
    # A narrow dock puts every label above its field, not some.
    win.resizeDocks([win.params_dock], [230], QtCore.Qt.Orientation.Horizontal)
    win.params_dock.raise_()
    qtbot.wait(20)
    shown = [n for n in win.params_dock.inputs.labels if win.params_dock.inputs.labels[n].isVisible()]
    assert sorted(_rows_above(win.params_dock.inputs)) == sorted(shown)


def test_apply_and_reset_stay_in_view_under_a_long_form(qtbot, open_window):
    from engine import models

    win = open_window(models.get("kkw").create(None, vehicles=20))
    win.resize(1280, 560)  # shorter than the form
    dock = win.params_dock
    dock.raise_()
    dock.fields["p"].setText("0.3")
    dock._update_pending()
    qtbot.wait(20)
    assert dock.scroll.verticalScrollBar().maximum() > 0  # the fields scroll (KKW's are many)
    for widget in (dock.reset_button, dock.pending):
        assert not dock.scroll.isAncestorOf(widget)
        assert not widget.visibleRegion().isEmpty()
    assert dock.pending.text() == "Changes apply on Reset (R)."


def test_the_focus_row_names_only_keys_a_field_takes(qtbot, window):
    from vdrgui.window import menus

    rows = menus.shortcut_rows(window)
    (keys,) = [k for k, what in rows if "keyboard focus" in what]
    assert set(keys.split(", ")) == {"Left", "R", "Right", "Space"}  # not F1, not Ctrl+Q


def test_the_parameters_dock_refuses_every_bad_field_before_the_model_runs_too(qtbot):
    from vdrgui.docks.parameters import ParameterDock

    dock = ParameterDock()  # no live model yet (live_params() is None)
    qtbot.addWidget(dock)
    dock.show()
    refused = []
    dock.reset_refused.connect(refused.append)
    _type(qtbot, dock.fields["cells"], "abc")
    _type(qtbot, dock.fields["p"], "1.5")
    dock.request_reset()
    shown = {n for n, e in dock.errors.items() if not e.isHidden()}
    assert {"cells", "p"} <= shown
    assert refused and refused[0].startswith("Reset refused: 2 fields need correcting")
