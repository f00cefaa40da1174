"""The lattice inspector: a zoomed lattice strip, the selected vehicle's rule-by-rule record of the
last step, and a sortable table of every vehicle. Everything shown comes from the engine's
:class:`~engine.simulation.StepRecord`; nothing here applies a rule.
"""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from engine import models
from engine.render.palette import EMPTY, speed_colors
from engine.simulation import case_label

from ..widgets.fields import Dock, DockScrollArea, dock_body, hold_wrapped_height

CASE_TEXT = {
    "1": "case 1: stopped inside a jam (v = 0, g = 0): stays at 0",
    "2": "case 2: stopped with space ahead (v = 0, g > 0): p' = p0",
    "3": "case 3: moving with no space ahead (v > 0, g = 0): brakes to 0",
    "4a": "case 4a: moving, v < g: R2 accelerates, R3 may take it back",
    "4b": "case 4b: moving, v >= g: R2 brakes to g, R3 may slow it further",
}
#: The case of a vehicle that entered an open road in the step (no rule ran for it).
ENTERED_TEXT = "entered in this step (at the entry or the on-ramp): no rule ran for it"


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
        self.length = 1
        self.open_road = False
        self._colors = speed_colors(5)

    def set_configuration(self, cells, positions, speeds, vmax, selected_cell=None, length=1, open_road=False):
        """Vehicles of ``length`` cells from their rear cells ``positions``; on an open road
        (``open_road``) the window stops at the road's ends instead of wrapping round."""
        self.cells, self.vmax, self.length, self.open_road = cells, vmax, length, open_road
        self._colors = speed_colors(vmax)
        self.positions = np.asarray(positions)
        self.speeds = np.asarray(speeds)
        self.selected_cell = selected_cell
        if selected_cell is not None:
            self.center = selected_cell
        self.update()

    def _window(self):
        n = max(1, min(self.cells, self.width() // 18))
        if self.cells <= n:
            return 0, n
        if self.open_road:  # (no cell after the last one: the window ends there)
            return min(max(self.center - n // 2, 0), self.cells - n), n
        return (self.center - n // 2) % self.cells, n

    def paintEvent(self, _event):
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), self.palette().window())
        if self.cells == 0:
            return
        start, n = self._window()
        w = self.width() / n
        # Only the vehicles in the window (a dict of all of them costs ~0.1 us each per paint).
        inside = (self.positions - start) % self.cells < n + self.length - 1
        occupied = {}
        for x, v in zip(self.positions[inside].tolist(), self.speeds[inside].tolist(), strict=True):
            for c in range(self.length):  # every cell of a vehicle
                occupied[(x + c) % self.cells] = v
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
            if c % 10 == 0 and j * w + p.fontMetrics().horizontalAdvance(str(c)) <= self.width():
                p.setPen(QtGui.QColor(90, 90, 90))  # (a number that would be cut is left out)
                p.drawText(QtCore.QRectF(j * w, 0, 60, 13), QtCore.Qt.AlignmentFlag.AlignLeft, str(c))
        p.end()

    def mousePressEvent(self, event):
        if self.cells == 0:
            return
        start, n = self._window()
        j = int(event.position().x() // (self.width() / n))
        self.vehicle_clicked.emit((start + j) % self.cells)


class VehicleTable(QtCore.QAbstractTableModel):
    """Every vehicle's record of the last step; sorts with numpy, so large N stay fast."""

    COLUMNS = ("vehicle", "x(t-1)", "x(t)", "v(t-1)", "gap", "p'", "ξ", "v after R2", "R3", "v(t)", "case")
    TIPS = (
        "vehicle (ring index)",
        "position before the step",
        "position after the step",
        "speed before the step",
        "space gap g_s(t-1): empty cells ahead",
        "R1: the noise p' (p0 if v(t-1) = 0, else p)",
        "R3: the random number ξ",
        "R2: min(v(t-1) + 1, gap, vmax)",
        "R3: slowed (ξ < p', by 1), fired (ξ < p', already 0) or – (ξ >= p')",
        "speed after the step",
        "the paper's case (section IV.B)",
    )
    #: Which columns the table shows first when the dock is too narrow for all: the ones that
    #: tell the story of a step (where, how fast, how much room, what came of it).
    PRIORITY = ("vehicle", "x(t)", "v(t-1)", "gap", "v(t)", "case", "R3", "p'", "ξ", "x(t-1)", "v after R2")

    #: Another model than the VDR-TCA: its rule's words in place of R1-R4's (no p' column).
    ZOO_COLUMNS = dict(
        zip(
            COLUMNS,
            ("vehicle", "x(t-1)", "x(t)", "v(t-1)", "gap", "", "ξ", "v before noise", "noise", "v(t)", "case"),
            strict=True,
        )
    )
    ZOO_TIPS = dict(
        zip(
            COLUMNS,
            (
                *TIPS[:5],
                "",
                "the random number its rule drew",
                "its speed before the rule's random part",
                "whether its noise fired",
                "speed after the step",
                "the case of its model's rule",
            ),
            strict=True,
        )
    )

    def __init__(self, parent=None):
        super().__init__(parent)
        self._cols: list[np.ndarray] = []
        self._order = np.zeros(0, np.int64)
        self.zoo = False  # another model than the VDR-TCA (set_zoo)
        self.case_samples: tuple[str, ...] = ("4b",)

    def set_zoo(self, zoo: bool, cases: tuple[str, ...] = ()):
        """Columns in the words of the VDR-TCA's rules R1-R4, or (``zoo``) of any model's, whose
        cases are ``cases``."""
        self.zoo = zoo
        self.case_samples = tuple(cases) if zoo and cases else ("4b",)
        self.headerDataChanged.emit(QtCore.Qt.Orientation.Horizontal, 0, len(self.COLUMNS) - 1)

    def hidden(self) -> set[int]:
        """Columns that mean nothing for the model shown (p' for a zoo model)."""
        return {self.COLUMNS.index("p'")} if self.zoo else set()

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
                record.speed_after_r2 if record.draws else np.full(n, "–"),
                np.where(record.r3_fired, "fired", "–")
                if record.case is not None
                else np.where(record.slowed_by_r3, "slowed", np.where(record.r3_fired, "fired", "–")),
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
        if orientation != QtCore.Qt.Orientation.Horizontal:
            return None
        name = self.COLUMNS[section]
        if role == QtCore.Qt.ItemDataRole.DisplayRole:
            return self.ZOO_COLUMNS[name] if self.zoo else name
        if role == QtCore.Qt.ItemDataRole.ToolTipRole:
            return self.ZOO_TIPS[name] if self.zoo else self.TIPS[section]
        return None

    def samples(self, cells: int, vehicles: int) -> list[tuple[str, ...]]:
        """Per column, the widest texts it can show for a ring of ``cells`` and ``vehicles``."""
        n = "9" * len(str(max(vehicles - 1, 0)))
        x = "9" * len(str(max(cells - 1, 0)))
        return [
            (n,),
            (x,),
            (x,),
            ("99",),
            (x,),
            ("0.0000",),
            ("0.0000",),
            ("99",),
            ("slowed", "fired"),
            ("99",),
            self.case_samples,
        ]

    def data(self, index, role=QtCore.Qt.ItemDataRole.DisplayRole):
        if role != QtCore.Qt.ItemDataRole.DisplayRole or not index.isValid():
            return None
        value = self._cols[index.column()][self._order[index.row()]]
        if isinstance(value, (float, np.floating)):
            return "–" if np.isnan(value) else f"{value:.4f}"
        return str(value)

    def vehicle_at_row(self, row: int) -> int:
        return int(self._order[row])

    def row_of_vehicle(self, vehicle: int) -> int | None:
        """The row that shows ``vehicle`` in the current sort order (None: not in the table)."""
        rows = np.flatnonzero(self._order == vehicle)
        return int(rows[0]) if rows.size else None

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


class RecordView(QtWidgets.QWidget):
    """The selected vehicle's record, a label and a value per field: two fields a row when the
    dock is wide enough for them, one otherwise (so that the vehicle table below keeps its rows
    in a short dock); the case, whose text names itself, across the whole width below."""

    #: Rows of the two-field arrangement (a row of one field spans the width); then the case.
    PAIRS = (
        ("vehicle", "position"),
        ("speed_before", "gap"),
        ("p_prime",),
        ("r2",),
        ("xi", "r3"),
        ("speed_after",),
    )

    def __init__(self, fields, tips, parent=None):
        super().__init__(parent)
        self.setObjectName("inspectorRecord")
        outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.setSpacing(1)
        self.grid = QtWidgets.QGridLayout()
        self.grid.setContentsMargins(0, 0, 0, 0)
        outer.addLayout(self.grid)
        self.grid.setHorizontalSpacing(10)
        self.grid.setVerticalSpacing(1)
        self.keys = [key for key, _ in fields]
        self.names: dict[str, QtWidgets.QLabel] = {}
        self.values: dict[str, QtWidgets.QLabel] = {}
        for key, text in fields:
            name = QtWidgets.QLabel(text)
            name.setObjectName(f"inspectName_{key}")
            name.setToolTip(tips.get(key, ""))
            lab = QtWidgets.QLabel("–")
            lab.setObjectName(f"inspect_{key}")
            lab.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
            lab.setWordWrap(key in ("p_prime", "case"))  # the others are short: one line
            self.names[key], self.values[key] = name, lab
        # The case, below the others across the width (its text says "case 4a: ..."; a grid
        # would not give a wrapped text across several columns the height it needs).
        self.names["case"].hide()
        outer.addWidget(self.values["case"])
        # The case changes with every step while running: its height is that of the longest
        # case's text, so that the view is never laid out again (nor caught a line short).
        self.values["case"].installEventFilter(self)
        self.case_texts: tuple[str, ...] = (*CASE_TEXT.values(), ENTERED_TEXT)
        self.hidden: set[str] = set()  # fields the model shown lacks (p' for a zoo model)
        hold_wrapped_height(self.values["case"], self.case_texts)
        self._two: bool | None = None
        self._samples = {"vehicle": "999", "position": "999 → 999", "gap": "999"}
        self._arrange(False)

    def set_words(self, names: dict, tips: dict, hidden: set, case_texts) -> None:
        """The fields' names and tips for the model shown, the fields it lacks (hidden), and
        every text its case can have (the case's height is that of the tallest)."""
        for key, text in names.items():
            self.names[key].setText(text)
            self.names[key].setToolTip(tips.get(key, ""))
        self.hidden = set(hidden)
        for key in self.keys:
            if key != "case":
                self.names[key].setVisible(key not in self.hidden)
                self.values[key].setVisible(key not in self.hidden)
        self.case_texts = (*case_texts, ENTERED_TEXT)
        hold_wrapped_height(self.values["case"], self.case_texts)
        self._two = None
        self._arrange(DockScrollArea.steady_width(self) >= self.two_width())

    def set_ring(self, cells: int, vehicles: int):
        """The widest values for this ring (the arrangement must not flip as they change)."""
        x = "9" * len(str(max(cells - 1, 0)))
        self._samples = {"vehicle": "9" * len(str(max(vehicles - 1, 0))), "position": f"{x} → {x}", "gap": x}
        self._two = None  # the columns' widths may have changed
        self._arrange(DockScrollArea.steady_width(self) >= self.two_width())

    def two_width(self) -> int:
        """The width two fields a row need: the widest name and value of each column."""
        return sum(self._two_columns()) + 3 * self.grid.horizontalSpacing()

    def _two_columns(self) -> list[int]:
        fm = self.fontMetrics()
        r3 = max(("yes — slowed by 1", "yes — already 0"), key=fm.horizontalAdvance)
        samples = {**self._samples, "speed_before": "99", "xi": "0.000000", "r3": r3}
        widths = [0, 0, 0, 0]
        for keys in self.PAIRS:
            if len(keys) < 2:
                continue
            for j, key in enumerate(keys):
                widths[2 * j] = max(widths[2 * j], self.names[key].sizeHint().width())
                widths[2 * j + 1] = max(widths[2 * j + 1], fm.horizontalAdvance(samples[key]) + 2)
        return widths

    def _arrange(self, two: bool):
        if two == self._two:
            return
        self._two = two
        while self.grid.count():
            item = self.grid.takeAt(0)
            inner = item.layout()
            while inner is not None and inner.count():
                inner.takeAt(0)
        top = QtCore.Qt.AlignmentFlag.AlignTop
        pairs = [tuple(k for k in keys if k not in self.hidden) for keys in self.PAIRS]
        rows = [keys for keys in pairs if keys] if two else [
            (key,) for key in self.keys if key != "case" and key not in self.hidden
        ]
        for r, keys in enumerate(rows):
            if two and len(keys) == 1:  # name and value across the row, not in the columns
                line = QtWidgets.QHBoxLayout()
                line.setSpacing(self.grid.horizontalSpacing())
                line.addWidget(self.names[keys[0]], 0, top)
                line.addWidget(self.values[keys[0]], 1, top)
                self.grid.addLayout(line, r, 0, 1, 4)
            else:
                for j, key in enumerate(keys):  # (no spans: a grid would not give a wrapped
                    self.grid.addWidget(self.names[key], r, 2 * j, top)  # text the height it needs)
                    self.grid.addWidget(self.values[key], r, 2 * j + 1, top)
        # Columns as wide as their widest values: stepping must not shift the second column.
        widths = self._two_columns() if two else [0, 0, 0, 0]
        for c, stretch in enumerate((0, 0, 0, 1) if two else (0, 1, 0, 0)):
            self.grid.setColumnStretch(c, stretch)
            self.grid.setColumnMinimumWidth(c, widths[c])
        self.grid.invalidate()
        self.updateGeometry()  # the dock lays out this view's new height

    def minimumSizeHint(self):
        hint = super().minimumSizeHint()
        if not self._two:
            return hint
        # Two fields a row only while there is room: the least width is that of one a row.
        fm = self.fontMetrics()
        names = max(self.names[k].sizeHint().width() for k in self.keys if k != "case")
        values = [*self._samples.values(), "yes — slowed by 1"]  # (p' wraps)
        one = names + self.grid.horizontalSpacing() + max(fm.horizontalAdvance(v) for v in values) + 2
        return QtCore.QSize(min(hint.width(), one), hint.height())

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self._arrange(DockScrollArea.steady_width(self) >= self.two_width())

    def eventFilter(self, obj, event):
        if obj is self.values.get("case") and event.type() == QtCore.QEvent.Type.Resize:
            hold_wrapped_height(obj, self.case_texts)
        return super().eventFilter(obj, event)


class InspectorDock(Dock):
    """Signals: ``vehicle_selected(int)`` from the strip or the table."""

    vehicle_selected = QtCore.Signal(int)
    cell_selected = QtCore.Signal(int)

    FIELDS = (
        ("vehicle", "vehicle"),
        ("position", "x(t-1) → x(t)"),
        ("speed_before", "v(t-1)"),
        ("gap", "gap g_s(t-1)"),
        ("p_prime", "R1: noise p'"),
        ("r2", "R2: min(v+1, g, vmax)"),
        ("xi", "R3: ξ"),
        ("r3", "R3: ξ < p' ?"),
        ("speed_after", "v(t)"),
        ("case", "case (section IV.B)"),
    )
    TIPS = {
        "vehicle": "the vehicle's index on the ring (0 is the first placed)",
        "position": "its cell before and after the step",
        "speed_before": "its speed before the step",
        "gap": "space gap: empty cells ahead of it before the step",
        "p_prime": "R1: the slowdown probability for this step (p0 if stopped, else p)",
        "r2": "R2: accelerate by one, brake to the gap, at most vmax",
        "xi": "R3: the random number drawn for it",
        "r3": "R3: slowed by one when ξ < p'",
        "speed_after": "its speed after the step (R4 moves it that far)",
    }

    #: Another model than the VDR-TCA: the record in its rule's words (engine.simulation:
    #: StepRecord, whose speed_after_r2 is then the speed before the noise, r3_fired the noise).
    ZOO_FIELDS = {"r2": "v before noise", "xi": "ξ", "r3": "noise fired?", "case": "case"}
    ZOO_TIPS = {
        "r2": "its speed before its rule's random part",
        "xi": "the random number its rule drew for it",
        "r3": "whether its noise fired",
        "speed_after": "its speed after the step",
    }

    CLICK = "Click a vehicle in the strip, the table or the diagram to select it."
    #: Rows of the vehicle table always in view (the dock scrolls down to them when short).
    TABLE_ROWS = 6
    #: Columns of the table (the first of VehicleTable.PRIORITY) that the dock always has room for.
    ALWAYS_SHOWN = 5

    def __init__(self, parent=None):
        super().__init__(parent)
        #: An open road's (show_state): the record's vehicles are those before the step, the
        #: state's those after it (some entered, some left), matched by their cells after it.
        self.open_road = False
        body, lay = dock_body("inspectorBody", 6)
        self.heading = QtWidgets.QLabel("Pause or step to inspect the last step.")
        self.heading.setObjectName("inspectorHeading")
        self.heading.setToolTip(self.CLICK)
        self.heading.setWordWrap(True)
        # A fixed height, the longest heading's at this width: the step number changes 10 times
        # a second while running, and the dock must not be laid out again each time.
        self.heading.installEventFilter(self)
        lay.addWidget(self.heading)
        #: The update rule of a model other than the VDR-TCA (whose R1-R4 the fields name).
        self.rule = QtWidgets.QLabel("")
        self.rule.setObjectName("inspectorRule")
        self.rule.setWordWrap(True)
        self.rule.setStyleSheet("color: #404040;")
        self.rule.hide()
        lay.addWidget(self.rule)
        self._model = models.get(models.DEFAULT_MODEL)
        self._heading_height()
        self.strip = LatticeStrip()
        self.strip.setToolTip(self.CLICK)
        lay.addWidget(self.strip)
        self.record_view = RecordView(self.FIELDS, self.TIPS)
        self.values: dict[str, QtWidgets.QLabel] = self.record_view.values
        lay.addWidget(self.record_view)
        self.model = VehicleTable(self)
        self.table = QtWidgets.QTableView()
        self.table.setObjectName("vehicleTable")
        self.table.setToolTip(self.CLICK + " Columns that do not fit show in a wider dock.")
        self.table.setModel(self.model)
        self.table.setSortingEnabled(True)
        self.table.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.SingleSelection)
        self.table.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.table.setHorizontalScrollMode(QtWidgets.QAbstractItemView.ScrollMode.ScrollPerPixel)
        self.table.setWordWrap(False)
        vh = self.table.verticalHeader()
        vh.hide()
        vh.setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Fixed)
        vh.setDefaultSectionSize(self.table.fontMetrics().height() + 6)
        header = self.table.horizontalHeader()
        header.setSectionResizeMode(QtWidgets.QHeaderView.ResizeMode.Fixed)
        header.setStretchLastSection(True)
        header.setHighlightSections(False)
        header.sortIndicatorChanged.connect(lambda *_: self._fit_columns())
        self.table.clicked.connect(lambda idx: self._row_clicked(idx.row()))
        self.table.viewport().installEventFilter(self)
        self._ring = (-1, -1)  # (cells, vehicles) the column widths were measured for
        self._widths: list[int] = []
        self._measure_columns(300, 60)
        lay.addWidget(self.table, 1)
        self.setWidget(DockScrollArea(body))
        self.strip.vehicle_clicked.connect(self.cell_selected)
        self.record = None
        self.selected: int | None = None
        self._positions = np.zeros(0, np.int64)  # the state's, now
        self._cells = 1
        self._length = 1

    def _row_clicked(self, row: int):
        """A row of the table: its vehicle selected (on an open road the vehicle now at its cell
        after the step; one that left the road is shown here alone, as nobody follows it)."""
        i = self.model.vehicle_at_row(row)
        if not self.open_road:
            self.vehicle_selected.emit(i)
            return
        now = self._now_index(i)
        if now is not None:
            self.vehicle_selected.emit(now)
        else:
            self._fill(i)

    def _now_index(self, i: int) -> int | None:
        """The state's index of the record's vehicle ``i`` (None: it left the road in the step)."""
        r = self.record
        if r is None or i >= r.position_after.size:
            return None
        hits = np.flatnonzero(self._positions == r.position_after[i])
        return int(hits[0]) if hits.size else None

    def _record_index(self, selected: int | None) -> int | None:
        """The record's index of the state's vehicle ``selected`` (on a ring the same; on an open
        road None for a vehicle that entered in the step)."""
        if selected is None or not self.open_road:
            return selected
        r = self.record
        if r is None or selected >= self._positions.size:
            return None
        hits = np.flatnonzero(r.position_after == self._positions[selected])
        return int(hits[0]) if hits.size else None

    def _left(self, i: int) -> bool:
        """Whether the record's vehicle ``i`` left the open road in the step (its front past the end)."""
        r = self.record
        return self.open_road and int(r.position_after[i]) + self._length - 1 >= self._cells

    # -- the vehicle table's columns -----------------------------------------------------------
    def _measure_columns(self, cells: int, vehicles: int):
        """Column widths for this ring: each column's header and its widest value. They change
        with the ring's size and the model only (at a reset), never with the numbers shown."""
        self._ring_shown = (cells, vehicles)
        if (cells, vehicles) == self._ring:
            return
        self._ring = (cells, vehicles)
        self.record_view.set_ring(cells, vehicles)
        header = self.table.horizontalHeader()
        style = header.style()
        margin = 2 * style.pixelMetric(QtWidgets.QStyle.PixelMetric.PM_HeaderMargin, None, header)
        self._indicator = (
            style.pixelMetric(QtWidgets.QStyle.PixelMetric.PM_HeaderMarkSize, None, header) + margin
        )
        hfm, cfm = header.fontMetrics(), self.table.fontMetrics()
        cell_pad = (
            2 * (style.pixelMetric(QtWidgets.QStyle.PixelMetric.PM_FocusFrameHMargin, None, self.table) + 1)
            + 4
        )
        self._widths = [
            max(
                hfm.horizontalAdvance(title) + margin, max(cfm.horizontalAdvance(t) for t in texts) + cell_pad
            )
            + 2
            for title, texts in zip(
                (self.model.headerData(i, QtCore.Qt.Orientation.Horizontal) for i in range(len(VehicleTable.COLUMNS))),
                self.model.samples(cells, vehicles),
                strict=True,
            )
        ]
        # The table never gets narrower than the columns it always shows.
        first = [VehicleTable.COLUMNS.index(c) for c in VehicleTable.PRIORITY[: self.ALWAYS_SHOWN]]
        frame = 2 * self.table.frameWidth()
        bar = style.pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent, None, self.table)
        self.table.setMinimumWidth(sum(self._widths[i] for i in first) + self._indicator + frame + bar)
        self.table.setMinimumHeight(
            header.sizeHint().height()
            + self.TABLE_ROWS * self.table.verticalHeader().defaultSectionSize()
            + frame
        )
        self._fit_columns()

    def _fit_columns(self):
        """Show the most useful columns that fit across (all of them in a wide dock), in their
        natural order; the sorted column has room for its arrow. Never a horizontal scroll."""
        header = self.table.horizontalHeader()
        available = self.table.viewport().width()
        sorted_col = header.sortIndicatorSection() if self.table.isSortingEnabled() else -1
        shown, used = set(), 0
        hidden = self.model.hidden()
        for name in VehicleTable.PRIORITY:
            i = VehicleTable.COLUMNS.index(name)
            if i in hidden:
                continue
            w = self._widths[i] + (self._indicator if i == sorted_col else 0)
            if shown and used + w > available:
                continue  # a narrower column further down the list may still fit
            shown.add(i)
            used += w
        for i, w in enumerate(self._widths):
            header.setSectionHidden(i, i not in shown)
            header.resizeSection(i, w + (self._indicator if i == sorted_col else 0))

    def eventFilter(self, obj, event):
        if event.type() == QtCore.QEvent.Type.Resize:
            if obj is self.heading:
                self._heading_height()
            elif hasattr(self, "table") and obj is self.table.viewport():
                self._fit_columns()
        return super().eventFilter(obj, event)

    def _heading_height(self):
        big = 10**9  # (the counts of an open road's longest heading)
        hold_wrapped_height(self.heading, self._headings(10**10 - 1, (big, big) if self.open_road else None))

    def _headings(self, step: int, crossed: tuple[int, int] | None = None) -> tuple[str, str]:
        """The heading while running and when the last step's record is shown (on an open road
        with the vehicles that entered and left in the step: ``crossed``)."""
        zoo = self._zoo
        record = (
            f"Step {step}: what {self._model.name}'s rule did to each vehicle."
            if zoo
            else f"Step {step}: what R1–R4 did to each vehicle."
        )
        if crossed is not None:
            record += f" Open road: {crossed[0]} entered (not in the table), {crossed[1]} left (x(t) past the end)."
        return f"Step {step}. Pause or step to see what each rule did.", record

    @property
    def _zoo(self) -> bool:
        """The model shown is not the VDR-TCA (whose rules R1-R4 the default words name)."""
        return self._model.id != models.DEFAULT_MODEL

    def bind(self, frames) -> None:
        """A vehicle chosen here (in the table or on the strip) is selected in ``frames`` (the
        window's Frames), which then shows it here."""
        self.vehicle_selected.connect(frames.select_vehicle)
        self.cell_selected.connect(lambda cell: frames.select_at(-1, cell))

    def set_model(self, model) -> None:
        """Show records of ``model`` (engine.models.Model): the VDR-TCA's in the words of R1-R4,
        another's in its own (its cases' names, its speed before the noise, whether the noise
        fired) with its update rule above."""
        if model is self._model:
            return
        self._model = model
        zoo = self._zoo
        self.rule.setText(f"{model.name}: {model.update}." if zoo else "")
        self.rule.setToolTip(model.citation)
        self.rule.setVisible(zoo)
        self.heading.setToolTip(self.CLICK)
        names = dict(self.FIELDS)
        tips = dict(self.TIPS)
        if zoo:
            names.update(self.ZOO_FIELDS)
            tips.update(self.ZOO_TIPS)
        self.record_view.set_words(
            names,
            tips,
            {"p_prime"} if zoo else set(),
            [f"case: {c}" for c in model.cases] if zoo else CASE_TEXT.values(),
        )
        self.model.set_zoo(zoo, model.cases)
        self._ring = (-1, -1)  # the columns' titles and widest values have changed
        self._measure_columns(*self._ring_shown)
        self._heading_height()

    def show_state(
        self, cells, positions, speeds, vmax, record, time_now, selected: int | None, length: int = 1,
        open_road: bool = False,
    ):  # fmt: skip
        """The state now (vehicles of ``length`` cells) and the record of the step to it; on an
        open road (``open_road``) the record's vehicles are those before the step: a vehicle
        that entered in it has no record, one that left has no place now."""
        if open_road != self.open_road:
            self.open_road = open_road
            self._heading_height()
        self.selected = selected
        self._positions, self._cells, self._length = np.asarray(positions), cells, length
        cell = int(positions[selected]) if selected is not None and selected < len(positions) else None
        self.strip.set_configuration(cells, positions, speeds, vmax, cell, length, open_road)
        # (an open road's vehicles vary: the columns are measured for a full road)
        self._measure_columns(cells, cells // max(length, 1) if open_road else len(positions))
        if record is not self.record:
            self.record = record
            self.model.set_record(record)
        if record is None or record.step != time_now:
            self.heading.setText(self._headings(time_now)[0])
            self._fill(None)
            if cell is not None:  # no record of its step, but the vehicle selected (and drawn)
                self.values["vehicle"].setText(f"{selected}")
            return
        crossed = None
        if open_road:
            left = int((record.position_after.astype(np.int64) + length - 1 >= cells).sum())
            crossed = (record.entered, left)
        self.heading.setText(self._headings(record.step, crossed)[1])
        i = self._record_index(selected)
        self._fill(i)
        if i is None and cell is not None and open_road:  # it entered in this step: no rule ran for it
            self.values["vehicle"].setText(f"{selected}")
            self.values["position"].setText(f"entered → {cell}")
            self.values["speed_after"].setText(f"{int(speeds[selected])}")
            self.values["case"].setText(ENTERED_TEXT)
        self._select_row(i)

    def _select_row(self, vehicle: int | None):
        """The table's highlighted row is the inspected vehicle's, however it was chosen (in the
        strip, the diagram or the table) and however the table is sorted."""
        row = None if vehicle is None else self.model.row_of_vehicle(vehicle)
        current = self.table.selectionModel().selectedRows()
        if row is None:
            self.table.clearSelection()
        elif [i.row() for i in current] != [row]:
            self.table.selectRow(row)

    def _fill(self, i):
        r = self.record
        if r is None or i is None or i >= r.speed_before.size:
            for lab in self.values.values():
                lab.setText("–")
            return
        position = f"{r.position_before[i]} → {r.position_after[i]}"
        if self._left(i):
            position += " (left)"
        if r.case is not None:  # a zoo model: its rule's case and noise
            vals = {
                "vehicle": f"{i}",
                "position": position,
                "speed_before": f"{r.speed_before[i]}",
                "gap": f"{r.space_gap[i]}",
                "p_prime": "–",
                "r2": f"{r.speed_after_r2[i]}",
                "xi": f"{r.xi[i]:.6f}",
                "r3": "yes" if r.r3_fired[i] else "no",
                "speed_after": f"{r.speed_after[i]}",
                "case": f"case: {r.case_names[r.case[i]]}",
            }
            if not r.draws:  # a plugin's rule: only its new speed is recorded (StepRecord.draws)
                vals.update(r2="– (not recorded)", xi="–", r3="–")
            for key, text in vals.items():
                self.values[key].setText(text)
            return
        case = case_label(int(r.speed_before[i]), int(r.space_gap[i]))
        vals = {
            "vehicle": f"{i}",
            "position": position,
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
