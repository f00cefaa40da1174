"""A dock that runs something described by a schema form: the Sweep and Phase diagram docks.

:class:`FormDock` makes its fields from ``vdrgui.docks.forms.form_fields(form, model)`` (the engine's
schema: labels, tips, defaults, choices), changes the model's rows when another model is chosen,
puts a refusal (an engine :class:`~engine.schema.ParameterError`) under the field that answers
for it, and pins Start / Cancel, the progress bar and the time left under the fields, which
scroll. A subclass says what its fields build (:meth:`FormDock.build`).
"""

from __future__ import annotations

import time

from PySide6 import QtCore, QtWidgets

from engine import models
from engine.measure.measurement import m2_segments
from engine.schema import SWEEP, ParameterError
from engine.sweep.progress import TimeLeft

from ..widgets.fields import Dock, DockScrollArea, FieldForm
from . import forms


def count_text(n, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def where_text(where: dict) -> str:
    """Where runs go, for a person (``where``: what the sweep's worker process reports)."""
    kind, workers, threads = where.get("backend"), where.get("workers"), where.get("threads")
    if kind == "threads":
        return f"on this computer, {count_text(threads, 'thread')}"
    counts = count_text(workers, "worker") + ("" if threads == workers else f", {count_text(threads, 'thread')}")
    if kind == "dask-local":
        return f"on a Dask local cluster, {counts}"
    return f"on Dask {where.get('address', '')}, {counts}"


class FormDock(Dock):
    """A dock of the schema form ``form``; its widgets are named from ``prefix`` (``<prefix>_<field>``,
    ``<prefix>Error_<field>``, ``<prefix>Start``, ``<prefix>Cancel``, ``<prefix>Progress``,
    ``<prefix>Status``). Signals: ``cancel_requested()``; a subclass adds its start signal and
    emits it from :meth:`request_start` with what :meth:`build` returns."""

    cancel_requested = QtCore.Signal()

    #: The field a refusal that no field answers for is shown under.
    FALLBACK = "cells"

    def __init__(self, form: str, prefix: str, parent=None):
        super().__init__(parent)
        self._form_name = form
        body = QtWidgets.QWidget()
        self._rows = QtWidgets.QVBoxLayout(body)
        self.form = QtWidgets.QFormLayout()
        self._rows.addLayout(self.form)
        self.form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        self.inputs = FieldForm(self.form, f"{prefix}_", f"{prefix}Error_")
        self.fields, self.errors = self.inputs.fields, self.inputs.errors
        self._model = models.DEFAULT_MODEL
        schema = forms.form_fields(form, self._model)
        self._model_fields = tuple(f.name for group, f in schema if group == "model")
        for _, field in schema:
            self.inputs.add_field(field)
        self.fields["model"].currentIndexChanged.connect(lambda: self.show_model(self.value("model")))
        self.refused: dict[str, str] = {}  # the last validation's refusals, by field
        self._recheck = QtCore.QTimer(self, singleShot=True, interval=300)
        self._recheck.timeout.connect(self.validate)
        self.inputs.on_edit = self._edited
        buttons = QtWidgets.QHBoxLayout()
        self.start_button = QtWidgets.QPushButton("Start")
        self.start_button.setObjectName(f"{prefix}Start")
        self.cancel_button = QtWidgets.QPushButton("Cancel")
        self.cancel_button.setObjectName(f"{prefix}Cancel")
        self.cancel_button.setEnabled(False)
        buttons.addWidget(self.start_button)
        buttons.addWidget(self.cancel_button)
        # Start, Cancel and the progress stay in view under the fields, which scroll: on a
        # small screen a running sweep's progress was below the fold.
        controls = QtWidgets.QWidget()
        controls.setObjectName(f"{prefix}Controls")
        pinned = QtWidgets.QVBoxLayout(controls)
        pinned.setContentsMargins(6, 4, 6, 4)
        pinned.addLayout(buttons)
        self.progress = QtWidgets.QProgressBar()
        self.progress.setObjectName(f"{prefix}Progress")
        self.progress.setRange(0, 1000)
        pinned.addWidget(self.progress)
        self.status = QtWidgets.QLabel("")
        self.status.setObjectName(f"{prefix}Status")
        self.status.setWordWrap(True)
        # Two lines kept: the progress text changes as a sweep runs, the dock should not jump.
        self.status.setMinimumHeight(2 * self.status.fontMetrics().lineSpacing())
        pinned.addWidget(self.status)
        # What the fields would cost (runs, vehicle-updates, about how long on this machine),
        # under the fields, refreshed as they change (engine.sweep.runner.estimate).
        self.estimate_label = QtWidgets.QLabel("")
        self.estimate_label.setObjectName(f"{prefix}Estimate")
        self.estimate_label.setWordWrap(True)
        self._rows.addWidget(self.estimate_label)
        self._estimated = None
        self._estimate_timer = QtCore.QTimer(self)
        self._estimate_timer.setInterval(400)
        self._estimate_timer.timeout.connect(self.refresh_estimate)
        self._estimate_timer.start()
        outer = QtWidgets.QWidget()
        column = QtWidgets.QVBoxLayout(outer)
        column.setContentsMargins(0, 0, 0, 0)
        column.setSpacing(0)
        self._rows.addStretch(1)
        self.scroll = DockScrollArea(body)
        column.addWidget(self.scroll, 1)
        column.addWidget(controls)
        self.setWidget(outer)
        self.start_button.clicked.connect(self.request_start)
        self.cancel_button.clicked.connect(self.cancel_requested)
        #: The clock progress is timed with (tests drive their own).
        self.clock = time.perf_counter
        self._t0 = 0.0
        self._time_left = TimeLeft()
        self._main_text, self._where, self._notice = "", "", ""
        self._opening = False  # the backend is still being opened (its "starting …" shown)

    def add_section(self, widget: QtWidgets.QWidget) -> None:
        """A section under the fields, scrolling with them (the Sweep dock's Compute)."""
        self._rows.insertWidget(self._rows.count() - 1, widget)

    # -- fields ------------------------------------------------------------------------------
    def value(self, name):
        return self.inputs.value(name)

    def _set(self, name, value):
        self.inputs.show(name, value)

    def show_model(self, model_id: str):
        """The rows of ``model_id``'s parameters (vdrgui.docks.forms.form_fields): a field both models
        have keeps a value typed in it that the new model takes, one at the old model's default
        takes the new one's (FieldForm.set_fields)."""
        models.get(model_id)
        if self.value("model") != model_id:
            self._set("model", model_id)  # (which calls this again)
            return
        if model_id == self._model:
            return
        if self.value("densities") == self.default_densities(self._model):
            self._set("densities", self.default_densities(model_id))
        self._model = model_id
        schema = forms.form_fields(self._form_name, model_id)
        self._model_fields = tuple(f.name for group, f in schema if group == "model")
        self.inputs.set_fields([f for _, f in schema])

    @staticmethod
    def default_densities(model_id: str) -> str:
        """The densities a new dock sweeps for ``model_id``: the schema's grid, up to the
        densest packing of a multi-cell model's vehicles (1 / length)."""
        length = models.get(model_id).length
        if length == 1:
            return SWEEP["densities"].default
        return f"{0.01 / length:.6g}:{1 / length:.6g}:100"

    def show_base(self, base) -> None:
        """Fill the model's rows from parameters (a preset or a re-opened result)."""
        self.show_model(models.of(base).id)
        values = base.field_values()
        for name in self._model_fields:
            self._set(name, values[name])

    def _clear_errors(self):
        self.inputs.clear_errors()

    def build(self):
        """What the fields describe (validated by the engine); raises ParameterError."""
        raise NotImplementedError

    def stand_in(self, name: str) -> str:
        """The text a refused field is read as while the others are checked: its default."""
        if name == "densities":
            return self.default_densities(self._model)
        field = self.inputs.schema_fields[name]
        if field.type == "flag":
            return field.choices[0 if field.default else 1]
        return field.default if field.type == "choice" else field.text(field.default)

    def _edited(self, _name: str) -> None:
        """A field edited while refusals are shown: they are checked again shortly (a fixed
        field's refusal goes, the others stay), not only at the next Start."""
        if self.inputs.has_errors():
            self._recheck.start()

    def validate(self):
        """:meth:`build`, or None with every refusal shown under its field (FieldForm.every_refusal)."""
        built, self.refused = self.inputs.every_refusal(self.build, self.stand_in, self.FALLBACK)
        return built

    def request_start(self):
        raise NotImplementedError

    def start_refused(self) -> None:
        """Start was refused: the status line says why (the reasons are under their fields)."""
        if not self.is_running:  # (a run going on keeps its progress shown)
            self._where, self._notice = "", ""
            n = len(self.refused)
            self._status(f"not started: {count_text(n, 'field')} {'needs' if n == 1 else 'need'} correcting")

    def estimate(self) -> dict | None:
        """What the fields would cost (engine.sweep.runner.estimate), None when they are not
        valid; raises ParameterError like :meth:`build`."""
        return None

    def refresh_estimate(self) -> None:
        """The estimate under the fields, when a field has changed since the last one."""
        if not self.isVisible():
            return
        snapshot = tuple(self.inputs.value(name) for name in self.fields)
        if snapshot == self._estimated:
            return
        self._estimated = snapshot
        from engine.sweep.runner import estimate_text

        try:
            est = self.estimate()
        except (ParameterError, ValueError, TypeError, OverflowError):
            est = None
        self.estimate_label.setText("" if est is None else estimate_text(est))

    # -- progress ----------------------------------------------------------------------------
    def running(self, on: bool, text: str = ""):
        self.start_button.setEnabled(True)
        if not on and self.cancel_button.hasFocus():
            # Focus goes to Start beside it: disabled with the focus, Cancel would hand it on to
            # the next widget in the chain, and the scroll area would scroll to show it.
            self.start_button.setFocus(QtCore.Qt.FocusReason.OtherFocusReason)
        self.cancel_button.setEnabled(on)
        if on:
            self._t0 = self.clock()
            self._time_left = TimeLeft()
            self.progress.setValue(0)
            self._where, self._notice = "", ""
        self._status(text)

    def _status(self, text: str) -> None:
        """The status line: ``text``, where the runs go, and what happened to their workers."""
        self._main_text = text
        self.status.setText("\n".join(t for t in (text, self._where, self._notice) if t))

    def show_backend(self, where) -> None:
        """Where the runs go: the chosen backend (an ``open_backend`` tuple) while the worker
        process opens it, then what the process reports (a dict: workers, threads)."""
        self._opening = not isinstance(where, dict)
        if isinstance(where, dict):
            self._where = where_text(where)
        else:
            kind, value = where
            self._where = {
                "threads": "",
                "dask-local": f"starting a Dask local cluster of {count_text(value, 'worker')}…",
                "dask-scheduler": f"connecting to {value}…",
            }[kind]
        self._status(self._main_text)

    def show_notice(self, text: str) -> None:
        """Something that happened to the workers (a Dask worker lost): not a failure."""
        self._notice = text
        self._status(self._main_text)

    @property
    def is_running(self) -> bool:
        """Between :meth:`running` (True) and its end (Cancel is enabled while it runs)."""
        return self.cancel_button.isEnabled()

    def show_opened(self, name: str, done: int, total: int):
        """A saved sweep (or phase diagram) was opened: the dock shows its settings and says so."""
        self.running(False)
        self._where, self._notice = "", ""  # (the last run's, not this file's)
        self.progress.setValue(int(1000 * done / total) if total else 0)
        self._status(f"opened {name}: {done} of {total} runs")

    def elapsed(self) -> float:
        """Seconds since Start: what the progress text and the final time both count."""
        return self.clock() - self._t0

    def show_progress(self, done: int, total: int):
        """``done`` of ``total`` units of work (vehicle-steps): bar and text show the same whole
        per cent (rounded down, so 100 % only when everything is done), and never less than
        shown before; the time left is engine.progress.TimeLeft's (none until the rate is
        measured)."""
        frac = done / total if total else 1.0
        self._set_bar(int(100 * frac))
        percent = self.progress.value() // 10
        left = self._time_left(self.clock(), done, total)
        self._status(
            f"{percent} % of the work — {self.elapsed():.0f} s elapsed"
            + (f", about {left:.0f} s left" if left is not None else "")
        )

    def _set_bar(self, percent: int) -> None:
        """The bar at ``percent`` (whole per cent), never back from what it shows in this run."""
        self.progress.setValue(max(self.progress.value(), 10 * percent))

    def show_finished(self, kept: int, total: int, in_words: int = 0):
        """The run has reported: complete (in the seconds since Start, as the progress counted
        them), or cancelled with ``kept`` of ``total`` runs (the bar stays at the work done; the
        text says how many runs were kept whole); ``in_words`` of them ran on the ensemble kernel."""
        elapsed = self.elapsed()
        self.running(False)
        if self._opening:  # cancelled before its backend opened: it never ran anywhere
            self._where, self._opening = "", False
        if kept == total:
            self.progress.setValue(1000)
            words = f" ({in_words} on the ensemble kernel)" if in_words else ""
            self._status(f"done: {total} runs{words} in {elapsed:.1f} s")
        else:
            self._set_bar(int(100 * kept / total) if total else 0)
            work = self.progress.value() // 10
            self._status(
                f"cancelled at {work} % of the work: {kept} of {total} runs kept ({int(100 * kept / total)} %)"
            )


def shown_measurement(measurement, name: str, cells: int):
    """A measurement's value as a dock shows it: M2 segments that the ring gets when none are
    given (engine.models.m2_segments) stay empty, so that they follow the ring."""
    value = getattr(measurement, name)
    return None if name == "segments" and value == m2_segments(cells) else value
