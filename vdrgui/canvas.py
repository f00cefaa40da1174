"""The time-space canvas: a scrolling pyqtgraph image of the diagram, the lattice strip, a legend.

Views only draw what they are given (rows of the uint8 diagram, positions, a trajectory); they
never compute physics. Time runs down and space to the right, as in the paper's figures.
"""

from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from engine import units

from .colors import EMPTY, lookup_table, speed_colors

pg.setConfigOptions(imageAxisOrder="row-major", antialias=False)


def settle_view(vb: pg.ViewBox) -> None:
    """Apply a view box's pending auto-range and transform now, not when it is painted: done
    during the paint, they schedule a second full repaint of the view right after it."""
    vb.prepareForPaint()


def nice_ticks(span: float, count: float) -> tuple[float, float]:
    """Major and minor tick spacing for about ``count`` labels over ``span``: the major step is
    the 1, 2 or 5 x 10^n closest above span / count, split in 5 (1, 5) or 4 (2) minor steps."""
    raw = span / max(count, 1.0)
    if not np.isfinite(raw) or raw <= 0:
        return 1.0, 1.0
    base = 10.0 ** np.floor(np.log10(raw))
    for mantissa, parts in ((1, 5), (2, 4), (5, 5), (10, 5)):
        if mantissa * base >= raw:
            return mantissa * base, mantissa * base / parts
    raise AssertionError("unreachable")


class ScrollingAxis(pg.AxisItem):
    """A vertical axis for a view that scrolls every frame: painted straight onto the view, labels
    on the major ticks only, without pyqtgraph's per-frame layout of a cached picture (which
    measures every label and costs a few ms a frame)."""

    LABEL_SPACING_PX = 60  # about one label per this many pixels

    def paint(self, p, opt, widget):
        bounds = self.mapRectFromParent(self.geometry())
        r0, r1 = self.range  # value at the bottom, value at the top
        h = bounds.height()
        if r1 == r0 or h <= 0 or not np.isfinite(r0 + r1):
            return
        scale = -h / (r1 - r0)
        lo, hi = min(r0, r1), max(r0, r1)
        major, minor = nice_ticks(hi - lo, h / self.LABEL_SPACING_PX)
        decimals = max(0, -math.floor(math.log10(major)))  # whole steps as integers, never 1e+06
        right = bounds.right()
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing, False)
        p.setPen(self.pen())
        p.drawLine(QtCore.QPointF(right, bounds.top()), QtCore.QPointF(right, bounds.bottom()))
        labels = []
        for j in range(math.ceil(lo / minor), math.floor(hi / minor) + 1):
            value = j * minor
            y = bounds.bottom() + (value - r0) * scale
            is_major = abs(value / major - round(value / major)) < 1e-6
            length = 5 if is_major else 2
            p.drawLine(QtCore.QPointF(right - length, y), QtCore.QPointF(right, y))
            if is_major:
                labels.append((y, f"{round(value / major) * major:.{decimals}f}"))
        font = self.style["tickFont"]
        if font is not None:
            p.setFont(font)
        p.setPen(self.textPen())
        height = p.fontMetrics().height()
        flags = QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter
        for y, text in labels:
            if bounds.top() <= y - height / 2 and y + height / 2 <= bounds.bottom() + 1:
                rect = QtCore.QRectF(bounds.left(), y - height / 2, bounds.width() - 8, height)
                p.drawText(rect, int(flags.value), text)


