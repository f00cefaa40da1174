"""Plot panels for sweep results and figures, shared by the app's views and ``vdrgui figure``.

Every panel draws what an engine result object holds (``SweepResult``, time-space diagrams) and the
values ``engine.sweep.derived`` derives from it (capacity, wave speed, regime transitions, the
hysteresis loop; ``engine.measure.analysis``: the model's bounds); no physics is computed here, and no
derived value is chosen here. Panels are pyqtgraph PlotItems,
so they can sit in any GraphicsLayout and be exported with pyqtgraph's exporters. Their curves
and symbols are smoothed (``antialias``, set on each item: :func:`curve_item`,
:func:`scatter_item`).

Text is kept off the data and never drawn over other text: legends sit in a row of their own
beside the plots (:class:`~vdrgui.plots.axes.SharedLegend`), named spans (regimes, transitions) on
a top axis (:class:`~vdrgui.plots.axes.SpanAxis`), and tick labels that would touch are left out
(:class:`~vdrgui.plots.axes.TidyAxis`). :func:`vdrgui.widgets.clipping.text_problems` checks a
drawn scene for text that is cut, overlaps, or lies on the data.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from engine import models, units
from engine.measure import analysis, observables
from engine.render.palette import lookup_table
from engine.sweep import derived

from .axes import SpanAxis, TidyAxis, _style
from .style import PALETTE, REGIME_BRUSHES, SYMBOLS, curve_item, curve_pen, plain_axis, scatter_item

DENSITY = ("Global density k", "Density k", "k")  # an axis title, longest first
#: An open road's swept rate (engine.sweep.spec.SweepSpec.rate) as an axis title, longest first.
RATE_TITLES = {"alpha": ("Entry rate \u03b1", "Entry \u03b1", "\u03b1"), "beta": ("Exit rate \u03b2", "Exit \u03b2", "\u03b2")}


def _upstream(spec) -> bool:
    """An open road's sweep with an on-ramp: its flow panel shows the current upstream of the ramp."""
    return spec.rate is not None and spec.road is not None and spec.road.on_ramp is not None


def shown_quantity(quantity: str, spec) -> str:
    """What a fundamental panel of ``quantity`` draws of a sweep of ``spec``: on an open road's
    sweep over a rate, J and the measured mean density against the rate (the speed panel shows
    the density; with an on-ramp the flow panel the current upstream of it, where the ramp's
    plateau shows), else ``quantity`` against the density."""
    if spec.rate is not None and quantity == "speed":
        return "density"
    return "upstream_rate" if quantity == "flow" and _upstream(spec) else quantity


def _extreme(params) -> bool:
    """The paper's extreme case p0 = 0, p = 1 (analysis.is_extreme_case: the VDR-TCA's only)."""
    return analysis.is_extreme_case(params)




# -- axes and legends that keep their text readable ---------------------------------------------


# -- checking drawn text ------------------------------------------------------------------------


# -- panels -------------------------------------------------------------------------------------


class Panel:
    """A pyqtgraph PlotItem plus the items it owns; ``update`` redraws from a result.

    Curves are kept and updated in place with ``setData`` while a sweep fills them in; the
    derived items (markers, lines, shading) are re-made only when asked for. ``legend_entries``
    lists what a shared legend shows for the panel.
    """

    def __init__(self, plot: pg.PlotItem | None = None, name: str = ""):
        self.plot = plot if plot is not None else pg.PlotItem()
        self.plot.setObjectName(name)
        self.plot.setMenuEnabled(False)
        # No "A" (auto-range) button: a double-click shows the whole plot again (see the views).
        self.plot.hideButtons()
        self.plot.setAxisItems({"left": TidyAxis("left"), "bottom": TidyAxis("bottom")})
        self._items: list = []
        self._curves: list = []
        self._curve_key = None

    def _curve_items(self, key, n: int, make) -> list:
        """``n`` curve items for ``key`` (what they depend on, e.g. the curves' labels): made
        once with ``make(i)``, reused while the key stays the same."""
        if key != self._curve_key:
            for item in self._curves:
                self.plot.removeItem(item)
            self._curves = [make(i) for i in range(n)]
            for item in self._curves:
                self.plot.addItem(item)
            self._curve_key = key
        return self._curves

    def _add(self, item, ignore_bounds: bool = False):
        """Add a derived item; shading passes ``ignore_bounds`` so the view's automatic range
        follows the data only."""
        self.plot.addItem(item, ignoreBounds=ignore_bounds)
        self._items.append(item)
        return item

    def clear(self):
        """Remove the derived items (the curves stay)."""
        for item in self._items:
            self.plot.removeItem(item)
        self._items.clear()

    def legend_entries(self) -> list[tuple[object, str]]:
        return [(c, c.name()) for c in self._curves if c.name()]

    def reset_view(self):
        """Show the whole plot again (after the user's zoom)."""
        self.plot.enableAutoRange()


