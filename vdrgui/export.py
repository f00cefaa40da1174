"""Exports of the live view: the diagram as PNG and as data (npz + JSON), the series as CSV, the
detectors' readings, tiles and records as CSV beside it (the files of ``vdr-tca run --detector``),
and widgets as PNG or SVG bytes (the video of a run is :class:`vdrgui.workers.video.VideoJob`).

Data comes from the engine's encodings and writers (``engine.files.tables``, ``engine.files.atomic``), always written atomically.
"""

from __future__ import annotations

import base64
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from engine.files.atomic import AtomicOutputs, sidecar_path
from engine.files.bundles import LocalReadings, write_run
from engine.files.codecs import params_to_dict
from engine.files.tables import history_npz_arrays, provenance, series_csv_lines, series_sidecar
from engine.measure.observables import OPEN_SERIES, SERIES
from engine.models import ModelParameters
from engine.render.palette import rgb_image


def diagram_qimage(rows: np.ndarray, vmax: int, scale: int = 1) -> QtGui.QImage:
    """The diagram coloured by speed, one pixel per cell and step (times ``scale``)."""
    rgb = rgb_image(rows, vmax)
    if scale > 1:
        rgb = np.repeat(np.repeat(rgb, scale, axis=0), scale, axis=1)
    rgb = np.ascontiguousarray(rgb)
    h, w, _ = rgb.shape
    img = QtGui.QImage(rgb.data, w, h, 3 * w, QtGui.QImage.Format.Format_RGB888)
    return img.copy()  # own the pixels


def write_diagram_png(path, rows: np.ndarray, vmax: int, scale: int = 1) -> None:
    with AtomicOutputs() as files:
        files.write_bytes(path, png_bytes(diagram_qimage(rows, vmax, scale)))


def png_bytes(img: QtGui.QImage) -> bytes:
    data = QtCore.QByteArray()
    buffer = QtCore.QBuffer(data)
    buffer.open(QtCore.QIODevice.OpenModeFlag.WriteOnly)
    if not img.save(buffer, "PNG"):
        raise OSError("could not encode PNG")
    buffer.close()
    return bytes(data.data())


def write_diagram_data(path, rows: np.ndarray, params: ModelParameters, first_step: int) -> None:
    """npz (``diagram``, ``first_step``, ``parameters``) and its JSON sidecar."""
    path = Path(path)
    doc = provenance("timespace", None)
    doc.update(
        parameters=params_to_dict(params),
        first_step=first_step,
        rows=int(rows.shape[0]),
        encoding="uint8 steps x cells: 0 empty, 1 + v a vehicle at speed v",
    )
    with AtomicOutputs() as files:
        files.write_npz(path, **history_npz_arrays(rows, params, first_step))
        files.write_sidecar(sidecar_path(path), doc)


def write_series_csv(path, series: np.ndarray, params: ModelParameters, segments: int, road=None) -> None:
    """The live series (the columns of vdrgui.workers.buffer.SERIES_NAMES: step, then the
    observables of engine.measure.observables.SERIES, then an open road's) as CSV + JSON sidecar,
    written as ``vdr-tca run`` writes its series; on ``road`` (engine.models.road.Road) an open
    road's columns (the vehicles on the road, entered, exited) too, and the road in the sidecar."""
    path = Path(path)
    table, doc = _live_series(series, "live-series", params, segments, road)
    with AtomicOutputs() as files:
        files.write_lines(path, series_csv_lines(series[:, 0].astype(np.int64), table))
        files.write_sidecar(sidecar_path(path), doc)


def _live_series(series: np.ndarray, kind: str, params, segments: int, road=None) -> tuple[dict, dict]:
    """The live series' columns by name and their sidecar (``kind``): a ring's observables, and
    on an open ``road`` its vehicles, entered and exited too; a road other than a plain ring in
    the sidecar."""
    table = {name: series[:, 1 + i] for i, name in enumerate(SERIES)}
    fields = {"m2_segments": segments}
    if road is not None and road.open:
        table.update({name: series[:, 1 + len(SERIES) + i] for i, name in enumerate(OPEN_SERIES)})
    if road is not None and not road.empty:
        fields["road"] = road.to_dict()
    doc = series_sidecar(kind, params, **fields)
    if road is not None and road.open:
        doc["columns"].update(OPEN_SERIES)
    return table, doc


