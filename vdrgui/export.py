"""Exports of the live view: the diagram as PNG and as data (npz + JSON), the series as CSV, the
detectors' readings, tiles and records as CSV beside it (the files of ``vdr-tca run --detector``),
a video of the run from its current state (:class:`VideoJob`, engine.video).

Data comes from the engine's encodings and writers (``engine.formats``, ``engine.outputs``), always written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from engine.formats import (
    detector_spec_to_dict,
    history_npz_arrays,
    local_path,
    local_table,
    params_to_dict,
    provenance,
    series_csv_lines,
    series_sidecar,
    table_csv_lines,
)
from engine.observables import SERIES
from engine.outputs import AtomicOutputs, sidecar_path
from engine.parameters import ModelParameters
from engine.runs import Cancelled
from engine.simulation import Simulation
from engine.video import record_run

from .colors import rgb_image
from .jobs import Job, JobFailed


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


def write_series_csv(path, series: np.ndarray, params: ModelParameters, segments: int) -> None:
    """The live series (float64[n, 6]: step, then the observables of engine.observables.SERIES)
    as CSV + JSON sidecar, written as ``vdr-tca run`` writes its series."""
    path = Path(path)
    table = {name: series[:, 1 + i] for i, name in enumerate(SERIES)}
    with AtomicOutputs() as files:
        files.write_lines(path, series_csv_lines(series[:, 0].astype(np.int64), table))
        files.write_sidecar(sidecar_path(path), series_sidecar("live-series", params, m2_segments=segments))


def local_files(path, spec) -> dict[str, Path]:
    """The files an export of the local measurements of ``spec`` to ``path`` (NAME.csv) writes
    beside the series and its sidecar, named as ``vdr-tca run`` names them, by kind."""
    kinds = [k for k, on in (("detectors", bool(spec.positions)), ("tiles", spec.tiles is not None),
                             ("vehicles", spec.records)) if on]  # fmt: skip
    return {kind: local_path(path, kind) for kind in kinds}


def write_local(path, series, params, segments: int, local) -> dict[str, Path]:
    """The live series to ``path`` (NAME.csv) and the detectors' readings kept by ``local``
    (a :class:`vdrgui.detector_data.DetectorReadings`) beside it: NAME.detectors.csv (every
    window kept, the one still filling last), NAME.tiles.csv, NAME.vehicles.csv, with one sidecar
    NAME.json describing them all, as ``vdr-tca run --detector ... --out NAME.csv`` writes them.
    Returns the local files written, by kind."""
    path = Path(path)
    spec, _params, origin, time = local.state()
    if spec is None:
        raise ValueError("no detectors to export")
    files_of = local_files(path, spec)
    tables = {"points": local.points(partial=True), "tiles": local.tiles(), "records": local.records()}
    done, kept = local.windows_kept()
    doc = series_sidecar("live-local", params, m2_segments=segments)
    doc["detectors"] = detector_spec_to_dict(spec)
    doc["local_window"] = {
        "origin": origin,
        "time": time,
        "complete_windows": done,
        "windows_kept": kept,
        "note": "the live view keeps the latest windows, tile rows and records only; "
        "the detectors' windows start at origin (a reset, a step back or a change of detectors)",
    }
    doc["local_files"] = {}
    table = {name: series[:, 1 + i] for i, name in enumerate(SERIES)}
    with AtomicOutputs() as files:
        files.write_lines(path, series_csv_lines(series[:, 0].astype(np.int64), table))
        for kind, file in files_of.items():
            data, columns = local_table(kind, params, tables["points"], tables["tiles"], tables["records"])
            files.write_lines(file, table_csv_lines(data, list(columns)))
            doc["local_files"][kind] = {"file": str(file), "columns": columns}
        files.write_sidecar(sidecar_path(path), doc)
    return files_of


def widget_svg_bytes(widget, title: str = "VDR-TCA Explorer") -> bytes:
    """Render a widget (a plot or a whole figure) to SVG with Qt's SVG generator, at its size.

    pyqtgraph's own SVGExporter fails on the paths current Qt versions write (pyqtgraph issue
    #3485), so the widget is painted into a QSvgGenerator instead.
    """
    from PySide6 import QtSvg

    data = QtCore.QByteArray()
    buffer = QtCore.QBuffer(data)
    buffer.open(QtCore.QIODevice.OpenModeFlag.WriteOnly)
    gen = QtSvg.QSvgGenerator()
    gen.setOutputDevice(buffer)
    size = widget.size()
    gen.setSize(size)
    gen.setViewBox(QtCore.QRect(0, 0, size.width(), size.height()))
    gen.setTitle(title)
    painter = QtGui.QPainter(gen)
    if isinstance(widget, QtWidgets.QGraphicsView):
        widget.render(painter)  # the scene, at the view's size
    else:  # a widget of several plots: each child painted in place
        QtWidgets.QWidget.render(widget, painter, QtCore.QPoint())
    painter.end()
    buffer.close()
    return bytes(data.data())


def widget_png_bytes(widget) -> bytes:
    """The widget as it is drawn, as PNG."""
    return png_bytes(widget.grab().toImage())


class VideoJob(Job):
    """A video of the live run from its current state on (engine.video.record_run), in a thread of
    its own (``vdr-video``): a new Simulation of ``params`` (on ``road``) put in the state
    (``positions``, ``speeds``), never the live worker's. ``progress(job, frames done, frames)``; ``returned(job,
    Recording)``, or ``returned(job, None)`` after a cancel (no file is left); ``failed(job,
    message)`` with one line (a bad file name or folder, a full disk)."""

    def __init__(
        self,
        params,
        positions,
        speeds,
        path,
        *,
        kind: str,
        steps: int,
        every: int,
        fps: float,
        time: int = 0,
        road=None,
        detectors=(),
        parent=None,
    ):
        super().__init__("vdr-video", parent)
        self.road = road  # the live run's bottlenecks (engine.road), None: none
        self.detectors = tuple(detectors)  # cell boundaries marked on the ring
        self.time = time  # the live run's step of that state: the frames count from it
        self.params, self.path = params, path
        self.positions, self.speeds = np.asarray(positions).copy(), np.asarray(speeds).copy()
        self.kind, self.steps, self.every, self.fps = kind, steps, every, fps

    def work(self):
        self.started.emit(self, None)
        sim = Simulation(self.params, road=self.road)
        sim.set_state(self.positions, self.speeds, time=self.time)  # the live run goes on
        try:
            return record_run(
                sim,
                self.steps,
                self.path,
                kind=self.kind,
                fps=self.fps,
                every=self.every,
                first_step=self.time,
                detectors=self.detectors,
                progress=lambda done, total: self.progress.emit(self, done, total),
                should_stop=self.stop_requested.is_set,
            )
        except Cancelled:
            return None
        except (ValueError, OSError) as exc:
            raise JobFailed(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