def _show_spans(plot: pg.PlotItem, axis: SpanAxis, spans) -> None:
    axis.set_spans(spans)
    if axis.isVisible() != bool(spans):
        plot.showAxis("top", bool(spans))


class FundamentalPanel(Panel):
    """(k, q) or (k, v̄): one curve per family member, with the derived values of the paper.

    Draws each curve's points as they arrive, and the derived values of its plot (``kq`` or
    ``kv``: engine.sweep.derived, which decides which exist): the capacity (maximum flow) of each
    curve, the backward wave speed from a regression on a superjam (congested) branch, hysteresis
    arrows when both a homogeneous and a superjam branch are present, and the four regimes of the
    p0 = 0, p = 1 curve shaded between the transitions its M2 minima give (named on the top axis).
    """

    #: The hysteresis arrows (``analysis.hysteresis_arrows``) in the directions of the paper's
    #: Fig. 3: an ArrowItem of angle a points in the screen direction 180 - a degrees.
    ARROW_ANGLES = {"rise": 150, "drop": -90, "recovery": -20}  # up-right, down, down-left
    #: The arrows' head length (pixels), and the least capacity drop (in heads, on screen) they
    #: are drawn for.
    ARROW_HEAD = 16
    ARROW_MIN_HEADS = 2

    def __init__(self, quantity: str = "flow", plot=None, real_units: bool = False):
        super().__init__(plot, quantity)
        self.quantity = quantity  # 'flow' or 'speed'
        self.real_units = real_units
        self.derived_text = ""
        self.derived_values: list = []  # what engine.sweep.derived gave the last update
        self._cell_m = units.CELL_LENGTH_M  # the metres of a cell of the result's base model
        self.spans = SpanAxis()
        self.plot.setAxisItems({"top": self.spans})
        self.plot.hideAxis("top")
        self._capacity_sample = scatter_item(symbol="star", size=12, brush=(255, 255, 255), pen=pg.mkPen("k"))
        self._extra: list = []  # derived items the legend names
        # The view is the user's once they pan or zoom, until the next sweep.
        self._view_spec, self._user_view = None, False
        self.plot.getViewBox().sigRangeChangedManually.connect(self._user_moved_view)
        self._labels()

    def _labels(self, rate: str | None = None, upstream: bool = False):
        """The axis titles; ``rate``: an open road's sweep over that rate (J and the density;
        ``upstream``: the current upstream of an on-ramp)."""
        unit = {
            ("flow", True): "vehicles/h",
            ("flow", False): "vehicles/step",
            ("speed", True): "km/h",
            ("speed", False): "cells/step",
        }[self.quantity, self.real_units]
        if self.quantity == "flow" and upstream:
            y = (f"Current upstream of the ramp [{unit}]", f"Upstream J [{unit}]", f"J [{unit}]")
        elif self.quantity == "flow":
            y = (f"Current J [{unit}]", f"J [{unit}]") if rate else (f"Flow q [{unit}]", f"q [{unit}]")
        elif rate:
            y = ("Mean density [vehicles/cell]", "Density [veh/cell]", "\u03c1")
        else:
            y = (f"Space mean speed v̄ [{unit}]", f"Mean speed v̄ [{unit}]", f"v̄ [{unit}]")
        self._rate, self._upstream = rate, upstream
        _style(self.plot, RATE_TITLES[rate] if rate else DENSITY, y)

    def set_real_units(self, on: bool):
        self.real_units = bool(on)
        self._user_view = False  # a view in the other units means nothing now
        self._labels(self._rate, self._upstream)

    def _scale(self, y):
        if not self.real_units or self._rate and self.quantity == "speed":  # (a density)
            return y
        return units.flow_vph(y) if self.quantity == "flow" else units.speed_kmh(y, self._cell_m)

    def _user_moved_view(self, *_):
        self._user_view = True

    def reset_view(self):
        self._user_view = False
        super().reset_view()

    def legend_entries(self):
        return super().legend_entries() + self._extra

    def clear(self):
        super().clear()
        self._extra = []

    def update(self, result, with_derived: bool = True, filling_in: bool = False):
        """Redraw from ``result``; ``filling_in``: a running sweep's partial result (the view
        then holds still at the model's bounds rather than following every new point)."""
        self.clear()
        spec = result.spec
        self._cell_m = models.of(spec.base).cell_length_m  # real units: the base model's cells
        if (spec.rate, _upstream(spec)) != (self._rate, self._upstream):
            self._labels(spec.rate, _upstream(spec))
        k = spec.x  # the densities, or an open road's swept rate
        y_all = result.mean(shown_quantity(self.quantity, spec))
        done = result.completed.any(axis=2)
        labels = derived.curve_labels(spec)

        def make(c):
            thick = _extreme(spec.curve_params(c)) and len(spec.curves) > 1
            return curve_item(
                pen=curve_pen(c, thick),
                symbol=SYMBOLS[c % len(SYMBOLS)],
                symbolSize=4 if len(k) > 60 else 6,
                symbolPen=None,
                symbolBrush=PALETTE[c % len(PALETTE)],
                name=labels[c],
            )

        for c, item in enumerate(self._curve_items((self.real_units, labels), len(labels), make)):
            # Point symbols cost most of a redraw: while a sweep fills the curves in (derived
            # values not asked for yet) they are lines only, the symbols come with the result.
            item.setSymbol(SYMBOLS[c % len(SYMBOLS)] if with_derived else None)
            item.setData(k[done[c]], self._scale(y_all[c][done[c]]))
        if spec is not self._view_spec:
            self._view_spec, self._user_view = spec, False
        if not self._user_view:  # (a view panned or zoomed by hand stays where it was put)
            if filling_in:
                # While the curves fill in, the view holds still at the bounds every curve stays
                # within (no re-layout of the axes at each new point).
                params = [spec.curve_params(c) for c in range(len(spec.curves))]
                if self.quantity == "flow":
                    top = max(analysis.flow_bound(p.vmax, p.length, models.of(p).sequential) for p in params)
                elif spec.rate is not None:  # the density of a full road
                    top = max(1.0 / p.length for p in params)
                else:
                    top = analysis.speed_bound(max(p.vmax for p in params))
                self.plot.setRange(xRange=(0, float(k.max())), yRange=(0, self._scale(top)), padding=0.02)
            else:
                self.plot.enableAutoRange()
        if not with_derived or not done.any():
            _show_spans(self.plot, self.spans, [])
            self.derived_text = ""
            self.derived_values = []
            return
        found = self.derived_values = self._derived(result)
        of = {name: [v for v in found if v.name == name] for name in ("capacity", "wave_speed", "hysteresis")}
        for v in of["capacity"]:
            self._add(
                scatter_item(
                    [v.data["k"]],
                    [self._scale(v.data["q"])],
                    symbol="star",
                    size=14,
                    brush=PALETTE[v.curve % len(PALETTE)],
                    pen=pg.mkPen("k"),
                )
            )
        if of["capacity"]:
            self._extra.append((self._capacity_sample, "capacity"))
        self._wave_speed(of["wave_speed"])
        self._hysteresis(result, done, of["hysteresis"])
        self._regimes([v for v in found if v.name == "regimes"])
        self.derived_text = "\n".join(v.text for v in found if v.text is not None)

    def _derived(self, result) -> list:
        """The derived values this panel draws (engine.sweep.derived, for its plot)."""
        return derived.values(result, "kq" if self.quantity == "flow" else "kv")

    def _wave_speed(self, found):
        for v in found:
            xs = np.array([v.data["k_from"], v.data["k_to"]])
            line = curve_item(
                xs,
                self._scale(v.data["slope"] * xs + v.data["intercept"]),
                pen=pg.mkPen((20, 20, 20), width=2, style=QtCore.Qt.PenStyle.DashLine),
            )
            line.setZValue(20)
            self._add(line)
            # Named in the legend, not beside the line: a label there would lie on the curves.
            self._extra.append((line, f"backward waves {v.data['kmh']:.1f} km/h"))

    def _hysteresis(self, result, done, found):
        for v in found:
            drop = v.data["drop"]
            if drop is not None:
                # The drop arrow is halfway down the drop: a drop shorter on screen than the arrows'
                # heads was covered by them (a black blob over the capacity). None is drawn then.
                top = np.nanmax(result.mean("flow")[done]) or 1.0
                height = self.plot.getViewBox().height() or 300
                if drop / top * height < self.ARROW_MIN_HEADS * self.ARROW_HEAD:
                    return
            for direction, x, y in v.data["arrows"]:
                self._add(
                    pg.ArrowItem(
                        pos=(x, self._scale(y)),
                        angle=self.ARROW_ANGLES[direction],
                        headLen=self.ARROW_HEAD,
                        tipAngle=35,
                        brush=(40, 40, 40),
                        pen=None,
                    )
                )

    def _regimes(self, found):
        spans = []
        for v in found:
            for i, r in enumerate(v.data["regimes"]):
                region = pg.LinearRegionItem(
                    values=(r["from"], r["to"]), movable=False, brush=REGIME_BRUSHES[i], pen=pg.mkPen(None)
                )
                region.setZValue(-10)
                self._add(region, ignore_bounds=True)
                spans.append((r["from"], r["to"], f"({r['numeral']}) {r['name']}", r["numeral"]))
        _show_spans(self.plot, self.spans, spans)


