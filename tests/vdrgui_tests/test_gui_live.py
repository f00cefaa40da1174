"""The live window (pytest-qt, offscreen): lifecycle, stepping exactly as the engine, step back,
invalid input, the inspector's case labels, exports and layout persistence."""

import subprocess
import sys

import numpy as np
import pytest
from PySide6 import QtCore, QtGui, QtWidgets

from engine.models import ModelParameters
from engine.render import palette as colors
from engine.simulation import Simulation
from vdrgui.window.mainwindow import MainWindow
from vdrgui.workers.live import LiveConfig

PARAMS = ModelParameters.create(300, density=0.2, p0=0.5, p=0.3, seed=5)


@pytest.fixture
def window(open_window):
    return open_window(PARAMS)


def _wait_time(qtbot, win, t):
    qtbot.waitUntil(lambda: win.controller.buffer.time == t, timeout=20_000)


def test_opens_with_stable_names_and_closes_without_threads(qtbot, window, qthreads):
    assert window.windowTitle() == "VDR-TCA Explorer — VDR-TCA"  # the live model named
    for name in ("parameterDock", "readoutDock", "inspectorDock"):
        assert window.findChild(QtWidgets.QDockWidget, name) is not None
    assert window.findChild(QtWidgets.QToolBar, "runToolbar") is not None
    assert window.findChild(QtWidgets.QTabWidget, "centralTabs") is not None
    window.close()
    assert qthreads.running() == []


def test_steps_and_step_back_match_the_engine_exactly(qtbot, window):
    ref = Simulation(PARAMS)
    states = {0: (ref.positions, ref.speeds)}
    for _ in range(60):
        ref.advance(1)
        states[ref.time] = (ref.positions, ref.speeds)
    c = window.controller
    c.step(1)
    _wait_time(qtbot, window, 1)
    c.step(49)
    _wait_time(qtbot, window, 50)
    t, x, v, record = c.buffer.state()
    assert np.array_equal(x, states[50][0]) and np.array_equal(v, states[50][1])
    assert record is not None and record.step == 50
    c.step_back(7)
    _wait_time(qtbot, window, 43)
    qtbot.waitUntil(lambda: c.buffer.state()[3] is not None and c.buffer.state()[3].step == 43)
    t, x, v, record = c.buffer.state()
    assert np.array_equal(x, states[43][0]) and np.array_equal(v, states[43][1])
    c.step(7)
    _wait_time(qtbot, window, 50)
    t, x, v, _ = c.buffer.state()
    assert np.array_equal(x, states[50][0]) and np.array_equal(v, states[50][1])
    # The diagram rows are the engine's configurations.
    rows, first = c.buffer.rows(41, 50)
    assert first == 41
    sim = Simulation(PARAMS)
    sim.advance(41)
    for j in range(10):
        assert np.array_equal(rows[j], sim.configuration())
        sim.advance(1)


def test_run_and_pause(qtbot, window):
    c = window.controller
    c.run()
    qtbot.waitUntil(lambda: c.buffer.time > 20, timeout=20_000)
    with qtbot.waitSignal(c.stepped, timeout=20_000) as paused:  # the pause says where it stopped
        c.pause()
    t = paused.args[0]
    assert not c.running and c.buffer.time == t
    ref = Simulation(PARAMS)
    ref.advance(t)
    assert np.array_equal(c.buffer.state()[1], ref.positions)
    # It stays there: one step more lands on t + 1 exactly.
    with qtbot.waitSignal(c.stepped, timeout=20_000) as stepped:
        c.step(1)
    assert stepped.args[0] == t + 1


