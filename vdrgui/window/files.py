"""What the window writes: the live view's exports (the diagram, its data, the series, the
detectors; a video in the background, with its progress dialog) and a result view's exports.

:class:`Files` works through the window's public parts (its docks, views and controllers); the
formats and the atomic writes are the engine's, the dialogs :mod:`.dialogs`; saved sweeps and
presets are opened and saved by :mod:`.opening`.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtWidgets

from engine.measure.observables import m2_segments

from .. import export
from ..widgets.fields import shown
from ..workers.video import VideoJob
from . import dialogs

#: A result view's exports: what -> (file dialog's title, filter, suffix).
VIEW_EXPORTS = {
    "png": ("Save the view as PNG", "PNG image (*.png)", ".png"),
    "svg": ("Save the view as SVG", "SVG image (*.svg)", ".svg"),
    "csv": ("Save the data (CSV + JSON)", "CSV (*.csv)", ".csv"),
    "sweep": ("Save the whole sweep (re-opens without computing)", "Saved sweep (*.npz)", ".npz"),
}


class Files:
    """The window's file operations; each says what it did in the status bar, or why not in a
    message box, and returns whether it did it."""

    def __init__(self, window):
        self.window = window
        self.video_job: VideoJob | None = None  # the video being written
        self.video_progress: QtWidgets.QProgressDialog | None = None
        self._video_state = None  # the live state a video dialog is open for
        #: The video dialog's answers, or None if cancelled; tests replace it.
        self.ask_video_options = self._ask_video_options

    # -- the live view -------------------------------------------------------------------------
    def diagram_rows(self, whole: bool = False) -> tuple[np.ndarray, int]:
        """The rows on screen (or the whole kept history), and the first row's step."""
        buf = self.window.controller.buffer
        if whole:
            return buf.rows()
        lo, hi = self.window.canvas.visible_range(buf.time, buf.history_span()[0])
        return buf.rows(lo, hi)

    def export_png(self, path, scale: int = 1, whole: bool = False) -> bool:
        rows, _ = self.diagram_rows(whole)
        vmax = self.window.controller.buffer.params.vmax
        return dialogs.written(self.window, export.write_diagram_png, path, rows, vmax, scale)

    def export_data(self, path, whole: bool = True) -> bool:
        rows, first = self.diagram_rows(whole)
        params = self.window.controller.buffer.params
        return dialogs.written(self.window, export.write_diagram_data, path, rows, params, first)

    def export_series(self, path) -> bool:
        buf = self.window.controller.buffer
        return dialogs.written(
            self.window, export.write_series_csv, path, buf.series(), buf.params, m2_segments(buf.params.cells),
            buf.road,
        )

    def export_local(self, path) -> bool:
        """The live series to ``path`` and the detectors' readings beside it (vdrgui.export.write_local)."""
        c = self.window.controller
        if c.local.spec is None:
            self.window.statusBar().showMessage("No detectors to export: apply some in the Detectors dock.", 8000)
            return False
        buf = c.buffer
        segments = m2_segments(buf.params.cells)
        return dialogs.written(
            self.window, export.write_local, path, buf.series(), buf.params, segments, c.local, buf.road
        )

    def export_local_dialog(self):
        if self.window.controller.local.spec is None:
            self.export_local(None)
            return
        title = "Export detectors (series + NAME.detectors.csv …)"
        path = dialogs.save_path(self.window, title, "CSV (*.csv)", "local.csv")
        if path:
            self.export_local(path)

    def export_png_dialog(self):
        path = dialogs.save_path(self.window, "Export time-space diagram", "PNG image (*.png)", "timespace.png")
        if path:
            scale, ok = QtWidgets.QInputDialog.getInt(
                self.window, "Scale", "Pixels per cell and step:", 1, 1, 16
            )
            if ok:
                self.export_png(path, scale)

    def export_data_dialog(self):
        path = dialogs.save_path(self.window, "Export time-space data", "NumPy archive (*.npz)", "timespace.npz")
        if path:
            self.export_data(path)

    def export_series_dialog(self):
        path = dialogs.save_path(self.window, "Export live series", "CSV (*.csv)", "series.csv")
        if path:
            self.export_series(path)

    # -- video -------------------------------------------------------------------------------
    def _ask_video_options(self) -> dict | None:
        w = self.window
        kind = "ring" if shown(w.ring_dock) else "timespace"
        time_now = self._video_state[0] if self._video_state is not None else w.controller.buffer.time
        dialog = dialogs.VideoOptions(w, time_now, kind)
        if dialog.exec() != QtWidgets.QDialog.DialogCode.Accepted:
            return None
        return dialog.values()

    def export_video_dialog(self):
        if self.video_job is not None:
            self.window.statusBar().showMessage("a video is being written; wait for it or cancel it", 5000)
            return
        if self.window.controller.params is None:
            self.window.statusBar().showMessage("nothing to record yet: the engine is starting", 5000)
            return
        # The state the dialog names is the one recorded, however long the dialogs stay open.
        state = self._video_state = self.window.controller.buffer.state()
        options = self.ask_video_options()
        self._video_state = None
        if options is None:
            return
        path = dialogs.video_path(self.window, options["kind"])
        if path:
            self.export_video(path, **options, state=state)

    def export_video(
        self, path, kind: str = "timespace", steps: int = 1000, every: int = 1, fps: float = 25, state=None
    ):
        """Record a video of the live run from its state now (or ``state``, the live buffer's
        ``(time, positions, speeds, record)`` taken earlier; a copy: the live run is not
        touched) in the background, with a progress dialog and Cancel; returns the job (None if
        nothing was started)."""
        w = self.window
        params = w.controller.params
        if params is None or self.video_job is not None:
            return None
        t, x, v, _ = w.controller.buffer.state() if state is None else state
        spec = w.detectors.spec  # the live detectors, marked on the ring
        job = VideoJob(
            params,
            x,
            v,
            path,
            kind=kind,
            steps=steps,
            every=every,
            fps=fps,
            time=t,
            road=w.controller.buffer.road,
            lane=w.controller.buffer.lane,
            detectors=spec.positions if spec is not None else (),
            parent=w,
        )
        frames = len(range(0, steps + 1, every)) + (steps % every != 0)
        dialog = QtWidgets.QProgressDialog(
            f"Writing {Path(path).name}: {steps:,} steps from t = {t}", "Cancel", 0, frames, w
        )
        dialog.setObjectName("videoProgress")
        dialog.setWindowTitle("Export video")
        # Not modal: the window stays usable while the video is written in the background, and
        # a modal dialog's setValue runs the event loop, where the job's finished() would delete
        # the dialog under it.
        dialog.setWindowModality(QtCore.Qt.WindowModality.NonModal)
        dialog.setAutoClose(False)
        dialog.setAutoReset(False)
        dialog.setMinimumDuration(0)
        dialog.canceled.connect(job.cancel)
        def progress(_job, done, total):
            if self.video_progress is not dialog:  # finished already
                return
            dialog.setValue(done)
            if done == total and Path(path).suffix.lower() == ".gif":
                dialog.setLabelText(f"Writing {Path(path).name}: every frame made, now the GIF itself")

        job.progress.connect(progress)
        job.returned.connect(self._video_returned)
        job.failed.connect(self._video_failed)
        job.finished.connect(self._video_finished)
        self.video_job, self.video_progress = job, dialog
        dialog.show()
        job.start()
        return job

    def _video_returned(self, _job, recording):
        if recording is None:
            self.window.statusBar().showMessage("video cancelled: no file written", 8000)
        else:
            self.window.statusBar().showMessage(
                f"saved {recording.path} ({recording.frames:,} frames, {recording.width} × "
                f"{recording.height}, {recording.fps:.3g} frames/s)",
                10000,
            )

    def _video_failed(self, _job, message: str):
        first = message.splitlines()[0] if message else "unknown error"
        if self.window.interactive:
            QtWidgets.QMessageBox.warning(self.window, "Video export failed", first)
        else:
            sys.stderr.write(f"vdrgui: error: video export failed: {first}\n")

    def _video_finished(self, job):
        if self.video_progress is not None:
            self.video_progress.close()
            self.video_progress.deleteLater()
        self.video_job = self.video_progress = None
        job.wait()  # its thread ends right after this last signal
        job.deleteLater()

    def shutdown(self):
        """Cancel a video being written and wait for it (the window closes): no file is left."""
        if self.video_job is not None:
            self.video_job.cancel()
            self.video_job.wait()

    # -- a result view -------------------------------------------------------------------------
    def export_view(self, kind: str, what: str):
        """``what`` of :data:`VIEW_EXPORTS` of the result view ``kind`` (a sweep's kind, or
        ``Kind.PHASE``: the phase diagram's tab), through a dialog."""
        view = self.window.runs.view(kind)
        if view.result is None:
            self.window.statusBar().showMessage("nothing to export yet", 4000)
            return
        title, filt, suffix = VIEW_EXPORTS[what]
        title = view.EXPORT_TITLES.get(what, title)
        path = dialogs.save_path(self.window, title, filt, (view.name or kind) + suffix)
        if path:
            dialogs.written(self.window, getattr(view, f"write_{what}"), path)