class OrderPanel(Panel):
    """M1 or M2 against density, one curve per family member, with the transitions M2 finds
    (engine.sweep.derived: dashed lines, their densities on the top axis)."""

    def __init__(self, name: str = "m2", plot=None):
        super().__init__(plot, name)
        self.name = name
        self.spans = SpanAxis()
        self.plot.setAxisItems({"top": self.spans})
        self.plot.hideAxis("top")
        y = ("Order parameter M1", "M1") if name == "m1" else ("Inhomogeneity measure M2", "M2")
        _style(self.plot, DENSITY, y)
        self.derived_text = ""

    def update(self, result, with_derived: bool = True, filling_in: bool = False):
        """Redraw from ``result`` (the view follows the points, also while they fill in)."""
        self.clear()
        spec = result.spec
        k = result.densities
        y = result.mean(self.name)
        done = result.completed.any(axis=2)
        spans = []
        labels = derived.curve_labels(spec)
        found = derived.values(result, self.name) if with_derived else []
        transitions = {v.curve: v.data["transitions"] for v in found if v.name == "transitions"}

        def make(c):
            thick = _extreme(spec.curve_params(c)) and len(spec.curves) > 1
            return curve_item(pen=curve_pen(c, thick), name=labels[c])

        curves = self._curve_items(labels, len(labels), make)
        for c in range(len(spec.curves)):
            curves[c].setData(k[done[c]], y[c][done[c]])
            for kt in transitions.get(c, ()):
                self._add(
                    pg.InfiniteLine(
                        kt, angle=90, pen=pg.mkPen((120, 120, 120), style=QtCore.Qt.PenStyle.DashLine)
                    )
                )
                spans.append((kt, kt, f"{kt:.3f}", f"{kt:.3f}"))
        _show_spans(self.plot, self.spans, spans)
        self.derived_text = "\n".join(v.text for v in found if v.text is not None)


