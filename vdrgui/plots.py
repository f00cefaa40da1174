"""Plot panels for sweep results and figures, shared by the app's views and ``vdrgui figure``.

Every panel draws what an engine result object holds (``SweepResult``, time-space diagrams) and the
values ``engine.analysis`` derives from it (capacity, wave speed, regime transitions); no physics
is computed here. Panels are pyqtgraph PlotItems, so they can sit in any GraphicsLayout and be
exported with pyqtgraph's exporters.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore

from engine import analysis, units

from .colors import lookup_table, speed_colors

pg.setConfigOptions(imageAxisOrder="row-major", antialias=True)

#: Curve colours, in order (colour-blind friendly, readable on white).
PALETTE = [
    (0, 114, 178),
    (213, 94, 0),
    (0, 158, 115),
    (204, 121, 167),
    (230, 159, 0),
    (86, 180, 233),
    (0, 0, 0),
    (120, 120, 120),
]
SYMBOLS = ["o", "s", "d", "x", "+", "star", "t", "p"]
REGIME_BRUSHES = [(0, 158, 115, 28), (230, 159, 0, 28), (0, 114, 178, 28), (213, 94, 0, 28)]


def curve_pen(i: int, thick: bool = False):
    return pg.mkPen(PALETTE[i % len(PALETTE)], width=3 if thick else 1.5)


def _is_extreme(params) -> bool:
    """The paper's limiting case p0 = 0, p = 1 (the one with four regimes)."""
    return params.p0 == 0.0 and params.p == 1.0


def _curve_labels(spec) -> tuple[str, ...]:
    return tuple(c.label or spec.curve_params(i).label() for i, c in enumerate(spec.curves))


def _style(plot: pg.PlotItem, x_label: str, y_label: str, title: str | None = None):
    plot.setLabel("bottom", x_label)
    plot.setLabel("left", y_label)
    for ax in ("bottom", "left"):
        plot.getAxis(ax).enableAutoSIPrefix(False)
        plot.getAxis(ax).setPen(pg.mkPen(60, 60, 60))
        plot.getAxis(ax).setTextPen(pg.mkPen(30, 30, 30))
    plot.showGrid(x=True, y=True, alpha=0.15)
    if title:
        plot.setTitle(title, size="10pt", color="#202020")


class Panel:
    """A pyqtgraph PlotItem plus the items it owns; ``update`` redraws from a result.

    Curves are kept and updated in place with ``setData`` while a sweep fills them in; the
    derived items (markers, lines, shading) are re-made only when asked for.
    """

    def __init__(self, plot: pg.PlotItem | None = None):
        self.plot = plot if plot is not None else pg.PlotItem()
        self.plot.setMenuEnabled(False)
        self._items: list = []
        self._curves: list = []
        self._curve_key = None

    def _curve_items(self, key, n: int, make) -> list:
        """``n`` curve items for ``key`` (what they depend on, e.g. the curves' labels): made
        once with ``make(i)``, reused while the key stays the same."""
        if key != self._curve_key:
            for item in self._curves:
                self.plot.removeItem(item)
            if self.plot.legend is not None:
                self.plot.legend.clear()
            self._curves = [make(i) for i in range(n)]
            for item in self._curves:
                self.plot.addItem(item)
            self._curve_key = key
        return self._curves

    def _add(self, item, ignore_bounds: bool = False):
        """Add a derived item; labels and shading pass ``ignore_bounds`` so the view's automatic
        range follows the data only (a label kept at the top would otherwise push it up forever)."""
        self.plot.addItem(item, ignoreBounds=ignore_bounds)
        self._items.append(item)
        return item

    def clear(self):
        """Remove the derived items (the curves stay)."""
        for item in self._items:
            self.plot.removeItem(item)
        self._items.clear()


