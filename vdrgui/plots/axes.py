"""Axis and legend items every plot shares: tick labels that never touch (:class:`TidyAxis`),
named spans on a top axis (:class:`SpanAxis`), the legend in a row of its own (:class:`SharedLegend`),
and the view-box helpers :func:`settle_view` and :func:`nice_ticks`.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from pyqtgraph.graphicsItems.LegendItem import ItemSample
from PySide6 import QtCore, QtGui, QtWidgets

from .style import plain_axis


def _is_number(text: str) -> bool:
    try:
        float(text.replace("−", "-"))
    except ValueError:
        return False
    return True


def tidy_labels(texts: list, gap: float = 3.0, stagger: bool = False) -> tuple[list, int]:
    """Tick label specs ``(rect, flags, text)`` without those that would touch another: the
    labels that are not plain numbers (≥10, +∞) are kept first, then the others in order, so a
    crowded axis keeps every second (or third) number. With ``stagger``, a label that is not a
    number and has no room goes on a second row instead (a number can be told from its
    neighbours, "+∞" cannot). Returns the specs and the number of rows."""
    order = sorted(range(len(texts)), key=lambda i: (_is_number(texts[i][2]), i))
    kept: list[tuple] = []
    rows = 1
    for i in order:
        rect, flags, text = texts[i]
        for row in range(2 if stagger and not _is_number(text) else 1):
            r = rect.translated(0, row * (rect.height() + gap))
            grown = r.adjusted(-gap, -gap / 2, gap, gap / 2)
            if not any(grown.intersects(k[0]) for k in kept):
                kept.append((r, flags, text, i))
                rows = max(rows, row + 1)
                break
    return [k[:3] for k in sorted(kept, key=lambda k: k[3])], rows


class TidyAxis(pg.AxisItem):
    """An axis whose tick labels never overlap (see :func:`tidy_labels`; the ticks stay): a
    horizontal axis puts a label that is not a number on a second row rather than leave it out.
    A label at either end may reach a little past the axis rather than be left out, and the
    axis title is shortened rather than cut where the plot is small (:meth:`set_titles`)."""

    _titles: tuple[str, ...] = ()
    _rows = 1
    OVERHANG = 12  # pixels a label at an end may reach past the axis

    def boundingRect(self):
        # pyqtgraph lets end labels overhang only without a grid; these axes have one.
        r = super().boundingRect()
        m = self.OVERHANG
        return r.adjusted(0, -m, 0, m) if self.orientation in ("left", "right") else r.adjusted(-m, 0, m, 0)

    def _updateMaxTextSize(self, x):
        rows = self._rows if self.orientation in ("top", "bottom") else 1
        super()._updateMaxTextSize(x * rows + 3 * (rows - 1))

    def generateDrawSpecs(self, p):
        specs = super().generateDrawSpecs(p)
        if not specs:
            return specs
        axis, ticks, texts = specs
        horizontal = self.orientation in ("top", "bottom")
        tidy, rows = tidy_labels(self._inside_scene(texts), stagger=self.orientation == "bottom")
        if rows != self._rows:  # one more row of labels (or one fewer): the axis grows (shrinks)
            self._rows = rows
            self._updateMaxTextSize(max((r.height() for r, _f, _t in texts), default=0) if horizontal else 0)
        return axis, ticks, tidy

    def _inside_scene(self, texts: list) -> list:
        """The labels that an overhang would take past the edge of the picture: numbers left out,
        other labels moved in."""
        scene = self.scene()
        if scene is None:
            return texts
        area = self.mapRectFromScene(scene.sceneRect())
        out = []
        for rect, flags, text in texts:
            if not area.contains(rect):
                if _is_number(text):
                    continue
                dx = max(0.0, area.left() - rect.left()) + min(0.0, area.right() - rect.right())
                dy = max(0.0, area.top() - rect.top()) + min(0.0, area.bottom() - rect.bottom())
                rect = rect.translated(dx, dy)
            out.append((rect, flags, text))
        return out

    def set_titles(self, *titles: str):
        """The axis title, in forms from the longest to the shortest: the first that fits along
        the axis is shown (a short plot says "v̄ [cells/step]" rather than cut its title)."""
        self._titles = titles
        self._fit_title()

    def resizeEvent(self, ev=None):
        super().resizeEvent(ev)
        self._fit_title()

    def _fit_title(self):
        if not self._titles:
            return
        vertical = self.orientation in ("left", "right")
        length = self.height() if vertical else self.width()
        fm = QtGui.QFontMetricsF(self.label.font())
        margin = 2 * self.label.document().documentMargin() + 2
        fits = [t for t in self._titles if fm.horizontalAdvance(t) + margin <= length]
        title = fits[0] if fits else self._titles[-1]
        if title != self.labelText or not self.label.isVisible():
            self.setLabel(title)
            super().resizeEvent(None)  # centre the new title along the axis


class SpanAxis(pg.AxisItem):
    """A top axis that names spans of the x axis instead of numbering it (the regimes, the
    transitions): each label is centred over the visible part of its span, in full where it fits
    the span and short where it does not, and put on a second row rather than over a neighbour.
    Above the view, the labels never lie on the data and follow the view when it moves."""

    GAP = 5  # pixels between two labels of a row

    def __init__(self):
        super().__init__("top")
        self.spans: list[tuple[float, float, str, str]] = []
        self.setTextPen(pg.mkPen(40, 40, 40))
        self.setStyle(tickLength=0)

    def set_spans(self, spans):
        """``spans``: ``(a, b, full, short)``; a point (a == b) is labelled at it."""
        self.spans = list(spans)
        self.picture = None
        self.update()

    def generateDrawSpecs(self, p):
        bounds = self.mapRectFromParent(self.geometry())
        fm = p.fontMetrics()
        h = fm.height()
        lo, hi = self.range
        rows: list[list[tuple[float, float]]] = []
        texts = []
        scale = bounds.width() / (hi - lo) if hi != lo else 0.0
        for a, b, full, short in self.spans if scale > 0 else ():
            xa = max(bounds.left() + (a - lo) * scale, bounds.left())
            xb = min(bounds.left() + (b - lo) * scale, bounds.right())
            if xb < xa:
                continue  # scrolled out of view
            # In full where it fits its span, else short; on the first row where it is clear of
            # the labels placed before it (in full there, else short there), else on a new row.
            forms = [full, short] if fm.horizontalAdvance(full) + 4 <= xb - xa else [short]
            row = text = None
            for r in range(len(rows) + 1):
                for form in forms:
                    w = fm.horizontalAdvance(form)
                    c = min(max((xa + xb) / 2, bounds.left() + w / 2), bounds.right() - w / 2)
                    x0, x1 = c - w / 2, c + w / 2
                    taken = rows[r] if r < len(rows) else []
                    if all(x1 + self.GAP <= u0 or x0 >= u1 + self.GAP for u0, u1 in taken):
                        row, text = r, form
                        break
                if row is not None:
                    break
            if row == len(rows):
                rows.append([])
            rows[row].append((x0, x1))
            rect = QtCore.QRectF(x0, bounds.bottom() - 2 - (row + 1) * h, w, h)
            flags = QtCore.Qt.AlignmentFlag.AlignCenter | QtCore.Qt.TextFlag.TextDontClip
            texts.append((rect, flags, text))
        height = max(1, len(rows)) * h + 4
        if abs(self.height() - height) > 0.5:
            self.setHeight(height)  # one more row (a narrow view): laid out again once
        axis = (QtGui.QPen(QtCore.Qt.PenStyle.NoPen), bounds.bottomLeft(), bounds.bottomRight())
        return axis, [], texts


class _Sample(ItemSample):
    """A legend sample that does not hide its curve when clicked (a shared legend's sample
    stands for the curves of several panels)."""

    def mouseClickEvent(self, event):
        event.ignore()


class SharedLegend:
    """One legend for panels that show the same curves, in a layout row of its own beside the
    plots (never on the data), with as many columns as fit its width."""

    SPACING = 6

    def __init__(self, layout: pg.GraphicsLayout, row: int, colspan: int):
        self.item = pg.LegendItem(
            labelTextSize="8pt", labelTextColor=(30, 30, 30), horSpacing=self.SPACING, sampleType=_Sample
        )
        self.item.layout.setContentsMargins(0, 0, 0, 0)
        policy = QtWidgets.QSizePolicy.Policy
        self.item.setSizePolicy(policy.Maximum, policy.Maximum)  # as wide as its entries, centred
        layout.addItem(self.item, row=row, col=0, colspan=colspan)
        layout.layout.setAlignment(self.item, QtCore.Qt.AlignmentFlag.AlignHCenter)
        self._key = None
        self.width = 800.0

    def set_entries(self, entries):
        """``entries``: ``(item, name)``, the item giving the sample's pen and symbol."""
        key = tuple((id(item), name) for item, name in entries)
        if key == self._key:
            return
        self._key = key
        self.item.clear()
        for item, name in entries:
            self.item.addItem(item, name)
        self.fit(self.width)

    def fit(self, width: float):
        """As many columns as fit ``width`` pixels."""
        self.width = width
        entries = [20 + self.SPACING + label.item.boundingRect().width() for _, label in self.item.items]
        cols = max(1, len(entries))
        while cols > 1:
            widths = [max(entries[j::cols]) for j in range(cols)]
            if sum(widths) + self.SPACING * (cols - 1) <= width - 16:
                break
            cols -= 1
        self.item.setColumnCount(cols)
        self.item.updateGeometry()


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


def _style(plot: pg.PlotItem, x_label, y_label, title: str | None = None):
    """Axis titles (a text, or texts longest first: the first that fits its axis is shown)."""
    for ax, label in (("bottom", x_label), ("left", y_label)):
        labels = (label,) if isinstance(label, str) else tuple(label)
        axis = plot.getAxis(ax)
        if isinstance(axis, TidyAxis):
            axis.set_titles(*labels)
        else:
            plot.setLabel(ax, labels[0])
    for ax in ("bottom", "left"):
        plain_axis(plot.getAxis(ax))
        plot.getAxis(ax).setPen(pg.mkPen(60, 60, 60))
        plot.getAxis(ax).setTextPen(pg.mkPen(30, 30, 30))
    plot.showGrid(x=True, y=True, alpha=0.15)
    if title:
        plot.setTitle(title, size="10pt", color="#202020")