def nearest_curve_point(panel, result, view_pos, within: float = 0.03) -> tuple[int, int] | None:
    """(curve, point) of ``result`` drawn in ``panel`` (a FundamentalPanel or an OrderPanel)
    nearest to a position in the panel's view, within ``within`` of the view's size."""
    (x0, x1), (y0, y1) = panel.plot.getViewBox().viewRange()
    quantity = getattr(panel, "quantity", None) or getattr(panel, "name", "flow")
    y = result.mean(shown_quantity(quantity, result.spec))
    if isinstance(panel, FundamentalPanel):
        y = np.array([panel._scale(row) for row in y])
    k = result.spec.x
    done = result.completed.any(axis=2)
    dx = (k[None, :] - view_pos.x()) / max(x1 - x0, 1e-12)
    dy = (y - view_pos.y()) / max(y1 - y0, 1e-12)
    d = np.where(done & np.isfinite(y), np.hypot(dx, dy), np.inf)
    c, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return (int(c), int(j)) if d[c, j] < within else None


class CellPanel(FundamentalPanel):
    """The fundamental diagram (k, q) of one phase-diagram cell: its branches (an
    ``engine.sweep.phase.cell_sweep`` result) with everything a FundamentalPanel marks (given the
    cell's values: engine.sweep.derived, which draws the hysteresis arrows only where the cell
    has hysteresis), and the cell's capacity drop (``engine.sweep.phase.cell_values``) as a red bar from
    the free branch's capacity down to the congested branch at the critical density."""

    DROP_PEN = pg.mkPen((200, 0, 0), width=3)

    _values: dict | None = None

    def update(self, result, values: dict | None = None, filling_in: bool = False):
        """``values``: the cell's derived values once it is done (None: still running)."""
        self._values = values
        super().update(result, with_derived=values is not None, filling_in=filling_in)
        for v in self.derived_values:
            if v.name != "capacity_drop":
                continue
            kc, qc, drop = v.data["k"], v.data["q"], v.data["drop"]
            bar = curve_item([kc, kc], self._scale(np.array([qc, qc - drop])), pen=self.DROP_PEN)
            bar.setZValue(25)
            self._add(bar)
            self._extra.append((bar, f"capacity drop {drop:.3f} veh/step"))

    def _derived(self, result) -> list:
        return derived.values(result, "kq" if self.quantity == "flow" else "kv", cell=self._values)


