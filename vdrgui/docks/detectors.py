"""The Detectors dock: where the live run measures locally, and what its detectors read.

The form is the engine's schema group ``DETECTORS`` (positions, window T, tiles L×T, vehicle
records, Edie's mode), each refusal shown under its field; Apply (or TCA+'s 14) sends the spec
through the :class:`~vdrgui.workers.detectors.DetectorController`. The table lists the
detectors measured, with their latest complete window's readings (the engine's numbers; units
from ``engine.units``); a detector's boundary is edited in place, selected ones are removed, and
Ctrl+click on the time-space diagram adds one.
"""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtWidgets

from engine import models, units
from engine.measure.detectors import (
    LOCAL_MEMORY_BUDGET,
    DetectorSpec,
    check_local_memory,
    parse_positions,
    parse_tiles,
)
from engine.schema import DETECTORS, ParameterError

from ..widgets.fields import Dock, DockScrollArea, FieldForm
from ..workers.detectors import DetectorReadings

#: The table's columns: (key, header, tooltip); the rows are numbered by detector (as in the CSV).
#: The flow, speeds and density are in lattice units or, with km / s, in real ones. Each column is
#: as wide as the widest value it can show for the model measured (:meth:`DetectorDock._samples`).
COLUMNS = (
    ("position", "at", "its cell boundary b (between cells b-1 and b); double-click to move it"),
    ("count", "n", "vehicles that crossed it in the latest complete window"),
    ("flow", "q", "flow: count / window steps"),
    ("time_mean_speed", "v̄t", "time-mean speed: the arithmetic mean of the crossers' speeds"),
    ("space_mean_speed", "v̄s", "space-mean speed: the harmonic mean of the crossers' speeds"),
    ("occupancy", "occ", "occupancy: the fraction of the window's steps its cell was covered"),
    ("density", "k", "density estimate: q / v̄s"),
)


#: Which columns a narrow dock keeps (the first ALWAYS_SHOWN always; the rest as they fit).
PRIORITY = ("position", "count", "flow", "space_mean_speed", "occupancy", "density", "time_mean_speed")
ALWAYS_SHOWN = 3


def _number(value, digits: int) -> str:
    return "–" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


