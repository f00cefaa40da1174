"""The main window, which only composes: the central tabs and the docks from their tables
(:mod:`vdrgui.window.docks`), and beside them the objects that do the work, connected here:

- the live simulation (:class:`~vdrgui.workers.live.LiveController`) and the sweeps
  (:class:`~vdrgui.workers.sweeps.SweepController`), both without widgets;
- the frames drawn from the live buffer (:class:`~vdrgui.window.frames.Frames`), into the canvas, the
  docks and the ring road (:class:`~vdrgui.docks.ring.RingDock`, tabbed with the inspector);
- the actions, menus and toolbar from their tables (:mod:`vdrgui.window.menus`);
- the exports (:class:`~vdrgui.window.files.Files`), the saved sweeps and presets
  (:class:`~vdrgui.window.opening.Opening`), the dialogs and questions (:mod:`vdrgui.window.dialogs`);
- the layout in QSettings and the docks' shares (:class:`~vdrgui.window.layout.WindowLayout`);
- the runs by kind: which dock starts them and which tab shows them, the Compute setting
  (:class:`~vdrgui.window.runs.RunRouter`).

The window itself asks the questions (replace or close while a sweep computes) and shows failures.
"""

from __future__ import annotations

import sys

from PySide6 import QtCore, QtWidgets

from engine import Kind, experiments, models
from engine.kinds import SWEEP_KINDS
from engine.simulation import replays_a_lane

from ..widgets.fields import guard_the_wheel
from ..widgets.notes import MessageBar
from ..widgets.tabs import ElidedLabel, FittingTabs
from ..workers.detectors import DetectorController
from ..workers.live import HISTORY_BUDGET_BYTES, LiveConfig, LiveController
from ..workers.sweeps import SweepController
from . import dialogs, menus
from .docks import DOCKS, TABS
from .files import Files
from .frames import Frames
from .layout import WindowLayout, arrange_docks, open_settings
from .opening import Opening
from .runs import RunRouter

