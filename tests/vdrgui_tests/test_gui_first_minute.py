"""What a new user meets in the first minute (offscreen, pytest-qt): the speed box is the speed
run, "No" changes nothing, a ramp run stops where its figure ends, Reset keeps a paused model
paused, limits are said, presets say what they saved. Rates on a real display: test_display.py."""

import json
from dataclasses import replace

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from engine import __version__, experiments
from engine.files import presets
from engine.files import saved as saved_files
from engine.measure.diagram import trajectory
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec
from vdrgui.window import menus
from vdrgui.window.dialogs import with_suffix_of
from vdrgui.window.mainwindow import MainWindow
from vdrgui.workers.buffer import Pacer
from vdrgui.workers.live import REWIND_STEPS, LiveConfig

BASE = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.2, seed=3)


def small_spec(steps=300, vehicles=(10, 30, 50)):
    return SweepSpec(BASE, vehicles, Measurement(50, steps), curves=(Curve("p = 0.2", (("p", 0.2),)),))


def round_trip(qtbot, controller) -> int:
    """One step through the live worker, and the time it lands on. The worker handles commands
    in order and its signals arrive in order: when the step's comes back, every command sent
    before has been handled and what it said has arrived."""
    before = controller.buffer.time
    with qtbot.waitSignal(controller.stepped, timeout=20_000, check_params_cb=lambda t: t > before) as blocker:
        controller.step(1)
    return blocker.args[0]


# -- the pacer: exact arithmetic on a clock of our own ---------------------------------------------
def test_pacer_runs_the_rate_and_leaves_no_debt_or_credit_behind():
    pacer = Pacer(60.0)
    run = 0
    for i in range(600):  # 10 s on a 60 Hz clock of loop turns
        n = pacer.due(i / 60)
        pacer.ran(n)
        run += n
    assert run == 600  # the first step at once, then one per 1/60 s
    # Fast chunks run while no rate is set must not leave a debt once one is (the old freeze).
    pacer.set_rate(30.0)
    assert pacer.due(100.0) == 1
    pacer.ran(1)
    assert pacer.due(100.0 + 0.5 / 30) == 0 and pacer.wait(100.0 + 0.5 / 30) == pytest.approx(0.5 / 30)
    assert pacer.due(100.0 + 1 / 30) == 1
    # A stall of 2 s is not made up in a burst: at most 0.1 s of steps (+ 1) are due.
    pacer.ran(1)
    assert pacer.due(102.0) == int(30 * 0.1 + 1)


def test_the_speed_box_is_the_rate_from_launch_and_after_fast(qtbot):
    win = MainWindow(autorun=True, initial=LiveConfig(ModelParameters.create(300, vehicles=50), 0))
    qtbot.addWidget(win)
    win.show()
    c = win.controller
    qtbot.waitUntil(lambda: c.running, timeout=60_000)
    assert win.rate.currentData() == 60
    # At 60 steps/s the model takes a second for 60 more steps, and is not thousands ahead
    # when it has run them (it ran at 10^6/s before).
    qtbot.waitUntil(lambda: c.buffer.time >= 60, timeout=10_000)
    t0 = c.buffer.time
    qtbot.waitUntil(lambda: c.buffer.time >= t0 + 60, timeout=10_000)
    assert c.buffer.time < t0 + 1000
    win.set_rate(None)  # as fast as possible
    qtbot.waitUntil(lambda: c.buffer.time > 20_000, timeout=20_000)
    win.set_rate(30)
    # The first advance after the change may be the chunk in flight when the rate changed; the
    # rate is set before the next one, so 30 more steps after that run at 30 steps/s.
    t0 = c.buffer.time
    qtbot.waitUntil(lambda: c.buffer.time > t0, timeout=10_000)
    t1 = c.buffer.time
    qtbot.waitUntil(lambda: c.buffer.time >= t1 + 30, timeout=10_000)  # froze at 0 steps/s before
    assert c.running
    win.close()


