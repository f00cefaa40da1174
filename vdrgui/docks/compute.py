"""The Compute section of the Sweep dock: where the runs go (this computer's threads, a Dask
local cluster, a Dask scheduler), from the schema's ``COMPUTE`` group, and Check.

The Compute setting belongs to the machine, not to a sweep: it is kept in the app's settings
(``compute/...``), never in a preset, and the numbers do not depend on it. The phase diagrams the
Phase dock starts run there too. Check asks the scheduler in a job of its own
(:class:`~vdrgui.workers.sweeps.CheckJob`), never on the GUI thread.
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from engine.compute.backends import DASK_EXTRA, dask_installed
from engine.schema import COMPUTE, ParameterError, check_address

from ..widgets.fields import FieldForm
from ..workers.sweeps import CheckJob
from .form_dock import count_text

#: The settings' keys of the Compute section's fields.
COMPUTE_KEYS = {"compute": "compute/backend", "local_workers": "compute/workers", "scheduler_address": "compute/scheduler"}

class Compute(QtWidgets.QGroupBox):
    """The Compute section. ``settings``: the app's QSettings, where the setting is read from and
    kept (None: the defaults, kept nowhere); ``reveal(widget)`` brings a refused field into sight."""

    def __init__(self, settings=None, reveal=None, parent=None):
        super().__init__("Compute", parent)
        self.setObjectName("sweepCompute")
        self.reveal = reveal or (lambda widget: None)  # brings a refused field into sight
        form = QtWidgets.QFormLayout(self)
        form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        self.form = FieldForm(form, "compute_", "computeError_")
        for field in COMPUTE:
            self.form.add_field(field)
            self.form.show(field.name, field.default)
        choice = self.form.fields["compute"]
        # No wider than the dock's other fields: the longest choice is elided rather than
        # widening the dock (and a small screen's window).
        choice.setSizeAdjustPolicy(QtWidgets.QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        choice.setMinimumContentsLength(10)
        self.dask_missing = not dask_installed()
        self.hint = QtWidgets.QLabel(
            f"Dask is not installed. To install it, run  {DASK_EXTRA}  in a terminal, then restart the app.",
            objectName="computeHint",
        )
        self.hint.setWordWrap(True)
        self.hint.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.hint.setStyleSheet("color: #505050;")
        form.insertRow(1, self.hint)
        self.hint.setVisible(self.dask_missing)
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
            self._restore(settings)
        self.settings = settings
        choice.currentIndexChanged.connect(self._changed)
        for name in ("local_workers", "scheduler_address"):
            self.form.fields[name].editingFinished.connect(self._changed)
        self.form.fields["scheduler_address"].textEdited.connect(lambda _t: self._show_check(""))
        self.check_button.clicked.connect(self.check_scheduler)
        self._rows()

    def _restore(self, settings) -> None:
        for name, key in COMPUTE_KEYS.items():
            value = settings.value(key)
            if value is None:
                continue
            if name == "compute":
                if value not in COMPUTE["compute"].choices or (self.dask_missing and value != "threads"):
                    continue
            self.form.set(name, str(value))

    def _changed(self, *_):
        self._rows()
        self.form.clear_errors()
        if self.settings is not None:
            for name, key in COMPUTE_KEYS.items():
                self.settings.setValue(key, self.form.value(name))

    def _rows(self):
        kind = self.form.value("compute")
        self.form.row_visible("local_workers", kind == "dask-local")
        self.form.row_visible("scheduler_address", kind == "dask-scheduler")
        self.form.form.setRowVisible(self.check_row, kind == "dask-scheduler")

    def backend(self) -> tuple[str, object] | None:
        """Where the next sweep runs, as ``engine.compute.backends.open_backend`` takes it
        (``("threads", None)``: every core), or None with the refusal under its field."""
        self.form.clear_errors()
        kind = self.form.value("compute")
        try:
            if kind == "dask-local":
                return kind, COMPUTE["local_workers"].check(self.form.read("local_workers"))
            if kind == "dask-scheduler":
                return kind, check_address("scheduler_address", self.form.value("scheduler_address"))
        except ParameterError as exc:
            self.form.show_refusal(exc.name, exc.reason, fallback="compute")
            self.reveal(self.form.fields[exc.name])
            return None
        return "threads", None

    def where(self) -> str:
        """Where the Compute setting sends the runs, in words (whether or not it is valid)."""
        kind = self.form.value("compute")
        if kind == "dask-local":
            return f"a Dask local cluster of {self.form.value('local_workers')} workers"
        if kind == "dask-scheduler":
            return f"the Dask scheduler at {self.form.value('scheduler_address') or '(no address)'}"
        return "this computer (threads)"

    def refusal(self) -> str:
        """Why the Compute setting was refused (what is under its fields), for stderr."""
        reasons = [e.text() for e in self.form.errors.values() if not e.isHidden() and e.text()]
        return f"the Compute setting ({self.where()}) is refused: {'; '.join(reasons) or 'see the Sweep dock'}"

    def use_this_computer(self) -> None:
        """Set Compute to this computer's threads (kept in the settings, as a choice of the user)."""
        self.form.set("compute", "threads")
        self._changed()

    def check_scheduler(self) -> CheckJob | None:
        """Ask the scheduler in the address field what it offers, in a job of its own; the
        answer (or why there is none) appears beside the field."""
        if self.check_job is not None:  # one at a time
            return None
        self._show_check("")
        try:
            address = check_address("scheduler_address", self.form.value("scheduler_address"))
        except ParameterError as exc:
            self.form.show_refusal(exc.name, exc.reason, fallback="compute")
            return None
        self.form.clear_errors()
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
        self.form.show_error("scheduler_address", message.splitlines()[0], "compute")

    def _check_ended(self, job):
        if job is self.check_job:
            self.check_job = None
            self.check_button.setEnabled(True)

    def _show_check(self, text: str, error: bool = False, dashboard: str | None = None):
        self.check_status.setText(text)
        self.check_status.setStyleSheet("color: #c00000;" if error else "")
        self.dashboard.setText(f'dashboard: <a href="{dashboard}">{dashboard}</a>' if dashboard else "")
        self.dashboard.setVisible(bool(dashboard))

    def shutdown(self) -> None:
        """Wait for a connection check still asking (the window is closing)."""
        if self.check_job is not None:
            self.check_job.wait()