#: The first thing a new user sees: the paper's Fig. 2 (a compact jam forms from free flow).
DEFAULT_RUN = experiments.get("tx-normal").timespace[0]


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
        guard_the_wheel(QtWidgets.QApplication.instance())  # before any drop-down is polished
        self.setObjectName("mainWindow")
        self.setWindowTitle("VDR-TCA Explorer")
        self.settings = open_settings()
        self.autorun = autorun
        #: False for unattended runs (--screenshot): errors go to stderr instead of a dialog.
        self.interactive = True
        #: Asked before a running sweep is cancelled for a new one; tests replace it.
        self.confirm_replace = lambda: dialogs.ask_yes_no(
            self, "A sweep is running", "A sweep is still running. Cancel it and start the new one?"
        )
        #: Asked before the window closes while a sweep computes (its runs would be lost).
        self.confirm_close = lambda: dialogs.ask_yes_no(
            self, "A sweep is running", "A sweep is still running; its results so far would be lost. Quit anyway?"
        )
        #: Asked when the Compute setting (a Dask backend) cannot be used: ``text`` says why and
        #: where sweeps are set to run; True: switch Compute to this computer. Tests replace it.
        self.offer_this_computer = lambda text: dialogs.offer_this_computer(self, text)
        self._closing = False  # the window is stopping its workers (closeEvent)
        self._initial = initial or LiveConfig(DEFAULT_RUN.params, DEFAULT_RUN.transient)
        self.controller = LiveController(
            self, HISTORY_BUDGET_BYTES if history_mb is None else history_mb << 20
        )
        # The engine's thread starts once the window has had its first paint.
        QtCore.QTimer.singleShot(50, self.controller, self.controller.start)
        self.sweep_controller = SweepController(self)
        #: The live run's detectors (place, move, remove; detectors_changed): the dock, the
        #: diagram and the ring view go through it.
        self.detectors = DetectorController(self.controller, self)
        self.files = Files(self)
        self.opening = Opening(self)
        self._build_centre()
        self._build_docks()
        self._build_status()
        self.frames = Frames(
            self.controller,
            self.canvas,
            self.legend,
            self.readout_dock,
            self.inspector_dock,
            self.status_time,
            self.status_rate,
            self,
            ring=self.ring_dock.view,
            local=self.local_view,
        )
        self.acts = menus.build_actions(self)  # by objectName
        self.toolbar = menus.build_toolbar(self, self.acts)
        self.addToolBar(self.toolbar)
        menus.build_menus(self, self.acts)
        #: The runs by kind: the dock that starts them, the tab that shows them.
        self.runs = RunRouter(self)
        self._connect()
        self.params_dock.show_params(self._initial.params, self._initial.transient, self._initial.road)
        model = models.of(self._initial.params)
        self.canvas.configure(self._initial.params.cells, self._initial.params.vmax, 1, model.cell_length_m)
        self.legend.set_vmax(self._initial.params.vmax, 1, model)
        self.readout_dock.set_model(model.cell_length_m)
        self.inspector_dock.set_model(model)
        self._model_shown(self._initial.params)
        self.window_layout = WindowLayout(self, self.settings, size)
        self.window_layout.tab_late_docks()  # the ring road behind the inspector
        # The docks' tabs (Parameters | Sweep | Phase | Detectors) tighter than the style's, so
        # that the four fit the left side of a 1024-pixel screen.
        self.setStyleSheet("QMainWindow > QTabBar::tab { padding: 4px 2px; }")
        # A model plugin kept out (engine.models.plugins) is said once, here; Help -> About lists it too.
        skipped = models.skipped_plugins()
        if skipped:
            self.statusBar().showMessage("; ".join(s.message() for s in skipped), 30000)

    # -- construction ------------------------------------------------------------------------
    def _build_centre(self):
        """The central tabs of :data:`TABS`: ``pages`` by key; the sweeps' result tabs are
        ``views`` by kind."""
        self.tabs = FittingTabs()
        self.tabs.setObjectName("centralTabs")
        self.pages = {}
        for row in TABS:
            page = self.pages[row.key] = row.make()
            self.tabs.add(page, row.title, row.short)
            if not row.shown:
                self.tabs.set_shown(page, False)
        self.canvas, self.legend = self.pages["timespace"].canvas, self.pages["timespace"].legend
        self.views = {kind: self.pages[kind] for kind in SWEEP_KINDS}
        self.local_view, self.phase_view = self.pages["local"], self.pages[Kind.PHASE]
        for kind in (*SWEEP_KINDS, Kind.PHASE):  # the tabs that show runs
            view = self.pages[kind]
            view.point_clicked.connect(lambda c, j, k=kind: self.open_point_live(k, c, j))
            view.export_requested.connect(lambda what, k=kind: self.files.export_view(k, what))
        self.setCentralWidget(self.tabs)

    def _build_docks(self):
        """The docks of :data:`DOCKS`, each as the window's attribute its row names."""
        for row in DOCKS:
            dock = row.make(self)
            dock.setObjectName(row.name)
            dock.setWindowTitle(row.title)
            setattr(self, row.attr, dock)
        # The docks' tabs above them, where the eye looks first (below, they were missed).
        self.setTabPosition(QtCore.Qt.DockWidgetArea.AllDockWidgetAreas, QtWidgets.QTabWidget.TabPosition.North)
        arrange_docks(self, late=False)

    def reset_layout(self) -> None:
        """View → Reset layout (:meth:`WindowLayout.reset`)."""
        self.window_layout.reset()

    def _build_status(self):
        sb = MessageBar()
        self.setStatusBar(sb)
        sb.setObjectName("statusBar")
        self.status_state = QtWidgets.QLabel("compiling the engine…", objectName="statusState")
        self.status_time, self.status_rate = QtWidgets.QLabel(""), QtWidgets.QLabel("")
        # The live model, at the left (a message covers it for a while).
        self.status_model = ElidedLabel(objectName="statusModel")
        sb.addWidget(self.status_model, 1)
        # Fixed widths: changing numbers must not re-layout the window at every update.
        for w, width in ((self.status_state, 150), (self.status_time, 110), (self.status_rate, 300)):
            w.setMinimumWidth(width)
            sb.addPermanentWidget(w)

    def _connect(self):
        c, show_params = self.controller, self.params_dock.show_params
        c.started.connect(self._live_started)
        c.failed.connect(self.show_failure)
        c.running_changed.connect(self._live_running)
        c.reset_done.connect(lambda params: show_params(params, self._initial.transient))
        c.reset_done.connect(self._model_shown)
        c.noise_changed.connect(lambda params: show_params(params, self._initial.transient))
        c.noise_changed.connect(self._model_shown)  # a live change is in the status bar's text too
        c.notice.connect(lambda text: self.statusBar().showMessage(text, 15000))
        self.params_dock.reset_requested.connect(self.start_live)
        self.params_dock.reset_refused.connect(self._reset_refused)
        self.params_dock.bind(c)
        self.inspector_dock.bind(self.frames)
        self.ring_dock.bind(self.frames, self.detectors)
        self.canvas.bind(self.detectors)
        self.canvas.follow_changed.connect(self.acts["actionFollow"].setChecked)
        d = self.detectors
        d.notice.connect(lambda text: self.statusBar().showMessage(text, 10000))
        d.readings_changed.connect(self.frames.show_local)
        self.detector_dock.show_local_requested.connect(lambda: self.tabs.setCurrentWidget(self.local_view))
        self.local_view.export_requested.connect(self.files.export_local_dialog)
        self.tabs.currentChanged.connect(self.frames.show_local_now)
        units_action = self.acts["actionRealUnits"]
        units_action.toggled.connect(self.local_view.set_real_units)
        units_action.toggled.connect(self.detector_dock.set_real_units)

    # -- live --------------------------------------------------------------------------------
    def start_live(self, config: LiveConfig, run: bool | None = None):
        """Restart the live view with ``config``. ``run``: start running after the reset (a
        preset, a sweep point, the first run at launch when autorun); None keeps the model
        running if it was and paused if it was (the dock's Reset)."""
        self._initial = config
        self.frames.select_vehicle(None)
        self.canvas.clear_trajectory()
        if run is None:
            run = self.controller.running
        self.controller.reset(config)
        if run:
            self.controller.run()

    def _show_live(self, params, transient: int, message: str, road=None, lane=None):
        """Open a run live on the diagram (on ``road``: its bottlenecks; as ``lane``, an
        ensemble word's lane: its noise), the Parameters dock in front, and say so."""
        self.tabs.setCurrentIndex(0)
        self.params_dock.raise_()
        self.params_dock.show_params(params, transient, road)
        self.start_live(LiveConfig(params, transient, road=road, lane=lane), run=self.autorun)
        self.statusBar().showMessage(message, 8000)

    def load_timespace_preset(self, ts: experiments.TimeSpaceRun):
        if ts.params.ramp is not None:
            self.window_steps.setValue(max(ts.rows, 50))
        self._show_live(ts.params, ts.transient, f"opened {ts.label} live", ts.road)

    def open_point_live(self, kind: str, curve: int, point: int):
        """Open the exact run behind a sweep point (its first replica: its parameters and seed,
        and for a run of the ensemble kernel its word's seed and lane, whose noise it draws) in
        the live view: ``kind`` names the view whose result it is (a sweep's kind, or PHASE)."""
        r = self.runs.view(kind).result
        if r is None:
            return
        spec = r.spec
        params = spec.curve_params(curve).with_changes(
            vehicles=spec.vehicles[point], seed=int(r.seeds[curve, point, 0])
        )
        lane = r.lane(curve, point, 0)
        label = spec.curves[curve].label or "curve"
        where = f"seed {params.seed}" if lane is None else f"{lane}, seed {params.seed}"
        if lane is not None and not replays_a_lane(params):  # a zoo model's lane: the ensemble's alone
            where = f"seed {params.seed}; its run in {lane} replays on the ensemble kernel only"
            lane = None
        road = spec.point_road(curve, point)  # (an open road's rates: the point's)
        at = f"k = {params.density:.4f}" if road is None or not road.open else road.label()
        message = f"opened {label} at {at} ({where}) live"
        self._show_live(params, spec.measurement.transient, message, road=road, lane=lane)

    def _model_shown(self, params):
        """The live model named in the window's title and the status bar."""
        model = models.of(params)
        self.setWindowTitle(f"VDR-TCA Explorer — {model.name}")
        # (an open road's vehicles vary: its start's N is not what runs, the road's label follows)
        label = params.label(vehicles=False) if self.controller.buffer.road.open else params.label()
        text = label if label.startswith(model.name) else f"{model.name}: {label}"
        road = self.controller.buffer.road.label()
        if road:
            text += f"; {road}"
        lane = self.controller.buffer.lane
        if lane is not None:  # a point of an ensemble sweep: that lane's noise
            text += f"; {lane}"
        self.status_model.set_full_text(text)
        self.status_model.setToolTip(f"{model.name}, {model.title}: {text}")

    def set_rate(self, steps_per_second: float | None):
        """Select a speed in the Speed box (a value not in its list is added to it)."""
        index = self.rate.findData(steps_per_second)
        if index < 0:
            self.rate.addItem(f"{steps_per_second:,g} steps/s", steps_per_second)
            index = self.rate.count() - 1
        self.rate.setCurrentIndex(index)

    def _live_started(self):
        for a in menus.live_actions(self.acts):
            a.setEnabled(True)
        self.controller.set_rate(self.rate.currentData())
        self.start_live(self._initial, run=self.autorun)

    def _live_running(self, running: bool):
        self.acts["actionRun"].setText("Pause" if running else "Run")
        self.status_state.setText("running" if running else "paused")

    def show_failure(self, message: str):
        """Say what failed: a message box, or stderr for unattended runs (nobody is there to
        click a message box)."""
        self.status_state.setText("error")
        if self.interactive:
            QtWidgets.QMessageBox.warning(self, "VDR-TCA Explorer", message.splitlines()[0])
        else:
            sys.stderr.write(f"vdrgui: error: {message.splitlines()[0]}\n")

    def _reset_refused(self, text: str) -> None:
        self.params_dock.raise_()  # where the reasons are
        self.statusBar().showMessage(text, 15000)

    # -- events --------------------------------------------------------------------------------
    def showEvent(self, event):
        super().showEvent(event)
        self.window_layout.shown()
        QtCore.QTimer.singleShot(0, self.window_layout.hide_stale_tab_bars)

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self.window_layout.resized(event)

    def closeEvent(self, event):
        if self._closing:  # (a second close, by Ctrl-C, while the first waits for the workers)
            event.ignore()
            return
        computing = self.sweep_controller.computing
        if self.interactive and computing and not self.confirm_close():
            event.ignore()  # No: the window, the sweep and its results stay
            return
        self._closing = True
        # Stopping the workers takes seconds: say so, with a busy cursor, and let the question
        # (if one was asked) leave the screen before the window waits for them.
        self.statusBar().showMessage("Stopping the sweep and closing…" if computing else "Closing…")
        QtWidgets.QApplication.setOverrideCursor(QtCore.Qt.CursorShape.WaitCursor)
        try:
            self.frames.timer.stop()
            self.repaint()
            QtWidgets.QApplication.processEvents(QtCore.QEventLoop.ProcessEventsFlag.ExcludeUserInputEvents)
            self.window_layout.save()
            self.files.shutdown()  # a video being written is cancelled (no file left)
            self.controller.shutdown()  # waits: a first compile cannot be interrupted
            self.sweep_controller.shutdown()  # each job stops within a chunk
            self.sweep_dock.shutdown()  # a connection check waits a few seconds at most
        finally:
            QtWidgets.QApplication.restoreOverrideCursor()
        super().closeEvent(event)
