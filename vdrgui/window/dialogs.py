"""The window's dialogs: the file dialogs in the folder last used (kept in QSettings), the
questions (Yes or No; run on this computer instead), what a video shows (:class:`VideoOptions`),
and a write said in the status bar or, failed, in a message box.

Each takes the window (or the parent of the dialog) it is asked over; none knows a dock or a run.
"""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtWidgets

from engine.files.video import SUFFIXES, fps_note
from engine.schema import VIDEO


def with_suffix_of(path: str, example: str) -> str:
    """``path`` ending in the file type of ``example`` (``.csv`` …), added when it does not: a
    CSV typed as ``x.json`` would otherwise be overwritten by its own sidecar."""
    suffix = Path(example).suffix
    return path if Path(path).suffix.lower() == suffix.lower() else path + suffix


def save_path(window, title: str, filt: str, default_name: str) -> str | None:
    """Our own save dialog in the remembered folder; None if cancelled."""
    w = window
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


def open_path(window, title: str, filt: str) -> str | None:
    """Our own open dialog in the remembered folder; None if cancelled."""
    w = window
    folder = w.settings.value("export/folder", str(Path.home()))
    path, _ = QtWidgets.QFileDialog.getOpenFileName(
        w, title, folder, filt, options=QtWidgets.QFileDialog.Option.DontUseNativeDialog
    )
    return path or None


def video_path(window, kind: str) -> str | None:
    """A save dialog for a video in the remembered folder: MP4 or GIF by the name's ending
    (the chosen filter's when the name has neither); None if cancelled."""
    w = window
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


def written(window, fn, *args) -> bool:
    """``fn(*args)`` (a write to the path ``args[0]``), said in the status bar; an OSError is
    said in a message box. Returns whether it wrote."""
    try:
        fn(*args)
    except OSError as exc:
        QtWidgets.QMessageBox.warning(window, "Export failed", str(exc))
        return False
    window.statusBar().showMessage(f"saved {args[0]}", 5000)
    return True


def ask_yes_no(parent, title: str, question: str) -> bool:
    """Yes or No to ``question``; True: Yes."""
    answer = QtWidgets.QMessageBox.question(parent, title, question)
    return answer == QtWidgets.QMessageBox.StandardButton.Yes


def offer_this_computer(parent, text: str) -> bool:
    """Ask whether to run on this computer instead (``text`` says why); True: yes."""
    box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Icon.Warning, "VDR-TCA Explorer", text, parent=parent)
    here = box.addButton("Run on this computer", QtWidgets.QMessageBox.ButtonRole.AcceptRole)
    box.addButton("Keep the setting", QtWidgets.QMessageBox.ButtonRole.RejectRole)
    box.setDefaultButton(here)
    box.exec()
    return box.clickedButton() is here


#: The video dialog's choices: (text, engine.files.video kind).
VIDEO_KINDS = (("Time-space diagram, growing", "timespace"), ("Ring road (an open road: straight)", "ring"))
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