def test_reset_keeps_a_paused_model_paused_and_a_running_one_running(qtbot, window):
    c = window.controller
    assert not c.running
    running = []
    c.running_changed.connect(running.append)
    with qtbot.waitSignal(c.reset_done, timeout=20_000):
        window.params_dock.request_reset()
    assert round_trip(qtbot, c) == 1  # the step after the reset: it never ran in between
    assert True not in running and not c.running
    c.run()
    qtbot.waitUntil(lambda: c.running)
    with qtbot.waitSignal(c.reset_done, timeout=20_000):
        window.params_dock.request_reset()
    qtbot.waitUntil(lambda: c.running and c.buffer.time > 0, timeout=10_000)


def test_a_ramp_run_pauses_where_its_ramp_ends_and_shows_p(qtbot, window):
    ts = experiments.get("tx-p-ramp").timespace[0]
    ramp = ts.params.ramp
    window.set_rate(None)
    messages = []
    window.controller.notice.connect(messages.append)
    window.start_live(LiveConfig(ts.params, ts.transient), run=True)
    end = ramp.start_step + ramp.duration
    qtbot.waitUntil(lambda: not window.controller.running and window.controller.buffer.time == end, timeout=20_000)
    qtbot.waitUntil(lambda: len(messages) == 1, timeout=20_000)  # the worker's last word at the end
    assert window.controller.buffer.time == end  # not one step past the figure
    assert f"t = {end}" in messages[-1]
    qtbot.waitUntil(lambda: "p = 1.000" in window.status_time.text(), timeout=5000)  # at the next frame
    window.controller.run()  # Run goes on past the end when asked
    qtbot.waitUntil(lambda: window.controller.buffer.time > end + 100, timeout=20_000)


def test_back_beyond_the_rewind_limit_says_so(qtbot, window):
    c = window.controller
    messages = []
    c.notice.connect(messages.append)
    c.step(REWIND_STEPS + 200)
    qtbot.waitUntil(lambda: c.buffer.time == REWIND_STEPS + 200, timeout=20_000)
    c.step_back(5000)
    qtbot.waitUntil(lambda: c.buffer.time == 200, timeout=20_000)
    # The notice is a queued signal from the engine's thread: it may come after the time.
    qtbot.waitUntil(lambda: bool(messages), timeout=5_000)
    assert f"went back {REWIND_STEPS}" in messages[-1]


def test_the_status_bar_shows_frames_per_second_only_while_running(qtbot, window):
    c = window.controller
    c.run()
    qtbot.waitUntil(lambda: "fps" in window.status_rate.text(), timeout=10_000)
    c.pause()
    qtbot.waitUntil(lambda: window.status_rate.text() == "", timeout=10_000)


def test_answering_no_changes_nothing_and_the_question_comes_only_while_a_sweep_runs(qtbot, window):
    asked = []
    window.confirm_replace = lambda: asked.append(1) or False
    window.runs.start(small_spec(steps=2_000_000), "fundamental", "long")
    running = window.sweep_controller.job
    qtbot.waitUntil(lambda: window.views["fundamental"].result is not None, timeout=20_000)
    before = {n: window.sweep_dock.value(n) for n in window.sweep_dock.fields}
    assert window.runs.load_experiment(experiments.get("m2")) is False
    assert len(asked) == 1
    assert {n: window.sweep_dock.value(n) for n in window.sweep_dock.fields} == before
    shown = window.views["fundamental"].result
    assert window.sweep_controller.job is running and shown.spec.measurement.steps == 2_000_000
    window.sweep_controller.cancel()
    qtbot.waitUntil(lambda: not running.is_running(), timeout=20_000)
    # A finished sweep is not running: no question.
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        window.runs.start(small_spec(), "fundamental", "short")
    assert window.runs.start(small_spec(), "order", "again") is True
    assert len(asked) == 1
    qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000).wait()