def write_local(path, series, params, segments: int, local, road=None) -> dict[str, Path]:
    """The live series to ``path`` (NAME.csv) and the detectors' readings kept by ``local``
    (a :class:`vdrgui.workers.detectors.DetectorReadings`) beside it: NAME.detectors.csv (every
    window kept, the one still filling last), NAME.tiles.csv, NAME.vehicles.csv, with one sidecar
    NAME.json describing them all, written by the writer of ``vdr-tca run``'s files
    (engine.files.bundles.write_run). Returns the local files written, by kind."""
    spec, _params, origin, time = local.state()
    if spec is None:
        raise ValueError("no detectors to export")
    readings = {"detectors": local.points(partial=True), "tiles": local.tiles(), "vehicles": local.records()}
    done, kept = local.windows_kept()
    window = {
        "origin": origin,
        "time": time,
        "complete_windows": done,
        "windows_kept": kept,
        "note": "the live view keeps the latest windows, tile rows and records only; "
        "the detectors' windows start at origin (a reset, a step back or a change of detectors)",
    }
    table, doc = _live_series(series, "live-local", params, segments, road)
    with AtomicOutputs() as files:
        written = write_run(
            files, Path(path), series[:, 0].astype(np.int64), table, doc,
            local=LocalReadings(spec, params, readings, window),
        )  # fmt: skip
    return written


def widget_svg_bytes(widget, title: str = "VDR-TCA Explorer") -> bytes:
    """Render a widget (a plot or a whole figure) to SVG with Qt's SVG generator, at its size,
    so that every SVG renderer (librsvg, QtSvg, browsers) draws it as the PNG of the same view.

    pyqtgraph's own SVGExporter fails on the paths current Qt versions write (pyqtgraph issue
    #3485), so the widget is painted into a QSvgGenerator instead, with what that exporter fixes
    done here:

    - the generator's resolution is the screen's: pyqtgraph caches axes and labels as QPictures
      recorded at that resolution, which play back at 72/96 of their size (axes off the data) on
      the generator's default 72 dpi;
    - the items are in pyqtgraph's export mode: scatter symbols are drawn as paths, not as pixmaps
      cut from an atlas;
    - the curves are drawn with cosmetic pens in data coordinates, which Qt writes as a group
      scaled by the view's transform with ``vector-effect="non-scaling-stroke"``: a renderer
      without that effect (librsvg) strokes them hundreds of pixels wide. The coordinates are
      mapped through those transforms instead (:func:`flatten_svg`), every stroke in the picture's
      pixels.

    Not done: clipping. Qt's SVG Tiny writes none (its SVG 1.1 clips cut the axes in other
    renderers), so what lies beyond a plot's edge is drawn (a curve on the edge shows its whole
    pen width; tests/vdrgui_tests/test_svg_export.py keeps that case as an expected failure).
    """
    from PySide6 import QtSvg

    data = QtCore.QByteArray()
    buffer = QtCore.QBuffer(data)
    buffer.open(QtCore.QIODevice.OpenModeFlag.WriteOnly)
    gen = QtSvg.QSvgGenerator()
    gen.setOutputDevice(buffer)
    gen.setResolution(QtGui.QPicture().logicalDpiX())  # the QPictures' own resolution
    size = widget.size()
    gen.setSize(size)
    gen.setViewBox(QtCore.QRect(0, 0, size.width(), size.height()))
    gen.setTitle(title)
    painter = QtGui.QPainter(gen)
    items = [
        item
        for view in [widget, *widget.findChildren(QtWidgets.QGraphicsView)]
        if isinstance(view, QtWidgets.QGraphicsView) and view.scene() is not None
        for item in view.scene().items()
        if hasattr(item, "setExportMode")
    ]
    for item in items:
        item.setExportMode(True, {"painter": painter, "antialias": True})
    try:
        if isinstance(widget, QtWidgets.QGraphicsView):
            widget.render(painter)  # the scene, at the view's size
        else:  # a widget of several plots: each child painted in place
            QtWidgets.QWidget.render(widget, painter, QtCore.QPoint())
    finally:
        painter.end()
        for item in items:
            item.setExportMode(False)
    buffer.close()
    return flatten_svg(bytes(data.data()))


