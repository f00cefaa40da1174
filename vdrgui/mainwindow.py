"""The main window: the time-space canvas in the centre, parameter, readout and inspector docks,
run controls, menus, exports; window layout persisted with QSettings.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from engine import __version__, experiments
from engine.diagram import trajectory, vehicle_index
from engine.formats import FileFormatError
from engine.outputs import AtomicOutputs
from engine.parameters import ModelParameters
from engine.presets import preset_text, read_preset_file
from engine.saved_sweeps import load_sweep
from engine.sweep.result import SweepResult

from . import export
from .canvas import SpeedLegend, TimeSpaceView
from .inspector_dock import InspectorDock
from .live import HISTORY_BUDGET_BYTES, LiveConfig, LiveController, live_segments
from .params_dock import ParameterDock
from .readout_dock import ReadoutDock
from .results_view import ResultsView
from .sweep import SweepJob, shutdown_spare
from .sweep_dock import SweepDock

#: The first thing a new user sees: the paper's Fig. 2 (a compact jam forms from free flow).
DEFAULT_RUN = experiments.get("tx-normal").timespace[0]

RATES = (
    ("1 step/s", 1),
    ("10 steps/s", 10),
    ("30 steps/s", 30),
    ("60 steps/s", 60),
    ("200 steps/s", 200),
    ("1,000 steps/s", 1000),
    ("10,000 steps/s", 10_000),
    ("100,000 steps/s", 100_000),
    ("as fast as possible", None),
)


def open_settings() -> QtCore.QSettings:
    """The app's settings; ``VDRGUI_SETTINGS`` names an ini file instead (tests, portable use)."""
    path = os.environ.get("VDRGUI_SETTINGS")
    if path:
        return QtCore.QSettings(path, QtCore.QSettings.Format.IniFormat)
    return QtCore.QSettings("VDR-TCA", "Explorer")