class TimeSpaceView(pg.GraphicsLayoutWidget):
    """Time-space diagram (top) and the current lattice (bottom strip), sharing the space axis.

    Signals
    -------
    cell_clicked(step, cell)
        A click on the diagram or the strip, in lattice coordinates.
    follow_changed(bool)
        Following the newest step was switched on or off (off when the user pans or zooms).
    painted()
        A repaint of the view has just finished.
    """

    cell_clicked = QtCore.Signal(int, int)
    follow_changed = QtCore.Signal(bool)
    painted = QtCore.Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("timeSpaceView")
        self.setBackground("w")
        self.plot = self.addPlot(row=0, col=0, enableMenu=False, axisItems={"left": ScrollingAxis("left")})
        self.plot.invertY(True)
        # A fixed axis width: the time labels grow (999 -> 1000) as the diagram scrolls, and a
        # wider label would re-layout the whole plot in the middle of a frame.
        self.plot.getAxis("left").setWidth(64)
        self.plot.setMenuEnabled(False)
        self.plot.showGrid(x=False, y=False)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.plot.addItem(self.image)
        self.trajectory = pg.PlotDataItem(pen=pg.mkPen((0, 170, 255), width=2), connect="finite")
        self.plot.addItem(self.trajectory)
        self.strip_plot = self.addPlot(row=1, col=0, enableMenu=False)
        self.strip_plot.setMaximumHeight(70)
        self.strip_plot.setMouseEnabled(x=True, y=False)
        self.strip_plot.hideAxis("left")
        self.strip_plot.setMenuEnabled(False)
        self.strip_plot.setXLink(self.plot)
        self.strip = pg.ImageItem(axisOrder="row-major")
        self.strip_plot.addItem(self.strip)
        # One triangle at (0, 0.5), moved to the selected vehicle's cell (cheaper per frame than
        # new data); hidden when nobody is selected.
        self.marker = pg.ScatterPlotItem([0.0], [0.5], size=12, symbol="t", brush=pg.mkBrush(0, 170, 255))
        self.marker.setVisible(False)
        self.strip_plot.addItem(self.marker)
        self.ci.layout.setRowStretchFactor(0, 8)
        self.visible_steps = 580
        self.real_units = False
        self.follow = True
        self.cells = 1
        self.factor = 1
        self.vmax = 5
        self._lut = lookup_table(5)
        self._setting_range = False
        self.plot.getViewBox().sigRangeChangedManually.connect(self._manual_range)
        self.scene().sigMouseClicked.connect(self._clicked)
        self._apply_labels()

    # -- configuration -----------------------------------------------------------------------
    def configure(self, cells: int, vmax: int, factor: int):
        self.cells, self.vmax, self.factor = cells, vmax, factor
        self._lut = lookup_table(vmax)
        self.trajectory.setData([], [])
        self.marker.setVisible(False)
        self.set_follow(True)

    def set_real_units(self, on: bool):
        self.real_units = bool(on)
        self._apply_labels()

    def set_visible_steps(self, n: int):
        self.visible_steps = max(10, int(n))

    def set_follow(self, on: bool):
        if on != self.follow:
            self.follow = on
            self.follow_changed.emit(on)

    def _apply_labels(self):
        if self.real_units:
            self.plot.setLabel("bottom", "Space", units="km")
            self.plot.setLabel("left", "Time", units="s")
        else:
            self.plot.setLabel("bottom", "Space [cells]")
            self.plot.setLabel("left", "Time [steps]")
        # No SI prefixes, also on the hidden axes: they follow the scrolling view too, and would
        # re-lay out their labels' HTML every frame.
        for plot in (self.plot, self.strip_plot):
            for ax in ("bottom", "left", "top", "right"):
                plot.getAxis(ax).enableAutoSIPrefix(False)
        self.strip_plot.setLabel("bottom", "Current configuration")

    def _sx(self, cells):
        return units.cells_to_km(cells) if self.real_units else cells

    def _st(self, steps):
        return units.steps_to_seconds(steps) if self.real_units else steps

    # -- drawing -----------------------------------------------------------------------------
    def visible_range(self, time_now: int, first_valid: int) -> tuple[int, int]:
        """Steps to draw: the newest ``visible_steps`` when following, else the view's range."""
        if self.follow:
            return max(first_valid, time_now - self.visible_steps + 1), time_now
        (_, _), (y0, y1) = self.plot.getViewBox().viewRange()
        scale = units.steps_to_seconds(1) if self.real_units else 1
        lo, hi = int(np.floor(y0 / scale)) - 5, int(np.ceil(y1 / scale)) + 5
        return max(first_valid, lo), min(time_now, hi)

    def show_rows(self, rows: np.ndarray, first_step: int, time_now: int):
        """Draw ``rows`` (uint8[n, W], codes) whose first row is step ``first_step``."""
        if rows.shape[0] == 0:
            self.image.clear()
            return
        self.image.setImage(rows, autoLevels=False, levels=(0, 255), lut=self._lut)
        width = rows.shape[1] * self.factor
        self.image.setRect(QtCore.QRectF(0, self._st(first_step), self._sx(width), self._st(rows.shape[0])))
        if self.follow:
            lo = max(time_now - self.visible_steps + 1, first_step - 0)
            self._setting_range = True
            vb = self.plot.getViewBox()
            vb.setRange(
                xRange=(0, self._sx(self.cells)),
                yRange=(self._st(lo), self._st(lo + self.visible_steps)),
                padding=0,
            )
            settle_view(vb)
            self._setting_range = False

    def show_configuration(self, row: np.ndarray):
        """The current lattice as a one-row image under the diagram."""
        self.strip.setImage(row[None, :], autoLevels=False, levels=(0, 255), lut=self._lut)
        self.strip.setRect(QtCore.QRectF(0, 0, self._sx(row.size * self.factor), 1))
        self.strip_plot.setYRange(0, 1, padding=0)
        settle_view(self.strip_plot.getViewBox())

    def show_trajectory(self, steps: np.ndarray, cells: np.ndarray, current_cell: int | None):
        """Highlight one vehicle: its cells over steps (-1 = unknown), and its current cell."""
        ok = cells >= 0
        x = self._sx(cells.astype(float) + 0.5)
        y = self._st(steps.astype(float) + 0.5)
        x[~ok] = np.nan
        wrap = np.zeros(len(cells), bool)
        wrap[1:] = np.diff(cells) < 0  # crossing the periodic boundary: break the line
        x[wrap] = np.nan
        self.trajectory.setData(x, y)
        if current_cell is None:
            self.marker.setVisible(False)
        else:
            self.marker.setPos(self._sx(current_cell + 0.5), 0)
            self.marker.setVisible(True)

    def clear_trajectory(self):
        self.trajectory.setData([], [])
        self.marker.setVisible(False)

    def paintEvent(self, event):
        super().paintEvent(event)
        self.painted.emit()

    # -- interaction -------------------------------------------------------------------------
    def _manual_range(self, *_):
        if not self._setting_range:
            self.set_follow(False)

    def _clicked(self, event):
        if event.button() != QtCore.Qt.MouseButton.LeftButton or event.double():
            return
        pos = event.scenePos()
        for plot, is_strip in ((self.plot, False), (self.strip_plot, True)):
            if plot.sceneBoundingRect().contains(pos):
                p = plot.getViewBox().mapSceneToView(pos)
                xs = units.CELL_LENGTH_M / 1000 if self.real_units else 1
                ts = units.TIME_STEP_S if self.real_units else 1
                cell = int(np.floor(p.x() / xs))
                if not 0 <= cell < self.cells:
                    return
                step = -1 if is_strip else int(np.floor(p.y() / ts))
                self.cell_clicked.emit(step, cell)
                return


