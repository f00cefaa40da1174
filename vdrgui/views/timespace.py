"""The time-space tab (:class:`TimeSpacePage`): a scrolling pyqtgraph image of the diagram, the
lattice strip, a legend.

Views only draw what they are given (rows of the uint8 diagram, positions, a trajectory); they
never compute physics. Time runs down and space to the right, as in the paper's figures.
"""

from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from engine import models, units
from engine.render.palette import EMPTY, lookup_table, speed_colors

from ..plots.axes import nice_ticks, settle_view
from ..plots.style import plain_axis
from ..widgets.clipping import text_problems


class ScrollingAxis(pg.AxisItem):
    """A vertical axis for a view that scrolls every frame: painted straight onto the view, labels
    on the major ticks only, without pyqtgraph's per-frame layout of a cached picture (which
    measures every label and costs a few ms a frame).

    Its width follows the widest label the range shows (it grows as the steps gain a digit, and
    shrinks after a reset), so labels are never cut and never run into the axis title."""

    LABEL_SPACING_PX = 60  # about one label per this many pixels
    TICK, GAP = 5, 3  # major tick length, and the space between a tick and its label
    MIN_WIDTH = 64

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._fm = QtGui.QFontMetricsF(self.font())

    def _spacing(self, bounds: QtCore.QRectF):
        """(lo, hi, major, minor, decimals) of the current range, or None if there is none."""
        r0, r1 = self.range
        if r1 == r0 or bounds.height() <= 0 or not np.isfinite(r0 + r1):
            return None
        lo, hi = min(r0, r1), max(r0, r1)
        major, minor = nice_ticks(hi - lo, bounds.height() / self.LABEL_SPACING_PX)
        decimals = max(0, -math.floor(math.log10(major)))  # whole steps as integers, never 1e+06
        return lo, hi, major, minor, decimals

    def _ticks(self, bounds: QtCore.QRectF):
        """(minor ticks as (y, is_major), labels as (y, text)) for the current range."""
        spacing = self._spacing(bounds)
        if spacing is None:
            return [], []
        lo, hi, major, minor, decimals = spacing
        r0, r1 = self.range  # value at the bottom, value at the top
        scale = -bounds.height() / (r1 - r0)
        ticks, labels = [], []
        for j in range(math.ceil(lo / minor), math.floor(hi / minor) + 1):
            value = j * minor
            y = bounds.bottom() + (value - r0) * scale
            is_major = abs(value / major - round(value / major)) < 1e-6
            ticks.append((y, is_major))
            if is_major:
                labels.append((y, f"{round(value / major) * major:.{decimals}f}"))
        return ticks, labels

    def _title_width(self) -> float:
        """Across the axis, the room its (rotated) title takes at the left edge."""
        if not self.label.isVisible():
            return 0.0
        return self.label.boundingRect().height() - 5  # pyqtgraph puts it 5 px left of the edge

    def label_rects(self) -> list[tuple[QtCore.QRectF, str]]:
        """The labels as painted: right-aligned at the tick, their own width (for the checks)."""
        bounds = self.mapRectFromParent(self.geometry())
        height = self._fm.height()
        right = bounds.right() - self.TICK - self.GAP
        out = []
        for y, text in self._ticks(bounds)[1]:
            if bounds.top() <= y - height / 2 and y + height / 2 <= bounds.bottom() + 1:
                w = self._fm.horizontalAdvance(text)
                out.append((QtCore.QRectF(right - w, y - height / 2, w, height), text))
        return out

    def setRange(self, mn, mx):
        super().setRange(mn, mx)
        self.fit_width()

    def fit_width(self):
        """As wide as the widest label of the range needs, beside the title: a few
        microseconds per frame; the layout changes only when the labels gain or lose a digit
        beyond what the minimum width holds (five digits)."""
        spacing = self._spacing(self.mapRectFromParent(self.geometry()))
        if spacing is None:
            return
        lo, hi, major, _minor, decimals = spacing
        # The widest labels are at the ends of the range (the most digits, a minus sign).
        ends = (math.ceil(lo / major) * major, math.floor(hi / major) * major)
        text = max(self._fm.horizontalAdvance(f"{v:.{decimals}f}") for v in ends)
        needed = max(self.MIN_WIDTH, math.ceil(text + self.TICK + self.GAP + self._title_width() + 4))
        width = self.width()
        if needed > width or needed < width - 16:
            self.setWidth(needed)

    def paint(self, p, opt, widget):
        bounds = self.mapRectFromParent(self.geometry())
        ticks, labels = self._ticks(bounds)
        if not ticks and not labels:
            return
        right = bounds.right()
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing, False)
        p.setPen(self.pen())
        p.drawLine(QtCore.QPointF(right, bounds.top()), QtCore.QPointF(right, bounds.bottom()))
        for y, is_major in ticks:
            length = self.TICK if is_major else 2
            p.drawLine(QtCore.QPointF(right - length, y), QtCore.QPointF(right, y))
        font = self.style["tickFont"]
        if font is not None:
            p.setFont(font)
        p.setPen(self.textPen())
        height = p.fontMetrics().height()
        flags = QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter
        for y, text in labels:
            if bounds.top() <= y - height / 2 and y + height / 2 <= bounds.bottom() + 1:
                rect = QtCore.QRectF(
                    bounds.left(), y - height / 2, bounds.width() - self.TICK - self.GAP, height
                )
                p.drawText(rect, int(flags.value), text)