class MainWindow(QtWidgets.QMainWindow):
    def __init__(
        self,
        *,
        autorun: bool = True,
        initial: LiveConfig | None = None,
        history_mb: int | None = None,
        size: tuple[int, int] | None = None,
    ):
        super().__init__()
        self._size = size  # None: the default size, fitted to the screen
        # Workers run Python between their (GIL-free) kernel calls; a short switch interval lets
        # the GUI thread take the GIL back within a millisecond instead of the default five.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.001))
        self.setObjectName("mainWindow")
        self.setWindowTitle("VDR-TCA Explorer")
        self.settings = open_settings()
        self.controller = LiveController(
            self, HISTORY_BUDGET_BYTES if history_mb is None else history_mb << 20
        )
        # The engine's thread starts once the window has had its first paint.
        QtCore.QTimer.singleShot(50, self.controller, self.controller.start)
        self.autorun = autorun
        #: False for unattended runs (--screenshot): errors go to stderr instead of a dialog.
        self.interactive = True
        self.selected: int | None = None
        self._version = -1
        self._frames: list[float] = []
        self._slow_refresh = 0.0
        self._chart_tick = False  # a strip chart on every other 10 Hz tick
        self._chart_after_paint = False  # a chart to redraw once the diagram's frame is painted
        self._chart_in_flight: float | None = None  # a chart redrawn, its paint not yet done
        self._chart_waited = None  # ... that chart
        self._charts_unpainted: set = set()  # charts whose last paint never came (scrolled away)
        self._segments = 10
        self._initial = initial or LiveConfig(DEFAULT_RUN.params, DEFAULT_RUN.transient)

        # centre
        self.tabs = FittingTabs()
        self.tabs.setObjectName("centralTabs")
        tx_page = QtWidgets.QWidget()
        tx_page.setObjectName("timeSpacePage")
        lay = QtWidgets.QVBoxLayout(tx_page)
        lay.setContentsMargins(2, 2, 2, 2)
        self.canvas = TimeSpaceView()
        self.legend = SpeedLegend()
        lay.addWidget(self.canvas, 1)
        lay.addWidget(self.legend)
        self.tabs.add(tx_page, "Time-space diagram", "Time-space")
        self.views: dict[str, ResultsView] = {}
        for kind, title, short in (
            ("fundamental", "Fundamental diagrams", "Fundamental"),
            ("distributions", "Distributions", "Distributions"),
            ("order", "Order parameters", "M1, M2"),
        ):
            view = ResultsView(kind)
            view.point_clicked.connect(lambda c, j, k=kind: self.open_point_live(k, c, j))
            view.export_requested.connect(lambda what, k=kind: self._export_view(k, what))
            self.views[kind] = view
            self.tabs.add(view, title, short)
        self.setCentralWidget(self.tabs)
        self.job: SweepJob | None = None
        self._old_jobs: list[SweepJob] = []
        self.sweep_result: SweepResult | None = None
        self._sweep_dirty = False
        #: Asked before a running sweep is cancelled for a new one; tests replace it.
        self.confirm_replace = lambda: self._ask_about_sweep(
            "A sweep is still running. Cancel it and start the new one?"
        )
        #: Asked before the window closes while a sweep computes (its runs would be lost).
        self.confirm_close = lambda: self._ask_about_sweep(
            "A sweep is still running; its results so far would be lost. Quit anyway?"
        )

        # docks
        self.params_dock = ParameterDock(self)
        self.readout_dock = ReadoutDock(self)
        self.inspector_dock = InspectorDock(self)
        self.sweep_dock = SweepDock(self)
        self.addDockWidget(QtCore.Qt.DockWidgetArea.LeftDockWidgetArea, self.params_dock)
        self.addDockWidget(QtCore.Qt.DockWidgetArea.LeftDockWidgetArea, self.sweep_dock)
        self.tabifyDockWidget(self.params_dock, self.sweep_dock)
        self.params_dock.raise_()
        self.addDockWidget(QtCore.Qt.DockWidgetArea.RightDockWidgetArea, self.readout_dock)
        self.addDockWidget(QtCore.Qt.DockWidgetArea.RightDockWidgetArea, self.inspector_dock)

        self._build_actions()
        self._build_toolbar()
        self._build_menus()
        self._build_status()
        self._connect()
        self.params_dock.show_params(self._initial.params, self._initial.transient)
        self.canvas.configure(self._initial.params.cells, self._initial.params.vmax, 1)
        self.legend.set_vmax(self._initial.params.vmax)

        # The display follows the engine at up to 66 frames/s: a precise 15 ms timer (a coarse
        # one may fire 5 % late, below 60 frames/s); a frame's work takes about half of it.
        self.timer = QtCore.QTimer(self)
        self.timer.setObjectName("displayTimer")
        self.timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
        self.timer.setInterval(15)
        self.timer.timeout.connect(self.refresh)
        self.timer.start()
        self._restore_layout()

    # -- construction ------------------------------------------------------------------------
    def _action(self, name, text, slot, shortcut=None, checkable=False, tip=""):
        a = QtGui.QAction(text, self)
        a.setObjectName(name)
        if shortcut:
            a.setShortcut(QtGui.QKeySequence(shortcut))
        a.setCheckable(checkable)
        a.setToolTip(tip or text)
        a.setStatusTip(tip or text)
        (a.toggled if checkable else a.triggered).connect(slot)
        self.addAction(a)
        return a

    def _build_actions(self):
        c = self.controller
        self.act_run = self._action(
            "actionRun", "Run", lambda: c.toggle(), "Space", tip="Run / pause (Space)"
        )
        self.act_step = self._action("actionStep", "Step", lambda: c.step(1), "Right", tip="One step (→)")
        self.act_back = self._action(
            "actionBack",
            "Back",
            lambda: c.step_back(1),
            "Left",
            tip="One step back, exactly (←); up to 1000 steps",
        )
        self.act_step_n = self._action(
            "actionStepN", "Step N", lambda: c.step(self.step_n.value()), tip="Run N steps, then pause"
        )
        self.act_back_n = self._action(
            "actionBackN", "Back N", lambda: c.step_back(self.step_n.value()), tip="Go N steps back, exactly"
        )
        self.act_reset = self._action(
            "actionReset",
            "Reset",
            self.params_dock.request_reset,
            "R",
            tip="Apply the parameters and restart from t = 0 (R)",
        )
        self.act_follow = self._action(
            "actionFollow",
            "Follow",
            self.canvas.set_follow,
            checkable=True,
            tip="Keep the newest step in view (panning switches it off)",
        )
        self.act_follow.setChecked(True)
        self.act_units = self._action(
            "actionRealUnits",
            "km / s",
            self._set_units,
            checkable=True,
            tip="Axes in km and s instead of cells and steps",
        )
        self.act_png = self._action("actionExportPng", "Export diagram as PNG…", self.export_png_dialog)
        self.act_npz = self._action("actionExportData", "Export diagram data (npz)…", self.export_data_dialog)
        self.act_csv = self._action(
            "actionExportSeries", "Export live series (CSV)…", self.export_series_dialog
        )
        self.act_quit = self._action("actionQuit", "Quit", self.close, QtGui.QKeySequence.StandardKey.Quit)
        self.act_open_sweep = self._action("actionOpenSweep", "Open saved sweep…", self.open_sweep_dialog)
        self.act_save_live_preset = self._action(
            "actionSaveLivePreset",
            "Save live parameters as preset…",
            lambda: self.save_preset_dialog("live"),
            tip="Save the Parameters dock (the live run's model, seed and transient) as a preset file",
        )
        self.act_save_sweep_preset = self._action(
            "actionSaveSweepPreset",
            "Save sweep settings as preset…",
            lambda: self.save_preset_dialog("sweep"),
            tip="Save the Sweep dock (experiment, densities, families, measurement) as a preset file",
        )
        self.act_load_preset = self._action("actionLoadPreset", "Load preset…", self.load_preset_dialog)

    def _build_toolbar(self):
        tb = QtWidgets.QToolBar("Run controls")
        tb.setObjectName("runToolbar")
        tb.setMovable(True)
        for a in (self.act_run, self.act_step, self.act_back):
            tb.addAction(a)
        # Run and Pause take the same room: the buttons after it do not shift when it changes.
        run_button = tb.widgetForAction(self.act_run)
        widths = []
        for text in ("Pause", "Run"):
            run_button.setText(text)
            widths.append(run_button.sizeHint().width())
        run_button.setMinimumWidth(max(widths))
        tb.addSeparator()
        self.step_n = QtWidgets.QSpinBox()
        self.step_n.setObjectName("stepNSpin")
        self.step_n.setRange(1, 1_000_000)
        self.step_n.setValue(100)
        self.step_n.setToolTip("N for Step N / Back N")
        tb.addWidget(self.step_n)
        tb.addAction(self.act_step_n)
        tb.addAction(self.act_back_n)
        tb.addSeparator()
        tb.addAction(self.act_reset)
        tb.addSeparator()
        tb.addWidget(QtWidgets.QLabel(" Speed "))
        self.rate = QtWidgets.QComboBox()
        self.rate.setObjectName("rateCombo")
        for text, value in RATES:
            self.rate.addItem(text, value)
        self.rate.setCurrentIndex(3)
        self.rate.currentIndexChanged.connect(lambda _i: self.controller.set_rate(self.rate.currentData()))
        tb.addWidget(self.rate)
        tb.addWidget(QtWidgets.QLabel(" Window "))
        self.window_steps = QtWidgets.QSpinBox()
        self.window_steps.setObjectName("windowSpin")
        self.window_steps.setRange(50, 20_000)
        self.window_steps.setValue(580)
        self.window_steps.setSuffix(" steps")
        self.window_steps.valueChanged.connect(self.canvas.set_visible_steps)
        self.window_steps.valueChanged.connect(self._redraw_soon)
        tb.addWidget(self.window_steps)
        tb.addSeparator()
        tb.addAction(self.act_follow)
        tb.addAction(self.act_units)
        self.addToolBar(tb)
        self.toolbar = tb

    def _build_menus(self):
        mb = self.menuBar()
        f = mb.addMenu("&File")
        f.setObjectName("menuFile")
        for a in (self.act_png, self.act_npz, self.act_csv):
            f.addAction(a)
        f.addSeparator()
        for a in (self.act_open_sweep, self.act_save_live_preset, self.act_save_sweep_preset, self.act_load_preset):
            f.addAction(a)
        f.addSeparator()
        f.addAction(self.act_quit)
        r = mb.addMenu("&Run")
        r.setObjectName("menuRun")
        for a in (
            self.act_run,
            self.act_step,
            self.act_back,
            self.act_step_n,
            self.act_back_n,
            self.act_reset,
        ):
            r.addAction(a)
        p = mb.addMenu("&Presets")
        p.setObjectName("menuPresets")
        for exp in experiments.EXPERIMENTS.values():
            if exp.sweep is not None:
                a = QtGui.QAction(f"{exp.name}: {exp.title}", self)
                a.setObjectName(f"preset_{exp.name}")
                a.triggered.connect(lambda _c=False, e=exp: self.load_experiment(e))
                p.addAction(a)
            for i, ts in enumerate(exp.timespace):
                a = QtGui.QAction(f"{exp.name}: {ts.label}", self)
                a.setObjectName(f"preset_{exp.name}_{i}")
                a.triggered.connect(lambda _c=False, t=ts: self.load_timespace_preset(t))
                p.addAction(a)
        v = mb.addMenu("&View")
        v.setObjectName("menuView")
        for dock in (self.params_dock, self.sweep_dock, self.readout_dock, self.inspector_dock):
            v.addAction(dock.toggleViewAction())
        v.addAction(self.toolbar.toggleViewAction())
        v.addSeparator()
        v.addAction(self.act_follow)
        v.addAction(self.act_units)
        h = mb.addMenu("&Help")
        h.setObjectName("menuHelp")
        shortcuts = QtGui.QAction("Keyboard shortcuts", self)
        shortcuts.setObjectName("actionShortcuts")
        shortcuts.setShortcut(QtGui.QKeySequence(QtGui.QKeySequence.StandardKey.HelpContents))
        shortcuts.triggered.connect(self._show_shortcuts)
        h.addAction(shortcuts)
        about = QtGui.QAction("About VDR-TCA Explorer", self)
        about.setObjectName("actionAbout")
        about.triggered.connect(self._about)
        h.addAction(about)

    def _build_status(self):
        sb = self.statusBar()
        sb.setObjectName("statusBar")
        self.status_state = QtWidgets.QLabel("compiling the engine…")
        self.status_state.setObjectName("statusState")
        self.status_time = QtWidgets.QLabel("")
        self.status_rate = QtWidgets.QLabel("")
        # Fixed widths: changing numbers must not re-layout the window at every update.
        for w, width in ((self.status_state, 150), (self.status_time, 110), (self.status_rate, 300)):
            w.setMinimumWidth(width)
            sb.addPermanentWidget(w)

    def _connect(self):
        c = self.controller
        c.compiled.connect(self._on_compiled)
        c.failed.connect(self._on_failed)
        c.running_changed.connect(self._on_running)
        c.reset_done.connect(self._on_reset)
        c.noise_changed.connect(lambda p: self.params_dock.show_params(p, self._initial.transient))
        c.notice.connect(lambda text: self.statusBar().showMessage(text, 15000))
        self.params_dock.reset_requested.connect(self.start_live)
        self.params_dock.noise_edited.connect(lambda ch: self.controller.set_noise(**ch))
        self.canvas.cell_clicked.connect(self._cell_clicked)
        self.canvas.painted.connect(self._diagram_painted)
        for chart in (self.readout_dock.flow_plot, self.readout_dock.speed_plot):
            chart.painted.connect(lambda chart=chart: self._chart_painted(chart))
        self.canvas.follow_changed.connect(self.act_follow.setChecked)
        self.canvas.follow_changed.connect(self._redraw_soon)
        self.canvas.plot.getViewBox().sigRangeChanged.connect(self._view_moved)
        self.inspector_dock.vehicle_selected.connect(self.select_vehicle)
        self.inspector_dock.cell_selected.connect(lambda cell: self._cell_clicked(-1, cell))
        self.sweep_dock.start_requested.connect(lambda spec, kind: self.start_sweep(spec, kind))
        self.sweep_dock.cancel_requested.connect(self.cancel_sweep)
        for w in self._run_actions():
            w.setEnabled(False)

    def _run_actions(self):
        return (self.act_run, self.act_step, self.act_back, self.act_step_n, self.act_back_n, self.act_reset)

    # -- live control ------------------------------------------------------------------------
    def start_live(self, config: LiveConfig, run: bool | None = None):
        """Restart the live view with ``config``. ``run``: start running after the reset (a
        preset, a sweep point, the first run at launch when autorun); None keeps the model
        running if it was and paused if it was (the dock's Reset)."""
        self._initial = config
        self.selected = None
        self.canvas.clear_trajectory()
        if run is None:
            run = self.controller.running
        self.controller.reset(config)
        if run:
            self.controller.run()

    def load_timespace_preset(self, ts: experiments.TimeSpaceRun):
        if ts.params.ramp is not None:
            self.window_steps.setValue(max(ts.rows, 50))
        self.tabs.setCurrentIndex(0)  # a time-space figure is seen on the diagram
        self.params_dock.raise_()
        self.statusBar().showMessage(f"opened {ts.label} live", 8000)
        self.params_dock.show_params(ts.params, ts.transient)
        self.start_live(LiveConfig(ts.params, ts.transient), run=self.autorun)

    def _on_compiled(self):
        for w in self._run_actions():
            w.setEnabled(True)
        self.controller.set_rate(self.rate.currentData())
        self.start_live(self._initial, run=self.autorun)

    def _on_failed(self, message: str):
        self.status_state.setText("error")
        if self.interactive:
            QtWidgets.QMessageBox.warning(self, "VDR-TCA Explorer", message.splitlines()[0])
        else:  # --screenshot and other unattended runs: nobody is there to click a message box
            sys.stderr.write(f"vdrgui: error: {message.splitlines()[0]}\n")

    def _on_running(self, running: bool):
        self.act_run.setText("Pause" if running else "Run")
        self.status_state.setText("running" if running else "paused")
        if not running:
            self.status_rate.setText("")  # no frames/s while paused
        self._redraw_soon()  # the readouts' paused/running form, even if no step comes

    def _on_reset(self, params: ModelParameters):
        self._segments = live_segments(params.cells)
        self.selected = 0 if params.vehicles else None  # the inspector always shows somebody
        self.canvas.configure(params.cells, params.vmax, self.controller.buffer.factor)
        self.legend.set_vmax(params.vmax, self.controller.buffer.factor)
        self.params_dock.show_params(params, self._initial.transient)
        self._version = -1

    def _set_units(self, on: bool):
        self.canvas.set_real_units(on)
        self._redraw_soon()

    def _redraw_soon(self, *_):
        """Redraw at the next display tick even if the model has not moved (it may be paused)."""
        self._version = -1

    def _view_moved(self, *_):
        if not self.canvas.follow:
            self._redraw_soon()

    # -- selection ---------------------------------------------------------------------------
    def _cell_clicked(self, step: int, cell: int):
        buf = self.controller.buffer
        t, x, v, _ = buf.state()
        if step < 0 or step >= t:
            self.select_vehicle(vehicle_index(x, cell))
            return
        rows, first = buf.rows(step, t)
        if rows.shape[0] == 0 or rows[0, min(cell // buf.factor, rows.shape[1] - 1)] == 0 or buf.factor > 1:
            return
        path = trajectory(rows, 0, cell, buf.params.vmax)
        if path[-1] >= 0:
            self.select_vehicle(vehicle_index(x, int(path[-1])))

    def select_vehicle(self, index: int | None):
        self.selected = index
        self._version = -1

    # -- display -----------------------------------------------------------------------------
    def refresh(self):
        now = time.perf_counter()
        if self._sweep_dirty and now - getattr(self, "_sweep_drawn", 0.0) > 0.25:  # 4 Hz is plenty
            self._sweep_dirty = False
            self._sweep_drawn = now
            self._show_sweep(filling_in=True)
        if self._chart_in_flight is not None:
            if now - self._chart_in_flight < 0.1:
                return  # the diagram's next frame waits for the chart's paint (see _chart_painted)
            self._chart_in_flight = None  # not painted (out of the dock's view): no more waiting
            self._charts_unpainted.add(self._chart_waited)
        buf = self.controller.buffer
        if buf.params is None or buf.version == self._version:
            return
        self._version = buf.version
        f = buf.snapshot(self.canvas.visible_range)
        t, x, v, record, rows, first = f.time, f.positions, f.speeds, f.record, f.rows, f.first_step
        if (f.params.cells, f.params.vmax, f.factor) != (
            self.canvas.cells,
            self.canvas.vmax,
            self.canvas.factor,
        ):
            self.canvas.configure(f.params.cells, f.params.vmax, f.factor)  # a reset not yet announced
        self.canvas.show_rows(rows, first, t)
        if f.current is not None:
            self.canvas.show_configuration(f.current)
        ends_now = rows.shape[0] > 0 and first + rows.shape[0] - 1 == t
        # The selected vehicle is followed back from where it is now: through the rows shown when
        # they end now, and through every row since the first one shown when the view looks back
        # while paused (a copy of up to the whole history: not at display rate while running).
        trace = None
        if self.selected is not None and self.selected < len(x) and f.factor == 1 and rows.shape[0]:
            if ends_now:
                trace = rows
            elif not self.controller.running:
                trace = self.controller.buffer.rows(first, t)[0]
        cell = int(x[self.selected]) if self.selected is not None and self.selected < len(x) else None
        if trace is not None and trace.shape[0] and trace[-1, cell]:
            path = trajectory(trace, trace.shape[0] - 1, cell, f.params.vmax)[: rows.shape[0]]
            self.canvas.show_trajectory(np.arange(first, first + rows.shape[0]), path, cell)
        elif self.selected is not None and self.selected < len(x):
            self.canvas.show_trajectory(np.zeros(0, int), np.zeros(0, int), int(x[self.selected]))
        else:
            self.canvas.clear_trajectory()
        now = time.perf_counter()
        self._frames = [f for f in self._frames if now - f < 1.0] + [now]
        # The diagram follows at display rate; numbers and the inspector at 10 Hz while running,
        # the charts in turn at 5 Hz, each after a frame of the diagram (nobody reads faster, and
        # no frame does it all), at once when paused or stepping.
        running = self.controller.running
        if running and now - self._slow_refresh < 0.1:
            return
        self._slow_refresh = now
        if self._chart_after_paint:  # the diagram was not painted (window minimised, say)
            self._chart_after_paint = False
            self._next_chart()
        series = buf.series(last=ReadoutDock.WINDOW)
        if running:
            self.readout_dock.update_numbers(series, f.params.density, self._segments)
            # One chart every other tick: a chart's paint holds the diagram back by about 10 ms
            # (see _diagram_painted).
            self._chart_tick = not self._chart_tick
            if self._chart_tick and self.canvas.isVisible():
                self._chart_after_paint = True
            elif self._chart_tick:  # another tab is shown: no diagram paint to wait for
                self._next_chart()
        else:
            self.readout_dock.update_values(series, f.params.density, self._segments)
        if self.inspector_dock.isVisible():
            self.inspector_dock.show_state(f.params.cells, x, v, f.params.vmax, record, t, self.selected)
        ramp = f.params.ramp
        self.status_time.setText(
            f"t = {t}" + (f" · p = {ramp.slowdown_probability(max(t, 1)):.3f}" if ramp is not None else "")
        )
        if running:
            stats = self.controller.stats
            rate = stats["steps"] / stats["busy_s"] if stats["busy_s"] > 0 else 0
            self.status_rate.setText(f"{len(self._frames)} fps · engine {rate:,.0f} steps/s when busy")
        else:
            self.status_rate.setText("")

    def _diagram_painted(self):
        # A strip chart due is redrawn once the diagram's frame has been painted, and the
        # diagram's next frame once the chart has been painted: each in a paint of its own, so
        # that the two never add up in one stretch of the event loop (Qt paints everything
        # updated within a few ms of the first update together).
        if self._chart_after_paint:
            self._chart_after_paint = False
            self._chart_in_flight = time.perf_counter()
            # A real timer (1 ms), not a zero one: Qt runs those with the posted events, so the
            # chart's repaint would follow the diagram's in the same stretch after all.
            QtCore.QTimer.singleShot(1, self._next_chart)

    def _next_chart(self):
        charts = []
        if self.controller.buffer.params is not None:
            charts = self.readout_dock.update_chart(
                self.controller.buffer.series(last=ReadoutDock.WINDOW), one=True
            )
        waited = [c for c in charts if c.isVisible() and c not in self._charts_unpainted]
        if self.canvas.isVisible() and waited:
            self._chart_waited = waited[0]
        else:
            self._chart_in_flight = None  # no paint to wait for

    def _chart_painted(self, chart):
        self._charts_unpainted.discard(chart)
        if self._chart_in_flight is not None and chart is self._chart_waited:
            self._chart_in_flight = None
            QtCore.QTimer.singleShot(1, self.refresh)  # the frame held back for the chart

    # -- export ------------------------------------------------------------------------------
    def _save_path(self, title: str, filt: str, default_name: str) -> str | None:
        folder = self.settings.value("export/folder", str(Path.home()))
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self,
            title,
            str(Path(folder) / default_name),
            filt,
            options=QtWidgets.QFileDialog.Option.DontUseNativeDialog,
        )
        if not path:
            return None
        self.settings.setValue("export/folder", str(Path(path).parent))
        return with_suffix_of(path, default_name)

    def _export(self, fn, *args):
        try:
            fn(*args)
        except OSError as exc:
            QtWidgets.QMessageBox.warning(self, "Export failed", str(exc))
            return False
        self.statusBar().showMessage(f"saved {args[0]}", 5000)
        return True

    def diagram_rows(self, whole: bool = False) -> tuple[np.ndarray, int]:
        """The rows on screen (or the whole kept history), and the first row's step."""
        buf = self.controller.buffer
        t = buf.time
        if whole:
            return buf.rows()
        lo, hi = self.canvas.visible_range(t, buf.history_span()[0])
        return buf.rows(lo, hi)

    def export_png(self, path, scale: int = 1, whole: bool = False) -> bool:
        rows, _ = self.diagram_rows(whole)
        return self._export(export.write_diagram_png, path, rows, self.controller.buffer.params.vmax, scale)

    def export_data(self, path, whole: bool = True) -> bool:
        rows, first = self.diagram_rows(whole)
        return self._export(export.write_diagram_data, path, rows, self.controller.buffer.params, first)

    def export_series(self, path) -> bool:
        buf = self.controller.buffer
        return self._export(export.write_series_csv, path, buf.series(), buf.params, self._segments)

    def export_png_dialog(self):
        path = self._save_path("Export time-space diagram", "PNG image (*.png)", "timespace.png")
        if path:
            scale, ok = QtWidgets.QInputDialog.getInt(self, "Scale", "Pixels per cell and step:", 1, 1, 16)
            if ok:
                self.export_png(path, scale)

    def export_data_dialog(self):
        path = self._save_path("Export time-space data", "NumPy archive (*.npz)", "timespace.npz")
        if path:
            self.export_data(path)

    def export_series_dialog(self):
        path = self._save_path("Export live series", "CSV (*.csv)", "series.csv")
        if path:
            self.export_series(path)

    # -- sweeps --------------------------------------------------------------------------------
    def _ask_about_sweep(self, question: str) -> bool:
        """Yes or No to ``question`` about the running sweep."""
        answer = QtWidgets.QMessageBox.question(self, "A sweep is running", question)
        return answer == QtWidgets.QMessageBox.StandardButton.Yes

    def sweep_running(self) -> bool:
        """A sweep is computing (not one that has reported and is only ending its thread, nor
        one cancelled and stopping within its chunk)."""
        job = self.job
        return job is not None and job.isRunning() and not job.reported and not job.cancelled

    def _may_replace_sweep(self) -> bool:
        """Ask before a running sweep is cancelled for something new; True: go ahead (the old
        one is cancelled), False: the user said No and nothing may change."""
        if not self.sweep_running():
            return True
        if not self.confirm_replace():
            return False
        self.cancel_sweep()
        return True

    def start_sweep(self, spec, kind: str, name: str = "", sections=()) -> bool:
        """Run a sweep in the background; its curves fill in as points finish."""
        if not self._may_replace_sweep():
            return False
        if self.job is not None and self.job.isRunning():  # reported, still ending: wait at close
            self._old_jobs.append(self.job)
        # The empty result (every point's seed) is made in the job's thread: for the largest
        # sweeps that takes seconds. Until it comes, the views show what they showed.
        self.sweep_result = None
        self._sweep_kind, self._sweep_name, self._sweep_sections = kind, name, tuple(sections)
        job = SweepJob(spec, kind, name, parent=self)
        job.prepared.connect(self._sweep_prepared)
        job.progressed.connect(self._sweep_progress)
        job.point_done.connect(self._sweep_point)
        job.done.connect(self._sweep_done)
        job.failed.connect(self._sweep_failed)
        self.job = job
        self.tabs.setCurrentWidget(self.views[kind])
        runs = len(spec.curves) * len(spec.vehicles) * spec.replicas
        self.sweep_dock.running(True, f"running {name or 'sweep'}: {runs:,} runs")
        job.start()
        return True

    def _sweep_prepared(self, job, result):
        if job is self.job:
            self.sweep_result = result
            self.views[self._sweep_kind].set_result(result, self._sweep_name, self._sweep_sections)

    def cancel_sweep(self):
        """Stop the running sweep (it stops within one chunk); its finished points stay shown."""
        job = self.job
        if job is None:
            return
        job.cancel()
        if job.isRunning():
            self._old_jobs.append(job)
        self._old_jobs = [j for j in self._old_jobs if j.isRunning()]

    def _sweep_progress(self, job, done, total):
        if job is self.job:
            self.sweep_dock.show_progress(done, total)

    def _sweep_point(self, job, point):
        if job is self.job and self.sweep_result is not None:
            self.sweep_result.add(point)
            self._sweep_dirty = True

    def _show_sweep(self, filling_in: bool = False):
        if self.sweep_result is not None:
            self.views[self._sweep_kind].set_result(
                self.sweep_result, self._sweep_name, self._sweep_sections, filling_in=filling_in
            )

    def _sweep_done(self, job, result):
        if job is not self.job:
            return
        self.sweep_result = result
        self._sweep_dirty = False
        self._show_sweep()
        self.sweep_dock.show_finished(int(result.completed.sum()), result.completed.size, result.elapsed)

    def _sweep_failed(self, job, message):
        if job is self.job:
            self.sweep_dock.running(False, "failed")
            self._on_failed(f"sweep failed: {message}")

    def load_experiment(self, exp):
        """A paper figure from the Presets menu: fill the sweep dock and start its runs."""
        if not self._may_replace_sweep():  # No: the dock and the views stay as they are
            return False
        self.sweep_dock.show_spec(exp.sweep, exp.kind)
        self.sweep_dock.raise_()
        return self.start_sweep(exp.sweep, exp.kind, exp.name, exp.sections)

    def open_point_live(self, kind: str, curve: int, point: int):
        """Open the exact run behind a sweep point (its parameters and seed) in the live view."""
        view = self.views[kind]
        r = view.result
        if r is None:
            return
        spec = r.spec
        params = spec.curve_params(curve).with_changes(
            vehicles=spec.vehicles[point], seed=int(r.seeds[curve, point, 0])
        )
        self.tabs.setCurrentIndex(0)
        self.params_dock.raise_()
        self.params_dock.show_params(params, spec.measurement.transient)
        self.start_live(LiveConfig(params, spec.measurement.transient), run=self.autorun)
        self.statusBar().showMessage(
            f"opened {spec.curves[curve].label or 'curve'} at k = {params.density:.4f} (seed {params.seed}) live",
            8000,
        )

    def _export_view(self, kind: str, what: str):
        view = self.views[kind]
        if view.result is None:
            self.statusBar().showMessage("nothing to export yet", 4000)
            return
        stem = view.name or kind
        ext = {
            "png": ("PNG image (*.png)", ".png"),
            "svg": ("SVG image (*.svg)", ".svg"),
            "csv": ("CSV (*.csv)", ".csv"),
            "sweep": ("Saved sweep (*.npz)", ".npz"),
        }[what]
        title = {
            "png": "Save the view as PNG",
            "svg": "Save the view as SVG",
            "csv": "Save the data (CSV + JSON)",
            "sweep": "Save the whole sweep (re-opens without computing)",
        }[what]
        path = self._save_path(title, ext[0], stem + ext[1])
        if path:
            fn = {
                "png": view.write_png,
                "svg": view.write_svg,
                "csv": view.write_csv,
                "sweep": view.write_sweep,
            }[what]
            self._export(fn, path)

    def open_sweep(self, path) -> bool:
        try:
            result, meta = load_sweep(path, with_meta=True)
        except FileFormatError as exc:
            QtWidgets.QMessageBox.warning(self, "Cannot open", str(exc))
            return False
        if not self._may_replace_sweep():
            return False
        self.cancel_sweep()
        self.job = None  # a running sweep must not draw over what was opened
        kind = meta.get("kind", "fundamental")
        kind = kind if kind in self.views else "fundamental"
        self.sweep_result, self._sweep_dirty = result, False
        self._sweep_kind, self._sweep_name, self._sweep_sections = kind, meta.get("name", Path(path).stem), ()
        self.sweep_dock.show_spec(result.spec, kind)
        done, total = int(result.completed.sum()), result.completed.size
        self.sweep_dock.show_opened(Path(path).name, done, total)
        self.tabs.setCurrentWidget(self.views[kind])
        self._show_sweep()
        return True

    def _open_path(self, title: str, filt: str) -> str | None:
        """Our own file dialog in the remembered folder; None if cancelled."""
        folder = self.settings.value("export/folder", str(Path.home()))
        path, _ = QtWidgets.QFileDialog.getOpenFileName(
            self, title, folder, filt, options=QtWidgets.QFileDialog.Option.DontUseNativeDialog
        )
        return path or None

    def open_sweep_dialog(self):
        path = self._open_path("Open saved sweep", "Saved sweep (*.npz)")
        if path:
            self.open_sweep(path)

    def save_preset(self, path, what: str) -> bool:
        """Save the Parameters dock (``what="live"``) or the Sweep dock (``"sweep"``) as a JSON
        preset; the status bar says which, and what it holds. A bad field is shown in its dock."""
        if what == "live":
            built = self.params_dock.validate()
            if built is None:
                self.params_dock.raise_()
                return False
            p, transient = built
            text = preset_text("live", params=p, transient=transient, name=Path(path).stem)
            summary = f"the live parameters (K = {p.cells}, N = {p.vehicles}, seed {p.seed})"
        elif what == "sweep":
            built = self.sweep_dock.validate()
            if built is None:
                self.sweep_dock.raise_()
                return False
            spec, kind = built
            text = preset_text(kind, spec=spec, name=Path(path).stem)
            summary = (
                f"the sweep settings ({kind}: {len(spec.curves)} curve(s) × {len(spec.vehicles)} densities)"
            )
        else:
            raise ValueError(f"what must be 'live' or 'sweep', not {what!r}")
        if not self._export(lambda p, t: _write_text(p, t), path, text):
            return False
        self.statusBar().showMessage(f"saved {summary} to {path}", 8000)
        return True

    def load_preset(self, path) -> bool:
        """Read a preset; a broken or foreign file is refused with a message and changes nothing."""
        try:
            preset = read_preset_file(path)  # a regular file, size-capped, strictly checked
        except FileFormatError as exc:  # its message starts with the path
            QtWidgets.QMessageBox.warning(self, "Cannot load preset", str(exc))
            return False
        if preset["kind"] == "live":
            self.tabs.setCurrentIndex(0)
            self.params_dock.show_params(preset["params"], preset["transient"])
            self.start_live(LiveConfig(preset["params"], preset["transient"]), run=self.autorun)
        else:
            if not self._may_replace_sweep():
                return False
            self.sweep_dock.show_spec(preset["spec"], preset["kind"])
            self.sweep_dock.raise_()
            self.start_sweep(preset["spec"], preset["kind"], preset["name"])
        return True

    def save_preset_dialog(self, what: str):
        title = "Save live parameters as preset" if what == "live" else "Save sweep settings as preset"
        path = self._save_path(title, "Preset (*.json)", f"{what}-preset.json")
        if path:
            self.save_preset(path, what)

    def load_preset_dialog(self):
        path = self._open_path("Load preset", "Preset (*.json)")
        if path:
            self.load_preset(path)

    # -- layout persistence, closing -----------------------------------------------------------
    def default_size(self) -> QtCore.QSize:
        """1280 x 800, or less so that the window and its frame fit the screen's free area."""
        area = self.screen().availableGeometry()
        # The window manager's frame is not known before the first show: leave room for it.
        return QtCore.QSize(min(1280, area.width() - 16), min(800, area.height() - 40))

    def _fits_screen(self) -> bool:
        area = self.screen().availableGeometry()
        frame = self.frameGeometry()
        return frame.width() <= area.width() and frame.height() <= area.height()

    def _restore_layout(self):
        geom = self.settings.value("window/geometry")
        state = self.settings.value("window/state")
        self._default_layout = state is None
        restored = geom is not None and self.restoreGeometry(geom)
        if self._size is not None:
            self.resize(*self._size)
        elif not restored or not self._fits_screen():
            # A layout saved on a larger screen is not restored as is: the docks' sizes would
            # push the status bar and the dock tabs off this one.
            self.setWindowState(QtCore.Qt.WindowState.WindowNoState)
            self.resize(self.default_size())
            self._default_layout = True
            state = None
        if state is not None:
            self.restoreState(state)

    def set_rate(self, steps_per_second: float | None):
        """Select a speed in the Speed box (a value not in its list is added to it)."""
        index = self.rate.findData(steps_per_second)
        if index < 0:
            self.rate.addItem(f"{steps_per_second:,g} steps/s", steps_per_second)
            index = self.rate.count() - 1
        self.rate.setCurrentIndex(index)

    def showEvent(self, event):
        super().showEvent(event)
        if not hasattr(self, "_dock_shares"):  # the first show
            self._dock_shares = {}  # dock area: (its share of the window's width, width set)
            # A restored layout shown maximised: the window manager's first resize brings the
            # window to the size whose dock widths were saved; nothing to scale then.
            full = QtCore.Qt.WindowState.WindowMaximized | QtCore.Qt.WindowState.WindowFullScreen
            self._dock_shares_wait = bool(self.windowState() & full) and not self._default_layout
        if self._default_layout:  # first launch: share the height and width sensibly
            self._default_layout = False
            w, h = self.width(), self.height()
            # The parameters as wide as their fields want (none under its label) if that is at
            # most a quarter of the width; the readouts and inspector about a third.
            wanted = max(d.widget().sizeHint().width() for d in (self.params_dock, self.sweep_dock))
            bar = self.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
            self.resizeDocks(
                [self.params_dock, self.readout_dock],
                [min(wanted + bar, round(0.25 * w)), round(0.31 * w)],
                QtCore.Qt.Orientation.Horizontal,
            )
            # The readouts as tall as they need (numbers and both charts), the inspector the rest.
            readouts = self.readout_dock.widget().widget().sizeHint().height()
            column = self.readout_dock.height() + self.inspector_dock.height() or h
            readouts = min(readouts + 4, column // 2)
            self.resizeDocks(
                [self.readout_dock, self.inspector_dock],
                [readouts, column - readouts],
                QtCore.Qt.Orientation.Vertical,
            )

    def resizeEvent(self, event):
        super().resizeEvent(event)
        # Qt gives a change of the window's width to the centre alone: the docks would stay
        # narrow in a maximised window (and be saved so). Each side keeps its share instead.
        old, new = event.oldSize().width(), event.size().width()
        if old <= 0 or new == old or not self.isVisible() or not hasattr(self, "_dock_shares"):
            return
        if self._dock_shares_wait:  # the first resize after a maximised show: see showEvent
            self._dock_shares_wait = False
            if new > old:
                return
        resized = []  # (area, dock, share)
        areas = QtCore.Qt.DockWidgetArea.LeftDockWidgetArea, QtCore.Qt.DockWidgetArea.RightDockWidgetArea
        for area in areas:
            shown = [
                d
                for d in (self.params_dock, self.sweep_dock, self.readout_dock, self.inspector_dock)
                if self.dockWidgetArea(d) == area and d.isVisible() and not d.isFloating()
            ]
            if not shown:
                continue
            dock = shown[0]
            before = dock.width()  # Qt kept it as it was, or:
            seen = dock.width_before_window
            if seen is not None and seen[0] == new and seen[1] > 0:  # Qt changed it just now
                before = seen[1]
            share, width_set = self._dock_shares.get(area, (None, None))
            if share is None or abs(before - width_set) > 1:  # resized by hand since
                share = before / old
            resized.append((area, dock, share))
        if resized:
            widths = [round(share * new) for *_, share in resized]
            self.resizeDocks([dock for _, dock, _ in resized], widths, QtCore.Qt.Orientation.Horizontal)
            # The widths the layout gives them (less than asked when the centre is at its least):
            # kept, so that a dock squeezed so keeps its share, and one resized by hand is seen.
            self.layout().activate()
            for area, dock, share in resized:
                self._dock_shares[area] = (share, dock.width())

    def _about(self):
        QtWidgets.QMessageBox.about(
            self,
            "About VDR-TCA Explorer",
            f"<p><b>VDR-TCA Explorer {__version__}</b></p>"
            "<p>A laboratory for the velocity dependent randomization traffic cellular automaton: "
            "watch it live, step it forwards and back exactly, sweep densities and export every "
            "figure and its data.</p>"
            "<p>The model and the experiments are those of S. Maerivoet and B. De Moor, "
            "<i>Advancing density waves and phase transitions in a velocity dependent "
            "randomization traffic cellular automaton</i>, Physical Review E 70, 016101 (2004), "
            "arXiv:cond-mat/0304126.</p>"
            "<p>Keyboard shortcuts: Help → Keyboard shortcuts (F1).</p>",
        )

    def shortcut_rows(self) -> list[tuple[str, str]]:
        """(keys, what they do) for every action that has a shortcut."""
        rows = []
        for a in self.findChildren(QtGui.QAction):
            keys = a.shortcut().toString(QtGui.QKeySequence.SequenceFormat.NativeText)
            if keys:
                rows.append((keys, a.toolTip() or a.text().replace("&", "")))
        return sorted(set(rows))

    def _show_shortcuts(self):
        rows = "".join(f"<tr><td><b>{k}</b></td><td>{t}</td></tr>" for k, t in self.shortcut_rows())
        QtWidgets.QMessageBox.information(
            self,
            "Keyboard shortcuts",
            f"<table cellspacing=6>{rows}</table>"
            "<p>In the time-space diagram: click a vehicle to follow it; drag to pan, wheel to zoom; "
            "Follow brings the newest step back.</p>",
        )

    def closeEvent(self, event):
        if self.interactive and self.sweep_running() and not self.confirm_close():
            event.ignore()  # No: the window, the sweep and its results stay
            return
        self.timer.stop()
        self.settings.setValue("window/geometry", self.saveGeometry())
        self.settings.setValue("window/state", self.saveState())
        self.settings.sync()
        self.controller.shutdown()
        for job in [self.job, *self._old_jobs]:
            if job is not None:
                job.cancel()
                job.wait()  # stops within a chunk (or after a first compile)
        shutdown_spare()
        super().closeEvent(event)


class FittingTabs(QtWidgets.QTabWidget):
    """Tabs with a full and a short title: the short ones (the full one in the tooltip) when the
    full ones do not fit the width, so that no tab is hidden behind scroll arrows."""

    def __init__(self):
        super().__init__()
        self._titles: list[tuple[str, str]] = []
        self._short = False

    def add(self, page: QtWidgets.QWidget, title: str, short: str) -> None:
        self._titles.append((title, short))
        self.setTabToolTip(self.addTab(page, title), title)
        self._fit()

    def _width_of(self, short: bool) -> int:
        bar, fm = self.tabBar(), self.tabBar().fontMetrics()
        pad = max(bar.tabSizeHint(i).width() - fm.horizontalAdvance(self.tabText(i)) for i in range(self.count()))
        return sum(fm.horizontalAdvance(t[short]) + pad for t in self._titles)

    def _fit(self):
        if not self._titles:
            return
        short = self._width_of(False) > self.width()
        if short != self._short or self.tabText(0) != self._titles[0][short]:
            self._short = short
            for i, titles in enumerate(self._titles):
                self.setTabText(i, titles[short])

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self._fit()


def with_suffix_of(path: str, example: str) -> str:
    """``path`` ending in the file type of ``example`` (``.csv`` …), added when it does not: a
    CSV typed as ``x.json`` would otherwise be overwritten by its own sidecar."""
    suffix = Path(example).suffix
    return path if Path(path).suffix.lower() == suffix.lower() else path + suffix


def _write_text(path, text: str) -> None:
    with AtomicOutputs() as files:
        files.write_text(path, text)