class FundamentalPanel(Panel):
    """(k, q) or (k, v̄): one curve per family member, with the derived values of the paper.

    Draws each curve's points as they arrive, the capacity (maximum flow) of each curve, the
    backward wave speed from a regression on a superjam (congested) branch, hysteresis arrows when
    both a homogeneous and a superjam branch are present, and the four regimes of the p0 = 0,
    p = 1 curve shaded between the transitions its M2 minima give.
    """

    def __init__(self, quantity: str = "flow", plot=None, real_units: bool = False):
        super().__init__(plot)
        self.quantity = quantity  # 'flow' or 'speed'
        self.real_units = real_units
        self.plot.addLegend(offset=(-10, 10), labelTextSize="8pt", labelTextColor=(30, 30, 30))
        self.derived_text = ""
        self._regime_labels: list = []  # kept at the top of the view as it moves
        self.plot.getViewBox().sigRangeChanged.connect(self._place_regime_labels)
        # The view is the user's once they pan or zoom, until the next sweep.
        self._view_spec, self._user_view = None, False
        self.plot.getViewBox().sigRangeChangedManually.connect(self._user_moved_view)
        self._labels()

    def _labels(self):
        if self.quantity == "flow":
            y = "Flow q [vehicles/h]" if self.real_units else "Flow q [vehicles/step]"
        else:
            y = "Space mean speed v̄ [km/h]" if self.real_units else "Space mean speed v̄ [cells/step]"
        _style(self.plot, "Global density k", y)

    def set_real_units(self, on: bool):
        self.real_units = bool(on)
        self._user_view = False  # a view in the other units means nothing now
        self._labels()

    def _scale(self, y):
        if not self.real_units:
            return y
        return units.flow_vph(y) if self.quantity == "flow" else units.speed_kmh(y)

    def _user_moved_view(self, *_):
        self._user_view = True

    def update(self, result, with_derived: bool = True, filling_in: bool = False):
        """Redraw from ``result``; ``filling_in``: a running sweep's partial result (the view
        then holds still at the model's bounds rather than following every new point)."""
        self.clear()
        spec = result.spec
        k = result.densities
        y_all = result.mean(self.quantity)
        done = result.completed.any(axis=2)
        texts = []
        labels = _curve_labels(spec)

        def make(c):
            thick = _is_extreme(spec.curve_params(c)) and len(spec.curves) > 1
            return pg.PlotDataItem(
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
        if self._user_view:
            pass
        elif filling_in:
            # While the curves fill in, the view holds still at the bounds every curve stays
            # within (no re-layout of the axes at each new point): v <= vmax and q <= vmax / (vmax
            # + 1), as q <= k vmax and q <= 1 - k (a speed never exceeds the gap).
            vmax = max(spec.curve_params(c).vmax for c in range(len(spec.curves)))
            top = vmax / (vmax + 1) if self.quantity == "flow" else vmax
            self.plot.setRange(xRange=(0, float(k.max())), yRange=(0, self._scale(top)), padding=0.02)
        else:
            self.plot.enableAutoRange()
        if not with_derived or not done.any():
            self.derived_text = ""
            return
        flow = result.mean("flow")
        if self.quantity == "flow":
            for c in range(len(spec.curves)):
                if done[c].sum() < 3:
                    continue
                kc, qc = analysis.capacity(k[done[c]], flow[c][done[c]])
                self._add(
                    pg.ScatterPlotItem(
                        [kc],
                        [self._scale(qc)],
                        symbol="star",
                        size=14,
                        brush=PALETTE[c % len(PALETTE)],
                        pen=pg.mkPen("k"),
                    )
                )
                texts.append(
                    f"capacity {spec.curves[c].label or c}: q = {qc:.3f} veh/step "
                    f"({units.flow_vph(qc):.0f} veh/h) at k = {kc:.3f}"
                )
            self._wave_speed(result, k, flow, done, texts)
            self._hysteresis(result, k, flow, done)
        self._regimes(result, k, done, texts)
        self.derived_text = "\n".join(texts)

    def _wave_speed(self, result, k, flow, done, texts):
        spec = result.spec
        for c in range(len(spec.curves)):
            if spec.curve_params(c).init != "jam" or done[c].sum() < 6:
                continue
            try:
                w = analysis.congested_wave_speed(k[done[c]], flow[c][done[c]])
            except ValueError:
                continue
            xs = np.array(w.k_range)
            line = pg.PlotDataItem(
                xs,
                self._scale(w.slope * xs + w.intercept),
                pen=pg.mkPen((20, 20, 20), width=2, style=QtCore.Qt.PenStyle.DashLine),
            )
            line.setZValue(20)
            self._add(line)
            t = pg.TextItem(f"backward waves: {w.kmh:.1f} km/h", color=(60, 60, 60), anchor=(1, 1))
            t.setPos(xs.mean(), self._scale(w.slope * xs.mean() + w.intercept))
            self._add(t, ignore_bounds=True)
            texts.append(
                f"backward wave speed (regression on '{spec.curves[c].label}', k in "
                f"[{xs[0]:.2f}, {xs[1]:.2f}]): {w.kmh:.2f} ± {units.speed_kmh(w.stderr):.2f} km/h"
            )

    def _hysteresis(self, result, k, flow, done):
        spec = result.spec
        inits = [spec.curve_params(c).init for c in range(len(spec.curves))]
        if "homogeneous" not in inits or "jam" not in inits:
            return
        h, j = inits.index("homogeneous"), inits.index("jam")
        if done[h].sum() < 5 or done[j].sum() < 5:
            return
        kh, qh = k[done[h]], flow[h][done[h]]
        i_cap = int(np.argmax(qh))
        kc = kh[i_cap]
        # Up the free branch to the capacity, down at the capacity drop, back along the congested
        # branch (recovery): the directions of the paper's Fig. 3. ArrowItem angle a points in
        # the screen direction 180 - a degrees: 150 up-right, -90 down, -20 down-left.
        spots = [(kh[i_cap // 2], qh[i_cap // 2], 150)]
        kj, qj = k[done[j]], flow[j][done[j]]
        after = np.flatnonzero(kj > kc)
        if after.size:
            spots.append((kc, (qh[i_cap] + qj[after[0]]) / 2, -90))
        back = np.flatnonzero((kj < kc) & (kj > kc / 2))
        if back.size:
            i = back[back.size // 2]
            spots.append((kj[i], qj[i], -20))
        for x, y, angle in spots:
            self._add(
                pg.ArrowItem(
                    pos=(x, self._scale(y)),
                    angle=angle,
                    headLen=16,
                    tipAngle=35,
                    brush=(40, 40, 40),
                    pen=None,
                )
            )

    def _regimes(self, result, k, done, texts):
        spec = result.spec
        m2 = result.mean("m2")
        self._regime_labels = []
        for c in range(len(spec.curves)):
            if not _is_extreme(spec.curve_params(c)) or done[c].sum() < 10:
                continue
            seg = spec.base.cells // spec.measurement.segments
            found = analysis.regime_transitions(k[done[c]], m2[c][done[c]], seg)
            if found is None:
                continue
            for i, (name, a, b) in enumerate(analysis.regimes(found)):
                region = pg.LinearRegionItem(
                    values=(a, b), movable=False, brush=REGIME_BRUSHES[i], pen=pg.mkPen(None)
                )
                region.setZValue(-10)
                self._add(region, ignore_bounds=True)
                label = pg.TextItem(
                    f"({'I' * (i + 1) if i < 3 else 'IV'}) {name}", color=(40, 40, 40), anchor=(0.5, 0)
                )
                self._add(label, ignore_bounds=True)
                label.setPos((a + b) / 2, 0)
                self._regime_labels.append(label)
            texts.append(
                "regime transitions (M2 minima of p0 = 0, p = 1): k = " + ", ".join(f"{x:.4f}" for x in found)
            )
            self._place_regime_labels()
            break

    def _place_regime_labels(self, *_):
        (_, _), (y0, y1) = self.plot.getViewBox().viewRange()
        for label in self._regime_labels:
            label.setPos(label.pos().x(), y1)


class OrderPanel(Panel):
    """M1 or M2 against density, one curve per family member, with the transitions M2 finds."""

    def __init__(self, name: str = "m2", plot=None):
        super().__init__(plot)
        self.name = name
        self.plot.addLegend(offset=(-10, 10), labelTextSize="8pt", labelTextColor=(30, 30, 30))
        y = "Order parameter M1" if name == "m1" else "Inhomogeneity measure M2"
        _style(self.plot, "Global density k", y)
        self.derived_text = ""

    def update(self, result, with_derived: bool = True, filling_in: bool = False):
        """Redraw from ``result`` (the view follows the points, also while they fill in)."""
        self.clear()
        spec = result.spec
        k = result.densities
        y = result.mean(self.name)
        done = result.completed.any(axis=2)
        texts = []
        labels = _curve_labels(spec)

        def make(c):
            thick = _is_extreme(spec.curve_params(c)) and len(spec.curves) > 1
            return pg.PlotDataItem(pen=curve_pen(c, thick), name=labels[c])

        curves = self._curve_items(labels, len(labels), make)
        for c in range(len(spec.curves)):
            cp = spec.curve_params(c)
            curves[c].setData(k[done[c]], y[c][done[c]])
            if with_derived and _is_extreme(cp) and done[c].sum() >= 10:
                seg = spec.base.cells // spec.measurement.segments
                found = analysis.regime_transitions(k[done[c]], result.mean("m2")[c][done[c]], seg)
                found = [] if found is None else found
                for kt in found:
                    self._add(
                        pg.InfiniteLine(
                            kt,
                            angle=90,
                            pen=pg.mkPen((120, 120, 120), style=QtCore.Qt.PenStyle.DashLine),
                            label=f"{kt:.3f}",
                            labelOpts={"position": 0.92, "color": (60, 60, 60)},
                        )
                    )
                if len(found):
                    texts.append(
                        "transitions where M2 drops to zero (p0 = 0, p = 1): k = "
                        + ", ".join(f"{x:.4f}" for x in found)
                    )
        self.derived_text = "\n".join(texts)


_GREY_LUT = np.stack([np.linspace(255, 0, 256)] * 3 + [np.full(256, 255)], axis=1).astype(np.uint8)


class DistributionPanel(Panel):
    """Density-by-class heat map of speed, space gap or time gap, with its mean and standard
    deviation (the median for time gaps) drawn on top, as in the paper's Figs. 4-6 and 11-13."""

    TITLES = {
        "speed": "Speed v [cells/s]",
        "space_gap": "Space gap g_s [cells]",
        "time_gap": "Time gap g_t [s]",
    }

    def __init__(self, quantity: str, plot=None):
        super().__init__(plot)
        self.quantity = quantity
        self.curve = 0
        self.image = pg.ImageItem(axisOrder="row-major")
        self.plot.addItem(self.image)
        self.section_line = pg.InfiniteLine(angle=90, movable=False, pen=pg.mkPen((0, 150, 255), width=1.5))
        self.section_line.hide()
        self.plot.addItem(self.section_line)
        _style(self.plot, "Global density k", self.TITLES[quantity])
        self.plot.addLegend(
            offset=(-10, 10), labelTextSize="8pt", labelTextColor=(30, 30, 30), brush=(255, 255, 255, 200)
        )

    def update(self, result, curve: int = 0):
        self.clear()
        self.curve = curve
        classes = result.classes(self.quantity)
        probs = result.probabilities(self.quantity)[curve]  # [P, classes]
        k = result.densities
        done = result.completed[curve].any(axis=1)
        if self.quantity == "speed":
            classes = classes[: result.spec.curve_params(curve).vmax + 1]
            probs = probs[:, : len(classes)]
        img = np.where(np.isfinite(probs), probs, 0.0).T  # [classes, P]
        order = np.argsort(k)
        img = img[:, order]
        ks = k[order]
        dk = (ks[-1] - ks[0]) / max(len(ks) - 1, 1) if len(ks) > 1 else 1.0
        top = float(img.max()) if img.size and img.max() > 0 else 1.0
        self.image.setImage(img, autoLevels=False, levels=(0, top), lut=_GREY_LUT)
        self.image.setRect(QtCore.QRectF(ks[0] - dk / 2, 0, dk * len(ks), len(classes)))
        if self.quantity == "time_gap":
            # Time gaps are continuous: class c holds [c, c + 1) s, so the axis is labelled at the
            # class edges and a value is drawn where it is; +inf has the top row.
            ticks = [(float(c), str(c)) for c in range(11)] + [(11.5, "+∞")]
        else:
            # Speeds and space gaps are integers: each class row is labelled at its centre.
            ticks = [(i + 0.5, "≥10" if c == ">=10" else c) for i, c in enumerate(classes)]
        self.plot.getAxis("left").setTicks([ticks])
        self.plot.setYRange(0, len(classes), padding=0)
        self.plot.setXRange(0, 1, padding=0.01)
        kk = k[done]
        if self.quantity == "time_gap":
            med = result.mean("time_gap_median")[curve][done]
            y = np.where(np.isinf(med), 11.5, np.minimum(med, 10.5))
            self._add(pg.PlotDataItem(kk, y, pen=pg.mkPen((220, 30, 30), width=3), name="median"))
        else:
            name = "speed" if self.quantity == "speed" else "space_gap_mean"
            std = "speed_std" if self.quantity == "speed" else "space_gap_std"
            cap = len(classes) - 0.5
            mean = np.minimum(result.mean(name)[curve][done] + 0.5, cap)
            sd = np.minimum(result.mean(std)[curve][done] + 0.5, cap)
            self._add(pg.PlotDataItem(kk, mean, pen=pg.mkPen((220, 30, 30), width=3), name="mean"))
            self._add(
                pg.PlotDataItem(kk, sd, pen=pg.mkPen((30, 90, 220), width=1.5), name="standard deviation")
            )

    def show_section(self, k: float | None):
        if k is None:
            self.section_line.hide()
        else:
            self.section_line.setValue(k)
            self.section_line.show()


class SectionPanel(Panel):
    """The histogram of one density: a cross-section of a distribution heat map."""

    def __init__(self, quantity: str, plot=None):
        super().__init__(plot)
        self.quantity = quantity
        _style(self.plot, DistributionPanel.TITLES[quantity], "Class probability")

    def update(self, result, k: float, curve: int = 0, title: str | None = None):
        self.clear()
        j = int(np.argmin(np.abs(result.densities - k)))
        classes = result.classes(self.quantity)
        probs = result.probabilities(self.quantity)[curve, j]
        if self.quantity == "speed":
            classes = classes[: result.spec.curve_params(curve).vmax + 1]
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
        super().__init__(plot)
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


def section_densities(experiment, result) -> list[float]:
    return list(experiment.sections) if experiment.sections else [float(np.median(result.densities))]


def build_figure(layout: pg.GraphicsLayout, res, *, real_units: bool = True) -> list[Panel]:
    """Fill ``layout`` with the panels of one experiment's figure (``ExperimentResult``).

    Returns the panels (their ``derived_text`` holds the derived values shown).
    """
    exp = res.experiment
    layout.clear()
    panels: list[Panel] = []
    title = layout.addLabel(
        f"<b>{exp.name}</b> — {exp.title}", row=0, col=0, colspan=4, size="11pt", color="#202020"
    )
    del title
    if exp.kind == "timespace":
        ncol = 4 if len(res.timespace) > 4 else len(res.timespace)
        for i, ts in enumerate(res.timespace):
            p = TimeSpacePanel(layout.addPlot(row=1 + i // ncol, col=i % ncol))
            p.update(ts.diagram, ts.run.params.vmax, ts.first_step, ts.run.label)
            panels.append(p)
        vmax = res.timespace[0].run.params.vmax
        swatches = " ".join(
            f"<span style='background-color: rgb{tuple(int(c) for c in rgb)}; color: "
            f"{'white' if v in (0, 1) else 'black'}'>&nbsp;{v}&nbsp;</span>"
            for v, rgb in enumerate(speed_colors(vmax))
        )
        layout.addLabel(
            f"Speed [cells/s]: empty = white, {swatches}; time runs down, vehicles move right",
            row=2 + (len(res.timespace) - 1) // ncol,
            col=0,
            colspan=ncol,
            size="9pt",
            color="#303030",
        )
    elif exp.kind == "fundamental":
        for i, quantity in enumerate(q for q in ("kq", "kv") if q in exp.plots):
            p = FundamentalPanel(
                "flow" if quantity == "kq" else "speed",
                layout.addPlot(row=1, col=i),
                real_units=real_units and quantity == "kq",
            )
            p.update(res.sweep)
            panels.append(p)
    elif exp.kind == "order":
        for i, name in enumerate(exp.plots):
            p = OrderPanel(name, layout.addPlot(row=1, col=i))
            p.update(res.sweep)
            panels.append(p)
    elif exp.kind == "distributions":
        sections = section_densities(exp, res.sweep)
        for i, quantity in enumerate(("speed", "space_gap", "time_gap")):
            p = DistributionPanel(quantity, layout.addPlot(row=1, col=i))
            p.update(res.sweep)
            panels.append(p)
            for s_i, ks in enumerate(sections):
                sp = SectionPanel(quantity, layout.addPlot(row=2 + s_i, col=i))
                actual = sp.update(res.sweep, ks, title=f"({'AB'[s_i] if s_i < 2 else s_i}) k = {ks:.4f}")
                p.show_section(actual)
                panels.append(sp)
    return panels


def figure_size(exp) -> tuple[int, int]:
    if exp.kind == "timespace":
        return (1600, 900) if len(exp.timespace) > 1 else (900, 900)
    if exp.kind == "distributions":
        return 1600, 1100
    n = max(1, len([p for p in exp.plots if p in ("kq", "kv", "m1", "m2")]))
    return 800 * n, 650