def test_opening_a_saved_sweep_while_one_runs_shows_the_opened_one(qtbot, window, tmp_path):
    saved = run_sweep(small_spec(vehicles=(20, 40)))
    path = tmp_path / "saved.npz"
    path.write_bytes(saved_files.save_sweep_bytes(saved, {"kind": "fundamental", "name": "saved"}))
    window.confirm_replace = lambda: True
    sweeps = window.sweep_controller
    window.runs.start(small_spec(steps=200_000, vehicles=tuple(range(5, 95, 5))), "fundamental", "long")
    qtbot.waitUntil(lambda: sweeps.result is not None and sweeps.result.completed.any(), timeout=30_000)
    running = sweeps.job
    # The running sweep's last signal comes after everything it still sends (points, its
    # cancelled result): none of it may be drawn over the opened file (a partial sweep was).
    with qtbot.waitSignal(running.finished, timeout=30_000):
        assert window.opening.open_sweep(path)
    qtbot.waitUntil(lambda: not sweeps.redraw_pending)
    shown = window.views["fundamental"].result
    assert shown.spec == saved.spec and shown.complete and sweeps.result is shown


def test_save_preset_says_what_it_saved(qtbot, window, tmp_path):
    window.sweep_dock.show_spec(small_spec(), "order")
    window.tabs.setCurrentIndex(1)  # the tab shown does not decide any more
    live_path, sweep_path = tmp_path / "live.json", tmp_path / "sweep.json"
    assert window.opening.save_preset(live_path, "live")
    assert "live parameters" in window.statusBar().full_message()
    assert window.opening.save_preset(sweep_path, "sweep")
    assert "sweep settings (order" in window.statusBar().full_message()
    assert presets.read_preset(live_path.read_text())["kind"] == "live"
    preset = presets.read_preset(sweep_path.read_text())
    assert preset["kind"] == "order" and preset["spec"] == small_spec()
    names = {a.objectName() for a in window.findChildren(QtGui.QAction)}
    assert {"actionSaveLivePreset", "actionSaveSweepPreset"} <= names


def test_about_names_the_version_and_the_paper_and_the_shortcuts_are_listed(qtbot, window, monkeypatch):
    seen = []
    monkeypatch.setattr(QtWidgets.QMessageBox, "about", lambda _w, title, text: seen.append(text))
    monkeypatch.setattr(QtWidgets.QMessageBox, "information", lambda _w, title, text: seen.append(text))
    window.findChild(QtGui.QAction, "actionAbout").trigger()
    window.findChild(QtGui.QAction, "actionShortcuts").trigger()
    assert __version__ in seen[0] and "Maerivoet" in seen[0] and "Physical Review E" in seen[0]
    keys = dict(menus.shortcut_rows(window))
    for key in ("Space", "R", "Right", "Left"):
        assert key in keys, keys
    assert "Space" in seen[1]


def test_the_report_lists_geometry_and_is_json(qtbot, window):
    from vdrgui.report import window_report

    report = window_report(window)
    json.dumps(report)
    assert set(report) >= {"screen", "window", "clipped"}
    assert all({"objectName", "text", "needed", "available"} <= set(c) for c in report["clipped"])


def test_an_export_name_gets_the_type_chosen_so_a_csv_never_becomes_its_own_sidecar():
    assert with_suffix_of("/d/data.json", "fd.csv") == "/d/data.json.csv"
    assert with_suffix_of("/d/data", "fd.csv") == "/d/data.csv"
    assert with_suffix_of("/d/Data.CSV", "fd.csv") == "/d/Data.CSV"
    assert with_suffix_of("/d/x.png", "timespace.png") == "/d/x.png"


@pytest.mark.parametrize("n", [0, -3, True, 2.5])
def test_step_counts_below_one_are_refused_not_taken_as_one(qtbot, window, n):
    with pytest.raises(ValueError):
        window.controller.step(n)
    with pytest.raises(ValueError):
        window.controller.step_back(n)
    assert round_trip(qtbot, window.controller) == 1  # nothing was sent before


@pytest.mark.parametrize("text", ["2", "abc"])
def test_a_bad_density_is_refused_under_its_field_and_kept_for_correction(qtbot, window, text):
    dock, c = window.params_dock, window.controller
    field = dock.fields["density"]
    field.setFocus()
    field.selectAll()
    qtbot.keyClicks(field, text)
    resets = []
    c.reset_done.connect(resets.append)
    qtbot.mouseClick(dock.reset_button, QtCore.Qt.MouseButton.LeftButton)  # Apply & Reset
    round_trip(qtbot, c)  # a reset sent by the click would have been handled before it
    assert resets == [] and c.params.vehicles == 20  # the model untouched
    assert field.text() == text  # kept for correction, not reverted
    assert "must be a number in [0, 1]" in dock.errors["density"].text()
    # Typing N instead makes N the source of the count: that reset goes through.
    vehicles = dock.fields["vehicles"]
    vehicles.setFocus()
    vehicles.selectAll()
    qtbot.keyClicks(vehicles, "30")
    with qtbot.waitSignal(c.reset_done, timeout=20_000):
        qtbot.mouseClick(dock.reset_button, QtCore.Qt.MouseButton.LeftButton)
    assert c.params.vehicles == 30 and field.text() == "0.3"


