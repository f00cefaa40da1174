"""The sweep dock: what to sweep (experiment, model, lattice, noise, densities, families,
measurement), where the runs go (its Compute section), and the Start / Cancel controls with
progress and remaining time. The fields are the engine's schema (``engine.models.form_fields(
"sweep")``, through :class:`~vdrgui.form_dock.FormDock`, and the ``COMPUTE`` group); values are
validated by the engine and its reason appears under the field that answers for it.

The Compute setting (this computer's threads, a Dask local cluster, a Dask scheduler) belongs to
the machine, not to a sweep: it is kept in the app's settings (``compute/...``), never in a preset,
and the numbers do not depend on it. The phase diagrams the Phase dock starts run there too. Check
asks the scheduler in a job of its own (:class:`~vdrgui.sweep_controller.CheckJob`), never on the
GUI thread.
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from engine import Kind, models
from engine.compute.backends import DASK_EXTRA, dask_installed
from engine.measure.measurement import Measurement
from engine.schema import COMPUTE, MEASUREMENT, ParameterError, check_address
from engine.sweep.spec import (
    SweepSpec,
    density_grid,
    families_text,
    parse_families_text,
    parse_vehicles,
    vehicles_for_densities,
    with_model_defaults,
)

from .fields import FieldForm
from .form_dock import FormDock, count_text, shown_measurement
from .sweep_controller import CheckJob
from .widgets import WrappedNote

#: The settings' keys of the Compute section's fields.
COMPUTE_KEYS = {"compute": "compute/backend", "local_workers": "compute/workers", "scheduler_address": "compute/scheduler"}


class SweepDock(FormDock):
    """Signals: ``start_requested(spec, kind)`` and ``cancel_requested()``.

    ``settings``: the app's QSettings, where the Compute setting is read from and kept (None: the
    defaults, kept nowhere)."""

    start_requested = QtCore.Signal(object, str)

    def __init__(self, parent=None, settings=None):
        super().__init__("Sweep", "sweep", "sweep", parent)
        # An order-parameter sweep shows M1 and M2 only: by default it skips the distributions.
        self.fields["kind"].currentIndexChanged.connect(
            lambda: self.inputs.show("distributions", self.value("kind") != Kind.ORDER)
        )
        self.add_section(self._compute_section(settings))
        # Beside the families: what a family over models runs each model with.
        self.families_note = WrappedNote("", objectName="sweepFamiliesNote")
        self.families_note.setStyleSheet("color: #505050;")
        self.families_note.hide()
        self.inputs.boxes["families"].layout().addWidget(self.families_note)
        self.fields["families"].textEdited.connect(lambda _t: self.note_families())
        self.fields["model"].currentIndexChanged.connect(lambda _i: self.note_families())
        for name in self._model_fields:
            if hasattr(self.fields[name], "textEdited"):
                self.fields[name].textEdited.connect(lambda _t: self.note_families())
        self.note_families()

    # -- compute ---------------------------------------------------------------------------------
    def _compute_section(self, settings) -> QtWidgets.QWidget:
        """The Compute section: where the runs go, from the schema's ``COMPUTE`` group, and Check."""
        box = QtWidgets.QGroupBox("Compute")
        box.setObjectName("sweepCompute")
        form = QtWidgets.QFormLayout(box)
        form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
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
        self.compute_hint = QtWidgets.QLabel(
            f"Dask is not installed. To install it, run  {DASK_EXTRA}  in a terminal, then restart the app.",
            objectName="computeHint",
        )
        self.compute_hint.setWordWrap(True)
        self.compute_hint.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.compute_hint.setStyleSheet("color: #505050;")
        form.insertRow(1, self.compute_hint)
        self.compute_hint.setVisible(self.dask_missing)
        if self.dask_missing:
            for i in range(choice.count()):
                if choice.itemData(i) != "threads":
                    choice.model().item(i).setEnabled(False)
                    choice.setItemData(
                        i, f"needs Dask: run  {DASK_EXTRA}  then restart the app", QtCore.Qt.ItemDataRole.ToolTipRole
                    )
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
        """Where the next sweep runs, as ``engine.compute.backends.open_backend`` takes it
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

    def compute_text(self) -> str:
        """Where the Compute setting sends the runs, in words (whether or not it is valid)."""
        kind = self.compute.value("compute")
        if kind == "dask-local":
            return f"a Dask local cluster of {self.compute.value('local_workers')} workers"
        if kind == "dask-scheduler":
            return f"the Dask scheduler at {self.compute.value('scheduler_address') or '(no address)'}"
        return "this computer (threads)"

    def compute_refusal(self) -> str:
        """Why the Compute setting was refused (what is under its fields), for stderr."""
        reasons = [e.text() for e in self.compute.errors.values() if not e.isHidden() and e.text()]
        return f"the Compute setting ({self.compute_text()}) is refused: {'; '.join(reasons) or 'see the Sweep dock'}"

    def use_this_computer(self) -> None:
        """Set Compute to this computer's threads (kept in the settings, as a choice of the user)."""
        self.compute.set("compute", "threads")
        self._compute_changed()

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
        text = f"connected: {count_text(info['workers'], 'worker')}, {count_text(info['threads'], 'thread')}"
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
    def show_spec(self, spec: SweepSpec, kind: str):
        """Fill the fields from a sweep (a preset or a re-opened result)."""
        b = spec.base
        self._set("kind", kind)
        self.show_base(b)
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
            self._set(field.name, shown_measurement(spec.measurement, field.name, b.cells))
        self._set("replicas", spec.replicas)
        self._clear_errors()

    def _typed_model_fields(self) -> frozenset[str]:
        return self.inputs.typed_names(self._model_fields)

    def note_families(self) -> None:
        """Say beside the families field what a family over models runs each model with (each
        model's own defaults for the parameters not typed: engine.sweep.spec.with_model_defaults)."""
        text = ""
        try:
            curves = parse_families_text(self.value("families"))
            base = models.get(self.value("model")).create(vehicles=0)
        except ParameterError:
            curves, base = (), None
        if any("model" in dict(c.changes) for c in curves):
            typed = sorted(self._typed_model_fields())
            parts = []
            for model in dict.fromkeys(dict(c.changes).get("model") for c in curves):
                defaults = models.own_defaults(base, model, typed) if model else {}
                if defaults:
                    own = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in defaults.items())
                    parts.append(f"{models.get(model).name} {own}")
            text = "Each model runs at its own defaults for what you did not type"
            if typed:
                text += f" (typed, so kept: {', '.join(typed)})"
            text += (": " + "; ".join(parts)) if parts else "."
        self.families_note.setText(text)
        self.families_note.setVisible(bool(text))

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
        else:  # a family over models: each model's defaults for what was not typed
            curves = with_model_defaults(parse_families_text(fam_text), base, self._typed_model_fields())
        measurement = Measurement(**{f.name: read(f.name) for f in MEASUREMENT})
        if read("kind") == Kind.DISTRIBUTIONS and not measurement.distributions:
            raise ParameterError("distributions", "a distributions sweep needs them measured")
        spec = SweepSpec(base, vehicles, measurement, curves=curves, replicas=read("replicas"))
        return spec, read("kind")

    def estimate(self) -> dict | None:
        from engine.sweep.runner import estimate

        return estimate(self.build()[0])

    def request_start(self):
        built = self.validate()
        if built is None:
            self.start_refused()
        else:
            self.start_requested.emit(*built)

