"""What the window opens and keeps: a saved sweep or phase diagram shown again, the presets saved
and loaded (the Parameters dock's live settings, the Sweep dock's).

:class:`Opening` works through the window's public parts (its docks, views and ``start_live`` /
``runs``); the formats and the atomic writes are the engine's, the dialogs :mod:`.dialogs`.
"""

from __future__ import annotations

from pathlib import Path

from PySide6 import QtWidgets

from engine import Kind
from engine.files.atomic import AtomicOutputs
from engine.files.phase import phase_of_meta
from engine.files.presets import preset_text, read_preset_file
from engine.files.saved import load_sweep
from engine.files.strict import FileFormatError
from engine.sweep.phase import PhaseMaps

from ..workers.live import LiveConfig
from . import dialogs


def _write_text(path, text: str) -> None:
    with AtomicOutputs() as files:
        files.write_text(path, text)


class Opening:
    """The window's saved sweeps and presets; each says what it did in the status bar, or why
    not in a message box, and returns whether it did it."""

    def __init__(self, window):
        self.window = window

    # -- saved sweeps ---------------------------------------------------------------------------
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
        path = dialogs.open_path(self.window, "Open saved sweep", "Saved sweep (*.npz)")
        if path:
            self.open_sweep(path)

    # -- presets --------------------------------------------------------------------------------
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
        if not dialogs.written(w, _write_text, path, text):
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
        path = dialogs.save_path(self.window, title, "Preset (*.json)", f"{what}-preset.json")
        if path:
            self.save_preset(path, what)

    def load_preset_dialog(self):
        path = dialogs.open_path(self.window, "Load preset", "Preset (*.json)")
        if path:
            self.load_preset(path)