_SVG = "http://www.w3.org/2000/svg"
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_PATH_TOKEN = re.compile(r"[A-Za-z]|[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _matrix(text: str | None):
    """(a, b, c, d, e, f) of a ``matrix(...)`` transform, None for anything else."""
    if not text or not text.strip().startswith("matrix("):
        return None
    values = [float(v) for v in _NUMBER.findall(text)]
    return tuple(values) if len(values) == 6 else None


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def _mapped_points(text: str, m) -> str:
    a, b, c, d, e, f = m
    xy = [float(v) for v in _NUMBER.findall(text)]
    return " ".join(
        f"{_fmt(a * x + c * y + e)},{_fmt(b * x + d * y + f)}"
        for x, y in zip(xy[0::2], xy[1::2], strict=False)
    )


def _mapped_path(d: str, m) -> str | None:
    """The path ``d`` with its points mapped by ``m``; None if it has a command other than the
    absolute M, L, C, Q, S, T and Z that Qt writes (the element then keeps the transform)."""
    out, pending = [], []
    for token in _PATH_TOKEN.findall(d):
        if token.isalpha():
            if token not in "MLCQSTZz":
                return None
            if len(pending) % 2:
                return None
            if pending:
                out.append(_mapped_points(" ".join(pending), m))
                pending = []
            out.append(token)
        else:
            pending.append(token)
    if len(pending) % 2:
        return None
    if pending:
        out.append(_mapped_points(" ".join(pending), m))
    return " ".join(out)


def _flatten(el, m) -> bool:
    """Map the geometry of one shape by ``m`` in place; False if it cannot be (left to the caller)."""
    a, b, c, d, e, f = m
    tag = el.tag.rsplit("}", 1)[-1]
    if el.get("transform"):
        return False
    if tag == "path":
        mapped = _mapped_path(el.get("d", ""), m)
        if mapped is None:
            return False
        el.set("d", mapped)
    elif tag in ("polyline", "polygon"):
        el.set("points", _mapped_points(el.get("points", ""), m))
    elif tag == "line":
        for xa, ya in (("x1", "y1"), ("x2", "y2")):
            x, y = float(el.get(xa, 0)), float(el.get(ya, 0))
            el.set(xa, _fmt(a * x + c * y + e))
            el.set(ya, _fmt(b * x + d * y + f))
    elif tag == "rect":
        x, y = float(el.get("x", 0)), float(el.get("y", 0))
        w, h = float(el.get("width", 0)), float(el.get("height", 0))
        corners = f"{x},{y} {x + w},{y} {x + w},{y + h} {x},{y + h}"
        for name in ("x", "y", "width", "height", "rx", "ry"):
            el.attrib.pop(name, None)
        el.tag = f"{{{_SVG}}}polygon"
        el.set("points", _mapped_points(corners, m))
    elif tag == "image" and b == c == 0:
        return _image_at_pixels(el, m)
    elif tag in ("ellipse", "circle") and (b == c == 0 or a == d == 0):
        cx, cy = float(el.get("cx", 0)), float(el.get("cy", 0))
        rx = float(el.get("rx", el.get("r", 0)))
        ry = float(el.get("ry", el.get("r", 0)))
        sx, sy = (abs(a), abs(d)) if b == c == 0 else (abs(c), abs(b))
        if a == d == 0:
            rx, ry = ry, rx
        el.attrib.pop("r", None)
        el.tag = f"{{{_SVG}}}ellipse"
        el.set("cx", _fmt(a * cx + c * cy + e))
        el.set("cy", _fmt(b * cx + d * cy + f))
        el.set("rx", _fmt(rx * sx))
        el.set("ry", _fmt(ry * sy))
    else:
        return False
    return True


def _image_at_pixels(el, m) -> bool:
    """An image scaled by ``m`` redrawn at the picture's pixels, as the view paints it (each
    cell a block of whole pixels, no smoothing), placed on whole pixels: every renderer then
    draws it one to one, none blurs the cells. False if it is not an embedded PNG or JPEG."""
    a, _b, _c, d, e, f = m  # b = c = 0
    href_key = next((k for k in el.attrib if k.endswith("href")), None)
    href = el.get(href_key, "") if href_key else ""
    head, _, payload = href.partition(",")
    if not head.startswith("data:image/") or not head.endswith(";base64"):
        return False
    img = QtGui.QImage.fromData(base64.b64decode(payload))
    if img.isNull():
        return False
    x, y = float(el.get("x", 0)), float(el.get("y", 0))
    w, h = float(el.get("width", img.width())), float(el.get("height", img.height()))
    x0, x1 = sorted((round(a * x + e), round(a * (x + w) + e)))
    y0, y1 = sorted((round(d * y + f), round(d * (y + h) + f)))
    if x1 <= x0 or y1 <= y0:
        return False
    if a < 0 or d < 0:  # a map drawn with its first row at the bottom
        img = img.transformed(QtGui.QTransform.fromScale(-1 if a < 0 else 1, -1 if d < 0 else 1))
    scaled = img.scaled(
        x1 - x0,
        y1 - y0,
        QtCore.Qt.AspectRatioMode.IgnoreAspectRatio,
        QtCore.Qt.TransformationMode.FastTransformation,
    )
    el.set(href_key, "data:image/png;base64," + base64.b64encode(png_bytes(scaled)).decode("ascii"))
    for name, value in (("x", x0), ("y", y0), ("width", x1 - x0), ("height", y1 - y0)):
        el.set(name, str(value))
    return True


def flatten_svg(svg: bytes) -> bytes:
    """Qt's SVG with every group transform other than a translation mapped into its shapes'
    coordinates, and no ``vector-effect``: each stroke is then as wide, in the picture's pixels, as
    the pen that drew it, in any renderer (see :func:`widget_svg_bytes`). What cannot be mapped
    (text, an arc) keeps the transform on itself. An image (a diagram, a map) is redrawn at the
    picture's pixels (:func:`_image_at_pixels`) and asks to be scaled without smoothing when the
    SVG is zoomed."""
    ET.register_namespace("", _SVG)
    ET.register_namespace("xlink", "http://www.w3.org/1999/xlink")
    root = ET.fromstring(svg)
    for group in root.iter(f"{{{_SVG}}}g"):
        m = _matrix(group.get("transform"))
        if m is None or m[:4] == (1.0, 0.0, 0.0, 1.0):
            continue  # a translation scales no stroke
        del group.attrib["transform"]
        for el in list(group):
            if not _flatten(el, m):
                own = el.get("transform")
                el.set("transform", f"matrix({','.join(_fmt(v) for v in m)})" + (f" {own}" if own else ""))
    for el in root.iter():
        el.attrib.pop("vector-effect", None)
        if el.tag == f"{{{_SVG}}}image":  # cells as squares, not blurred, as the view draws them
            el.set("image-rendering", "optimizeSpeed")  # (SVG Tiny 1.2, librsvg)
            el.set("style", "image-rendering:pixelated")  # (CSS: browsers)
    return (
        b'<?xml version="1.0" encoding="UTF-8" standalone="no"?>\n'
        + ET.tostring(root, encoding="unicode").encode()
    )


def widget_png_bytes(widget) -> bytes:
    """The widget as it is drawn, as PNG."""
    return png_bytes(widget.grab().toImage())
