"""The ring road view: the live lattice drawn as a circle (an open road as a straight band),
vehicles coloured by speed.

The geometry and the frame are the engine's (engine.render.ring.RingRaster: cell 0 at the top, cells
clockwise, so vehicles drive clockwise; an open road's StraightRaster: cell 0 at the left, vehicles
driving to the right; the palette of the time-space canvas, engine.render.palette): a
redraw is one gather of the current configuration through the raster's pixel map. Overlays mark
the selected vehicle and the detectors' cell boundaries. Nothing here computes physics.
"""

from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from engine.measure.diagram import coarse_rows
from engine.render.ring import (
    BACKGROUND_RGB,
    Raster,
    StraightRaster,
    frame_palette,
    ring_factor,
    road_raster,
    straight_factor,
)

from ..widgets.fields import Dock

#: The selected vehicle's pointer, the colour of its trajectory in the diagram.
SELECTED_RGB = (0, 170, 255)
DETECTOR_RGB = (20, 20, 20)
ORIGIN_RGB = (110, 110, 110)
#: The bottlenecks' colours: the slow zone's arc, the traffic light on red and on green, an open
#: road's on-ramp (its mark beside the road, as the diagram's band).
ZONE_RGB = (255, 150, 0)
RAMP_RGB = (150, 0, 200)
RED_LIGHT_RGB, GREEN_LIGHT_RGB = (220, 0, 0), (0, 160, 0)

#: The raster's side in device pixels, at least and at most.
MIN_SIDE, MAX_SIDE = 96, 1400