def test_progress_bar_and_text_agree_while_running_and_after_cancel(qtbot, window):
    dock = window.sweep_dock
    dock.running(True)
    dock.show_progress(209, 1000)  # 20.9 %: the bar said 20 %, the text 21 %
    bar = dock.progress
    assert bar.text() == "20%" and dock.status.text().startswith("20 %")
    window.confirm_replace = lambda: True
    sweeps = window.sweep_controller
    # Runs of the scalar kernel, finishing one by one (auto would run these 18 as one word).
    spec = replace(small_spec(steps=2_000_000, vehicles=tuple(range(5, 95, 5))), kernel="scalar")
    window.runs.start(spec, "fundamental", "long")
    qtbot.waitUntil(lambda: sweeps.result is not None and sweeps.result.completed.sum() >= 2, timeout=30_000)
    sweeps.cancel()
    qtbot.waitUntil(lambda: "cancelled" in dock.status.text(), timeout=30_000)
    kept, total = int(sweeps.result.completed.sum()), sweeps.result.completed.size
    assert f"{kept} of {total} runs kept ({int(100 * kept / total)} %)" in dock.status.text()
    # The bar stays at the work done (never back to the share of runs kept), as the text says.
    work = bar.value() // 10
    assert bar.text() == f"{work}%" and f"cancelled at {work} % of the work" in dock.status.text()
    assert work >= int(100 * kept / total)
    derived = window.views["fundamental"].derived.text()
    assert "appear when the sweep is done" not in derived and f"Stopped with {kept} of {total}" in derived


def test_starting_the_largest_sweep_does_not_hold_the_window(qtbot, window, monkeypatch):
    # The seeds of 200,000 runs (the engine's budget) take seconds to derive (it took ~5 s in
    # the window's thread): the empty result is made in the job's thread (shown on 20,000).
    import threading

    from engine.sweep.result import SweepResult
    from engine.sweep.spec import Curve as C

    made_in = []
    empty = SweepResult.empty.__func__
    monkeypatch.setattr(
        SweepResult, "empty", classmethod(lambda cls, spec: made_in.append(threading.current_thread()) or empty(cls, spec))
    )
    curves = tuple(C(f"p = {i / 200:g}", (("p", i / 200),)) for i in range(200))
    spec = SweepSpec(BASE, tuple(range(1, 101)), Measurement(10, 10), curves=curves)
    window.runs.start(spec, "fundamental", "huge")
    sweeps = window.sweep_controller
    job = sweeps.job
    qtbot.waitUntil(lambda: sweeps.result is not None, timeout=60_000)
    sweeps.cancel()
    qtbot.waitUntil(lambda: not job.is_running(), timeout=60_000)
    assert sweeps.result.seeds.shape == (200, 100, 1)
    assert made_in and threading.main_thread() not in made_in


def test_yes_to_replacing_a_sweep_asks_once_and_starts_the_new_one(qtbot, window):
    asked = []
    window.confirm_replace = lambda: asked.append(1) or True
    window.runs.start(small_spec(steps=2_000_000), "fundamental", "long")
    sweeps = window.sweep_controller
    old = sweeps.job
    qtbot.waitUntil(lambda: window.views["fundamental"].result is not None, timeout=20_000)
    exp = experiments.get("fd-normal")
    assert window.runs.load_experiment(experiments.get("fd-normal")) is True
    assert asked == [1]  # it asked a second time, and a second No lost both sweeps
    assert sweeps.job is not old and sweeps.job.spec == exp.sweep
    sweeps.cancel()
    qtbot.waitUntil(lambda: not sweeps.job.is_running() and not old.is_running(), timeout=30_000)


