"""The text-clipping checker: :func:`text_problems` finds text in a drawn pyqtgraph scene that is
cut, overlaps other text, or lies on the data.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

#: Pixels of slack before text counts as cut or overlapping (as in vdrgui.report).
SLACK = 1


def _text_rect(item: QtWidgets.QGraphicsTextItem) -> QtCore.QRectF:
    """The scene rectangle of a text item's text (without the document's margin)."""
    m = item.document().documentMargin()
    return item.mapRectToScene(item.boundingRect().adjusted(m, m, -m, -m))


def _ancestor(item, cls):
    while item is not None and not isinstance(item, cls):
        item = item.parentItem()
    return item


def _owner_name(item, owner: str) -> str:
    while item is not None:
        if isinstance(item, QtWidgets.QGraphicsWidget) and item.objectName():
            return f"{owner}/{item.objectName()}"
        item = item.parentItem()
    return owner


def tick_texts(axis: pg.AxisItem) -> list[tuple[QtCore.QRectF, str]]:
    """The tick labels an axis draws, in scene coordinates."""
    rects = getattr(axis, "label_rects", None)
    if callable(rects):
        return [(axis.mapRectToScene(r), t) for r, t in rects()]
    if not axis.style["showValues"] or axis.linkedView() is None:
        return []
    image = QtGui.QImage(4, 4, QtGui.QImage.Format.Format_ARGB32)
    p = QtGui.QPainter(image)
    try:
        if axis.style["tickFont"] is not None:
            p.setFont(axis.style["tickFont"])
        specs = axis.generateDrawSpecs(p)
    finally:
        p.end()
    return [(axis.mapRectToScene(r), t) for r, _f, t in (specs[2] if specs else [])]


def _data_shapes(vb: pg.ViewBox):
    """What a view box shows as data, in scene coordinates: line segments (n x 4) and boxes
    (symbols, bars, arrows, images). Shading, section lines and text are not data."""
    t = vb.childGroup.sceneTransform()
    segments, boxes = [], []

    def scene_xy(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return t.m11() * x + t.m21() * y + t.dx(), t.m12() * x + t.m22() * y + t.dy()

    for item in vb.addedItems:
        if not item.isVisible():
            continue
        if isinstance(item, pg.PlotDataItem):
            x, y = item.getData()
            if x is None or len(x) == 0:
                continue
            sx, sy = scene_xy(x, y)
            if item.curve.isVisible() and item.opts["pen"] is not None and len(sx) > 1:
                seg = np.stack([sx[:-1], sy[:-1], sx[1:], sy[1:]], axis=1)
                segments.append(seg[np.isfinite(seg).all(axis=1)])
            if item.opts["symbol"] is not None:
                r = item.opts["symbolSize"] / 2
                boxes += [QtCore.QRectF(a - r, b - r, 2 * r, 2 * r) for a, b in zip(sx, sy, strict=True)]
        elif isinstance(item, pg.ScatterPlotItem):
            pts = item.data
            sx, sy = scene_xy(pts["x"], pts["y"])
            for a, b, s in zip(sx, sy, pts["size"], strict=True):
                r = (item.opts["size"] if s < 0 else s) / 2
                boxes.append(QtCore.QRectF(a - r, b - r, 2 * r, 2 * r))
        elif isinstance(item, pg.BarGraphItem):
            o = item.opts
            x0 = np.asarray(o["x"], float) - np.asarray(o["width"], float) / 2
            for xl, xr, hgt in zip(x0, x0 + o["width"], np.broadcast_to(o["height"], x0.shape), strict=True):
                if hgt > 0:
                    (ax, ay), (bx, by) = scene_xy([xl, xr], [0, hgt])
                    boxes.append(QtCore.QRectF(QtCore.QPointF(ax, ay), QtCore.QPointF(bx, by)).normalized())
        elif isinstance(item, pg.ImageItem | pg.ArrowItem) and item.boundingRect().isValid():
            if not isinstance(item, pg.ImageItem) or item.image is not None:
                boxes.append(item.sceneBoundingRect())
    seg = np.concatenate(segments) if segments else np.zeros((0, 4))
    return seg, boxes


def _hits_data(r: QtCore.QRectF, seg: np.ndarray, boxes) -> bool:
    """Whether ``r`` (shrunk by the slack) meets a segment or a box."""
    r = r.adjusted(SLACK, SLACK, -SLACK, -SLACK)
    if any(r.intersects(b) for b in boxes):
        return True
    if not len(seg):
        return False
    x0, y0, x1, y1 = seg.T
    near = (
        (np.maximum(x0, x1) >= r.left())
        & (np.minimum(x0, x1) <= r.right())
        & (np.maximum(y0, y1) >= r.top())
        & (np.minimum(y0, y1) <= r.bottom())
    )
    if not near.any():
        return False
    x0, y0, x1, y1 = x0[near], y0[near], x1[near], y1[near]
    corners = ((r.left(), r.top()), (r.right(), r.top()), (r.left(), r.bottom()), (r.right(), r.bottom()))
    side = np.stack([(x1 - x0) * (cy - y0) - (y1 - y0) * (cx - x0) for cx, cy in corners])
    return bool(np.any((side.min(axis=0) <= 0) & (side.max(axis=0) >= 0)))


def _entry(owner, cls, text, needed, available, what) -> dict:
    return {
        "objectName": owner,
        "class": cls,
        "text": text,
        "needed": int(round(needed)),
        "available": int(round(available)),
        "what": what,
    }


def text_problems(view: pg.GraphicsView, owner: str) -> list[dict]:
    """Text that a pyqtgraph widget draws itself and that a reader cannot read in full: cut by
    its plot area (or the widget), overlapping other text, or lying on the data.

    Covers every text item of the scene (titles, axis labels, legend entries, labels in the
    plots) and the tick labels of every axis. Returns ``{objectName, class, text, needed,
    available, what}`` entries (pixels), as :mod:`vdrgui.report` lists them.
    """
    scene = view.scene()
    if scene is None or not view.isVisible():
        return []
    area = view.mapToScene(view.viewport().rect()).boundingRect()
    texts = []  # (text, rect, class, container or None, view box or None, owner item)
    for item in scene.items():
        if not item.isVisible() or item.opacity() == 0:
            continue
        if isinstance(item, QtWidgets.QGraphicsTextItem):
            text = item.toPlainText().strip()
            if not text:
                continue
            rect = _text_rect(item)
            vb = _ancestor(item, pg.ViewBox)
            axis = _ancestor(item, pg.AxisItem)
            container = None
            if vb is not None:
                container = vb.sceneBoundingRect()
            elif axis is not None:  # an axis title must fit along its axis
                a = axis.sceneBoundingRect()
                big = 1e9
                vertical = axis.orientation in ("left", "right")
                container = a.adjusted(-big, 0, big, 0) if vertical else a.adjusted(0, -big, 0, big)
            owner_item = _ancestor(item, pg.LegendItem) or _ancestor(item, pg.TextItem) or axis or item
            texts.append((text, rect, type(owner_item).__name__, container, vb, item))
        elif isinstance(item, pg.AxisItem):
            container = item.mapRectToScene(item.boundingRect())
            for rect, text in tick_texts(item):
                texts.append((text, rect, type(item).__name__ + " tick", container, None, item))
    out = []
    for text, rect, cls, container, _vb, item in texts:
        name = _owner_name(item, owner)
        for box, what in ((container, "cut by its plot area"), (area, "cut by the edge of the view")):
            if box is None:
                continue
            seen = rect.intersected(box)
            if seen.width() + SLACK < rect.width() or seen.height() + SLACK < rect.height():
                horizontal = seen.width() + SLACK < rect.width()
                needed = rect.width() if horizontal else rect.height()
                shown = max(0.0, seen.width() if horizontal else seen.height())
                out.append(_entry(name, cls, text, needed, shown, what))
                break
    for i, (text, rect, cls, _c, _vb, item) in enumerate(texts):
        for other, orect, *_ in texts[i + 1 :]:
            both = rect.intersected(orect)
            if both.width() > SLACK and both.height() > SLACK:
                out.append(
                    _entry(
                        _owner_name(item, owner),
                        cls,
                        text,
                        rect.width(),
                        rect.width() - both.width(),
                        f"overlaps the text '{other}'",
                    )
                )
    shapes = {}
    for text, rect, cls, _c, vb, item in texts:
        if vb is None:
            continue
        if getattr(_ancestor(item, pg.TextItem), "names_the_data", False):
            continue  # a label that names the region it lies on (a phase map's names)
        if vb not in shapes:
            shapes[vb] = _data_shapes(vb)
        if _hits_data(rect.intersected(vb.sceneBoundingRect()), *shapes[vb]):
            out.append(_entry(_owner_name(item, owner), cls, text, rect.width(), 0, "lies on the data"))
    return out