class _Cover(QtWidgets.QGraphicsRectItem):
    """White over the whole view, taking the mouse: the plots before there is anything to show."""

    def __init__(self):
        super().__init__()
        self.setBrush(QtGui.QBrush(QtGui.QColor(255, 255, 255)))
        self.setPen(QtGui.QPen(QtCore.Qt.PenStyle.NoPen))
        self.setZValue(1e6)

    def mousePressEvent(self, event):
        event.accept()  # no pan, zoom or click on the plots under it

    def wheelEvent(self, event):
        event.accept()


class TimeSpaceView(pg.GraphicsLayoutWidget):
    """Time-space diagram (top) and the current lattice (bottom strip), sharing the space axis.

    Signals
    -------
    cell_clicked(step, cell)
        A click on the diagram or the strip, in lattice coordinates.
    boundary_clicked(boundary)
        A Ctrl+click there: the cell boundary nearest to it (b, between cells b - 1 and b).
    follow_changed(bool)
        Following the newest step was switched on or off (off when the user pans or zooms).
    painted()
        A repaint of the view has just finished.
    """

    cell_clicked = QtCore.Signal(int, int)
    boundary_clicked = QtCore.Signal(int)
    follow_changed = QtCore.Signal(bool)
    painted = QtCore.Signal()

    #: Shown until the first rows are drawn.
    WAITING = (
        "Starting the simulation engine…\n\nThe time-space diagram appears here as soon as it is "
        "ready. On the first launch the engine is compiled first, which takes a few seconds."
    )

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("timeSpaceView")
        self.setBackground("w")
        self.plot = self.addPlot(row=0, col=0, enableMenu=False, axisItems={"left": ScrollingAxis("left")})
        self.plot.invertY(True)
        # A fixed axis width, changed only when the labels gain a digit (see ScrollingAxis): a
        # width that followed every label would re-layout the whole plot in the middle of a frame.
        self.plot.getAxis("left").setWidth(ScrollingAxis.MIN_WIDTH)
        self.plot.setMenuEnabled(False)
        self.plot.showGrid(x=False, y=False)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.plot.addItem(self.image)
        # Not smoothed (antialias=False, as the marker below): the view is redrawn every frame.
        self.trajectory = pg.PlotDataItem(
            pen=pg.mkPen((0, 170, 255), width=2), connect="finite", antialias=False
        )
        self.plot.addItem(self.trajectory)
        self.strip_plot = self.addPlot(row=1, col=0, enableMenu=False)
        self.strip_plot.setMaximumHeight(70)
        self.strip_plot.setMouseEnabled(x=True, y=False)
        self.strip_plot.setMenuEnabled(False)
        self.strip_plot.setXLink(self.plot)
        # An empty left axis as wide as the diagram's: x-linked views align by their position on
        # screen, so a strip without one showed cells left of 0 (-50 ...).
        spacer = self.strip_plot.getAxis("left")
        spacer.setStyle(showValues=False, tickLength=0)
        spacer.setPen(None)
        main_axis = self.plot.getAxis("left")
        spacer.setWidth(main_axis.width())
        main_axis.geometryChanged.connect(lambda: spacer.setWidth(main_axis.width()))
        self.strip = pg.ImageItem(axisOrder="row-major")
        self.strip_plot.addItem(self.strip)
        # One triangle at (0, 0.5), moved to the selected vehicle's cell (cheaper per frame than
        # new data); hidden when nobody is selected.
        self.marker = pg.ScatterPlotItem(
            [0.0], [0.5], size=12, symbol="t", brush=pg.mkBrush(0, 170, 255), antialias=False
        )
        self.marker.setVisible(False)
        self.strip_plot.addItem(self.marker)
        self.ci.layout.setRowStretchFactor(0, 8)
        for plot in (self.plot, self.strip_plot):
            plot.hideButtons()  # no "A" (auto-range) button: Follow brings the newest steps back
        # Until the first rows arrive (the engine may still be compiling): a message, no axes.
        # The plots are laid out and painted as ever, under a cover that also keeps the mouse
        # off them (hidden plots would be laid out afresh when shown, in the middle of a frame).
        self.cover = _Cover()
        self.scene().addItem(self.cover)
        self.message = QtWidgets.QGraphicsTextItem()
        self.message.setDefaultTextColor(QtGui.QColor(60, 60, 60))
        self.message.document().setDefaultTextOption(QtGui.QTextOption(QtCore.Qt.AlignmentFlag.AlignCenter))
        self.message.setZValue(self.cover.zValue() + 1)
        self.scene().addItem(self.message)
        self.has_rows = False
        self.set_message(self.WAITING)
        self.visible_steps = 580
        self.real_units = False
        self.follow = True
        self.cells = 1
        self.factor = 1
        self.vmax = 5
        self.cell_m = units.CELL_LENGTH_M  # metres per cell of the model shown
        self._lut = lookup_table(5)
        self._setting_range = False
        self.detectors: list[int] = []  # cell boundaries marked (set_detectors)
        self._detector_lines: list[pg.InfiniteLine] = []
        self.plot.getViewBox().sigRangeChangedManually.connect(self._manual_range)
        self.scene().sigMouseClicked.connect(self._clicked)
        self._apply_labels()

    # -- configuration -----------------------------------------------------------------------
    def configure(self, cells: int, vmax: int, factor: int, cell_m: float = units.CELL_LENGTH_M):
        """A new lattice: ``cells`` of ``cell_m`` metres (the model's), speeds up to ``vmax``,
        ``factor`` cells a pixel."""
        self.cells, self.vmax, self.factor, self.cell_m = cells, vmax, factor, cell_m
        self._lut = lookup_table(vmax)
        self.trajectory.setData([], [])
        self.marker.setVisible(False)
        self.set_follow(True)

    def set_real_units(self, on: bool):
        self.real_units = bool(on)
        self._apply_labels()

    def bind(self, detectors) -> None:
        """Ctrl+click at a boundary places a detector through ``detectors`` (the
        DetectorController); its boundaries are drawn as dashed lines."""
        self.boundary_clicked.connect(detectors.place)
        detectors.detectors_changed.connect(self.set_detectors)

    def set_visible_steps(self, n: int):
        self.visible_steps = max(10, int(n))

    def set_follow(self, on: bool):
        if on != self.follow:
            self.follow = on
            self.follow_changed.emit(on)

    def _apply_labels(self):
        # Units in the label's text, not as pyqtgraph units: those get an SI prefix ("Time (Ms)")
        # that the directly painted labels, in plain seconds, do not follow.
        if self.real_units:
            self.plot.setLabel("bottom", "Space [km]")
            self.plot.setLabel("left", "Time [s]")
        else:
            self.plot.setLabel("bottom", "Space [cells]")
            self.plot.setLabel("left", "Time [steps]")
        # No SI prefixes, also on the hidden axes: they follow the scrolling view too, and would
        # re-lay out their labels' HTML every frame.
        for plot in (self.plot, self.strip_plot):
            for ax in ("bottom", "left", "top", "right"):
                plain_axis(plot.getAxis(ax))
        self.strip_plot.setLabel("bottom", "Current configuration")
        self._place_detector_lines()

    #: The detectors' lines: thin, dashed, in a colour no speed has.
    DETECTOR_PEN = (190, 0, 190)

    def set_detectors(self, boundaries) -> None:
        """Mark the point detectors: a thin vertical line at each cell boundary (on the diagram
        and the strip)."""
        self.detectors = [int(b) for b in boundaries]
        while len(self._detector_lines) < 2 * len(self.detectors):
            for plot in (self.plot, self.strip_plot):
                line = pg.InfiniteLine(
                    angle=90, movable=False, pen=pg.mkPen(self.DETECTOR_PEN, width=1, style=QtCore.Qt.PenStyle.DashLine)
                )
                line.setZValue(5)
                plot.addItem(line, ignoreBounds=True)
                self._detector_lines.append(line)
        self._place_detector_lines()

    def _place_detector_lines(self):
        if not hasattr(self, "_detector_lines"):
            return
        for i, line in enumerate(self._detector_lines):
            shown = i // 2 < len(self.detectors)
            line.setVisible(shown)
            if shown:
                line.setValue(self._sx(self.detectors[i // 2]))

    #: The road's marks: the slow zone's band, the stop line, and the light's red phases on it;
    #: an open road's on-ramp as a band of its own colour.
    ZONE_BRUSH = (255, 170, 0, 45)
    RAMP_BRUSH = (150, 0, 200, 40)
    LIGHT_PEN = (90, 90, 90)
    RED_PEN = (220, 0, 0)
    GREEN_PEN = (0, 160, 0)

    def _road_items(self):
        if not hasattr(self, "_zone_bands"):
            self._zone_bands = []
            for plot in (self.plot, self.plot, self.strip_plot, self.strip_plot):  # two: a zone may wrap
                band = pg.LinearRegionItem(movable=False, brush=pg.mkBrush(self.ZONE_BRUSH), pen=pg.mkPen(None))
                band.setZValue(1)  # over the diagram, translucent: it tints the zone's cells
                plot.addItem(band, ignoreBounds=True)
                self._zone_bands.append(band)
            self._stop_line = pg.InfiniteLine(angle=90, movable=False, pen=pg.mkPen(self.LIGHT_PEN, width=1))
            self._stop_line.setZValue(6)
            self.plot.addItem(self._stop_line, ignoreBounds=True)
            self._red = pg.PlotDataItem(pen=pg.mkPen(self.RED_PEN, width=3), connect="pairs", antialias=False)
            self._red.setZValue(7)
            self.plot.addItem(self._red, ignoreBounds=True)
            self._lamp = pg.ScatterPlotItem([0.0], [0.5], size=11, symbol="s", antialias=False)
            self._lamp.setZValue(7)
            self.strip_plot.addItem(self._lamp, ignoreBounds=True)
            self._ramp_bands = []
            for plot in (self.plot, self.strip_plot):
                band = pg.LinearRegionItem(movable=False, brush=pg.mkBrush(self.RAMP_BRUSH), pen=pg.mkPen(None))
                band.setZValue(1)
                plot.addItem(band, ignoreBounds=True)
                self._ramp_bands.append(band)
        return self._zone_bands

    def show_road(self, road, first_step: int, rows: int, time_now: int) -> None:
        """Mark the bottlenecks (engine.models.road) on the diagram whose rows are steps ``first_step`` ..
        ``first_step + rows - 1``: the slow zone as a band, the traffic light as its stop line,
        red where the light was red during the step, and a lamp on the strip in its colour now;
        an open road's on-ramp as a band."""
        if road is None or (road.light is None and road.zone is None and road.on_ramp is None):
            if hasattr(self, "_zone_bands"):
                for item in (*self._zone_bands, *self._ramp_bands, self._stop_line, self._red, self._lamp):
                    item.setVisible(False)
            return
        bands = self._road_items()
        ramp = road.on_ramp
        for band in self._ramp_bands:
            band.setVisible(ramp is not None)
            if ramp is not None:
                band.setRegion((self._sx(ramp.start), self._sx(ramp.end)))
        z = road.zone
        spans = []
        if z is not None:
            spans = [(z.start, z.end)] if z.end > z.start else [(z.start, self.cells), (0, z.end)]
        for i, band in enumerate(bands):
            span = spans[i % 2] if i % 2 < len(spans) else None
            band.setVisible(span is not None)
            if span is not None:
                band.setRegion((self._sx(span[0]), self._sx(span[1])))
        lt = road.light
        for item in (self._stop_line, self._red, self._lamp):
            item.setVisible(lt is not None)
        if lt is None:
            return
        x = self._sx(lt.position)
        self._stop_line.setValue(x)
        # row j (step first_step + j) spans y in [first_step + j, first_step + j + 1)
        steps = np.arange(first_step, first_step + rows)
        red = (steps - 1 + lt.offset) % (lt.red + lt.green) < lt.red  # TrafficLight.is_red, per row
        edges = np.flatnonzero(np.diff(np.concatenate([[0], red.astype(np.int8), [0]])))
        ys = (first_step + edges).astype(float)  # start, end, start, end ... of the red runs
        self._red.setData(np.full(ys.size, x), self._st(ys))
        now_red = lt.is_red(time_now + 1)  # the light for the next step
        self._lamp.setData([x], [0.5], brush=pg.mkBrush(self.RED_PEN if now_red else self.GREEN_PEN))

    def set_message(self, text: str | None):
        """Show ``text`` in place of the diagram (``None``: the diagram)."""
        self.message.setPlainText(text or "")
        self.message.setVisible(bool(text))
        self.cover.setVisible(bool(text))
        self._place_message()

    def _place_message(self):
        w, h = self.width(), self.height()
        self.cover.setRect(0, 0, w, h)
        self.message.setTextWidth(max(100.0, min(520.0, w - 40.0)))
        r = self.message.boundingRect()
        self.message.setPos(max(0.0, (w - r.width()) / 2), max(0.0, (h - r.height()) / 2))

    def resizeEvent(self, event):
        super().resizeEvent(event)
        if hasattr(self, "message"):  # not during the base class's set-up
            self._place_message()

    def _sx(self, cells):
        return units.cells_to_km(cells, self.cell_m) if self.real_units else cells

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
        if not self.has_rows:
            self.has_rows = True
            self.set_message(None)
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

    # -- checks ------------------------------------------------------------------------------
    def clipped_labels(self) -> list[dict]:
        """Text the diagram draws itself (axis titles, time and space labels, the message) that
        is cut or overlaps other text (vdrgui.report); axes with nothing on them count too."""
        out = text_problems(self, self.objectName())
        if self.cover.isVisible():  # only the message shows, the plots are under the cover
            message = self.message.toPlainText().strip()
            return [e for e in out if e["text"] == message and e["what"].startswith("cut")]
        if not self.has_rows:
            out.append(
                {
                    "objectName": self.objectName(),
                    "class": type(self).__name__,
                    "text": "",
                    "needed": 0,
                    "available": 0,
                    "what": "empty axes shown before there is a diagram",
                }
            )
        return out

    # -- interaction -------------------------------------------------------------------------
    def _manual_range(self, *_):
        if not self._setting_range:
            self.set_follow(False)

    def _clicked(self, event):
        if event.button() != QtCore.Qt.MouseButton.LeftButton or event.double() or not self.has_rows:
            return
        pos = event.scenePos()
        for plot, is_strip in ((self.plot, False), (self.strip_plot, True)):
            if plot.sceneBoundingRect().contains(pos):
                p = plot.getViewBox().mapSceneToView(pos)
                xs = units.cells_to_km(1, self.cell_m) if self.real_units else 1  # one cell, one step on the axes
                ts = units.steps_to_seconds(1) if self.real_units else 1
                cell = int(np.floor(p.x() / xs))
                if not 0 <= cell < self.cells:
                    return
                if event.modifiers() & QtCore.Qt.KeyboardModifier.ControlModifier:
                    self.boundary_clicked.emit(int(np.round(p.x() / xs)) % self.cells)
                    return
                step = -1 if is_strip else int(np.floor(p.y() / ts))
                self.cell_clicked.emit(step, cell)
                return


class SpeedLegend(QtWidgets.QWidget):
    """Swatches: empty, v = 0 (stopped), 1 .. vmax, the speed written in each swatch (compact
    enough for the narrowest window); for a coarse diagram, what a pixel shows on a second line."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("speedLegend")
        outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(4, 0, 4, 0)
        outer.setSpacing(0)
        self._row = QtWidgets.QWidget()
        self._layout = QtWidgets.QHBoxLayout(self._row)
        self._layout.setContentsMargins(0, 0, 0, 0)
        self._layout.setSpacing(4)
        outer.addWidget(self._row)
        self.note = QtWidgets.QLabel("")
        self.note.setObjectName("speedLegendNote")
        self.note.setWordWrap(True)
        outer.addWidget(self.note)
        self.set_vmax(5)

    @staticmethod
    def _swatch(rgb, text: str = "") -> QtWidgets.QLabel:
        width = 18
        pm = QtGui.QPixmap(width, 16)
        pm.fill(QtGui.QColor(*rgb))
        painter = QtGui.QPainter(pm)
        painter.setPen(QtGui.QColor(120, 120, 120))
        painter.drawRect(0, 0, width - 1, 15)
        if text:
            light = sum(rgb) > 400  # dark text on light colours, white on dark ones
            painter.setPen(QtGui.QColor(0, 0, 0) if light else QtGui.QColor(255, 255, 255))
            painter.drawText(QtCore.QRect(0, 0, width, 16), int(QtCore.Qt.AlignmentFlag.AlignCenter), text)
        painter.end()
        sw = QtWidgets.QLabel()
        sw.setPixmap(pm)
        return sw

    def set_vmax(self, vmax: int, factor: int = 1, model=None):
        """Swatches for speeds 0 .. ``vmax``; ``model`` (engine.models.Model, None: the
        VDR-TCA) named before them, and its cells and vehicles' length if they are not the
        VDR-TCA's."""
        while self._layout.count():
            item = self._layout.takeAt(0)
            if item.widget():
                item.widget().hide()  # gone now, not only once the event loop deletes it
                item.widget().deleteLater()
        colors = [tuple(int(c) for c in rgb) for rgb in speed_colors(vmax)]
        add = self._layout.addWidget
        model = model or models.get(models.DEFAULT_MODEL)
        add(QtWidgets.QLabel(f"{model.name} · speed [cells/step]:"))
        add(self._swatch(EMPTY))
        add(QtWidgets.QLabel("empty"))
        self._layout.addSpacing(6)
        add(self._swatch(colors[0], "0"))
        add(QtWidgets.QLabel("stopped"))
        self._layout.addSpacing(6)
        if vmax <= 9:  # each speed its own numbered swatch
            for v in range(1, vmax + 1):
                add(self._swatch(colors[v], str(v)))
        else:  # many speeds: one strip of their colours between its end values
            add(QtWidgets.QLabel("1"))
            step = max(2, 80 // vmax)
            pm = QtGui.QPixmap(step * vmax, 16)
            painter = QtGui.QPainter(pm)
            for v in range(1, vmax + 1):
                painter.fillRect((v - 1) * step, 0, step, 16, QtGui.QColor(*colors[v]))
            painter.end()
            strip = QtWidgets.QLabel()
            strip.setPixmap(pm)
            add(strip)
            add(QtWidgets.QLabel(str(vmax)))
        self._layout.addStretch(1)
        notes = []
        if model.length > 1 or model.cell_length_m != units.CELL_LENGTH_M:
            notes.append(
                f"Cells of {model.cell_length_m:g} m"
                + (f"; a vehicle is {model.length} cells ({model.length * model.cell_length_m:g} m)." if model.length > 1 else ".")
            )
        if factor > 1:
            notes.append(f"One pixel = {factor} cells: it shows their vehicles' mean speed.")
        self.note.setText(" ".join(notes))
        self.note.setVisible(bool(notes))


class TimeSpacePage(QtWidgets.QWidget):
    """The time-space tab: the diagram (:attr:`canvas`) over its speed legend (:attr:`legend`)."""

    def __init__(self):
        super().__init__(objectName="timeSpacePage")
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        self.canvas, self.legend = TimeSpaceView(), SpeedLegend()
        lay.addWidget(self.canvas, 1)
        lay.addWidget(self.legend)
