"""Where a run goes and what answers it: :data:`ROUTES` (a kind of run -> the dock that starts it
and the tab that shows it) and :class:`RunRouter`, which starts, replaces and gives way, asks the
Compute setting where runs go, and hands the sweep controller's news (progress, finished, failed,
opened, notice) to the dock and tab of the kind running.

Every kind of run goes through the one :class:`~vdrgui.workers.sweeps.SweepController`: the
sweeps (fundamental diagrams, distributions, order parameters) from the Sweep dock into their
result tabs, a phase diagram (``Kind.PHASE``: its sweep over every cell) from the Phase dock into
its tab. To add a kind of run: one ``engine.Kind`` member, one row here, its tab in
:data:`vdrgui.window.docks.TABS`.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass

from engine import Kind
from engine.kinds import SWEEP_KINDS

from ..docks.phase import PRESET_NAME, PRESETS, preset_spec


def _runs(sweep) -> int:
    return len(sweep.curves) * len(sweep.vehicles) * sweep.replicas


def _sweep(spec, name: str):
    return spec, f"running {name or 'sweep'}: {_runs(spec):,} runs"


def _phase(spec, name: str):
    nx, ny = spec.shape
    return spec.sweep, f"running {name or 'phase diagram'}: {nx} × {ny} cells, {_runs(spec.sweep):,} runs"


@dataclass(frozen=True)
class Route:
    dock: str  # the window's attribute of the dock that starts runs of the kind
    words: str  # what a run of the kind is called
    #: (the spec the dock built, its name) -> (the SweepSpec that runs, the dock's "running …" text)
    start: Callable
    #: its tab fills a map as points finish (``view.watch``) and counts the cells done
    maps: bool = False


#: A kind of run -> its route; the tab is the window's page of the same key.
ROUTES = {
    **{kind: Route("sweep_dock", "sweep", _sweep) for kind in SWEEP_KINDS},
    Kind.PHASE: Route("phase_dock", "phase diagram", _phase, maps=True),
}


class RunRouter:
    """Routes the runs of ``window`` (a :class:`~vdrgui.window.mainwindow.MainWindow`: its docks,
    pages, sweep controller, questions) by kind, through :data:`ROUTES`."""

    def __init__(self, window):
        self.window = window
        s = self.controller = window.sweep_controller
        s.result_changed.connect(lambda filling: self.view(s.kind).set_result(s.result, s.name, s.sections, filling_in=filling))
        s.result_changed.connect(
            lambda _filling: window.local_view.set_sweep(s.result) if s.kind == Kind.FUNDAMENTAL else None
        )
        s.progress.connect(lambda done, total: self.dock(s.kind).show_progress(done, total))
        s.finished.connect(self._finished)
        s.failed.connect(self._failed)
        s.opened.connect(self._opened)
        s.notice.connect(self._notice)
        window.sweep_dock.start_requested.connect(self.start)  # (spec, kind)
        window.phase_dock.start_requested.connect(lambda spec: self.start(spec, Kind.PHASE))
        for dock in (window.sweep_dock, window.phase_dock):
            dock.cancel_requested.connect(s.cancel)

    # -- where -------------------------------------------------------------------------------
    def view(self, kind: str):
        """The tab that shows results of ``kind``."""
        return self.window.pages[kind]

    def dock(self, kind: str):
        """The dock that starts runs of ``kind``."""
        return getattr(self.window, ROUTES[kind].dock)

    @property
    def compute(self):
        """The Compute setting (the Sweep dock's section): where every kind of run goes."""
        return self.window.sweep_dock.compute

    def backend(self):
        """The Compute setting's backend (``open_backend``'s arguments), or None: refused, the
        reason under its field and the Sweep dock saying nothing started. Asked before a running
        sweep is cancelled for a new one."""
        backend = self.compute.backend()
        if backend is None:
            self.window.sweep_dock.sweep_not_started()
        return backend

    # -- start -------------------------------------------------------------------------------
    def may_replace(self) -> bool:
        """Ask before a computing run is cancelled for something new; True: go ahead (it is
        cancelled), False: the user said No and nothing may change."""
        if not self.controller.computing:
            return True
        if not self.window.confirm_replace():
            return False
        self.controller.cancel()
        return True

    def give_way(self, kind: str) -> None:
        """The other docks' runs (if running) give way to a new one of ``kind``."""
        mine = self.dock(kind)
        for other in {id(d): d for d in map(self.dock, ROUTES)}.values():
            if other is not mine and other.is_running:
                other.running(False, f"cancelled for the {ROUTES[kind].words}")

    def start(self, spec, kind: str, name: str = "", sections=()) -> bool:
        """Run ``spec`` (a SweepSpec of a sweep's ``kind``, or a phase diagram's PhaseSpec) in the
        background where the Compute setting says (asks first if a run computes); its tab fills
        in. False: not started (declined, or the Compute setting refused under its field)."""
        backend = self.backend()
        if backend is None or not self.may_replace():
            return False
        route, view, dock = ROUTES[kind], self.view(kind), self.dock(kind)
        self.give_way(kind)
        sweep, text = route.start(spec, name)
        watch = (lambda job: view.watch(spec, job, name)) if route.maps else None
        self.controller.start(sweep, kind, name, sections, backend, watch=watch)
        self.window.tabs.set_shown(view, True)
        self.window.tabs.setCurrentWidget(view)
        dock.running(True, text)
        dock.show_backend(backend)
        return True

    def load_experiment(self, exp) -> bool:
        """A paper figure from the Presets menu: fill the Sweep dock and start its runs."""
        if self.backend() is None or not self.may_replace():  # No: all stays as it is
            return False
        dock = self.dock(exp.kind)
        dock.show_spec(exp.sweep, exp.kind)
        dock.raise_()
        return self.start(exp.sweep, exp.kind, exp.name, exp.sections)

    def load_phase_preset(self, name: str = PRESET_NAME) -> bool:
        """Presets → a phase diagram (vdrgui.docks.phase.PRESETS): fill the Phase dock and start it."""
        if name not in PRESETS:
            raise ValueError(f"no phase diagram preset {name!r}")
        if self.backend() is None or not self.may_replace():
            return False
        spec = preset_spec(name)
        dock = self.dock(Kind.PHASE)
        dock.show_spec(spec)
        dock.raise_()
        return self.start(spec, Kind.PHASE, name)

    def show_opened(self, kind: str, result, name: str) -> None:
        """A saved run of ``kind`` opened: its tab shown, in front, the controller's result."""
        self.window.tabs.set_shown(self.view(kind), True)
        self.window.tabs.setCurrentWidget(self.view(kind))
        self.controller.open(result, kind, name)

    # -- news of the run ---------------------------------------------------------------------
    def _finished(self, r):
        kind, name = self.controller.kind, self.controller.name
        # The other tabs, still empty, say what this run did not give them.
        for view in self.window.views.values():
            view.note_other_run(kind, name, r.spec.measurement.distributions)
        kept, total = int(r.completed.sum()), r.completed.size
        in_words = int((r.lanes[r.completed] >= 0).sum())  # the runs the ensemble kernel ran
        if ROUTES[kind].maps:
            maps = self.view(kind).maps
            self.dock(kind).show_finished(kept, total, in_words, (int(maps.done.sum()), maps.done.size))
        else:
            self.dock(kind).show_finished(kept, total, in_words)

    def _failed(self, message: str):
        self.dock(self.controller.kind).running(False, f"failed: {message.splitlines()[0]}")
        if self.compute.form.value("compute") == "threads":
            self.window.show_failure(f"sweep failed: {message}")
            return
        # A machine setting that may make every sweep fail: say it is set, and offer the way out.
        self.compute_failed(f"The sweep failed: {message.splitlines()[0]}.")

    def _opened(self, where: dict):
        """The run's worker process has opened its backend: the dock says where it runs, and a
        phase diagram's result (the map's own, filled point by point) records it for its exports."""
        kind = self.controller.kind
        self.dock(kind).show_backend(where)
        view = self.view(kind)
        if ROUTES[kind].maps and view.maps is not None:
            view.maps.result.backend = where

    def _notice(self, text: str):
        """Something that happened to the run's workers (a Dask worker lost): said, not failed."""
        self.dock(self.controller.kind).show_notice(text)
        self.window.statusBar().showMessage(f"sweep: {text}", 15000)

    # -- the Compute setting -----------------------------------------------------------------
    def compute_failed(self, what: str) -> None:
        """The Compute setting (a Dask backend) failed: ``what`` happened. Say where sweeps are
        set to run and offer this computer instead (unattended: stderr says how)."""
        w = self.window
        text = (
            f"{what} Sweeps are set to run on {self.compute.where()} (the Sweep dock's "
            "Compute setting, kept in this computer's settings)."
        )
        if not w.interactive:
            w.status_state.setText("error")
            line = text[0].lower() + text[1:]  # (after "error:", as every other error line)
            sys.stderr.write(f'vdrgui: error: {line} Choose "This computer" there to run here.\n')
            return
        w.statusBar().showMessage(text, 15000)
        if w.offer_this_computer(text + " Run sweeps on this computer instead?"):
            self.compute.use_this_computer()
            w.statusBar().showMessage("Compute: sweeps now run on this computer (threads)", 15000)

    def announce_compute(self) -> None:
        """At launch: if sweeps are set to run elsewhere than on this computer, say so; for a
        scheduler, ask it at once (in the background) and, if it cannot be reached, offer this
        computer instead, before a sweep is started and fails."""
        kind = self.compute.form.value("compute")
        if kind == "threads":
            return
        self.window.statusBar().showMessage(
            f"Sweeps run on {self.compute.where()} (the Sweep dock's Compute setting)", 15000
        )
        if kind == "dask-scheduler":
            job = self.compute.check_scheduler()
            if job is None:  # the address is refused: the reason is under its field
                self.compute_failed("The Compute setting's scheduler address is refused.")
            else:
                job.failed.connect(
                    lambda _job, message: self.compute_failed(
                        f"The scheduler cannot be reached: {message.splitlines()[0]}."
                    )
                )