class RingView(pg.GraphicsLayoutWidget):
    """The ring road, redrawn by :meth:`show_state` (vdrgui.window.frames does, while it is visible).

    Signals
    -------
    cell_clicked(cell)
        A click on (or just beside) the ring: the cell under it (Frames selects the vehicle).
    boundary_clicked(boundary)
        A Ctrl+click there, as on the diagram: the cell boundary nearest it (b: between cells
        b - 1 and b), where a detector goes (:meth:`set_detectors`).
    """

    cell_clicked = QtCore.Signal(int)
    boundary_clicked = QtCore.Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("ringView")
        self.setBackground(BACKGROUND_RGB)
        self.setMinimumSize(160, 160)
        self.view = self.addViewBox(lockAspect=True, enableMouse=False, invertY=True, enableMenu=False)
        self.view.setDefaultPadding(0)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.view.addItem(self.image)
        self.detector_marks = pg.PlotDataItem(
            pen=pg.mkPen(DETECTOR_RGB, width=2), connect="pairs", antialias=False
        )
        self.view.addItem(self.detector_marks)
        self.pointer = pg.PlotDataItem(pen=pg.mkPen(SELECTED_RGB, width=4), antialias=False)
        self.pointer_tip = pg.ScatterPlotItem(size=9, brush=pg.mkBrush(SELECTED_RGB), pen=None, antialias=False)
        for item in (self.pointer, self.pointer_tip):
            item.setVisible(False)
            self.view.addItem(item)
        # Where the ring starts: a tick across it at cell 0 and "0" inside (placed on a new raster).
        self.origin = pg.PlotDataItem(pen=pg.mkPen(ORIGIN_RGB, width=1), antialias=False)
        self.origin_label = pg.TextItem("0", color=ORIGIN_RGB, anchor=(0.5, 0.0))
        self.view.addItem(self.origin)
        self.view.addItem(self.origin_label)
        # An open road's end (the exit): a tick and its boundary's number, L.
        self.end = pg.PlotDataItem(pen=pg.mkPen(ORIGIN_RGB, width=1), antialias=False)
        self.end_label = pg.TextItem("", color=ORIGIN_RGB, anchor=(0.5, 0.0))
        for item in (self.end, self.end_label):
            item.setVisible(False)
            self.view.addItem(item)
        # The road's bottlenecks (show_road): the slow zone as an arc outside the ring, the
        # traffic light as a thick mark across it in its colour now.
        self.zone_arc = pg.PlotDataItem(pen=pg.mkPen(ZONE_RGB, width=5), antialias=False)
        self.ramp_mark = pg.PlotDataItem(pen=pg.mkPen(RAMP_RGB, width=5), antialias=False)
        self.light_mark = pg.PlotDataItem(antialias=False)
        for item in (self.zone_arc, self.ramp_mark, self.light_mark):
            item.setVisible(False)
            self.view.addItem(item)
        self.road = None
        self.cells, self.vmax, self.factor, self.length = 1, 5, 1, 1
        self.straight = False  # an open road: a straight band (engine.render.ring.StraightRaster)
        self.raster: Raster | None = None
        self.detectors: list[int] = []
        self.drawn = 0  # redraws so far
        self._lut = self._palette(5)
        self._last: tuple | None = None  # what show_state drew last, to redraw on a new raster
        self._rebuild_timer = QtCore.QTimer(self, singleShot=True, interval=120)
        self._rebuild_timer.timeout.connect(self._rebuild)
        self.scene().sigMouseClicked.connect(self._clicked)

    @staticmethod
    def _palette(vmax: int) -> np.ndarray:
        lut = np.full((256, 4), 255, np.uint8)
        lut[:, :3] = frame_palette(vmax)
        return lut

    # -- configuration -----------------------------------------------------------------------
    def configure(self, cells: int, vmax: int, factor: int = 1, length: int = 1, straight: bool = False) -> None:
        """A new lattice: ``cells`` cells, speeds up to ``vmax``, its rows ``factor`` cells an
        entry (the live buffer's display factor), vehicles of ``length`` cells; ``straight``: an
        open road, drawn as a straight band."""
        new = (cells, vmax, factor, length, bool(straight))
        if new == (self.cells, self.vmax, self.factor, self.length, self.straight):
            return
        self.cells, self.vmax, self.factor, self.length, self.straight = new
        self._lut = self._palette(vmax)
        self._last = None
        self.image.clear()
        self._rebuild()

    def _side(self) -> int:
        ratio = self.devicePixelRatioF()
        side = int(min(self.width(), self.height()) * ratio)
        side = max(MIN_SIDE, min(MAX_SIDE, side))
        return side - side % 2

    def _size(self) -> tuple[int, int]:
        """The raster's width and height in device pixels: a ring's square, an open road's band
        across the whole view."""
        if not self.straight:
            return self._side(), self._side()
        ratio = self.devicePixelRatioF()
        w, h = (max(MIN_SIDE, min(MAX_SIDE, int(d * ratio))) for d in (self.width(), self.height()))
        return w - w % 2, h - h % 2

    def _rebuild(self) -> None:
        """The raster for the view's size now (and the overlays drawn on it)."""
        width, height = self._size()
        # A slot of the road is a whole number of the buffer's entries (factor cells each).
        entries = -(-self.cells // self.factor)
        fits = straight_factor(entries, width) if self.straight else ring_factor(entries, width, height)
        factor = self.factor * fits
        r = self.raster
        shape = (self.cells, width, height, factor, self.straight)
        if r is None or (r.cells, r.width, r.height, r.factor, isinstance(r, StraightRaster)) != shape:
            self.raster = road_raster(self.cells, width, height, open_road=self.straight, factor=factor)
            self.view.setRange(xRange=(0, width), yRange=(0, height), padding=0)
            r = self.raster
            x0, y0, x1, y1 = r.boundary_segment(0, overhang=0.15)
            self.origin.setData([x0, x1], [y0, y1])
            self.origin_label.setPos(x0, y0)
            for item in (self.end, self.end_label):
                item.setVisible(self.straight)
            if self.straight:  # the exit's boundary, L
                x0, y0, x1, y1 = r.boundary_segment(self.cells, overhang=0.15)
                self.end.setData([x0, x1], [y0, y1])
                self.end_label.setText(f"{self.cells}")
                self.end_label.setPos(x0, y0)
        self._draw_detectors()
        self._draw_zone()
        if self._last is not None:
            self.show_state(*self._last)

    def resizeEvent(self, event):
        super().resizeEvent(event)
        r = getattr(self, "raster", None)  # (None during the base class's set-up)
        if r is not None:
            width, height = self._size()
            if abs(width - r.width) > 2 or abs(height - r.height) > 2:
                self._rebuild_timer.start()  # once the size has settled (a raster costs ~30 ms)

    # -- drawing -----------------------------------------------------------------------------
    def show_state(self, row: np.ndarray, positions=None, selected: int | None = None) -> None:
        """Draw the configuration ``row`` (uint8 codes, at the configured factor); ``positions``
        (the vehicles' rear cells, ring order) give the separators between vehicles and the
        ``selected`` vehicle's pointer."""
        self._last = (row, positions, selected)
        r = self.raster
        if r is None:
            return
        slots = row
        if r.factor > self.factor:  # the buffer's entries grouped further
            slots = coarse_rows(np.ascontiguousarray(row)[None, :], r.factor // self.factor)[0]
        fronts = None
        if positions is not None and r.factor == 1:
            fronts = (np.asarray(positions, np.int64) + self.length - 1) % self.cells
        codes = r.render(slots, fronts)
        self.image.setImage(codes, autoLevels=False, levels=(0, 255), lut=self._lut)
        self.image.setRect(QtCore.QRectF(0, 0, r.width, r.height))
        self._point_at(None if selected is None or positions is None or selected >= len(positions) else int(positions[selected]))
        self.drawn += 1

    def _point_at(self, rear: int | None) -> None:
        """The pointer beside the vehicle whose rear cell is ``rear`` (None: hidden)."""
        r = self.raster
        shown = rear is not None and r is not None
        self.pointer.setVisible(shown)
        self.pointer_tip.setVisible(shown)
        if not shown:
            return
        centre = rear + self.length / 2
        margin = r.margin
        x0, y0 = r.point(centre, r.outer + 2)
        x1, y1 = r.point(centre, r.outer + max(6.0, 0.7 * margin))
        self.pointer.setData([x0, x1], [y0, y1])
        self.pointer_tip.setData([x1], [y1])

    def show_road(self, road, time_now: int) -> None:
        """The bottlenecks (engine.models.road; None or an empty Road: none): the slow zone's arc and
        the traffic light, red or green for the next step."""
        if road != self.road:
            self.road = road
            self._draw_zone()
        lt = None if road is None else road.light
        r = self.raster
        self.light_mark.setVisible(lt is not None and r is not None)
        if lt is None or r is None:
            return
        x0, y0, x1, y1 = r.boundary_segment(lt.position, overhang=0.5)
        colour = RED_LIGHT_RGB if lt.is_red(time_now + 1) else GREEN_LIGHT_RGB
        self.light_mark.setData([x0, x1], [y0, y1], pen=pg.mkPen(colour, width=4))

    def _draw_zone(self) -> None:
        ramp = None if self.road is None else self.road.on_ramp
        r = self.raster
        self.ramp_mark.setVisible(ramp is not None and r is not None)
        if ramp is not None and r is not None:  # below the road (the slow zone's arc is above it)
            (x0, y0), (x1, y1) = r.point(ramp.start, r.inner - 5), r.point(ramp.end, r.inner - 5)
            self.ramp_mark.setData([x0, x1], [y0, y1])
        z = None if self.road is None else self.road.zone
        self.zone_arc.setVisible(z is not None and r is not None)
        if z is None or r is None:
            return
        span = z.length(self.cells)
        ts = z.start + np.linspace(0.0, span, max(8, int(span * 720 / max(self.cells, 1))))
        xs, ys = zip(*(r.point(t, r.outer + 5) for t in ts), strict=True)
        self.zone_arc.setData(list(xs), list(ys))

    def set_detectors(self, boundaries) -> None:
        """Marks across the ring at the cell boundaries ``boundaries`` (b: between cells b - 1
        and b), where detectors count; an empty list removes them."""
        self.detectors = sorted({int(b) % self.cells for b in boundaries})
        self._draw_detectors()

    def _draw_detectors(self) -> None:
        r = self.raster
        if r is None or not self.detectors:
            self.detector_marks.setData([], [])
            return
        xs, ys = [], []
        for b in self.detectors:
            x0, y0, x1, y1 = r.boundary_segment(b)
            xs += [x0, x1]
            ys += [y0, y1]
        self.detector_marks.setData(xs, ys)

    def detector_points(self) -> list[tuple[float, float, float, float]]:
        """The detectors' marks as drawn: (x0, y0, x1, y1) in the raster's pixels (for tests)."""
        x, y = self.detector_marks.getData()
        if x is None:
            return []
        return [(x[i], y[i], x[i + 1], y[i + 1]) for i in range(0, len(x), 2)]

    def widget_point(self, position: float, radius: float | None = None) -> QtCore.QPointF:
        """Where ``position`` cells round the ring is (``radius`` raster pixels from its centre),
        in the coordinates of this view's viewport (to click, to read a grab)."""
        return self.to_widget(*self.raster.point(position, radius))

    def to_widget(self, x: float, y: float) -> QtCore.QPointF:
        """The raster's point (x, y) in the viewport's coordinates."""
        return self.viewportTransform().map(self.view.mapViewToScene(QtCore.QPointF(x, y)))

    # -- interaction -------------------------------------------------------------------------
    def _clicked(self, event):
        if event.button() != QtCore.Qt.MouseButton.LeftButton or event.double() or self.raster is None:
            return
        p = self.view.mapSceneToView(event.scenePos())
        r = self.raster
        slack = 0.5 * (r.outer - r.inner)
        cell = r.cell_at(p.x(), p.y(), slack)
        if cell is None:
            return
        if event.modifiers() & QtCore.Qt.KeyboardModifier.ControlModifier:
            self.boundary_clicked.emit(r.boundary_at(p.x(), p.y(), slack))
        else:
            self.cell_clicked.emit(cell)

    @property
    def click_tolerance(self) -> int:
        """Cells either side of a click where a vehicle counts as clicked: about 3 pixels."""
        r = self.raster
        if r is None:
            return 0
        return max(0, math.ceil(3 / max(r.cell_px / self.devicePixelRatioF(), 1e-9)))


class RingDock(Dock):
    """The ring road view in a dock, with a line on how to read it (an open road's, as a
    straight band, after a reset onto one: :meth:`set_open`)."""

    RING_NOTE = (
        "Cell 0 at the top; vehicles drive clockwise, coloured by speed as in the diagram. "
        "Click a vehicle to follow it; Ctrl+click to place a detector."
    )
    OPEN_NOTE = (
        "Open road: vehicles enter at cell 0 (left, at rate \u03b1) and leave past the last cell (right, "
        "\u03b2), coloured by speed as in the diagram. Click a vehicle to follow it; Ctrl+click to place a detector."
    )

    def __init__(self, parent=None):
        super().__init__(parent)
        body = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(body)
        lay.setContentsMargins(2, 2, 2, 2)
        self.view = RingView()
        lay.addWidget(self.view, 1)
        self.note = QtWidgets.QLabel(self.RING_NOTE)
        self.note.setObjectName("ringNote")
        self.note.setWordWrap(True)
        lay.addWidget(self.note)
        self.setWidget(body)

    def bind(self, frames, detectors) -> None:
        """Drawn by ``frames`` (the window's Frames) only while shown: brought to the front, at
        once, also while paused (its visibility changes either way); Ctrl+click places a detector
        through ``detectors`` (the DetectorController), whose boundaries it marks."""
        self.visibilityChanged.connect(frames.redraw_soon)
        live = frames.controller
        live.reset_done.connect(lambda _params: self.set_open(live.buffer.road.open))
        self.view.boundary_clicked.connect(detectors.place)
        detectors.detectors_changed.connect(self.view.set_detectors)

    def set_open(self, on: bool) -> None:
        """The note and the title of a ring ("Ring road") or of an open road ("Open road")."""
        self.note.setText(self.OPEN_NOTE if on else self.RING_NOTE)
        self.setWindowTitle("Open road" if on else "Ring road")