class DetectorDock(Dock):
    """Signals: ``show_local_requested()`` (the maps and points tab)."""

    show_local_requested = QtCore.Signal()

    def __init__(self, controller, parent=None):
        """``controller``: the :class:`~vdrgui.workers.detectors.DetectorController`."""
        super().__init__(parent)
        self.controller = controller
        self.real_units = False
        body = QtWidgets.QWidget(objectName="detectorBody")
        lay = QtWidgets.QVBoxLayout(body)
        lay.setContentsMargins(4, 4, 4, 4)
        self._make_form()
        lay.addLayout(self.form)
        buttons = QtWidgets.QHBoxLayout()
        self.apply_button = QtWidgets.QPushButton("Apply", objectName="detectorApply")
        self.apply_button.setToolTip("measure with these detectors and tiles from now on")
        self.apply_button.clicked.connect(self.request_apply)
        self.tcaplus_button = QtWidgets.QPushButton("TCA+'s 14", objectName="detectorTcaPlus")
        self.tcaplus_button.setToolTip("14 detectors spread evenly over the ring, as TCA+ places them (evenly:14)")
        self.tcaplus_button.clicked.connect(self.apply_tcaplus)
        buttons.addWidget(self.apply_button)
        buttons.addWidget(self.tcaplus_button)
        buttons.addStretch(1)
        lay.addLayout(buttons)
        self.hint = QtWidgets.QLabel(
            "Ctrl+click the time-space diagram to add a detector at the cell boundary there. "
            "Any change starts the detectors' windows again.",
            objectName="detectorHint",
        )
        self.hint.setWordWrap(True)
        self.hint.setStyleSheet("color: #505050;")
        lay.addWidget(self.hint)
        self.status = QtWidgets.QLabel("No detectors.", objectName="detectorStatus")
        self.status.setWordWrap(True)
        lay.addWidget(self.status)
        self.table = self._make_table()
        self._sized_for = None
        self._size_columns(None)
        self.table.installEventFilter(self)
        self.table.itemChanged.connect(self._item_changed)
        lay.addWidget(self.table, 1)
        self.units = QtWidgets.QLabel("", objectName="detectorUnits")
        self.units.setWordWrap(True)
        self.units.setStyleSheet("color: #505050;")
        lay.addWidget(self.units)
        self.table_error = QtWidgets.QLabel("", objectName="detectorTableError")
        self.table_error.setStyleSheet("color: #c00000;")
        self.table_error.setWordWrap(True)
        self.table_error.hide()
        lay.addWidget(self.table_error)
        below = QtWidgets.QHBoxLayout()
        self.remove_button = QtWidgets.QPushButton("Remove", objectName="detectorRemove")
        self.remove_button.setToolTip("remove the detectors selected in the table")
        self.remove_button.clicked.connect(self.remove_selected)
        self.local_button = QtWidgets.QPushButton("Maps and points", objectName="detectorShowLocal")
        self.local_button.setToolTip("the k, q, v maps of the tiles and the local fundamental diagram")
        self.local_button.clicked.connect(self.show_local_requested)
        below.addWidget(self.remove_button)
        below.addWidget(self.local_button)
        below.addStretch(1)
        lay.addLayout(below)
        self.setWidget(DockScrollArea(body))
        self._headers()
        controller.spec_changed.connect(self.show_spec)
        controller.refused.connect(self.show_refused)
        self._refusal = ""  # why the live run measures no detectors (show_refused), until it does
        controller.readings_changed.connect(self.show_readings)
        self._filling = False

    def _make_form(self) -> None:
        """The schema's detector fields (engine.schema.DETECTORS), each checked as it is left."""
        self.form = QtWidgets.QFormLayout()
        self.form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        self.inputs = FieldForm(self.form, "detector_", "detectorError_")
        self.fields, self.errors = self.inputs.fields, self.inputs.errors
        for field in DETECTORS.fields:
            widget = self.inputs.add_field(field)
            self.inputs.show(field.name, field.default)
            if isinstance(widget, QtWidgets.QComboBox):
                widget.currentIndexChanged.connect(lambda _i: self.validate())
            else:
                widget.editingFinished.connect(self.validate)

    def _make_table(self) -> QtWidgets.QTableWidget:
        """The table of the detectors' readings: one row per detector, fixed column widths."""
        table = QtWidgets.QTableWidget(0, len(COLUMNS), objectName="detectorTable")
        table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        table.verticalHeader().setToolTip("the detector's number (as in the exported CSV)")
        table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.DoubleClicked)
        # Fixed column widths for the widest value each shows: changing numbers never re-lay out
        # the dock, and the table is as wide as its columns (nothing cut, no scrolling across).
        table.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        table.setStyleSheet("QTableView::item { padding: 0px; } QHeaderView::section { padding: 1px 2px; }")
        header = table.horizontalHeader()
        header.setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Fixed)
        header.setStretchLastSection(False)
        fm = table.fontMetrics()
        rows = table.verticalHeader()
        rows.setDefaultSectionSize(fm.height() + 4)
        rows.setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Fixed)
        rows.setMinimumWidth(fm.horizontalAdvance("000") + 8)
        table.setMinimumHeight(160)
        return table

    def eventFilter(self, obj, event):
        if obj is self.table and event.type() == QtCore.QEvent.Type.Resize:
            self._fit_columns()
        return super().eventFilter(obj, event)

    def _fit_columns(self):
        """The most useful columns that fit across (all of them in a wide dock), in their order."""
        # From the table's own width (its viewport is resized after it): less the row numbers,
        # the frame and the vertical scroll bar.
        bar = self.table.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
        available = self.table.width() - self.table.verticalHeader().width() - 2 * self.table.frameWidth() - bar
        keys = [c[0] for c in COLUMNS]
        shown, used = set(), 0
        for key in PRIORITY:
            i = keys.index(key)
            if shown and used + self._widths[i] > available and len(shown) >= ALWAYS_SHOWN:
                continue
            shown.add(i)
            used += self._widths[i]
        header = self.table.horizontalHeader()
        for i in range(len(COLUMNS)):
            header.setSectionHidden(i, i not in shown)
        self.hidden_columns = [COLUMNS[i][1] for i in range(len(COLUMNS)) if i not in shown]
        self._units_text()

    hidden_columns: list = []

    def _samples(self, params) -> list[str]:
        """The widest value each column shows for ``params`` (None: the VDR-TCA's defaults) in
        the units chosen: a KKW's speeds reach 60.00 cells/step, its boundaries 4499."""
        cells = params.cells if params is not None else 1000
        vmax = params.vmax if params is not None else 5
        cell_m = models.of(params).cell_length_m if params is not None else units.CELL_LENGTH_M
        window = self.controller.spec.window if self.controller.spec is not None else 100
        if self.real_units:
            flow, speed = f"{units.flow_vph(1.0):.0f}", f"{units.speed_kmh(vmax, cell_m):.0f}"
            density = f"{units.density_per_km(1.0, cell_m):.1f}"
        else:
            flow, speed, density = "0.000", f"{vmax:.2f}", "0.000"
        samples = {
            "position": str(max(cells - 1, 999)),
            "count": str(max(window, 999)),
            "flow": flow,
            "time_mean_speed": speed,
            "space_mean_speed": speed,
            "occupancy": "0.00",
            "density": density,
        }
        return ["8" * len(samples[key]) if key in ("position", "count") else samples[key] for key, *_ in COLUMNS]

    def _size_columns(self, params) -> None:
        """Each column as wide as its widest value and its header (fixed: changing numbers never
        lay the dock out again); the table as wide as the columns always shown."""
        samples = self._samples(params)
        if samples == self._sized_for:
            return
        self._sized_for = samples
        fm = self.table.fontMetrics()
        header = self.table.horizontalHeader()
        self._widths = [
            max(fm.horizontalAdvance(sample), fm.horizontalAdvance(text)) + 8
            for (_key, text, _tip), sample in zip(COLUMNS, samples, strict=True)
        ]
        for i, w in enumerate(self._widths):
            header.resizeSection(i, w)
        bar = self.table.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
        keys = [c[0] for c in COLUMNS]
        first = sum(self._widths[keys.index(k)] for k in PRIORITY[:ALWAYS_SHOWN])
        rows = self.table.verticalHeader()
        self.table.setMinimumWidth(first + rows.minimumWidth() + 2 * self.table.frameWidth() + bar + 2)
        self._fit_columns()

    # -- the form ----------------------------------------------------------------------------
    def _cells(self) -> int:
        return self.controller.cells or 1

    def build(self) -> DetectorSpec:
        """The spec in the fields; raises ParameterError naming the field."""
        text = self.inputs.value("detectors")
        positions = parse_positions(text, self._cells()) if text else ()
        window = DETECTORS["detector_window"].check(self.inputs.read("detector_window"))
        tiles_text = self.inputs.value("tiles")
        tiles = parse_tiles(tiles_text) if tiles_text else None
        spec = DetectorSpec(positions, window, tiles, self.inputs.read("vehicle_records"), self.inputs.read("edie"))
        spec.check(self._cells())
        # What the live view keeps of them (DetectorReadings), within the budget, before measuring.
        check_local_memory(
            spec, self._cells(), LOCAL_MEMORY_BUDGET, windows=DetectorReadings.WINDOWS,
            tile_rows=DetectorReadings.TILE_ROWS, records=DetectorReadings.RECORDS,
        )  # fmt: skip
        return spec

    def validate(self) -> DetectorSpec | None:
        """The spec, or None with every refusal shown under its field."""
        self.inputs.clear_errors()
        refused = {}
        checks = (
            ("detectors", lambda: parse_positions(self.inputs.value("detectors"), self._cells())
             if self.inputs.value("detectors") else ()),
            ("detector_window", lambda: DETECTORS["detector_window"].check(self.inputs.read("detector_window"))),
            ("tiles", lambda: DetectorSpec(tiles=parse_tiles(self.inputs.value("tiles"))).check(self._cells())
             if self.inputs.value("tiles") else None),
        )  # fmt: skip
        for _name, check in checks:
            try:
                check()
            except ParameterError as exc:
                refused.setdefault(exc.name, exc.reason)
        spec = None
        if not refused:
            try:
                spec = self.build()
            except ParameterError as exc:
                refused[exc.name] = exc.reason
        for name, reason in refused.items():
            self.inputs.show_refusal(name, reason, fallback="detectors")
        return spec

    def request_apply(self) -> bool:
        spec = self.validate()
        if spec is None:
            return False
        try:
            self.controller.apply(spec)
        except ParameterError as exc:
            self.inputs.show_refusal(exc.name, exc.reason, fallback="detectors")
            return False
        return True

    def apply_tcaplus(self):
        self.inputs.set("detectors", "evenly:14")
        self.request_apply()

    def show_spec(self, spec):
        """The spec measured now, in the form and the table (after the worker's answer)."""
        if spec is not None:
            try:
                same = parse_positions(self.inputs.value("detectors"), self._cells()) == spec.positions
            except ParameterError:
                same = False
            if not same:
                self.inputs.set("detectors", ",".join(map(str, spec.positions)))
            self.inputs.show("detector_window", spec.window)
            self.inputs.set("tiles", "" if spec.tiles is None else f"{spec.tiles[0]}x{spec.tiles[1]}")
            self.inputs.show("vehicle_records", spec.records)
            self.inputs.show("edie", spec.edie)
        else:
            self.inputs.set("detectors", "")
        self.inputs.clear_errors()
        self._refusal = ""
        self._fill_rows(spec)
        self.show_readings()

    def show_refused(self, name: str, reason: str):
        """The live run refused the detectors (on an open road: tiles, a detector at the entry):
        why, under the field that answers for it and in the status line."""
        self.inputs.show_refusal(name, reason, fallback="detectors")
        self._refusal = f"Not measured: detectors {reason}."
        self.status.setText(self._refusal)

    # -- the table ---------------------------------------------------------------------------
    def set_real_units(self, on: bool):
        self.real_units = bool(on)
        self._size_columns(self.controller.local.state()[1])
        self._headers()
        self.show_readings()

    def _headers(self):
        speed, density = ("km/h", "veh/km") if self.real_units else ("cells/step", "veh/cell")
        flow = "veh/h" if self.real_units else "veh/step"
        for i, (key, text, tip) in enumerate(COLUMNS):
            item = QtWidgets.QTableWidgetItem(text)
            unit = speed if key.endswith("speed") else density if key == "density" else flow if key == "flow" else ""
            item.setToolTip(f"{tip} [{unit}]" if unit else tip)
            self.table.setHorizontalHeaderItem(i, item)
        self._units_text()

    def _units_text(self):
        if not hasattr(self, "units"):
            return
        speed, density = ("km/h", "veh/km") if self.real_units else ("cells/step", "veh/cell")
        hidden = f" Widen the dock for {', '.join(self.hidden_columns)}." if self.hidden_columns else ""
        self.units.setText(
            f"The latest complete window. q in {'veh/h' if self.real_units else 'veh/step'}, v̄t and v̄s in {speed}, "
            "occupancy as a fraction, "
            f"k = q / v̄s in {density} (in a jam few vehicles cross, and k underestimates; the occupancy does not)."
            + hidden
        )

    def _fill_rows(self, spec):
        positions = spec.positions if spec is not None else ()
        self._filling = True
        try:
            self.table.setRowCount(len(positions))
            self.table.setVerticalHeaderLabels([str(d) for d in range(len(positions))])
            for row, b in enumerate(positions):
                for col, (key, _text, _tip) in enumerate(COLUMNS):
                    item = QtWidgets.QTableWidgetItem(str(b) if key == "position" else "")
                    flags = QtCore.Qt.ItemFlag.ItemIsSelectable | QtCore.Qt.ItemFlag.ItemIsEnabled
                    if key == "position":
                        flags |= QtCore.Qt.ItemFlag.ItemIsEditable
                    item.setFlags(flags)
                    item.setTextAlignment(QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter)
                    self.table.setItem(row, col, item)
        finally:
            self._filling = False

    def show_readings(self):
        """The latest complete window of every detector in the table, and the status line."""
        local = self.controller.local
        spec, params, origin, time = local.state()
        if spec is None:
            self.status.setText(
                self._refusal or "No detectors: type positions above, press TCA+'s 14, or Ctrl+click the diagram."
            )
            return
        done, kept = local.windows_kept()
        parts = []
        if spec.positions:
            parts.append(f"{len(spec.positions)} detector{'s' if len(spec.positions) > 1 else ''}, windows of {spec.window} steps")
        if spec.tiles is not None:
            parts.append(f"tiles {spec.tiles[0]}×{spec.tiles[1]} ({spec.edie})")
        since = f"since t = {origin:,}"
        if spec.positions:
            since += f": {done:,} complete window{'s' if done != 1 else ''}"
            if kept < done:
                since += f" (the last {kept:,} kept)"
        self.status.setText("; ".join([*parts, since]) + ".")
        latest = local.latest()
        if latest is None or self.table.rowCount() != len(spec.positions):
            return
        cell_m = models.of(params).cell_length_m if params is not None else units.CELL_LENGTH_M
        self._size_columns(params)
        values = {
            "count": (latest["count"], 0),
            "flow": (units.flow_vph(latest["flow"]), 0) if self.real_units else (latest["flow"], 3),
            "occupancy": (latest["occupancy"], 2),
        }
        for key in ("time_mean_speed", "space_mean_speed"):
            v = latest[key]
            values[key] = (units.speed_kmh(v, cell_m), 0) if self.real_units else (v, 2)
        k = latest["density"]
        values["density"] = (units.density_per_km(k, cell_m), 1) if self.real_units else (k, 3)
        self._filling = True
        try:
            for col, (key, _t, _tip) in enumerate(COLUMNS):
                if key not in values:
                    continue
                column, digits = values[key]
                for row in range(len(spec.positions)):
                    item = self.table.item(row, col)
                    if item is not None:
                        item.setText(_number(float(column[row]), digits))
        finally:
            self._filling = False

    def _item_changed(self, item):
        if self._filling or COLUMNS[item.column()][0] != "position":
            return
        self.table_error.hide()
        text = item.text().strip()
        try:
            b = int(text)
            cells = self._cells()
            if not 0 <= b < cells:
                raise ParameterError("detectors", f"a position must be a cell boundary in [0, {cells}), got {text}")
            positions = self.controller.positions()
            if b in positions and positions.index(b) != item.row():
                raise ParameterError("detectors", f"there is a detector at {b} already")
            self.controller.move(item.row(), b)
        except (ValueError, ParameterError) as exc:
            reason = exc.reason if isinstance(exc, ParameterError) else f"a boundary is a whole number, got {text!r}"
            self.table_error.setText(reason)
            self.table_error.show()
            self._fill_rows(self.controller.spec)  # back to what is measured
            self.show_readings()

    def remove_selected(self):
        rows = sorted({i.row() for i in self.table.selectedIndexes()})
        if rows:
            self.controller.remove(rows)