class PhaseMapPanel(Panel):
    """A phase diagram's map of one quantity: cell (ix, iy) is the unit square around (ix, iy),
    coloured by its value (viridis; the colour bar beside the map gives the scale), light grey
    while it is not computed yet, white where the value is not defined for it (engine.sweep.phase:
    NaN). The axes are the two parameters, ticked with their values; :meth:`cell_at` finds the
    cell under a point of the scene."""

    PENDING = (205, 205, 205, 255)
    UNDEFINED = (255, 255, 255, 255)
    SELECTED = (220, 20, 60)
    #: The selected cell's frame, in pixels: a band inside the cell, so that a cell on the map's
    #: border is framed as wide as the others (a pen centred on the border was half cut by the
    #: plot's edge, and drawn whole in an SVG, which keeps no clipping). At most a sixth of the cell.
    FRAME_PX = 3.0

    def __init__(self, plot=None):
        super().__init__(plot, "phaseMap")
        self.image = pg.ImageItem(axisOrder="row-major")
        self.plot.addItem(self.image)
        self.cmap = pg.colormap.get("viridis")
        self.bar = pg.ColorBarItem(values=(0, 1), colorMap=self.cmap, interactive=False, width=14)
        plain_axis(self.bar.axis)
        self.bar.axis.setTextPen(pg.mkPen(30, 30, 30))
        # Beside the map as ColorBarItem.setImageItem(insert_in=) puts it; the image is coloured
        # here (its not-yet and undefined cells are not on the scale), so the bar is not linked.
        self.plot.layout.addItem(self.bar, 2, 5)
        self.plot.layout.setColumnFixedWidth(4, 5)
        self.selected = QtWidgets.QGraphicsPathItem()
        self.selected.setPen(QtGui.QPen(QtCore.Qt.PenStyle.NoPen))
        self.selected.setBrush(pg.mkBrush(self.SELECTED))
        self.selected.setZValue(10)
        self.selected.hide()
        self.plot.addItem(self.selected, ignoreBounds=True)
        self._cell = None
        self.plot.getViewBox().sigTransformChanged.connect(lambda *_: self._frame())
        self.plot.setMouseEnabled(False, False)  # a few cells: nothing to pan or zoom
        self.shape = (0, 0)

    def set_axes(self, spec, label_of):
        """Ticks at every value of ``spec``'s axes (the tidy axis leaves out those that would
        touch), titled ``label_of(name)``."""
        nx, ny = spec.shape
        self.shape = (nx, ny)
        for ax, axis in (("bottom", spec.x), ("left", spec.y)):
            self.plot.getAxis(ax).setTicks([[(i, f"{v:g}") for i, v in enumerate(axis.values)]])
        _style(self.plot, label_of(spec.x.name), label_of(spec.y.name))
        self.plot.showGrid(x=False, y=False)
        self.plot.setRange(xRange=(-0.5, nx - 0.5), yRange=(-0.5, ny - 0.5), padding=0)

    def update(self, values: np.ndarray, done: np.ndarray, title: str):
        """Colour the cells by ``values`` (float64[nx, ny]) where ``done``; the colour bar's range
        is that of the finite values shown."""
        nx, ny = values.shape
        finite = done & np.isfinite(values)
        lo, hi = (float(values[finite].min()), float(values[finite].max())) if finite.any() else (0.0, 1.0)
        if hi <= lo:  # one value everywhere: a range around it
            pad = 0.05 * max(abs(lo), 1.0)
            lo, hi = lo - pad, hi + pad
        scaled = np.clip((np.where(finite, values, lo) - lo) / (hi - lo), 0.0, 1.0)
        rgba = self.cmap.map(scaled.ravel(), mode="byte").reshape(nx, ny, 4)
        rgba[~done] = self.PENDING
        rgba[done & ~np.isfinite(values)] = self.UNDEFINED
        # Row-major: row = y (drawn upwards from 0), column = x.
        self.image.setImage(np.ascontiguousarray(rgba.transpose(1, 0, 2)), autoLevels=False, levels=(0, 255))
        self.image.setRect(QtCore.QRectF(-0.5, -0.5, nx, ny))
        self.bar.setLevels((lo, hi))
        self.plot.setTitle(title, size="10pt", color="#202020")

    def select(self, cell: tuple[int, int] | None):
        if cell is None:
            self._cell = None
            self.selected.hide()
            return
        self._cell = cell
        self._frame()
        self.selected.show()

    def _frame(self):
        """The selected cell's frame at the view's scale (FRAME_PX pixels wide)."""
        if self._cell is None:
            return
        px = self.plot.getViewBox().viewPixelSize()
        fx = min(self.FRAME_PX * abs(px[0]), 1 / 6) if px[0] else 0.06
        fy = min(self.FRAME_PX * abs(px[1]), 1 / 6) if px[1] else 0.06
        outer = QtCore.QRectF(self._cell[0] - 0.5, self._cell[1] - 0.5, 1, 1)
        path = QtGui.QPainterPath()
        path.setFillRule(QtCore.Qt.FillRule.OddEvenFill)
        path.addRect(outer)
        path.addRect(outer.adjusted(fx, fy, -fx, -fy))
        self.selected.setPath(path)

    def name_regions(self, codes: np.ndarray | None, names=()) -> None:
        """The phase-name layer: each name of ``names`` (by code) written at the middle of the
        cells of ``codes`` (float64[nx, ny]: an open road's phase map, NaN where none) that have its
        code, when it has any; None: no names."""
        for item in getattr(self, "_names", ()):
            self.plot.removeItem(item)
        self._names = []
        if codes is None:
            return
        for code, name in enumerate(names):
            cells = np.argwhere(codes == code)
            if not len(cells):
                continue
            # the cell of that phase nearest its cells' mean (a region's middle: inside it)
            mid = cells.mean(axis=0)
            ix, iy = cells[np.argmin(((cells - mid) ** 2).sum(axis=1))]
            text = pg.TextItem(name, color=(20, 20, 20), fill=pg.mkBrush(255, 255, 255, 200), anchor=(0.5, 0.5))
            text.setPos(float(ix), float(iy))
            text.setZValue(30)
            text.names_the_data = True  # (on its region by design: vdrgui.widgets.clipping lets it lie there)
            self.plot.addItem(text, ignoreBounds=True)
            self._names.append(text)

    def cell_at(self, scene_pos) -> tuple[int, int] | None:
        """The (ix, iy) of the cell under ``scene_pos``, or None outside the map."""
        if not self.plot.getViewBox().sceneBoundingRect().contains(scene_pos):
            return None
        at = self.plot.getViewBox().mapSceneToView(scene_pos)
        ix, iy = int(np.floor(at.x() + 0.5)), int(np.floor(at.y() + 0.5))
        nx, ny = self.shape
        return (ix, iy) if 0 <= ix < nx and 0 <= iy < ny else None