@pytest.mark.parametrize("case", ["diagram shown", "other tab", "diagram never painted"])
def test_strip_charts_follow_a_run_with_the_diagram_shown_or_not(qtbot, window, case):
    # While running, a chart is redrawn after the diagram's frame is painted, at once when
    # another tab hides the diagram, and at the next tick when no paint came (a minimised
    # window): in every case both charts keep up with the run.
    window.tabs.setCurrentIndex(1 if case == "other tab" else 0)
    assert window.canvas.isVisible() == (case != "other tab")
    if case == "diagram never painted":
        window.canvas.painted.disconnect()
    c = window.controller
    c.set_rate(None)
    c.run()
    dock = window.readout_dock

    def charted(curve):
        x, _ = curve.getData()
        return -1 if x is None or len(x) == 0 else int(x[-1])

    for curve in (dock.flow_curve, dock.speed_curve):
        qtbot.waitUntil(lambda curve=curve: charted(curve) > 5000, timeout=20_000)
    first = {curve: charted(curve) for curve in (dock.flow_curve, dock.speed_curve)}
    for curve in first:
        qtbot.waitUntil(lambda curve=curve: charted(curve) > first[curve], timeout=20_000)
    c.pause()
    qtbot.waitUntil(lambda: not c.running)


@pytest.mark.parametrize("case", ["readouts closed", "charts never painted"])
def test_the_diagram_never_waits_long_for_a_chart(qtbot, window, case):
    # The diagram's frame after a chart waits for that chart's paint: never for a hidden chart,
    # and for one that is not painted (scrolled out of the dock) once, 0.1 s, then no more.
    if case == "readouts closed":
        window.readout_dock.close()
    else:
        for chart in (window.readout_dock.flow_plot, window.readout_dock.speed_plot):
            chart.painted.disconnect()
    waiting = []  # after each chart redraw: is the diagram's next frame held back?
    window.frames.chart_redrawn.connect(waiting.append)
    c = window.controller
    c.set_rate(None)
    c.run()
    qtbot.waitUntil(lambda: c.buffer.time > 1000, timeout=20_000)
    first = window.frames.drawn
    # Charts are redrawn at 5 Hz, in turn: 6 redraws take more than a second, and the diagram
    # goes on meanwhile.
    qtbot.waitUntil(lambda: len(waiting) >= 6, timeout=20_000)
    frames = window.frames.drawn - first
    c.pause()
    qtbot.waitUntil(lambda: not c.running)
    if case == "readouts closed":
        assert not any(waiting)
    else:
        assert waiting[:2] == [True, True] and not any(waiting[2:]) and frames >= 20


def test_invalid_parameter_is_refused_and_the_model_keeps_running(qtbot, window):
    c = window.controller
    c.set_rate(None)
    c.run()
    qtbot.waitUntil(lambda: c.buffer.time > 10, timeout=20_000)
    dock = window.params_dock
    field = dock.fields["p"]
    field.setText("1.5")
    field.editingFinished.emit()
    err = dock.errors["p"]
    assert not err.isHidden() and "[0, 1]" in err.text()
    t = c.buffer.time
    qtbot.waitUntil(lambda: c.buffer.time > t + 10, timeout=20_000)
    assert c.params.p == 0.3  # the live model was not touched
    resets = []
    c.reset_done.connect(resets.append)
    dock.request_reset()  # a reset with the bad value is refused too
    field.setText("0.9")
    field.editingFinished.emit()
    assert err.isHidden()
    # Noise applies live: the worker says so after handling every command sent before.
    qtbot.waitUntil(lambda: c.params.p == 0.9, timeout=20_000)
    assert resets == [] and c.buffer.time > t and c.running
    c.pause()


@pytest.mark.parametrize(
    "speed, gap, case",
    [(0, 0, "1"), (0, 3, "2"), (3, 0, "3"), (2, 4, "4a"), (4, 2, "4b")],
)
def test_inspector_case_labels_on_hand_made_configurations(qtbot, window, speed, gap, case):
    c = window.controller
    params = ModelParameters.create(40, vehicles=2, p0=0.0, p=1.0)
    c.reset(LiveConfig(params, 0))
    qtbot.waitUntil(lambda: c.buffer.params is not None and c.buffer.params.cells == 40)
    c.set_state([10, 10 + gap + 1], [speed, 0])
    with qtbot.waitSignal(c.stepped, timeout=20_000, check_params_cb=lambda t: t == 1):
        c.step(1)
    qtbot.waitUntil(lambda: c.buffer.state()[3] is not None, timeout=20_000)
    window.frames.select_vehicle(0)
    window.frames.refresh()
    text = window.inspector_dock.values["case"].text()
    assert text.startswith(f"case {case}:"), text
    rec = c.buffer.state()[3]
    assert window.inspector_dock.values["gap"].text() == str(gap) == str(rec.space_gap[0])
    assert window.inspector_dock.values["speed_after"].text() == str(rec.speed_after[0])


