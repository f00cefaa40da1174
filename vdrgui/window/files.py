"""What the window reads and writes: the file dialogs (in the folder last used, kept in
QSettings), the live view's exports (a video in the background, with its progress dialog), a
result view's exports, presets and saved sweeps.

:class:`Files` works through the window's public parts (its docks, views, controllers and
``start_live`` / ``runs.start``); the formats and the atomic writes are the engine's.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtWidgets

from engine import Kind
from engine.files.atomic import AtomicOutputs
from engine.files.phase import phase_of_meta
from engine.files.presets import preset_text, read_preset_file
from engine.files.saved import load_sweep
from engine.files.strict import FileFormatError
from engine.files.video import SUFFIXES, fps_note
from engine.measure.observables import m2_segments
from engine.schema import VIDEO
from engine.sweep.phase import PhaseMaps

from .. import export
from ..widgets.fields import shown
from ..workers.live import LiveConfig
from ..workers.video import VideoJob

#: A result view's exports: what -> (file dialog's title, filter, suffix).
VIEW_EXPORTS = {
    "png": ("Save the view as PNG", "PNG image (*.png)", ".png"),
    "svg": ("Save the view as SVG", "SVG image (*.svg)", ".svg"),
    "csv": ("Save the data (CSV + JSON)", "CSV (*.csv)", ".csv"),
    "sweep": ("Save the whole sweep (re-opens without computing)", "Saved sweep (*.npz)", ".npz"),
}


def with_suffix_of(path: str, example: str) -> str:
    """``path`` ending in the file type of ``example`` (``.csv`` …), added when it does not: a
    CSV typed as ``x.json`` would otherwise be overwritten by its own sidecar."""
    suffix = Path(example).suffix
    return path if Path(path).suffix.lower() == suffix.lower() else path + suffix


def _write_text(path, text: str) -> None:
    with AtomicOutputs() as files:
        files.write_text(path, text)


#: The video dialog's choices: (text, engine.files.video kind).
VIDEO_KINDS = (("Time-space diagram, growing", "timespace"), ("Ring road", "ring"))
VIDEO_FILTERS = {".mp4": "MP4 video (*.mp4)", ".gif": "GIF animation (*.gif)"}


class VideoOptions(QtWidgets.QDialog):
    """What a video shows: the time-space diagram growing or the ring road, how many steps, a
    frame every how many steps, frames per second."""

    def __init__(self, parent, time_now: int, kind: str = "timespace"):
        super().__init__(parent)
        self.setObjectName("videoOptions")
        self.setWindowTitle("Export video")
        form = QtWidgets.QFormLayout(self)
        self.kind = QtWidgets.QComboBox(objectName="videoKind")
        for text, value in VIDEO_KINDS:
            self.kind.addItem(text, value)
        self.kind.setCurrentIndex(max(0, self.kind.findData(kind)))
        self.steps = QtWidgets.QSpinBox(objectName="videoSteps", suffix=" steps")
        self.steps.setRange(1, 1_000_000)
        self.steps.setValue(1000)
        self.every = QtWidgets.QSpinBox(objectName="videoEvery", suffix=" step(s)")
        self.every.setRange(1, 100_000)
        self.fps = QtWidgets.QSpinBox(objectName="videoFps", suffix=" frames/s")
        fps = VIDEO["video_fps"]  # the range and default of vdr-tca run --video-fps
        self.fps.setRange(int(fps.lo), int(fps.hi))
        self.fps.setValue(fps.default)
        form.addRow("Show", self.kind)
        form.addRow("Record", self.steps)
        form.addRow("A frame every", self.every)
        form.addRow("Play at", self.fps)
        # A GIF keeps only 100/n frames/s: said where the rate is chosen (the name's ending, MP4
        # or GIF, comes after this dialog).
        self.fps_note = QtWidgets.QLabel(objectName="videoFpsNote")
        self.fps_note.setWordWrap(True)
        self.fps.valueChanged.connect(self._note_fps)
        self._note_fps(self.fps.value())
        form.addRow("", self.fps_note)
        note = QtWidgets.QLabel(
            f"From the live run's state at t = {time_now} with its parameters, run on in a copy: "
            "the live view goes on untouched. MP4 or GIF by the file name's ending."
        )
        note.setWordWrap(True)
        form.addRow(note)
        buttons = QtWidgets.QDialogButtonBox(
            QtWidgets.QDialogButtonBox.StandardButton.Ok | QtWidgets.QDialogButtonBox.StandardButton.Cancel
        )
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)

    def _note_fps(self, fps: int):
        note = fps_note(fps)
        self.fps_note.setText(
            f"MP4 plays at {fps} frames/s; {note.split('; ')[0]}." if note else f"MP4 and GIF play at {fps} frames/s."
        )

    def values(self) -> dict:
        return {
            "kind": self.kind.currentData(),
            "steps": self.steps.value(),
            "every": self.every.value(),
            "fps": self.fps.value(),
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

    # -- dialogs -------------------------------------------------------------------------------
    def save_path(self, title: str, filt: str, default_name: str) -> str | None:
        """Our own save dialog in the remembered folder; None if cancelled."""
        w = self.window
        folder = w.settings.value("export/folder", str(Path.home()))
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            w,
            title,
            str(Path(folder) / default_name),
            filt,
            options=QtWidgets.QFileDialog.Option.DontUseNativeDialog,
        )
        if not path:
            return None
        w.settings.setValue("export/folder", str(Path(path).parent))
        return with_suffix_of(path, default_name)

    def open_path(self, title: str, filt: str) -> str | None:
        """Our own open dialog in the remembered folder; None if cancelled."""
        w = self.window
        folder = w.settings.value("export/folder", str(Path.home()))
        path, _ = QtWidgets.QFileDialog.getOpenFileName(
            w, title, folder, filt, options=QtWidgets.QFileDialog.Option.DontUseNativeDialog
        )
        return path or None

    def _write(self, fn, *args) -> bool:
        try:
            fn(*args)
        except OSError as exc:
            QtWidgets.QMessageBox.warning(self.window, "Export failed", str(exc))
            return False
        self.window.statusBar().showMessage(f"saved {args[0]}", 5000)
        return True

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
        return self._write(
            export.write_diagram_png, path, rows, self.window.controller.buffer.params.vmax, scale
        )

    def export_data(self, path, whole: bool = True) -> bool:
        rows, first = self.diagram_rows(whole)
        return self._write(export.write_diagram_data, path, rows, self.window.controller.buffer.params, first)

    def export_series(self, path) -> bool:
        buf = self.window.controller.buffer
        return self._write(
            export.write_series_csv, path, buf.series(), buf.params, m2_segments(buf.params.cells)
        )

    def export_local(self, path) -> bool:
        """The live series to ``path`` and the detectors' readings beside it (vdrgui.export.write_local)."""
        c = self.window.controller
        if c.local.spec is None:
            self.window.statusBar().showMessage("No detectors to export: apply some in the Detectors dock.", 8000)
            return False
        buf = c.buffer
        return self._write(export.write_local, path, buf.series(), buf.params, m2_segments(buf.params.cells), c.local)

    def export_local_dialog(self):
        if self.window.controller.local.spec is None:
            self.export_local(None)
            return
        path = self.save_path("Export detectors (series + NAME.detectors.csv …)", "CSV (*.csv)", "local.csv")
        if path:
            self.export_local(path)

    def export_png_dialog(self):
        path = self.save_path("Export time-space diagram", "PNG image (*.png)", "timespace.png")
        if path:
            scale, ok = QtWidgets.QInputDialog.getInt(
                self.window, "Scale", "Pixels per cell and step:", 1, 1, 16
            )
            if ok:
                self.export_png(path, scale)

    def export_data_dialog(self):
        path = self.save_path("Export time-space data", "NumPy archive (*.npz)", "timespace.npz")
        if path:
            self.export_data(path)

    def export_series_dialog(self):
        path = self.save_path("Export live series", "CSV (*.csv)", "series.csv")
        if path:
            self.export_series(path)

    # -- video -------------------------------------------------------------------------------
    def _ask_video_options(self) -> dict | None:
        w = self.window
        kind = "ring" if shown(w.ring_dock) else "timespace"
        time_now = self._video_state[0] if self._video_state is not None else w.controller.buffer.time
        dialog = VideoOptions(w, time_now, kind)
        if dialog.exec() != QtWidgets.QDialog.DialogCode.Accepted:
            return None
        return dialog.values()

    def video_path(self, kind: str) -> str | None:
        """A save dialog for a video in the remembered folder: MP4 or GIF by the name's ending
        (the chosen filter's when the name has neither); None if cancelled."""
        w = self.window
        folder = w.settings.value("export/folder", str(Path.home()))
        path, chosen = QtWidgets.QFileDialog.getSaveFileName(
            w,
            "Export video",
            str(Path(folder) / f"{kind}.mp4"),
            ";;".join(VIDEO_FILTERS.values()),
            options=QtWidgets.QFileDialog.Option.DontUseNativeDialog,
        )
        if not path:
            return None
        w.settings.setValue("export/folder", str(Path(path).parent))
        if Path(path).suffix.lower() not in SUFFIXES:
            path += next((s for s, f in VIDEO_FILTERS.items() if f == chosen), ".mp4")
        return path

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
        path = self.video_path(options["kind"])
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
        path = self.save_path(title, filt, (view.name or kind) + suffix)
        if path:
            self._write(getattr(view, f"write_{what}"), path)

    # -- saved sweeps and presets --------------------------------------------------------------
    def open_sweep(self, path) -> bool:
        """Show a saved sweep (asks first if one is computing); a broken file is refused."""
        w = self.window
        try:
            result, meta = load_sweep(path, with_meta=True)
        except FileFormatError as exc:
            QtWidgets.QMessageBox.warning(w, "Cannot open", str(exc))
            return False
        try:
            phase = phase_of_meta(meta, result)
        except FileFormatError as exc:
            QtWidgets.QMessageBox.warning(w, "Cannot open", f"{path}: {exc}")
            return False
        if not w.runs.may_replace():
            return False
        name = meta.get("name", Path(path).stem)
        if phase is not None:  # a phase diagram (vdr-tca phase --save, or the tab's Save)
            kind = Kind.PHASE
            w.runs.give_way(kind)
            w.phase_view.show_maps(PhaseMaps(phase, result), name)  # first: the controller redraws it
            w.phase_dock.show_spec(phase)
        else:
            kind = meta.get("kind", Kind.FUNDAMENTAL)
            kind = kind if kind in w.views else Kind.FUNDAMENTAL
            w.runs.give_way(kind)  # a phase diagram computing was cancelled: its dock says so
            w.sweep_dock.show_spec(result.spec, kind)
        w.runs.dock(kind).show_opened(Path(path).name, int(result.completed.sum()), result.completed.size)
        w.runs.show_opened(kind, result, name)
        return True

    def open_sweep_dialog(self):
        path = self.open_path("Open saved sweep", "Saved sweep (*.npz)")
        if path:
            self.open_sweep(path)

    def save_preset(self, path, what: str) -> bool:
        """Save the Parameters dock (``what="live"``) or the Sweep dock (``"sweep"``) as a JSON
        preset; the status bar says which, and what it holds. A bad field is shown in its dock."""
        w = self.window
        docks = {"live": w.params_dock, "sweep": w.sweep_dock}
        if what not in docks:
            raise ValueError(f"what must be 'live' or 'sweep', not {what!r}")
        built = docks[what].validate()
        if built is None:
            docks[what].raise_()
            return False
        name = Path(path).stem
        if what == "live":
            p, transient, road = built
            text = preset_text("live", params=p, transient=transient, name=name, road=road)
            summary = f"the live parameters (K = {p.cells}, N = {p.vehicles}, seed {p.seed})"
        else:
            spec, kind = built
            text = preset_text(kind, spec=spec, name=name)
            summary = (
                f"the sweep settings ({kind}: {len(spec.curves)} curve(s) × {len(spec.vehicles)} densities)"
            )
        if not self._write(_write_text, path, text):
            return False
        w.statusBar().showMessage(f"saved {summary} to {path}", 8000)
        return True

    def load_preset(self, path) -> bool:
        """Read a preset; a broken or foreign file is refused with a message and changes nothing."""
        w = self.window
        try:
            preset = read_preset_file(path)  # a regular file, size-capped, strictly checked
        except FileFormatError as exc:  # its message starts with the path
            QtWidgets.QMessageBox.warning(w, "Cannot load preset", str(exc))
            return False
        if preset["kind"] == "live":
            w.tabs.setCurrentIndex(0)
            w.params_dock.show_params(preset["params"], preset["transient"], preset["road"])
            w.start_live(LiveConfig(preset["params"], preset["transient"], road=preset["road"]), run=w.autorun)
            return True
        if not w.runs.may_replace():
            return False
        w.sweep_dock.show_spec(preset["spec"], preset["kind"])
        w.sweep_dock.raise_()
        return w.runs.start(preset["spec"], preset["kind"], preset["name"])

    def save_preset_dialog(self, what: str):
        title = "Save live parameters as preset" if what == "live" else "Save sweep settings as preset"
        path = self.save_path(title, "Preset (*.json)", f"{what}-preset.json")
        if path:
            self.save_preset(path, what)

    def load_preset_dialog(self):
        path = self.open_path("Load preset", "Preset (*.json)")
        if path:
            self.load_preset(path)