_GREY_LUT = np.stack([np.linspace(255, 0, 256)] * 3 + [np.full(256, 255)], axis=1).astype(np.uint8)
MEAN_PEN = pg.mkPen((220, 30, 30), width=3)
STD_PEN = pg.mkPen((30, 90, 220), width=1.5)
SECTION_PEN = pg.mkPen((0, 158, 115), width=2, style=QtCore.Qt.PenStyle.DashLine)


class DistributionPanel(Panel):
    """Density-by-class heat map of speed, space gap or time gap, with its mean and standard
    deviation (the median for time gaps) drawn on top, as in the paper's Figs. 4-6 and 11-13.
    The map fills the plot, so the legend (:meth:`map_legend_entries`) goes beside the maps."""

    TITLES = {
        "speed": ("Speed v [cells/s]", "v [cells/s]"),
        "space_gap": ("Space gap g_s [cells]", "g_s [cells]"),
        "time_gap": ("Time gap g_t [s]", "g_t [s]"),
    }

    def __init__(self, quantity: str, plot=None):
        super().__init__(plot, f"map_{quantity}")
        self.quantity = quantity
        self.curve = 0
        self.image = pg.ImageItem(axisOrder="row-major")
        self.plot.addItem(self.image)
        self.section_line = pg.InfiniteLine(angle=90, movable=False, pen=SECTION_PEN)
        self.section_line.hide()
        self.plot.addItem(self.section_line)
        _style(self.plot, DENSITY[1:], self.TITLES[quantity])  # three maps side by side: short

    @staticmethod
    def map_legend_entries() -> list[tuple[object, str]]:
        """What the red and blue lines of the maps are (one legend for the three maps)."""
        return [
            (curve_item(pen=MEAN_PEN), "mean (time gaps: median)"),
            (curve_item(pen=STD_PEN), "standard deviation"),
            (curve_item(pen=SECTION_PEN), "density of the histograms below"),
        ]

    def update(self, result, curve: int = 0):
        self.clear()
        self.curve = curve
        classes = result.classes(self.quantity)
        probs = result.probabilities(self.quantity)[curve]  # [P, classes]
        k = result.densities
        done = result.completed[curve].any(axis=1)
        if self.quantity == "speed":  # the classes of this curve's speeds
            classes = observables.speed_classes(result.spec.curve_params(curve).vmax)
            probs = probs[:, : len(classes)]
        img = np.where(np.isfinite(probs), probs, 0.0).T  # [classes, P]
        order = np.argsort(k)
        img = img[:, order]
        ks = k[order]
        dk = (ks[-1] - ks[0]) / max(len(ks) - 1, 1) if len(ks) > 1 else 1.0
        top = float(img.max()) if img.size and img.max() > 0 else 1.0
        self.image.setImage(img, autoLevels=False, levels=(0, top), lut=_GREY_LUT)
        self.image.setRect(QtCore.QRectF(ks[0] - dk / 2, 0, dk * len(ks), len(classes)))
        # Class c is the row [c, c + 1); values are drawn where observables puts them.
        if self.quantity == "time_gap":
            # Time gaps are continuous: the axis is labelled at the class edges 0 ... 10 s, and
            # +inf at its row.
            at = observables.time_gap_position([*range(11), np.inf])
            ticks = list(zip(at.tolist(), [*(str(c) for c in range(11)), "+∞"], strict=True))
        else:
            # Speeds and space gaps are integers: each class row is labelled at its centre.
            at = observables.class_position(np.arange(len(classes)), len(classes))
            ticks = [(float(y), "≥10" if c == ">=10" else c) for y, c in zip(at, classes, strict=True)]
        self.plot.getAxis("left").setTicks([ticks])
        self.plot.setYRange(0, len(classes), padding=0)
        self.plot.setXRange(0, 1, padding=0.01)
        kk = k[done]
        if self.quantity == "time_gap":
            med = observables.time_gap_position(result.mean("time_gap_median")[curve][done])
            self._add(curve_item(kk, med, pen=MEAN_PEN))
        else:
            name = "speed" if self.quantity == "speed" else "space_gap_mean"
            std = "speed_std" if self.quantity == "speed" else "space_gap_std"
            mean = observables.class_position(result.mean(name)[curve][done], len(classes))
            sd = observables.class_position(result.mean(std)[curve][done], len(classes))
            self._add(curve_item(kk, mean, pen=MEAN_PEN))
            self._add(curve_item(kk, sd, pen=STD_PEN))

    def show_section(self, k: float | None):
        if k is None:
            self.section_line.hide()
        else:
            self.section_line.setValue(k)
            self.section_line.show()