def test_click_in_the_diagram_selects_the_vehicle_and_follows_it(qtbot, window):
    c = window.controller
    c.step(30)
    _wait_time(qtbot, window, 30)
    t, x, v, _ = c.buffer.state()
    rows, first = c.buffer.rows(20, 20)
    cell = int(np.flatnonzero(rows[0])[3])  # a vehicle at step 20
    window.frames.select_at(20, cell)  # as a click on the diagram does
    assert window.frames.selected is not None
    # Going forward from step 20 with the engine finds the same vehicle.
    sim = Simulation(PARAMS)
    sim.advance(20)
    idx = int(np.flatnonzero(sim.positions == cell)[0])
    assert window.frames.selected == idx
    window.frames.refresh()
    xs, ys = window.canvas.trajectory.getData()
    assert xs is not None and np.isfinite(xs).sum() > 20
    # The strip's marker points at its current cell.
    marker = window.canvas.marker
    assert marker.isVisible() and marker.pos().x() + marker.getData()[0][0] == x[idx] + 0.5
    window.frames.select_vehicle(None)
    window.frames.refresh()
    assert not marker.isVisible()


def test_diagram_export_reads_back(qtbot, window, tmp_path):
    c = window.controller
    c.step(100)
    _wait_time(qtbot, window, 100)
    window.frames.refresh()
    path = tmp_path / "tx.png"
    assert window.files.export_png(path, whole=True)
    img = QtGui.QImage(str(path))
    rows, first = c.buffer.rows()
    assert (img.width(), img.height()) == (300, rows.shape[0])
    lut = colors.lookup_table(PARAMS.vmax)
    for r, col in [(0, 0), (5, 17), (rows.shape[0] - 1, 299), (50, 150)]:
        px = img.pixelColor(col, r)
        assert (px.red(), px.green(), px.blue()) == tuple(int(c) for c in lut[rows[r, col], :3])
    data = tmp_path / "tx.npz"
    assert window.files.export_data(data)
    with np.load(data) as z:
        assert np.array_equal(z["diagram"], rows) and int(z["first_step"]) == first
    series = tmp_path / "series.csv"
    assert window.files.export_series(series)
    # Written as `vdr-tca run` writes its series, and the same numbers: byte for byte the CSV
    # of the same run from the command line.
    from engine.cli import main

    cli = tmp_path / "cli.csv"
    argv = ["run", "--cells", "300", "--density", "0.2", "--p0", "0.5", "--p", "0.3", "--seed", "5"]
    assert main([*argv, "--transient", "0", "--steps", "100", "--out", str(cli)]) == 0
    assert series.read_bytes() == cli.read_bytes()
    s = np.genfromtxt(series, names=True, delimiter=",")
    assert s.dtype.names == ("step", "flow", "speed", "m1", "m2", "stopped_fraction") and s.size == 100
    assert (tmp_path / "series.json").exists() and (tmp_path / "tx.json").exists()
    from engine.files import atomic

    for name in ("series.csv", "tx.npz"):  # the sidecars vouch for their files (size, SHA-256)
        assert atomic.check_pair(tmp_path / name).ok, atomic.check_pair(tmp_path / name)


def test_layout_is_restored(qtbot, tmp_path):
    win = MainWindow(autorun=False, initial=LiveConfig(PARAMS, 0))
    qtbot.addWidget(win)
    win.show()
    qtbot.waitSignal(win.controller.reset_done, timeout=60_000).wait()
    win.inspector_dock.hide()
    win.close()
    again = MainWindow(autorun=False, initial=LiveConfig(PARAMS, 0))
    qtbot.addWidget(again)
    again.show()
    assert again.inspector_dock.isHidden()
    again.close()


