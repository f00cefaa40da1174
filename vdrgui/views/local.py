"""The live run's local measurements drawn: Edie's k(t, x), q(t, x), v(t, x) maps over the
tiles, and the local (k, q), (k, v), (q, v) points of the detectors' windows (or of the tiles)
over the global fundamental diagram, coloured by time.

Views draw what they are given: the readings of :class:`vdrgui.workers.detectors.DetectorReadings`
(the engine's numbers), the bounds of ``engine.measure.analysis``, the units of ``engine.units``.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from engine import models, units
from engine.measure import analysis
from engine.measure.detectors import density_from_occupancy

from ..plots.axes import _style
from ..plots.style import scatter_item
from ..widgets.clipping import text_problems
from ..widgets.notes import empty_or_content

#: Where the local points' density comes from: (key, label, tip).
SOURCES = (
    ("density", "detectors: k = q / v̄s", "each detector's window: k from its flow and space-mean speed"),
    ("occupancy", "detectors: k = occupancy / length", "each detector's window: k from the time its cell was covered"),
    ("tiles", "tiles (Edie)", "each tile of the maps: Edie's k, q and v"),
)

#: Colours of time, oldest first (viridis: dark purple to yellow), one scatter item each.
TIME_COLOURS = 8


def _time_brushes():
    cmap = pg.colormap.get("viridis")
    return [cmap.map(x, mode="qcolor") for x in np.linspace(0.0, 0.92, TIME_COLOURS)]


class Dots(pg.GraphicsObject):
    """Many points, each a round dot of one of a few colours, rasterised with numpy into one
    image per paint: a ScatterPlotItem takes about 3 µs a point to take new data (a quarter of a
    second for the 56,000 points of 4000 windows of 14 detectors) and QPainter's wide points 2 µs
    a point to paint; this takes a few ms whatever the count."""

    #: The dot's pixels around its centre (a disc of radius 2).
    OFFSETS = [(dx, dy) for dx in range(-2, 3) for dy in range(-2, 3) if dx * dx + dy * dy <= 5]

    def __init__(self, colours):
        super().__init__()
        # ARGB32 pixels (0xAARRGGBB), as QImage.Format_ARGB32 holds them.
        self._lut = np.array([QtGui.QColor(c).rgba() for c in colours], np.uint32)
        self._x = self._y = np.zeros(0)
        self._c = np.zeros(0, np.intp)
        self._rect = QtCore.QRectF()

    def setData(self, x, y, colour=None):
        """Points (x, y) of colours ``colour`` (indices into the colours; None: the first)."""
        x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
        self.prepareGeometryChange()
        self._x, self._y = x, y
        self._c = np.zeros(len(x), np.intp) if colour is None else np.asarray(colour, np.intp)
        self._rect = QtCore.QRectF(x.min(), y.min(), np.ptp(x), np.ptp(y)) if len(x) else QtCore.QRectF()
        self.informViewBoundsChanged()
        self.update()

    def getData(self):
        return self._x, self._y

    def dataBounds(self, ax, frac=1.0, orthoRange=None):
        v = self._x if ax == 0 else self._y
        return (float(v.min()), float(v.max())) if v.size else (None, None)

    def pixelPadding(self):
        return 3

    def boundingRect(self):
        return self._rect

    def paint(self, p, *_args):
        if not self._x.size:
            return
        vb = self.getViewBox()
        if vb is None:
            return
        t = p.transform()  # item -> device pixels (no rotation here)
        clip = t.mapRect(self.mapRectFromView(vb.viewRect())).toAlignedRect()
        w, h = clip.width(), clip.height()
        if w <= 0 or h <= 0:
            return
        px = np.rint(t.m11() * self._x + t.m21() * self._y + t.dx() - clip.left()).astype(np.intp)
        py = np.rint(t.m12() * self._x + t.m22() * self._y + t.dy() - clip.top()).astype(np.intp)
        seen = (px >= -2) & (px < w + 2) & (py >= -2) & (py < h + 2)
        px, py, colours = px[seen], py[seen], self._lut[self._c[seen]]
        img = np.zeros(h * w, np.uint32)
        for dx, dy in self.OFFSETS:
            xx, yy = px + dx, py + dy
            ok = (xx >= 0) & (xx < w) & (yy >= 0) & (yy < h)
            img[(yy * w + xx)[ok]] = colours[ok]
        image = QtGui.QImage(img.data, w, h, 4 * w, QtGui.QImage.Format.Format_ARGB32)
        p.save()
        p.resetTransform()
        p.drawImage(clip.topLeft(), image)
        p.restore()


class LocalView(QtWidgets.QWidget):
    """The tab of local measurements. ``export_requested()``: the user asks to export them."""

    export_requested = QtCore.Signal()

    EMPTY = (
        "No local measurements yet.\n\nPut point detectors in the Detectors dock (or Ctrl+click the "
        "time-space diagram at a cell boundary), and give tiles L×T there for the k, q, v maps: "
        "their readings appear here while the model runs."
    )
    MAPS = (("density", "k(t, x)"), ("flow", "q(t, x)"), ("speed", "v(t, x)"))  # (tiles' key, title)

    #: The latest windows whose points are drawn (of every detector): enough to see the
    #: branches, few enough to draw in a few ms.
    POINT_WINDOWS = 1000

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("localView")
        lay, self.empty, self.content, inner = empty_or_content(self, self.EMPTY, "localEmpty", "localContent")
        bar = QtWidgets.QHBoxLayout()
        bar.addWidget(QtWidgets.QLabel("Points from:"))
        self.source = QtWidgets.QComboBox(objectName="localSource")
        for key, label, tip in SOURCES:
            self.source.addItem(label, key)
            self.source.setItemData(self.source.count() - 1, tip, QtCore.Qt.ItemDataRole.ToolTipRole)
        self.source.setToolTip("where the local (k, q, v) points come from")
        self.source.currentIndexChanged.connect(lambda _i: self.redraw())
        bar.addWidget(self.source)
        bar.addStretch(1)
        export = QtWidgets.QPushButton("CSV…", objectName="export_local_csv")
        export.setToolTip("Export the detectors' readings, the tiles and the records (CSV + JSON)")
        export.clicked.connect(self.export_requested)
        bar.addWidget(export)
        inner.addLayout(bar)
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setObjectName("localGraphics")
        self.graphics.setBackground("w")
        inner.addWidget(self.graphics, 1)
        self.note = QtWidgets.QLabel("", objectName="localNote")
        self.note.setWordWrap(True)
        inner.addWidget(self.note)
        self.real_units = False
        self.params = None
        self.spec = None
        self._data = (None, None, None)  # points, tiles, global (k, q, v)
        self._sweep = None  # the global FD: a fundamental sweep's result, or None
        self.maps = None  # the six plots are built with the first readings (_build)
        self._wide = True  # maps in the top row, points under them; narrow: maps left, points right

    # -- construction ------------------------------------------------------------------------
    def _build(self):
        """The six plots, made when the first readings come (a third of the window's start-up
        otherwise, for a tab most runs never fill)."""
        ci = self.graphics.ci
        self.maps, self.images, self.bars = [], [], []
        cmap = pg.colormap.get("viridis")
        for col, (key, _title) in enumerate(self.MAPS):
            plot = ci.addPlot(row=0, col=col)
            plot.setObjectName(f"localMap_{key}")
            plot.invertY(True)  # time runs down, as in the diagram
            plot.setMenuEnabled(False)
            plot.hideButtons()
            image = pg.ImageItem(axisOrder="row-major")
            plot.addItem(image)
            bar = pg.ColorBarItem(values=(0, 1), colorMap=cmap, interactive=False, width=12)
            bar.setImageItem(image, insert_in=plot)
            self.maps.append(plot)
            self.images.append(image)
            self.bars.append(bar)
        self.scatters, self._points_items, self._global_items, self._sweep_items = [], [], [], []
        brushes = _time_brushes()
        for col, name in enumerate(("kq", "kv", "qv")):
            plot = ci.addPlot(row=1, col=col)
            plot.setObjectName(f"localScatter_{name}")
            plot.setMenuEnabled(False)
            plot.hideButtons()
            items = Dots(brushes)
            plot.addItem(items)
            sweep = pg.PlotDataItem(pen=pg.mkPen((150, 150, 150), width=2), antialias=True)
            plot.addItem(sweep)
            here = scatter_item(symbol="star", size=16, brush=(255, 255, 255), pen=pg.mkPen("k", width=1.5))
            here.setZValue(10)
            plot.addItem(here)
            self.scatters.append(plot)
            self._points_items.append(items)
            self._sweep_items.append(sweep)
            self._global_items.append(here)
        if not self._wide:
            self._arrange()
        self._labels()

    #: Below this width the maps go in a column at the left and the points in one at the right.
    WIDE_PX = 860

    def resizeEvent(self, event):
        super().resizeEvent(event)
        wide = event.size().width() >= self.WIDE_PX
        if wide != self._wide:
            self._wide = wide
            if self.maps is not None:
                self._arrange()

    def _arrange(self):
        ci = self.graphics.ci
        plots = self.maps + self.scatters
        for plot in plots:
            ci.removeItem(plot)
        for i, plot in enumerate(plots):
            row, col = (i // 3, i % 3) if self._wide else (i % 3, i // 3)
            ci.addItem(plot, row=row, col=col)

    def _units(self):
        cell_m = models.of(self.params).cell_length_m if self.params is not None else units.CELL_LENGTH_M
        if not self.real_units:
            same = lambda x: np.asarray(x, np.float64)  # noqa: E731
            return same, same, same, ("veh/cell", "veh/step", "cells/step")
        return (
            lambda k: units.density_per_km(np.asarray(k, np.float64), cell_m),
            lambda q: units.flow_vph(np.asarray(q, np.float64)),
            lambda v: units.speed_kmh(np.asarray(v, np.float64), cell_m),
            ("veh/km", "veh/h", "km/h"),
        )

    def _labels(self):
        if self.maps is None:
            return
        _k, _q, _v, (ku, qu, vu) = self._units()
        space, time = ("Space [km]", "Time [s]") if self.real_units else ("Space [cells]", "Time [steps]")
        for plot, (_key, title), unit in zip(self.maps, self.MAPS, (ku, qu, vu), strict=True):
            _style(plot, space, time)
            plot.setTitle(f"{title} [{unit}]", size="9pt", color="#202020")
        for plot, (x, y) in zip(
            self.scatters,
            ((f"k [{ku}]", f"q [{qu}]"), (f"k [{ku}]", f"v [{vu}]"), (f"q [{qu}]", f"v [{vu}]")),
            strict=True,
        ):
            _style(plot, x, y)

    # -- input -------------------------------------------------------------------------------
    def set_real_units(self, on: bool):
        self.real_units = bool(on)
        self._labels()
        self.redraw()

    def set_sweep(self, result):
        """The global fundamental diagram to draw the local points over: a fundamental sweep's
        result (its first curve), or None."""
        self._sweep = result
        self.redraw()

    def show_readings(self, spec, params, points, tiles, global_point=None):
        """Draw the readings of ``spec`` (an engine.measure.detectors.DetectorSpec, None: none) on the
        ring of ``params``: ``points`` (DetectorReadings.points(): complete windows) and
        ``tiles`` (DetectorReadings.tiles()); ``global_point``: the whole ring's (k, q, v) now,
        or None."""
        relabel = params is not None and (self.params is None or models.of(params) is not models.of(self.params))
        self.spec = spec
        self.params = params if params is not None else self.params
        if relabel:
            self._labels()
        self._data = (points, tiles, global_point)
        self.redraw()

    @property
    def source_key(self) -> str:
        return self.source.currentData()

    # -- drawing -----------------------------------------------------------------------------
    def redraw(self):
        points, tiles, here = self._data
        has = points is not None or tiles is not None
        self.empty.setVisible(not has)
        self.content.setVisible(has)
        if not has or self.params is None or self.spec is None:
            return
        if self.maps is None:
            self._build()
        self._draw_maps(tiles)
        self._draw_points(points, tiles, here)

    def _bounds(self):
        p = self.params
        m = models.of(p)
        return 1.0 / p.length, analysis.flow_bound(p.vmax, p.length, m.sequential), analysis.speed_bound(p.vmax)

    def _draw_maps(self, tiles):
        fk, fq, fv, _ = self._units()
        sx = (lambda c: units.cells_to_km(c, models.of(self.params).cell_length_m)) if self.real_units else float
        st = units.steps_to_seconds if self.real_units else float
        for plot, image, bar, (key, title), f, top in zip(
            self.maps, self.images, self.bars, self.MAPS, (fk, fq, fv), self._bounds(), strict=True
        ):
            if tiles is None or tiles[key].shape[0] == 0:
                image.clear()
                plot.setTitle(f"{title}: give tiles L×T in the Detectors dock", size="9pt", color="#707070")
                continue
            values = f(tiles[key])
            image.setImage(values, autoLevels=False)
            bar.setLevels((0.0, float(f(top))))
            t0 = int(tiles["window_start"][0, 0])
            rows, cols = values.shape
            width, period = self.spec.tiles
            image.setRect(QtCore.QRectF(0, st(t0), sx(width * cols), st(period * rows)))
            plot.setXRange(0, sx(self.params.cells), padding=0)
        self._labels_of_maps(tiles)

    def _labels_of_maps(self, tiles):
        if tiles is None:
            return
        _k, _q, _v, (ku, qu, vu) = self._units()
        for plot, (key, title), unit in zip(self.maps, self.MAPS, (ku, qu, vu), strict=True):
            if tiles[key].shape[0]:
                plot.setTitle(f"{title} [{unit}]", size="9pt", color="#202020")

    def local_points(self, points, tiles):
        """(k, q, v, time) of the points shown, in lattice units, from the source chosen; None
        when that source has nothing."""
        key = self.source_key
        if key == "tiles":
            if tiles is None or tiles["density"].shape[0] == 0:
                return None
            full = tiles["window_steps"][:, 0] == self.spec.tiles[1]  # not the row still filling
            t = tiles["window_start"][full].ravel()
            return (
                tiles["density"][full].ravel(),
                tiles["flow"][full].ravel(),
                tiles["speed"][full].ravel(),
                t,
            )
        if points is None or points["count"].size == 0:
            return None
        k = points["density"] if key == "density" else density_from_occupancy(points["occupancy"], self.params.length)
        return k, points["flow"], points["space_mean_speed"], points["window_start"]

    def _draw_points(self, points, tiles, here):
        fk, fq, fv, _ = self._units()
        got = self.local_points(points, tiles)
        n = 0
        if got is None:
            for item in self._points_items:
                item.setData([], [])
        else:
            k, q, v, t = (np.asarray(a, np.float64) for a in got)
            k, q, v = fk(k), fq(q), fv(v)
            lo, hi = (float(t.min()), float(t.max())) if t.size else (0.0, 0.0)
            group = np.minimum(((t - lo) / max(hi - lo, 1) * TIME_COLOURS).astype(int), TIME_COLOURS - 1)
            for item, (x, y) in zip(self._points_items, ((k, q), (k, v), (q, v)), strict=True):
                sel = np.isfinite(x) & np.isfinite(y)
                item.setData(x[sel], y[sel], group[sel])
            n = int((np.isfinite(k) & np.isfinite(q)).sum())
        self._draw_global(here)
        text = [f"{n:,} points" + (f", t = {lo:,.0f} … {hi:,.0f}: dark purple (old) to yellow (new)" if n else "")]
        if self._sweep_drawn:
            text.append("grey: the fundamental diagram of the sweep in the Fundamental tab")
        if here is not None:
            text.append("☆: the whole ring, mean of the last 2000 steps")
        self.note.setText("; ".join(text) + ".")

    def _draw_global(self, here):
        fk, fq, fv, _ = self._units()
        for item, (a, b) in zip(self._global_items, ((0, 1), (0, 2), (1, 2)), strict=True):
            if here is None:
                item.setData([], [])
            else:
                f = (fk, fq, fv)
                item.setData([float(f[a](here[a]))], [float(f[b](here[b]))])
        r = self._sweep
        self._sweep_drawn = False
        same = r is not None and self.params is not None and (
            models.of(r.spec.base).cell_length_m == models.of(self.params).cell_length_m
        )
        for item, (a, b) in zip(self._sweep_items, ((0, 1), (0, 2), (1, 2)), strict=True):
            if not same:
                item.setData([], [])
                continue
            done = r.completed[0].any(axis=1)
            curve = (r.densities[done], r.mean("flow")[0][done], r.mean("speed")[0][done])
            f = (fk, fq, fv)
            item.setData(f[a](curve[a]), f[b](curve[b]))
            self._sweep_drawn = True

    _sweep_drawn = False

    # -- checks ------------------------------------------------------------------------------
    def clipped_labels(self) -> list[dict]:
        """Text the plots draw themselves that is cut or overlaps (vdrgui.report)."""
        if not self.content.isVisible():
            return []
        return text_problems(self.graphics, self.objectName())