class SpeedLegend(QtWidgets.QWidget):
    """Swatches: empty, v = 0 (stopped), 1 .. vmax."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("speedLegend")
        self._layout = QtWidgets.QHBoxLayout(self)
        self._layout.setContentsMargins(4, 0, 4, 0)
        self._layout.setSpacing(6)
        self.set_vmax(5)

    def set_vmax(self, vmax: int, factor: int = 1):
        while self._layout.count():
            item = self._layout.takeAt(0)
            if item.widget():
                item.widget().deleteLater()
        entries = [("empty", EMPTY)] + [
            ("v = 0 (stopped)" if v == 0 else f"{v}", tuple(int(c) for c in rgb))
            for v, rgb in enumerate(speed_colors(vmax))
        ]
        self._layout.addWidget(QtWidgets.QLabel("Speed [cells/step]:"))
        for text, rgb in entries:
            sw = QtWidgets.QLabel()
            pm = QtGui.QPixmap(14, 14)
            pm.fill(QtGui.QColor(*rgb))
            painter = QtGui.QPainter(pm)
            painter.setPen(QtGui.QColor(120, 120, 120))
            painter.drawRect(0, 0, 13, 13)
            painter.end()
            sw.setPixmap(pm)
            self._layout.addWidget(sw)
            self._layout.addWidget(QtWidgets.QLabel(text))
        if factor > 1:
            self._layout.addWidget(
                QtWidgets.QLabel(f"  (one pixel = {factor} cells: their vehicles' mean speed)")
            )
        self._layout.addStretch(1)
