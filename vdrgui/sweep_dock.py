"""The sweep dock: what to sweep (experiment, model, lattice, noise, densities, families,
measurement), where the runs go (its Compute section), and the Start / Cancel controls with
progress and remaining time. The fields are the engine's schema (``engine.models.form_fields(
"sweep")``, and the ``COMPUTE`` group); values are validated by the engine and its reason appears
under the field that answers for it.

The Compute setting (this computer's threads, a Dask local cluster, a Dask scheduler) belongs to
the machine, not to a sweep: it is kept in the app's settings (``compute/...``), never in a preset,
and the numbers do not depend on it. Check asks the scheduler in a job of its own
(:class:`~vdrgui.sweep_controller.CheckJob`), never on the GUI thread.
"""

from __future__ import annotations

import time

from PySide6 import QtCore, QtWidgets

from engine import Kind, models
from engine.parameters import Measurement
from engine.schema import COMPUTE, MEASUREMENT, SWEEP, ParameterError, check_address
from engine.sweep.backends import DASK_EXTRA, dask_installed
from engine.sweep.spec import (
    SweepSpec,
    density_grid,
    families_text,
    parse_families_text,
    parse_vehicles,
    vehicles_for_densities,
)

from .fields import Dock, DockScrollArea, FieldForm
from .sweep_controller import CheckJob

#: The settings' keys of the Compute section's fields.
COMPUTE_KEYS = {"compute": "compute/backend", "local_workers": "compute/workers", "scheduler_address": "compute/scheduler"}


