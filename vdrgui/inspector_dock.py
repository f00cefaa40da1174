"""The lattice inspector: a zoomed lattice strip, the selected vehicle's rule-by-rule record of the
last step, and a sortable table of every vehicle. Everything shown comes from the engine's
:class:`~engine.simulation.StepRecord`; nothing here applies a rule.
"""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from engine.simulation import case_label

from .colors import EMPTY, speed_colors

CASE_TEXT = {
    "1": "case 1: stopped inside a jam (v = 0, g = 0): stays at 0",
    "2": "case 2: stopped with space ahead (v = 0, g > 0): p' = p0",
    "3": "case 3: moving with no space ahead (v > 0, g = 0): brakes to 0",
    "4a": "case 4a: moving, v < g: R2 accelerates, R3 may take it back",
    "4b": "case 4b: moving, v >= g: R2 brakes to g, R3 may slow it further",
}


class LatticeStrip(QtWidgets.QWidget):
    """Cells around the selected vehicle, each drawn with its speed; click a vehicle to select."""

    vehicle_clicked = QtCore.Signal(int)  # cell

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("latticeStrip")
        self.setMinimumHeight(46)
        self.cells = 0
        self.positions = np.zeros(0, np.int64)
        self.speeds = np.zeros(0, np.int64)
        self.selected_cell: int | None = None
        self.center = 0
        self.vmax = 5
        self._colors = speed_colors(5)

    def set_configuration(self, cells, positions, speeds, vmax, selected_cell=None):
        self.cells, self.vmax = cells, vmax
        self._colors = speed_colors(vmax)
        self.positions = np.asarray(positions)
        self.speeds = np.asarray(speeds)
        self.selected_cell = selected_cell
        if selected_cell is not None:
            self.center = selected_cell
        self.update()

    def _window(self):
        n = max(1, min(self.cells, self.width() // 18))
        start = (self.center - n // 2) % max(self.cells, 1) if self.cells > n else 0
        return start, n

    def paintEvent(self, _event):
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), self.palette().window())
        if self.cells == 0:
            return
        start, n = self._window()
        w = self.width() / n
        # Only the vehicles in the window (a dict of all of them costs ~0.1 us each per paint).
        inside = (self.positions - start) % self.cells < n
        occupied = dict(zip(self.positions[inside].tolist(), self.speeds[inside].tolist(), strict=True))
        font = p.font()
        font.setPointSizeF(max(6.0, min(10.0, w * 0.55)))
        p.setFont(font)
        for j in range(n):
            c = (start + j) % self.cells
            rect = QtCore.QRectF(j * w, 14, w - 1, 24)
            if c in occupied:
                v = occupied[c]
                col = QtGui.QColor(*[int(x) for x in self._colors[v]])
                p.fillRect(rect, col)
                p.setPen(QtGui.QColor("white") if v <= 2 or v == self.vmax else QtGui.QColor("black"))
                p.drawText(rect, QtCore.Qt.AlignmentFlag.AlignCenter, str(v))
            else:
                p.fillRect(rect, QtGui.QColor(*EMPTY))
            p.setPen(QtGui.QColor(170, 170, 170))
            p.drawRect(rect)
            if c == self.selected_cell:
                p.setPen(QtGui.QPen(QtGui.QColor(0, 170, 255), 3))
                p.drawRect(rect.adjusted(-1, -1, 1, 1))
            if c % 10 == 0:
                p.setPen(QtGui.QColor(90, 90, 90))
                p.drawText(QtCore.QRectF(j * w, 0, 40, 13), QtCore.Qt.AlignmentFlag.AlignLeft, str(c))
        p.end()

    def mousePressEvent(self, event):
        if self.cells == 0:
            return
        start, n = self._window()
        j = int(event.position().x() // (self.width() / n))
        self.vehicle_clicked.emit((start + j) % self.cells)


class VehicleTable(QtCore.QAbstractTableModel):
    """Every vehicle's record of the last step; sorts with numpy, so large N stay fast."""

    COLUMNS = ("vehicle", "x(t-1)", "x(t)", "v(t-1)", "gap", "p'", "xi", "v after R2", "R3", "v(t)", "case")

    def __init__(self, parent=None):
        super().__init__(parent)
        self._cols: list[np.ndarray] = []
        self._order = np.zeros(0, np.int64)

    def set_record(self, record):
        self.beginResetModel()
        if record is None:
            self._cols, self._order = [], np.zeros(0, np.int64)
        else:
            n = record.speed_before.size
            cases = record.case_labels()
            self._cols = [
                np.arange(n),
                record.position_before,
                record.position_after,
                record.speed_before,
                record.space_gap,
                record.p_prime,
                record.xi,
                record.speed_after_r2,
                np.where(record.slowed_by_r3, "slowed", np.where(record.r3_fired, "fired", "–")),
                record.speed_after,
                cases,
            ]
            self._order = np.arange(n)
        self.endResetModel()

    def rowCount(self, parent=None):
        return 0 if parent is not None and parent.isValid() else int(self._order.size)

    def columnCount(self, parent=None):
        return 0 if parent is not None and parent.isValid() else len(self.COLUMNS)

    def headerData(self, section, orientation, role=QtCore.Qt.ItemDataRole.DisplayRole):
        if role == QtCore.Qt.ItemDataRole.DisplayRole and orientation == QtCore.Qt.Orientation.Horizontal:
            return self.COLUMNS[section]
        return None

    def data(self, index, role=QtCore.Qt.ItemDataRole.DisplayRole):
        if role != QtCore.Qt.ItemDataRole.DisplayRole or not index.isValid():
            return None
        value = self._cols[index.column()][self._order[index.row()]]
        if isinstance(value, (float, np.floating)):
            return f"{value:.4f}"
        return str(value)

    def vehicle_at_row(self, row: int) -> int:
        return int(self._order[row])

    def sort(self, column, order=QtCore.Qt.SortOrder.AscendingOrder):
        if not self._cols:
            return
        self.layoutAboutToBeChanged.emit()
        key = self._cols[column]
        idx = np.argsort(
            key.astype(str) if key.dtype == object or key.dtype.kind == "U" else key, kind="stable"
        )
        if order == QtCore.Qt.SortOrder.DescendingOrder:
            idx = idx[::-1]
        self._order = idx
        self.layoutChanged.emit()


class InspectorDock(QtWidgets.QDockWidget):
    """Signals: ``vehicle_selected(int)`` from the strip or the table."""

    vehicle_selected = QtCore.Signal(int)
    cell_selected = QtCore.Signal(int)

    FIELDS = (
        ("vehicle", "vehicle (ring index)"),
        ("position", "position x(t-1) → x(t)"),
        ("speed_before", "v(t-1)"),
        ("gap", "space gap g_s(t-1)"),
        ("p_prime", "R1: noise p'"),
        ("r2", "R2: min(v+1, g, vmax)"),
        ("xi", "R3: ξ"),
        ("r3", "R3: ξ < p' ?"),
        ("speed_after", "v(t)"),
        ("case", "case (section IV.B)"),
    )

    def __init__(self, parent=None):
        super().__init__("Lattice inspector", parent)
        self.setObjectName("inspectorDock")
        body = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(body)
        self.heading = QtWidgets.QLabel("Pause or step to inspect the last step.")
        self.heading.setObjectName("inspectorHeading")
        self.heading.setWordWrap(True)
        lay.addWidget(self.heading)
        self.strip = LatticeStrip()
        lay.addWidget(self.strip)
        form = QtWidgets.QFormLayout()
        self.values: dict[str, QtWidgets.QLabel] = {}
        for key, text in self.FIELDS:
            lab = QtWidgets.QLabel("–")
            lab.setObjectName(f"inspect_{key}")
            lab.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
            lab.setWordWrap(True)
            self.values[key] = lab
            form.addRow(text, lab)
        lay.addLayout(form)
        self.model = VehicleTable(self)
        self.table = QtWidgets.QTableView()
        self.table.setObjectName("vehicleTable")
        self.table.setModel(self.model)
        self.table.setSortingEnabled(True)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.SingleSelection)
        self.table.verticalHeader().hide()
        self.table.clicked.connect(
            lambda idx: self.vehicle_selected.emit(self.model.vehicle_at_row(idx.row()))
        )
        self.table.setMinimumHeight(120)
        lay.addWidget(self.table, 1)
        scroll = QtWidgets.QScrollArea()
        scroll.setWidgetResizable(True)
        scroll.setWidget(body)
        self.setWidget(scroll)
        self.strip.vehicle_clicked.connect(self.cell_selected)
        self.record = None
        self.selected: int | None = None

    def show_state(self, cells, positions, speeds, vmax, record, time_now, selected: int | None):
        self.selected = selected
        cell = int(positions[selected]) if selected is not None and selected < len(positions) else None
        self.strip.set_configuration(cells, positions, speeds, vmax, cell)
        if record is not self.record:
            self.record = record
            self.model.set_record(record)
        if record is None or record.step != time_now:
            self.heading.setText(f"Step {time_now}. Pause or step to see what each rule did.")
            self._fill(None)
            return
        self.heading.setText(
            f"Step {record.step}: what R1–R4 did to each vehicle "
            "(click a vehicle in the strip, the table or the diagram)."
        )
        self._fill(selected)

    def _fill(self, i):
        r = self.record
        if r is None or i is None or i >= r.speed_before.size:
            for lab in self.values.values():
                lab.setText("–")
            return
        case = case_label(int(r.speed_before[i]), int(r.space_gap[i]))
        vals = {
            "vehicle": f"{i}",
            "position": f"{r.position_before[i]} → {r.position_after[i]}",
            "speed_before": f"{r.speed_before[i]}",
            "gap": f"{r.space_gap[i]}",
            "p_prime": f"{r.p_prime[i]:g}  ({'p0: v(t-1) = 0' if r.speed_before[i] == 0 else 'p: v(t-1) > 0'})",
            "r2": f"{r.speed_after_r2[i]}",
            "xi": f"{r.xi[i]:.6f}",
            "r3": (
                "yes — slowed by 1" if r.slowed_by_r3[i] else "yes — already 0" if r.r3_fired[i] else "no"
            ),
            "speed_after": f"{r.speed_after[i]}",
            "case": CASE_TEXT.get(case, case),
        }
        for key, text in vals.items():
            self.values[key].setText(text)