class SectionPanel(Panel):
    """The histogram of one density: a cross-section of a distribution heat map."""

    def __init__(self, quantity: str, plot=None):
        super().__init__(plot, f"section_{quantity}")
        self.quantity = quantity
        _style(self.plot, DistributionPanel.TITLES[quantity], ("Class probability", "Probability", "P"))

    def update(self, result, k: float, curve: int = 0, title: str | None = None):
        self.clear()
        j = analysis.nearest_point(result.densities, k)
        classes = result.classes(self.quantity)
        probs = result.probabilities(self.quantity)[curve, j]
        if self.quantity == "speed":  # the classes of this curve's speeds
            classes = observables.speed_classes(result.spec.curve_params(curve).vmax)
            probs = probs[: len(classes)]
        probs = np.where(np.isfinite(probs), probs, 0.0)
        x = np.arange(len(classes))
        self._add(pg.BarGraphItem(x=x, height=probs, width=0.8, brush=(90, 90, 90)))
        ticks = [(i, "+∞" if c == "inf" else "≥10" if c == ">=10" else c) for i, c in enumerate(classes)]
        self.plot.getAxis("bottom").setTicks([ticks])
        self.plot.setYRange(0, 1.05, padding=0)
        self.plot.setTitle(title or f"k = {result.densities[j]:.4f}", size="9pt", color="#202020")
        return float(result.densities[j])


class TimeSpacePanel(Panel):
    """One time-space diagram of a figure: time down, space to the right, coloured by speed."""

    def __init__(self, plot=None):
        super().__init__(plot, "timespace")
        self.plot.invertY(True)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.plot.addItem(self.image)

    def update(self, diagram: np.ndarray, vmax: int, first_step: int, title: str):
        self.image.setImage(diagram, autoLevels=False, levels=(0, 255), lut=lookup_table(vmax))
        self.image.setRect(QtCore.QRectF(0, first_step, diagram.shape[1], diagram.shape[0]))
        self.plot.setRange(
            xRange=(0, diagram.shape[1]), yRange=(first_step, first_step + diagram.shape[0]), padding=0
        )
        _style(self.plot, f"Space ({diagram.shape[1]} cells)", f"Time ({diagram.shape[0]} s)", title)