def _count(n, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def where_text(where: dict) -> str:
    """Where a sweep runs, for a person (``where``: what its worker process reports)."""
    kind, workers, threads = where.get("backend"), where.get("workers"), where.get("threads")
    if kind == "threads":
        return f"on this computer, {_count(threads, 'thread')}"
    counts = _count(workers, "worker") + ("" if threads == workers else f", {_count(threads, 'thread')}")
    if kind == "dask-local":
        return f"on a Dask local cluster, {counts}"
    return f"on Dask {where.get('address', '')}, {counts}"


class SweepDock(Dock):
    """Signals: ``start_requested(spec, kind)`` and ``cancel_requested()``.

    ``settings``: the app's QSettings, where the Compute setting is read from and kept (None: the
    defaults, kept nowhere)."""

    start_requested = QtCore.Signal(object, str)
    cancel_requested = QtCore.Signal()

    def __init__(self, parent=None, settings=None):
        super().__init__("Sweep", parent)
        self.setObjectName("sweepDock")
        body = QtWidgets.QWidget()
        rows = QtWidgets.QVBoxLayout(body)
        self.form = QtWidgets.QFormLayout()
        rows.addLayout(self.form)
        self.form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        # A narrow dock puts a field that does not fit beside its label under it.
        self.form.setRowWrapPolicy(QtWidgets.QFormLayout.RowWrapPolicy.WrapLongRows)
        self.inputs = FieldForm(self.form, "sweep_", "sweepError_")
        self.fields, self.errors = self.inputs.fields, self.inputs.errors
        self._model = models.DEFAULT_MODEL
        schema = models.form_fields("sweep", self._model)
        self._model_fields = tuple(f.name for group, f in schema if group == "model")
        for _, field in schema:
            self.inputs.add_field(field)
        self.fields["model"].currentIndexChanged.connect(lambda: self.show_model(self.value("model")))
        # An order-parameter sweep shows M1 and M2 only: by default it skips the distributions.
        self.fields["kind"].currentIndexChanged.connect(
            lambda: self.inputs.show("distributions", self.value("kind") != Kind.ORDER)
        )
        rows.addWidget(self._compute_section(settings))
        rows.addStretch(1)
        buttons = QtWidgets.QHBoxLayout()
        self.start_button = QtWidgets.QPushButton("Start")
        self.start_button.setObjectName("sweepStart")
        self.cancel_button = QtWidgets.QPushButton("Cancel")
        self.cancel_button.setObjectName("sweepCancel")
        self.cancel_button.setEnabled(False)
        buttons.addWidget(self.start_button)
        buttons.addWidget(self.cancel_button)
        # Start, Cancel and the progress stay in view under the fields, which scroll: on a
        # small screen a running sweep's progress was below the fold.
        controls = QtWidgets.QWidget()
        controls.setObjectName("sweepControls")
        pinned = QtWidgets.QVBoxLayout(controls)
        pinned.setContentsMargins(6, 4, 6, 4)
        pinned.addLayout(buttons)
        self.progress = QtWidgets.QProgressBar()
        self.progress.setObjectName("sweepProgress")
        self.progress.setRange(0, 1000)
        pinned.addWidget(self.progress)
        self.status = QtWidgets.QLabel("")
        self.status.setObjectName("sweepStatus")
        self.status.setWordWrap(True)
        # Two lines kept: the progress text changes as a sweep runs, the dock should not jump.
        self.status.setMinimumHeight(2 * self.status.fontMetrics().lineSpacing())
        pinned.addWidget(self.status)
        self._main_text, self._where, self._notice = "", "", ""
        outer = QtWidgets.QWidget()
        column = QtWidgets.QVBoxLayout(outer)
        column.setContentsMargins(0, 0, 0, 0)
        column.setSpacing(0)
        self.scroll = DockScrollArea(body)
        column.addWidget(self.scroll, 1)
        column.addWidget(controls)
        self.setWidget(outer)
        self.start_button.clicked.connect(self.request_start)
        self.cancel_button.clicked.connect(self.cancel_requested)
        self._t0 = 0.0

    # -- compute ---------------------------------------------------------------------------------
    def _compute_section(self, settings) -> QtWidgets.QWidget:
        """The Compute section: where the runs go, from the schema's ``COMPUTE`` group, and Check."""
        box = QtWidgets.QGroupBox("Compute")
        box.setObjectName("sweepCompute")
        form = QtWidgets.QFormLayout(box)
        form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        form.setRowWrapPolicy(QtWidgets.QFormLayout.RowWrapPolicy.WrapLongRows)
        self.compute = FieldForm(form, "compute_", "computeError_")
        for field in COMPUTE:
            self.compute.add_field(field)
            self.compute.show(field.name, field.default)
        choice = self.compute.fields["compute"]
        # No wider than the dock's other fields: the longest choice is elided rather than
        # widening the dock (and a small screen's window).
        choice.setSizeAdjustPolicy(QtWidgets.QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        choice.setMinimumContentsLength(10)
        self.dask_missing = not dask_installed()
        self.compute_hint = QtWidgets.QLabel(f"Dask is not installed: {DASK_EXTRA}", objectName="computeHint")
        self.compute_hint.setWordWrap(True)
        self.compute_hint.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.compute_hint.setStyleSheet("color: #505050;")
        form.insertRow(1, self.compute_hint)
        self.compute_hint.setVisible(self.dask_missing)
        if self.dask_missing:
            for i in range(choice.count()):
                if choice.itemData(i) != "threads":
                    choice.model().item(i).setEnabled(False)
                    choice.setItemData(i, f"needs Dask: {DASK_EXTRA}", QtCore.Qt.ItemDataRole.ToolTipRole)
        self.check_button = QtWidgets.QPushButton("Check", objectName="computeCheck")
        self.check_button.setToolTip("ask the scheduler for its workers (waits a few seconds at most)")
        self.check_status = QtWidgets.QLabel("", objectName="computeStatus")
        self.check_status.setWordWrap(True)
        self.dashboard = QtWidgets.QLabel("", objectName="computeDashboard")
        self.dashboard.setOpenExternalLinks(True)
        self.dashboard.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.LinksAccessibleByMouse)
        self.dashboard.hide()
        self.check_row = QtWidgets.QWidget(objectName="computeCheckRow")
        row = QtWidgets.QGridLayout(self.check_row)
        row.setContentsMargins(0, 0, 0, 0)
        row.addWidget(self.check_button, 0, 0, QtCore.Qt.AlignmentFlag.AlignTop)
        row.addWidget(self.check_status, 0, 1)
        row.addWidget(self.dashboard, 1, 1)
        row.setColumnStretch(1, 1)
        form.addRow(self.check_row)
        self.check_job: CheckJob | None = None
        self.settings = None
        if settings is not None:
            self._restore_compute(settings)
        self.settings = settings
        choice.currentIndexChanged.connect(self._compute_changed)
        for name in ("local_workers", "scheduler_address"):
            self.compute.fields[name].editingFinished.connect(self._compute_changed)
        self.compute.fields["scheduler_address"].textEdited.connect(lambda _t: self._show_check(""))
        self.check_button.clicked.connect(self.check_scheduler)
        self._compute_rows()
        return box

    def _restore_compute(self, settings) -> None:
        for name, key in COMPUTE_KEYS.items():
            value = settings.value(key)
            if value is None:
                continue
            if name == "compute":
                if value not in COMPUTE["compute"].choices or (self.dask_missing and value != "threads"):
                    continue
            self.compute.set(name, str(value))

    def _compute_changed(self, *_):
        self._compute_rows()
        self.compute.clear_errors()
        if self.settings is not None:
            for name, key in COMPUTE_KEYS.items():
                self.settings.setValue(key, self.compute.value(name))

    def _compute_rows(self):
        kind = self.compute.value("compute")
        self.compute.row_visible("local_workers", kind == "dask-local")
        self.compute.row_visible("scheduler_address", kind == "dask-scheduler")
        self.compute.form.setRowVisible(self.check_row, kind == "dask-scheduler")

    def compute_backend(self) -> tuple[str, object] | None:
        """Where the next sweep runs, as ``engine.sweep.backends.open_backend`` takes it
        (``("threads", None)``: every core), or None with the refusal under its field."""
        self.compute.clear_errors()
        kind = self.compute.value("compute")
        try:
            if kind == "dask-local":
                return kind, COMPUTE["local_workers"].check(self.compute.read("local_workers"))
            if kind == "dask-scheduler":
                return kind, check_address("scheduler_address", self.compute.value("scheduler_address"))
        except ParameterError as exc:
            self.compute.show_refusal(exc.name, exc.reason, fallback="compute")
            self.scroll.ensureWidgetVisible(self.compute.fields[exc.name])
            return None
        return "threads", None

    def check_scheduler(self) -> CheckJob | None:
        """Ask the scheduler in the address field what it offers, in a job of its own; the
        answer (or why there is none) appears beside the field."""
        if self.check_job is not None:  # one at a time
            return None
        self._show_check("")
        try:
            address = check_address("scheduler_address", self.compute.value("scheduler_address"))
        except ParameterError as exc:
            self.compute.show_refusal(exc.name, exc.reason, fallback="compute")
            return None
        self.compute.clear_errors()
        self.check_job = job = CheckJob(address, parent=self)
        job.returned.connect(self._checked)
        job.failed.connect(self._check_failed)
        job.finished.connect(self._check_ended)
        self.check_button.setEnabled(False)
        self._show_check(f"asking {address}…")
        job.start()
        return job

    def _checked(self, job, info):
        text = f"connected: {_count(info['workers'], 'worker')}, {_count(info['threads'], 'thread')}"
        ok = info["versions"] == "ok"
        self._show_check(text if ok else f"{text}; {info['versions']}", error=not ok, dashboard=info["dashboard"])

    def _check_failed(self, job, message):
        self._show_check("")
        self.compute.show_error("scheduler_address", message.splitlines()[0], "compute")

    def _check_ended(self, job):
        if job is self.check_job:
            self.check_job = None
            self.check_button.setEnabled(True)

    def _show_check(self, text: str, error: bool = False, dashboard: str | None = None):
        self.check_status.setText(text)
        self.check_status.setStyleSheet("color: #c00000;" if error else "")
        self.dashboard.setText(f'dashboard: <a href="{dashboard}">{dashboard}</a>' if dashboard else "")
        self.dashboard.setVisible(bool(dashboard))

    def sweep_not_started(self) -> None:
        """A sweep asked for while the Compute setting is refused (the reason is under its field)."""
        self.raise_()
        if not self.cancel_button.isEnabled():  # (a sweep running goes on, its progress shown)
            self._where, self._notice = "", ""
            self._status("not started: the Compute setting is refused (the reason is under its field)")

    def shutdown(self) -> None:
        """Wait for a connection check still asking (the window is closing)."""
        if self.check_job is not None:
            self.check_job.wait()

    # -- fields ------------------------------------------------------------------------------
    def value(self, name):
        return self.inputs.value(name)

    def _set(self, name, value):
        self.inputs.show(name, value)

    def show_model(self, model_id: str):
        """The rows of ``model_id``'s parameters (engine.models.form_fields): a field both models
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
        schema = models.form_fields("sweep", model_id)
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

    def show_spec(self, spec: SweepSpec, kind: str):
        """Fill the fields from a sweep (a preset or a re-opened result)."""
        b = spec.base
        self._set("kind", kind)
        self.show_model(models.of(b).id)
        values = b.field_values()
        for name in self._model_fields:
            self._set(name, values[name])
        # Evenly spread counts as START:STOP:COUNT (when that gives exactly these counts back),
        # which fits the field: a list of 100 counts does not.
        grid = density_grid(spec.vehicles, b.cells)
        self._set("densities", grid or "")
        self._set("vehicles", "" if grid else ",".join(str(n) for n in spec.vehicles))
        text = families_text(spec.curves)
        self._set("families", text)
        # Unless the field is edited, the sweep keeps these curves as they are (with their labels).
        self._shown_curves = (text, spec.curves)
        for field in MEASUREMENT:
            self._set(field.name, getattr(spec.measurement, field.name))
        self._set("replicas", spec.replicas)
        self._clear_errors()

    def _clear_errors(self):
        self.inputs.clear_errors()

    def build(self) -> tuple[SweepSpec, str]:
        read = self.inputs.read
        model = models.get(read("model"))
        base = model.create(**{n: read(n) for n in self._model_fields}, vehicles=0)
        if read("vehicles"):
            vehicles = parse_vehicles(read("vehicles"), base.cells)
        else:
            vehicles = vehicles_for_densities(read("densities"), base.cells)
        fam_text = read("families")
        shown = getattr(self, "_shown_curves", None)
        if shown is not None and fam_text == shown[0]:
            curves = shown[1]
        else:
            curves = parse_families_text(fam_text)
        measurement = Measurement(**{f.name: read(f.name) for f in MEASUREMENT})
        if read("kind") == Kind.DISTRIBUTIONS and not measurement.distributions:
            raise ParameterError("distributions", "a distributions sweep needs them measured")
        spec = SweepSpec(base, vehicles, measurement, curves=curves, replicas=read("replicas"))
        return spec, read("kind")

    def validate(self) -> tuple[SweepSpec, str] | None:
        self._clear_errors()
        try:
            return self.build()
        except ParameterError as exc:
            self.inputs.show_refusal(exc.name, exc.reason, fallback="cells")
            return None

    def request_start(self):
        built = self.validate()
        if built is not None:
            self.start_requested.emit(*built)

    # -- progress ----------------------------------------------------------------------------
    def running(self, on: bool, text: str = ""):
        self.start_button.setEnabled(True)
        if not on and self.cancel_button.hasFocus():
            # Focus goes to Start beside it: disabled with the focus, Cancel would hand it on to
            # the next widget in the chain, and the scroll area would scroll to show it.
            self.start_button.setFocus(QtCore.Qt.FocusReason.OtherFocusReason)
        self.cancel_button.setEnabled(on)
        if on:
            self._t0 = time.perf_counter()
            self.progress.setValue(0)
            self._where, self._notice = "", ""
        self._status(text)

    def _status(self, text: str) -> None:
        """The status line: ``text``, where the sweep runs, and what happened to its workers."""
        self._main_text = text
        self.status.setText("\n".join(t for t in (text, self._where, self._notice) if t))

    def show_backend(self, where) -> None:
        """Where the sweep runs: the chosen backend (a ``compute_backend()`` tuple) while its
        worker process opens it, then what the process reports (a dict: workers, threads)."""
        if isinstance(where, dict):
            self._where = where_text(where)
        else:
            kind, value = where
            self._where = {
                "threads": "",
                "dask-local": f"starting a Dask local cluster of {_count(value, 'worker')}…",
                "dask-scheduler": f"connecting to {value}…",
            }[kind]
        self._status(self._main_text)

    def show_notice(self, text: str) -> None:
        """Something that happened to the sweep's workers (not a failure)."""
        self._notice = text
        self._status(self._main_text)

    def show_progress(self, done: int, total: int):
        """``done`` of ``total`` units of work (vehicle-steps): bar and text show the same whole
        per cent (rounded down, so 100 % only when everything is done)."""
        frac = done / total if total else 1.0
        percent = int(100 * frac)
        self.progress.setValue(10 * percent)
        elapsed = time.perf_counter() - self._t0
        left = elapsed * (1 - frac) / frac if frac > 0.01 else float("nan")
        self._status(
            f"{percent} % of the work — {elapsed:.0f} s elapsed"
            + (f", about {left:.0f} s left" if left == left else "")
        )

    def show_opened(self, name: str, done: int, total: int):
        """A saved sweep was opened: the dock shows its settings and says so."""
        self.running(False)
        self._where, self._notice = "", ""
        self.progress.setValue(int(1000 * done / total) if total else 0)
        self._status(f"opened {name}: {done} of {total} runs")

    def show_finished(self, kept: int, total: int, elapsed: float):
        """The sweep has reported: complete, or cancelled with ``kept`` of ``total`` runs (the bar
        then shows the runs kept, as the text says)."""
        self.running(False)
        if kept == total:
            self.progress.setValue(1000)
            self._status(f"done: {total} runs in {elapsed:.1f} s")
        else:
            self.progress.setValue(int(1000 * kept / total) if total else 0)
            self._status(f"cancelled: {kept} of {total} runs kept ({int(100 * kept / total)} %)")
