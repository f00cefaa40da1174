"""The main window, which only composes: the time-space canvas and the result tabs in the centre,
the docks, and beside them the objects that do the work, connected here:

- the live simulation (:class:`~vdrgui.workers.live.LiveController`) and the sweeps
  (:class:`~vdrgui.workers.sweeps.SweepController`), both without widgets;
- the frames drawn from the live buffer (:class:`~vdrgui.window.frames.Frames`), into the canvas, the
  docks and the ring road (:class:`~vdrgui.docks.ring.RingDock`, tabbed with the inspector);
- the actions, menus and toolbar from their tables (:mod:`vdrgui.window.menus`);
- the file dialogs, exports, presets and saved sweeps (:class:`~vdrgui.window.files.Files`);
- the layout in QSettings and the docks' shares (:class:`~vdrgui.window.layout.WindowLayout`).

The window itself asks the questions (replace or close while a sweep computes) and shows failures.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from PySide6 import QtCore, QtWidgets

from engine import Kind, experiments, models
from engine.kinds import SWEEP_KINDS, TITLES
from engine.measure.observables import SERIES

from ..docks.detectors import DetectorDock
from ..docks.inspector import InspectorDock
from ..docks.parameters import ParameterDock
from ..docks.phase import PRESET_NAME, PhaseDock, preset_spec
from ..docks.readouts import ReadoutDock
from ..docks.ring import RingDock
from ..docks.sweep import SweepDock
from ..views.local import LocalView
from ..views.phase import PHASE, PhaseView
from ..views.results import ResultsView
from ..views.timespace import SpeedLegend, TimeSpaceView
from ..widgets.fields import guard_the_wheel
from ..widgets.notes import MessageBar
from ..widgets.tabs import ElidedLabel, FittingTabs
from ..workers.detectors import DetectorController
from ..workers.live import HISTORY_BUDGET_BYTES, LiveConfig, LiveController
from ..workers.sweeps import SweepController
from . import menus
from .files import Files
from .frames import Frames
from .layout import WindowLayout, arrange_docks, open_settings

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
        self.confirm_replace = lambda: self._ask_about_sweep(
            "A sweep is still running. Cancel it and start the new one?"
        )
        #: Asked before the window closes while a sweep computes (its runs would be lost).
        self.confirm_close = lambda: self._ask_about_sweep(
            "A sweep is still running; its results so far would be lost. Quit anyway?"
        )
        #: Asked when the Compute setting (a Dask backend) cannot be used: ``text`` says why and
        #: where sweeps are set to run; True: switch Compute to this computer. Tests replace it.
        self.offer_this_computer = self._offer_this_computer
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
        self._local_drawn = 0.0  # when the local tab was drawn last
        self.files = Files(self)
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
        )
        self.acts = menus.build_actions(self)  # by objectName
        self.toolbar = menus.build_toolbar(self, self.acts)
        self.addToolBar(self.toolbar)
        menus.build_menus(self, self.acts)
        self._connect()
        self.params_dock.show_params(self._initial.params, self._initial.transient, self._initial.road)
        model = models.of(self._initial.params)
        self.canvas.configure(self._initial.params.cells, self._initial.params.vmax, 1, model.cell_length_m)
        self.legend.set_vmax(self._initial.params.vmax, 1, model)
        self.readout_dock.set_model(model.cell_length_m)
        self.inspector_dock.set_model(model)
        self._model_shown(self._initial.params)
        self.window_layout = WindowLayout(self, self.settings, size)
        if self.window_layout.is_default or not self.window_layout.placed("ringDock"):
            # The ring road in a tab beside the inspector, behind it. After the layout's restore:
            # a tab group made before it has the window's minimum size applied to the restored
            # geometry, which then no longer fits a small screen and is not restored.
            self.tabifyDockWidget(self.inspector_dock, self.ring_dock)
            self.inspector_dock.raise_()
        # The docks' tabs (Parameters | Sweep | Phase | Detectors) tighter than the style's, so
        # that the four fit the left side of a 1024-pixel screen.
        self.setStyleSheet("QMainWindow > QTabBar::tab { padding: 4px 2px; }")

    # -- construction ------------------------------------------------------------------------
    def _build_centre(self):
        self.tabs = FittingTabs()
        self.tabs.setObjectName("centralTabs")
        page = QtWidgets.QWidget(objectName="timeSpacePage")
        lay = QtWidgets.QVBoxLayout(page)
        lay.setContentsMargins(2, 2, 2, 2)
        self.canvas, self.legend = TimeSpaceView(), SpeedLegend()
        lay.addWidget(self.canvas, 1)
        lay.addWidget(self.legend)
        self.tabs.add(page, "Time-space diagram", "Time-space")
        self.views: dict[str, ResultsView] = {}
        for kind in SWEEP_KINDS:  # a result tab per kind of sweep
            view = ResultsView(kind)
            view.point_clicked.connect(lambda c, j, k=kind: self.open_point_live(k, c, j))
            view.export_requested.connect(lambda what, k=kind: self.files.export_view(k, what))
            self.views[kind] = view
            self.tabs.add(view, TITLES[kind].tab, TITLES[kind].short)
        self.local_view = LocalView()
        self.tabs.add(self.local_view, "Local measurements", "Local")
        # A phase diagram's sweep runs through the same SweepController (kind PHASE).
        self.phase_view = PhaseView()
        self.phase_view.point_clicked.connect(lambda c, j: self.open_point_live(PHASE, c, j))
        self.phase_view.export_requested.connect(lambda what: self.files.export_view(PHASE, what))
        self.tabs.add(self.phase_view, "Phase diagram", "Phase")
        # Shown once a phase diagram is started: six tabs do not fit the centre of a small screen.
        self.tabs.set_shown(self.phase_view, False)
        self.setCentralWidget(self.tabs)

    def _build_docks(self):
        self.params_dock = ParameterDock(self, live_params=lambda: self.controller.params)
        self.readout_dock = ReadoutDock(self)
        self.inspector_dock = InspectorDock(self)
        self.sweep_dock = SweepDock(self, settings=self.settings)
        self.phase_dock = PhaseDock(self)
        self.ring_dock = RingDock(self)
        self.detector_dock = DetectorDock(self.detectors, self)
        # The docks' tabs above them, where the eye looks first (below, they were missed).
        self.setTabPosition(QtCore.Qt.DockWidgetArea.AllDockWidgetAreas, QtWidgets.QTabWidget.TabPosition.North)
        arrange_docks(self, ring=False)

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
        c, s, show_params = self.controller, self.sweep_controller, self.params_dock.show_params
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
        self.params_dock.noise_edited.connect(lambda changes: c.set_noise(**changes))
        self.canvas.follow_changed.connect(self.acts["actionFollow"].setChecked)
        self.inspector_dock.vehicle_selected.connect(self.frames.select_vehicle)
        # The two tabs on the right are drawn only while shown: the one brought to the front is
        # drawn at once, also while paused (the ring's visibility changes either way).
        self.ring_dock.visibilityChanged.connect(self.frames.redraw_soon)
        self.inspector_dock.cell_selected.connect(lambda cell: self.frames.select_at(-1, cell))
        self.sweep_dock.start_requested.connect(lambda spec, kind: self.start_sweep(spec, kind))
        self.sweep_dock.cancel_requested.connect(s.cancel)
        self.phase_dock.start_requested.connect(lambda spec: self.start_phase(spec))
        self.phase_dock.cancel_requested.connect(s.cancel)
        s.result_changed.connect(
            lambda filling: self.result_view(s.kind).set_result(s.result, s.name, s.sections, filling_in=filling)
        )
        s.progress.connect(lambda done, total: self._run_dock(s.kind).show_progress(done, total))
        s.finished.connect(self._sweep_finished)
        s.failed.connect(self._sweep_failed)
        s.opened.connect(self._sweep_opened)
        s.notice.connect(self._sweep_notice)
        s.result_changed.connect(
            lambda _filling: self.local_view.set_sweep(s.result) if s.kind == Kind.FUNDAMENTAL else None
        )
        d = self.detectors
        self.canvas.boundary_clicked.connect(d.place)
        self.ring_dock.view.boundary_clicked.connect(d.place)  # Ctrl+click on the ring, too
        d.detectors_changed.connect(self.ring_dock.view.set_detectors)
        d.detectors_changed.connect(self.canvas.set_detectors)
        d.notice.connect(lambda text: self.statusBar().showMessage(text, 10000))
        d.readings_changed.connect(self._show_local)
        self.detector_dock.show_local_requested.connect(lambda: self.tabs.setCurrentWidget(self.local_view))
        self.local_view.export_requested.connect(self.files.export_local_dialog)
        self.tabs.currentChanged.connect(self._show_local_now)
        units_action = self.acts["actionRealUnits"]
        units_action.toggled.connect(self.local_view.set_real_units)
        units_action.toggled.connect(self.detector_dock.set_real_units)

    def _show_local_now(self, *_):
        self._local_drawn = 0.0
        self._show_local()

    def _show_local(self, *_):
        """The local maps and points from the detectors' readings (when their tab is shown; at
        most twice a second while running: a redraw of the six plots takes some 40 ms)."""
        if not self.local_view.isVisible():
            return
        now = time.perf_counter()
        if self.controller.running and now - self._local_drawn < 0.5:
            return
        self._local_drawn = now
        local = self.controller.local
        spec, params, _origin, _time = local.state()
        here = None
        series = self.controller.buffer.series(last=ReadoutDock.WINDOW)
        if params is not None and series.shape[0]:
            flow, speed = (np.nanmean(series[:, 1 + list(SERIES).index(n)]) for n in ("flow", "speed"))
            here = (params.density, flow, speed)
        points = local.points(last=self.local_view.POINT_WINDOWS)
        self.local_view.show_readings(spec, params, points, local.tiles(), here)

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

    def _show_live(self, params, transient: int, message: str, road=None):
        """Open a run live on the diagram (on ``road``: its bottlenecks), the Parameters dock in
        front, and say so."""
        self.tabs.setCurrentIndex(0)
        self.params_dock.raise_()
        self.params_dock.show_params(params, transient, road)
        self.start_live(LiveConfig(params, transient, road=road), run=self.autorun)
        self.statusBar().showMessage(message, 8000)

    def load_timespace_preset(self, ts: experiments.TimeSpaceRun):
        if ts.params.ramp is not None:
            self.window_steps.setValue(max(ts.rows, 50))
        self._show_live(ts.params, ts.transient, f"opened {ts.label} live", ts.road)

    def open_point_live(self, kind: str, curve: int, point: int):
        """Open the exact run behind a sweep point (its parameters and seed) in the live view:
        ``kind`` names the view whose result it is (a sweep's kind, or PHASE)."""
        r = self.result_view(kind).result
        if r is None:
            return
        spec = r.spec
        params = spec.curve_params(curve).with_changes(
            vehicles=spec.vehicles[point], seed=int(r.seeds[curve, point, 0])
        )
        label = spec.curves[curve].label or "curve"
        message = f"opened {label} at k = {params.density:.4f} (seed {params.seed}) live"
        self._show_live(params, spec.measurement.transient, message)

    def _model_shown(self, params):
        """The live model named in the window's title and the status bar."""
        model = models.of(params)
        self.setWindowTitle(f"VDR-TCA Explorer — {model.name}")
        label = params.label()
        text = label if label.startswith(model.name) else f"{model.name}: {label}"
        road = self.controller.buffer.road.label()
        if road:
            text += f"; {road}"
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

    # -- sweeps ------------------------------------------------------------------------------
    def _ask_about_sweep(self, question: str) -> bool:
        """Yes or No to ``question`` about the running sweep."""
        answer = QtWidgets.QMessageBox.question(self, "A sweep is running", question)
        return answer == QtWidgets.QMessageBox.StandardButton.Yes

    def may_replace_sweep(self) -> bool:
        """Ask before a computing sweep is cancelled for something new; True: go ahead (it is
        cancelled), False: the user said No and nothing may change."""
        if not self.sweep_controller.computing:
            return True
        if not self.confirm_replace():
            return False
        self.sweep_controller.cancel()
        return True

    def _reset_refused(self, text: str) -> None:
        self.params_dock.raise_()  # where the reasons are
        self.statusBar().showMessage(text, 15000)

    def result_view(self, kind: str):
        """The tab that shows results of ``kind``: a sweep's view, or the phase diagram's."""
        return self.phase_view if kind == PHASE else self.views[kind]

    def _run_dock(self, kind: str):
        """The dock that started runs of ``kind``."""
        return self.phase_dock if kind == PHASE else self.sweep_dock

    def give_way(self, kind: str) -> None:
        """The other dock's run (if it was running) gives way to a new one of ``kind``."""
        other = self.sweep_dock if kind == PHASE else self.phase_dock
        if other.is_running:
            other.running(False, f"cancelled for the {'phase diagram' if kind == PHASE else 'sweep'}")

    def start_sweep(self, spec, kind: str, name: str = "", sections=()) -> bool:
        """Run a sweep in the background (asks first if one computes) where the Sweep dock's
        Compute setting says; its curves fill in. False: not started (declined, or a Compute
        setting refused under its field)."""
        backend = self._compute_backend()
        if backend is None or not self.may_replace_sweep():
            return False
        self.give_way(kind)
        self.sweep_controller.start(spec, kind, name, sections, backend)
        self.tabs.setCurrentWidget(self.views[kind])
        runs = len(spec.curves) * len(spec.vehicles) * spec.replicas
        self.sweep_dock.running(True, f"running {name or 'sweep'}: {runs:,} runs")
        self.sweep_dock.show_backend(backend)
        return True

    def start_phase(self, spec, name: str = "") -> bool:
        """Run a phase diagram (an engine.sweep.phase.PhaseSpec) in the background: its sweep through
        the sweep controller (asks first if one computes); the map fills in as cells finish."""
        backend = self._compute_backend()
        if backend is None or not self.may_replace_sweep():
            return False
        self.give_way(PHASE)
        self.sweep_controller.start(
            spec.sweep, PHASE, name, (), backend, watch=lambda job: self.phase_view.watch(spec, job, name)
        )
        self.tabs.set_shown(self.phase_view, True)
        self.tabs.setCurrentWidget(self.phase_view)
        sweep = spec.sweep
        runs = len(sweep.curves) * len(sweep.vehicles) * sweep.replicas
        nx, ny = spec.shape
        self.phase_dock.running(True, f"running {name or 'phase diagram'}: {nx} × {ny} cells, {runs:,} runs")
        self.phase_dock.show_backend(backend)
        return True

    def _compute_backend(self):
        """The Compute setting's backend (``open_backend``'s arguments), or None: refused, the
        reason under its field and the Sweep dock saying nothing started. Asked before a running
        sweep is cancelled for a new one."""
        backend = self.sweep_dock.compute.backend()
        if backend is None:
            self.sweep_dock.sweep_not_started()
        return backend

    def _compute_ready(self) -> bool:
        return self._compute_backend() is not None

    def load_phase_preset(self) -> bool:
        """Presets → Phase diagram (p0 × p): fill the Phase dock and start it."""
        if not self._compute_ready() or not self.may_replace_sweep():
            return False
        spec = preset_spec()
        self.phase_dock.show_spec(spec)
        self.phase_dock.raise_()
        return self.start_phase(spec, PRESET_NAME)

    def load_experiment(self, exp):
        """A paper figure from the Presets menu: fill the sweep dock and start its runs."""
        if not self._compute_ready() or not self.may_replace_sweep():  # No: all stays as it is
            return False
        self.sweep_dock.show_spec(exp.sweep, exp.kind)
        self.sweep_dock.raise_()
        return self.start_sweep(exp.sweep, exp.kind, exp.name, exp.sections)

    def _sweep_finished(self, r):
        # The other tabs, still empty, say what this sweep did not give them.
        kind, name = self.sweep_controller.kind, self.sweep_controller.name
        for view in self.views.values():
            view.note_other_run(kind, name, r.spec.measurement.distributions)
        kept, total = int(r.completed.sum()), r.completed.size
        if self.sweep_controller.kind == PHASE:
            maps = self.phase_view.maps
            self.phase_dock.show_finished(kept, total, (int(maps.done.sum()), maps.done.size))
        else:
            self.sweep_dock.show_finished(kept, total)

    def _sweep_failed(self, message: str):
        self._run_dock(self.sweep_controller.kind).running(False, f"failed: {message.splitlines()[0]}")
        if self.sweep_dock.compute.form.value("compute") == "threads":
            self.show_failure(f"sweep failed: {message}")
            return
        # A machine setting that may make every sweep fail: say it is set, and offer the way out.
        self._compute_failed(f"The sweep failed: {message.splitlines()[0]}.")

    def _compute_failed(self, what: str) -> None:
        """The Compute setting (a Dask backend) failed: ``what`` happened. Say where sweeps are
        set to run and offer this computer instead (unattended: stderr says how)."""
        text = (
            f"{what} Sweeps are set to run on {self.sweep_dock.compute.where()} (the Sweep dock's "
            "Compute setting, kept in this computer's settings)."
        )
        if not self.interactive:
            self.status_state.setText("error")
            line = text[0].lower() + text[1:]  # (after "error:", as every other error line)
            sys.stderr.write(f'vdrgui: error: {line} Choose "This computer" there to run here.\n')
            return
        self.statusBar().showMessage(text, 15000)
        if self.offer_this_computer(text + " Run sweeps on this computer instead?"):
            self.sweep_dock.compute.use_this_computer()
            self.statusBar().showMessage("Compute: sweeps now run on this computer (threads)", 15000)

    def _offer_this_computer(self, text: str) -> bool:
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Icon.Warning, "VDR-TCA Explorer", text, parent=self)
        here = box.addButton("Run on this computer", QtWidgets.QMessageBox.ButtonRole.AcceptRole)
        box.addButton("Keep the setting", QtWidgets.QMessageBox.ButtonRole.RejectRole)
        box.setDefaultButton(here)
        box.exec()
        return box.clickedButton() is here

    def announce_compute(self) -> None:
        """At launch: if sweeps are set to run elsewhere than on this computer, say so; for a
        scheduler, ask it at once (in the background) and, if it cannot be reached, offer this
        computer instead, before a sweep is started and fails."""
        kind = self.sweep_dock.compute.form.value("compute")
        if kind == "threads":
            return
        self.statusBar().showMessage(
            f"Sweeps run on {self.sweep_dock.compute.where()} (the Sweep dock's Compute setting)", 15000
        )
        if kind == "dask-scheduler":
            job = self.sweep_dock.compute.check_scheduler()
            if job is None:  # the address is refused: the reason is under its field
                self._compute_failed("The Compute setting's scheduler address is refused.")
            else:
                job.failed.connect(
                    lambda _job, message: self._compute_failed(
                        f"The scheduler cannot be reached: {message.splitlines()[0]}."
                    )
                )

    def _sweep_opened(self, where: dict):
        """The sweep's worker process has opened its backend: the dock says where it runs, and a
        phase diagram's result (the map's own, filled point by point) records it for its exports."""
        kind = self.sweep_controller.kind
        self._run_dock(kind).show_backend(where)
        if kind == PHASE and self.phase_view.maps is not None:
            self.phase_view.maps.result.backend = where

    def _sweep_notice(self, text: str):
        """Something that happened to the sweep's workers (a Dask worker lost): said, not failed."""
        self._run_dock(self.sweep_controller.kind).show_notice(text)
        self.statusBar().showMessage(f"sweep: {text}", 15000)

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