def test_screenshot_command(tmp_path):
    out = tmp_path / "shot.png"
    proc = subprocess.run(
        [sys.executable, "-m", "vdrgui", "--screenshot", str(out), "--run-steps", "100"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    img = QtGui.QImage(str(out))
    assert (img.width(), img.height()) == (1280, 800)


def test_bad_command_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "vdrgui", "--preset", "nope", "--screenshot", str(tmp_path / "a.png")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2 and proc.stderr.startswith("vdrgui: error: --preset")
    proc = subprocess.run(
        [sys.executable, "-m", "vdrgui", "--history-mb", "0", "--screenshot", str(tmp_path / "a.png")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert (
        proc.returncode == 2
        and proc.stderr.strip() == "vdrgui: error: --history-mb: must be an integer from 1 to 65536"
    )


def test_the_live_history_takes_the_memory_it_is_given(qtbot):
    # vdrgui --history-mb: the diagram keeps as many rows as fit (1 MB at K = 300: 3,495 rows).
    win = MainWindow(autorun=False, initial=LiveConfig(PARAMS, 0), history_mb=1)
    qtbot.addWidget(win)
    win.show()
    with qtbot.waitSignal(win.controller.reset_done, timeout=60_000):
        pass
    assert win.controller.buffer.ring.shape == ((1 << 20) // 300, 300)
    win.close()


def test_closing_during_a_long_transient_stops_the_worker(qtbot, qthreads):
    huge = LiveConfig(ModelParameters.create(1000, density=0.3, p0=0.5, p=0.5), transient=10**9)
    win = MainWindow(autorun=False, initial=huge)
    qtbot.addWidget(win)
    win.show()
    # Once compiled, the window sends the reset; once the worker has taken it, it is in its
    # transient of 10^9 steps, which only the stop flag can end.
    qtbot.waitUntil(lambda: win.controller.is_ready, timeout=60_000)
    qtbot.waitUntil(lambda: win.controller.commands_waiting == 0, timeout=10_000)
    assert win.controller.buffer.params is None  # (the reset has not finished: it is running)
    win.close()
    assert qthreads.running() == []


def test_wide_lattice_runs_fast_and_steps_back_far(qtbot, monkeypatch):
    errors = []
    monkeypatch.setattr(QtWidgets.QMessageBox, "warning", lambda *a, **k: errors.append(a[2]))
    wide = ModelParameters.create(200_000, density=0.2, p0=0.5, p=0.5)
    win = MainWindow(autorun=False, initial=LiveConfig(wide, 0))
    qtbot.addWidget(win)
    win.show()
    qtbot.waitSignal(win.controller.reset_done, timeout=60_000).wait()
    c = win.controller
    assert c.buffer.factor > 1  # shown coarse-grained
    c.set_rate(100_000)
    c.run()
    qtbot.waitUntil(lambda: c.buffer.time > 300, timeout=60_000)
    c.pause()
    qtbot.waitUntil(lambda: not c.running)
    t = c.buffer.time
    c.step_back(250)
    qtbot.waitUntil(lambda: c.buffer.time == t - 250, timeout=60_000)
    c.step(1)
    qtbot.waitUntil(lambda: c.buffer.time == t - 249, timeout=60_000)
    win.frames.refresh()
    assert errors == []
    win.close()


class _RecordingPainter:
    """Stands in for a QPainter: records what the time axis draws."""

    def __init__(self):
        self.lines, self.texts = [], []

    def drawLine(self, a, b):
        self.lines.append((a.x(), a.y(), b.x(), b.y()))

    def drawText(self, rect, flags, text):
        self.texts.append((rect.center().y(), text))

    def fontMetrics(self):
        return QtGui.QFontMetrics(QtGui.QFont())

    def setRenderHint(self, *_):
        pass

    def setPen(self, *_):
        pass

    def setFont(self, *_):
        pass


def test_time_axis_labels_the_steps_shown(qtbot, window):
    from vdrgui.plots.axes import nice_ticks

    assert nice_ticks(580, 8) == (100, 20)
    assert nice_ticks(580, 2) == (500, 100)
    assert nice_ticks(37, 8) == (5, 1)
    assert nice_ticks(1.5e6, 8) == (2e5, 5e4)
    # Steps 990 .. 1570 shown, time running down: labels 1000 .. 1500 from top to bottom.
    vb = window.canvas.plot.getViewBox()
    vb.setRange(yRange=(990, 1570), padding=0)
    vb.prepareForPaint()
    axis = window.canvas.plot.getAxis("left")
    painter = _RecordingPainter()
    axis.paint(painter, None, None)
    ys = [y for y, _ in painter.texts]
    texts = [text for _, text in painter.texts]
    assert texts == [str(s) for s in range(1000, 1501, 100)]
    assert ys == sorted(ys) and len(set(ys)) == len(ys)
    # Each label sits where the view puts its step.
    for y, text in painter.texts:
        scene_y = vb.mapViewToScene(QtCore.QPointF(0, float(text))).y()
        assert abs(axis.mapToScene(QtCore.QPointF(0, y)).y() - scene_y) < 1.0
    assert len(painter.lines) == 1 + 29  # the axis line, a tick every 20 steps (1000 .. 1560)
    # Long runs and deep zooms: whole steps as integers, every label distinct.
    for lo, hi, first in (
        (1_233_990, 1_234_570, "1234000"),
        (1e8 - 10, 1e8 + 570, "100000000"),
        (1e6, 1e6 + 2, None),
    ):
        vb.setRange(yRange=(lo, hi), padding=0)
        vb.prepareForPaint()
        painter = _RecordingPainter()
        axis.paint(painter, None, None)
        texts = [text for _, text in painter.texts]
        assert len(texts) >= 3 and len(set(texts)) == len(texts) and "e" not in "".join(texts)
        assert first is None or texts[0] == first
        assert all(abs(float(t) - round(float(t), 1)) < 1e-9 for t in texts)


def test_a_ring_not_divisible_by_ten_resets_live_after_a_transient(qtbot):
    params = ModelParameters.create(101, vehicles=20, p0=0.5, p=0.3, seed=2)
    win = MainWindow(autorun=False, initial=LiveConfig(params, 50))
    qtbot.addWidget(win)
    win.show()
    failures = []
    win.controller.failed.connect(failures.append)
    with qtbot.waitSignal(win.controller.reset_done, timeout=60_000):
        pass
    assert win.controller.buffer.time == 50 and not failures
    win.controller.step(10)
    qtbot.waitUntil(lambda: win.controller.buffer.time == 60, timeout=20_000)
    win.close()


def test_the_worker_takes_its_commands_by_name_and_refuses_others(qtbot):
    """Each command of COMMANDS is a method of the worker; before the first reset only those of
    BEFORE_RESET act (a "run" is dropped); an unknown name is an error (the worker says it in
    ``failed`` and goes on)."""
    from vdrgui.workers.buffer import LiveBuffer
    from vdrgui.workers.live import BEFORE_RESET, COMMANDS, LiveWorker

    worker = LiveWorker(LiveBuffer())
    assert BEFORE_RESET < COMMANDS and all(callable(getattr(worker, f"_cmd_{name}")) for name in COMMANDS)
    worker._dispatch("run")  # no simulation yet: nothing to run
    assert not worker._running
    worker._dispatch("rate", 40.0)
    assert worker.pacer.rate == 40.0
    with pytest.raises(ValueError, match="unknown live command 'jump'"):
        worker._dispatch("jump", 3)
    worker._dispatch("reset", LiveConfig(ModelParameters.create(50, vehicles=5, seed=1)))
    worker._dispatch("step", 3)
    assert worker.buffer.time == 3
    with pytest.raises(ValueError, match="unknown live command"):
        worker._dispatch("stop")  # "stop" ends the loop in work(); it is no command to carry out