def test_a_time_space_preset_shows_the_diagram(qtbot, window):
    window.tabs.setCurrentIndex(1)
    window.sweep_dock.raise_()
    ts = experiments.get("tx-regions").timespace[3]
    with qtbot.waitSignal(window.controller.reset_done, timeout=20_000):
        window.load_timespace_preset(ts)
    assert window.tabs.currentIndex() == 0 and window.params_dock.isVisible()
    assert window.controller.params == ts.params


def test_the_table_highlights_the_inspected_vehicle_in_any_sort_order(qtbot, window):
    c, dock = window.controller, window.inspector_dock
    c.step(5)
    qtbot.waitUntil(lambda: c.buffer.time == 5 and dock.record is not None and dock.record.step == 5, timeout=20_000)

    def highlighted():
        rows = dock.table.selectionModel().selectedRows()
        return [dock.model.vehicle_at_row(i.row()) for i in rows]

    for column in (0, 4):  # vehicle, then another column
        dock.table.sortByColumn(column, QtCore.Qt.SortOrder.DescendingOrder)
        for vehicle in (3, 11):
            window.frames.select_vehicle(vehicle)
            qtbot.waitUntil(lambda v=vehicle: highlighted() == [v], timeout=5000)


def test_run_and_pause_take_the_same_room_in_the_toolbar(qtbot, window):
    button = window.toolbar.widgetForAction(window.acts["actionRun"])
    step = window.toolbar.widgetForAction(window.acts["actionStep"])
    x = step.x()
    window.controller.run()
    qtbot.waitUntil(lambda: button.text() == "Pause", timeout=10_000)
    window.toolbar.layout().activate()  # laid out for the new text
    assert step.x() == x  # the buttons after it no longer shift by 13 px
    window.controller.pause()
    qtbot.waitUntil(lambda: button.text() == "Run", timeout=10_000)
    window.toolbar.layout().activate()
    assert step.x() == x


def test_looking_back_while_paused_shows_the_selected_vehicles_trajectory(qtbot, window):
    c, canvas = window.controller, window.canvas
    c.step(400)
    qtbot.waitUntil(lambda: c.buffer.time == 400, timeout=20_000)
    canvas.set_follow(False)
    canvas.plot.getViewBox().setYRange(50, 150, padding=0)  # steps 50..150, long before now
    window.frames.select_vehicle(7)
    window.frames.refresh()
    xs, ys = canvas.trajectory.getData()
    assert xs is not None and np.isfinite(xs).sum() > 50  # it drew nothing when not at now
    # The line is vehicle 7's path: followed forward from its first drawn point with the
    # diagram itself, it ends where vehicle 7 is now.
    steps = np.round(np.asarray(ys)[np.isfinite(xs)] - 0.5).astype(int)
    cells = np.round(np.asarray(xs)[np.isfinite(xs)] - 0.5).astype(int)
    rows, first = c.buffer.rows(int(steps[0]), 400)
    assert first == steps[0] and np.all(rows[steps - first, cells] > 0)
    forward = trajectory(rows, 0, int(cells[0]), 5)
    assert forward[-1] == c.buffer.state()[1][7]


def test_every_bad_field_is_flagged_at_once(qtbot, window):
    dock, c = window.params_dock, window.controller
    for name, text in (("density", "abc"), ("seed", "1" * 30), ("vmax", "0")):
        field = dock.fields[name]
        field.setFocus()
        field.selectAll()
        qtbot.keyClicks(field, text)
    resets = []
    c.reset_done.connect(resets.append)
    qtbot.mouseClick(dock.reset_button, QtCore.Qt.MouseButton.LeftButton)
    round_trip(qtbot, c)  # a reset sent by the click would have been handled before it
    shown = {n for n, e in dock.errors.items() if not e.isHidden()}
    assert shown == {"density", "seed", "vmax"}  # one at a time, three presses, before
    assert resets == [] and dock.fields["seed"].text() == "1" * 30
    # Mended one by one, the others stay flagged until they are mended too.
    dock.fields["vmax"].setText("5")
    dock.validate()
    assert {n for n, e in dock.errors.items() if not e.isHidden()} == {"density", "seed"}
