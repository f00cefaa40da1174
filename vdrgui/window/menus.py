"""The window's actions, menus and run toolbar, declared as tables: :data:`ACTIONS` (name, text,
what it does, shortcut, tip), :data:`MENUS` and :data:`TOOLBAR` (which entries, in which order),
the Presets menu from the experiments table; and the Help menu's two dialogs.

An entry of a menu or of the toolbar is an action's objectName, a dock's or the toolbar's
objectName (its show/hide action), a toolbar widget's objectName, or None (a separator). What an
action does is a function of the window, so this module holds no state of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from PySide6 import QtCore, QtGui, QtWidgets

from engine import Kind, __version__, experiments, models

from ..docks.phase import PRESET_NAME
from ..docks.phase import PRESETS as PHASE_PRESETS
from .docks import DOCKS

StandardKey = QtGui.QKeySequence.StandardKey


@dataclass(frozen=True)
class Action:
    name: str  # objectName
    text: str
    does: Callable  # does(window), or does(window, checked) when checkable
    shortcut: str | QtGui.QKeySequence.StandardKey | None = None
    tip: str = ""  # tooltip and status tip (the text when empty)
    checkable: bool = False
    checked: bool = False
    live: bool = False  # drives the live engine: enabled once it has started


ACTIONS = (
    Action("actionRun", "Run", lambda w: w.controller.toggle(), "Space", "Run / pause (Space)", live=True),
    Action("actionStep", "Step", lambda w: w.controller.step(1), "Right", "One step (→)", live=True),
    Action(
        "actionBack",
        "Back",
        lambda w: w.controller.step_back(1),
        "Left",
        "One step back, exactly (←); up to 1000 steps",
        live=True,
    ),
    Action(
        "actionStepN",
        "Step N",
        lambda w: w.controller.step(w.step_n.value()),
        tip="Run N steps, then pause",
        live=True,
    ),
    Action(
        "actionBackN",
        "Back N",
        lambda w: w.controller.step_back(w.step_n.value()),
        tip="Go N steps back, exactly",
        live=True,
    ),
    Action(
        "actionReset",
        "Reset",
        lambda w: w.params_dock.request_reset(),
        "R",
        "Apply the parameters and restart from t = 0 (R)",
        live=True,
    ),
    Action(
        "actionFollow",
        "Follow",
        lambda w, on: w.canvas.set_follow(on),
        tip="Keep the newest step in view (panning switches it off)",
        checkable=True,
        checked=True,
    ),
    Action(
        "actionRealUnits",
        "km / s",
        lambda w, on: w.frames.set_real_units(on),
        tip="Axes in km and s instead of cells and steps",
        checkable=True,
    ),
    Action("actionExportPng", "Export diagram as PNG…", lambda w: w.files.export_png_dialog()),
    Action("actionExportData", "Export diagram data (npz)…", lambda w: w.files.export_data_dialog()),
    Action("actionExportSeries", "Export live series (CSV)…", lambda w: w.files.export_series_dialog()),
    Action(
        "actionExportVideo",
        "Export video…",
        lambda w: w.files.export_video_dialog(),
        tip="Record the run from its state now as MP4 or GIF: the time-space diagram growing, or the ring road",
    ),
    Action(
        "actionExportLocal",
        "Export detectors (CSV)…",
        lambda w: w.files.export_local_dialog(),
        tip="The live series with the detectors' readings, tiles and records beside it (NAME.detectors.csv …) + JSON",
    ),
    Action(
        "actionExportPhase",
        "Export phase diagram (CSV)…",
        lambda w: w.files.export_view(Kind.PHASE, "csv"),
        tip="The phase diagram's long CSV, NAME.points.csv (every cell's sweep) and the JSON sidecar: the files "
        "of vdr-tca phase",
    ),
    *(
        Action(
            "preset_phase" if name == PRESET_NAME else f"preset_{name}",
            preset.label,
            lambda w, n=name: w.runs.load_phase_preset(n),
            tip=preset.tip,
        )
        for name, preset in PHASE_PRESETS.items()
    ),
    Action(
        "actionResetLayout",
        "Reset layout",
        lambda w: w.reset_layout(),
        tip="Every dock and the toolbar back where and as large as on the first launch",
    ),
    Action("actionQuit", "Quit", lambda w: w.close(), StandardKey.Quit),
    Action("actionOpenSweep", "Open saved sweep…", lambda w: w.opening.open_sweep_dialog()),
    Action(
        "actionSaveLivePreset",
        "Save live parameters as preset…",
        lambda w: w.opening.save_preset_dialog("live"),
        tip="Save the Parameters dock (the live run's model, seed and transient) as a preset file",
    ),
    Action(
        "actionSaveSweepPreset",
        "Save sweep settings as preset…",
        lambda w: w.opening.save_preset_dialog("sweep"),
        tip="Save the Sweep dock (experiment, densities, families, measurement) as a preset file",
    ),
    Action("actionLoadPreset", "Load preset…", lambda w: w.opening.load_preset_dialog()),
    Action("actionShortcuts", "Keyboard shortcuts", lambda w: show_shortcuts(w), StandardKey.HelpContents),
    Action("actionAbout", "About VDR-TCA Explorer", lambda w: show_about(w)),
)


def _preset_names() -> tuple[str, ...]:
    """``preset_<name>`` for a figure's sweep, ``preset_<name>_<i>`` for its time-space runs."""
    names = []
    for exp in experiments.EXPERIMENTS.values():
        if exp.sweep is not None:
            names.append(f"preset_{exp.name}")
        names += [f"preset_{exp.name}_{i}" for i in range(len(exp.timespace))]
    return tuple(names)


MENUS = (
    (
        "&File",
        "menuFile",
        (
            "actionExportPng",
            "actionExportData",
            "actionExportSeries",
            "actionExportVideo",
            "actionExportLocal",
            "actionExportPhase",
            None,
            "actionOpenSweep",
            "actionSaveLivePreset",
            "actionSaveSweepPreset",
            "actionLoadPreset",
            None,
            "actionQuit",
        ),
    ),
    (
        "&Run",
        "menuRun",
        ("actionRun", "actionStep", "actionBack", "actionStepN", "actionBackN", "actionReset"),
    ),
    (
        "&Presets",
        "menuPresets",
        ("preset_phase", *(f"preset_{n}" for n in PHASE_PRESETS if n != PRESET_NAME), None, *_preset_names()),
    ),
    (
        "&View",
        "menuView",
        (*(row.name for row in DOCKS if row.in_view_menu), "runToolbar", None)
        + ("actionFollow", "actionRealUnits", None, "actionResetLayout"),
    ),
    ("&Help", "menuHelp", ("actionShortcuts", "actionAbout")),
)

TOOLBAR = (
    ("actionRun", "actionStep", "actionBack", None, "stepNSpin", "actionStepN", "actionBackN", None)
    + ("actionReset", None, "speedLabel", "rateCombo", "windowLabel", "windowSpin", None)
    + ("actionFollow", "actionRealUnits")
)

#: The Speed box: (text, steps per second; None: as fast as possible).
RATES = (
    ("1 step/s", 1),
    ("10 steps/s", 10),
    ("30 steps/s", 30),
    ("60 steps/s", 60),
    ("200 steps/s", 200),
    ("1,000 steps/s", 1000),
    ("10,000 steps/s", 10_000),
    ("100,000 steps/s", 100_000),
    ("as fast as possible", None),
)


def build_actions(window) -> dict[str, QtGui.QAction]:
    """Every action of :data:`ACTIONS` and every preset, by objectName; the table's actions are
    the window's too, so their shortcuts work with the menus and the toolbar hidden."""
    actions = {}
    for spec in ACTIONS:
        a = QtGui.QAction(spec.text, window)
        a.setObjectName(spec.name)
        if spec.shortcut:
            a.setShortcut(QtGui.QKeySequence(spec.shortcut))
        a.setCheckable(spec.checkable)
        a.setToolTip(spec.tip or spec.text)
        a.setStatusTip(spec.tip or spec.text)
        if spec.checkable:
            a.toggled.connect(lambda on, f=spec.does: f(window, on))
        else:
            a.triggered.connect(lambda _checked=False, f=spec.does: f(window))
        a.setChecked(spec.checked)
        a.setEnabled(not spec.live)
        window.addAction(a)
        actions[spec.name] = a
    for exp in experiments.EXPERIMENTS.values():
        if exp.sweep is not None:
            a = QtGui.QAction(f"{exp.name}: {exp.title}", window, objectName=f"preset_{exp.name}")
            a.triggered.connect(lambda _c=False, e=exp: window.runs.load_experiment(e))
            actions[a.objectName()] = a
        for i, ts in enumerate(exp.timespace):
            a = QtGui.QAction(f"{exp.name}: {ts.label}", window, objectName=f"preset_{exp.name}_{i}")
            a.triggered.connect(lambda _c=False, t=ts: window.load_timespace_preset(t))
            actions[a.objectName()] = a
    return actions


def live_actions(actions: dict[str, QtGui.QAction]) -> list[QtGui.QAction]:
    """The actions that drive the live engine."""
    return [actions[spec.name] for spec in ACTIONS if spec.live]


def build_toolbar(window, actions: dict[str, QtGui.QAction]) -> QtWidgets.QToolBar:
    """The run toolbar of :data:`TOOLBAR`; its widgets become ``window.step_n``, ``window.rate``
    and ``window.window_steps``."""
    tb = QtWidgets.QToolBar("Run controls")
    tb.setObjectName("runToolbar")
    tb.setMovable(True)
    window.step_n = QtWidgets.QSpinBox(objectName="stepNSpin", toolTip="N for Step N / Back N")
    window.step_n.setRange(1, 1_000_000)
    window.step_n.setValue(100)
    window.rate = QtWidgets.QComboBox(objectName="rateCombo")
    for text, value in RATES:
        window.rate.addItem(text, value)
    window.rate.setCurrentIndex(3)
    window.rate.currentIndexChanged.connect(lambda _i: window.controller.set_rate(window.rate.currentData()))
    window.window_steps = QtWidgets.QSpinBox(objectName="windowSpin", suffix=" steps")
    window.window_steps.setRange(50, 20_000)
    window.window_steps.setValue(580)
    window.window_steps.valueChanged.connect(window.canvas.set_visible_steps)
    window.window_steps.valueChanged.connect(window.frames.redraw_soon)
    widgets = {
        "stepNSpin": window.step_n,
        "speedLabel": QtWidgets.QLabel(" Speed "),
        "rateCombo": window.rate,
        "windowLabel": QtWidgets.QLabel(" Window "),
        "windowSpin": window.window_steps,
    }
    for entry in TOOLBAR:
        if entry is None:
            tb.addSeparator()
        elif entry in widgets:
            tb.addWidget(widgets[entry])
        else:
            tb.addAction(actions[entry])
    # Run and Pause take the same room: the buttons after it do not shift when it changes.
    run_button = tb.widgetForAction(actions["actionRun"])
    widths = []
    for text in ("Pause", "Run"):
        run_button.setText(text)
        widths.append(run_button.sizeHint().width())
    run_button.setMinimumWidth(max(widths))
    return tb


def build_menus(window, actions: dict[str, QtGui.QAction]) -> None:
    """The menu bar of :data:`MENUS` (call once the docks and the toolbar are in the window)."""
    bars = [*window.findChildren(QtWidgets.QDockWidget), *window.findChildren(QtWidgets.QToolBar)]
    shown = {w.objectName(): w.toggleViewAction() for w in bars}
    for title, name, entries in MENUS:
        menu = window.menuBar().addMenu(title)
        menu.setObjectName(name)
        for entry in entries:
            if entry is None:
                menu.addSeparator()
            else:
                menu.addAction(actions[entry] if entry in actions else shown[entry])


#: What the mouse does beside the keys (the Help dialog's rows after the shortcuts).
POINTER_ROWS = (
    ("Click", "a vehicle in the time-space diagram, the ring road or the inspector's strip: inspect it"),
    ("Ctrl+click", "the time-space diagram or the ring road at a cell boundary: a detector there (Detectors dock)"),
    ("Drag, wheel", "pan and zoom the time-space diagram (Follow brings the newest step back)"),
)


def _typed(key) -> bool:
    """Whether a text field takes ``key`` (a character, or a key that moves its cursor)."""
    Key = QtCore.Qt.Key
    return key.value < 0x01000000 or key in (Key.Key_Left, Key.Key_Right, Key.Key_Up, Key.Key_Down, Key.Key_Home, Key.Key_End)


def shortcut_rows(window) -> list[tuple[str, str]]:
    """(keys, what they do) for every action of the window that has a shortcut, then what a key
    of one key does not do (while a text field has the keyboard focus the key goes to the
    field: Space, R and the arrows type or move the cursor there) and :data:`POINTER_ROWS`."""
    rows, single = [], []
    for a in window.findChildren(QtGui.QAction):
        keys = a.shortcut().toString(QtGui.QKeySequence.SequenceFormat.NativeText)
        if keys:
            rows.append((keys, a.toolTip() or a.text().replace("&", "")))
            combo = a.shortcut()[0]
            if a.shortcut().count() == 1 and not combo.keyboardModifiers() and _typed(combo.key()):
                single.append(keys)
    rows = sorted(set(rows))
    if single:
        rows.append(
            (
                ", ".join(sorted(set(single))),
                "not while a text field has the keyboard focus (the key goes to the field): "
                "use the toolbar or the Run menu then",
            )
        )
    return rows + list(POINTER_ROWS)


def show_shortcuts(window) -> None:
    rows = "".join(f"<tr><td><b>{k}</b></td><td>{t}</td></tr>" for k, t in shortcut_rows(window))
    QtWidgets.QMessageBox.information(
        window,
        "Keyboard shortcuts",
        f"<table cellspacing=6>{rows}</table>",
    )


def plugin_lines() -> str:
    """The About text's paragraph on model plugins (engine.models.plugins): the models they add,
    with their packages, and those kept out with why; empty without any."""
    from html import escape

    added = [m for m in models.MODELS.values() if m.plugin is not None]
    lines = [f"{escape(m.name)} ({escape(m.id)}) from {escape(m.package)}" for m in added]
    lines += [escape(s.message()) for s in models.skipped_plugins()]
    return f"<p>Model plugins: {'; '.join(lines)}.</p>" if lines else ""


def show_about(window) -> None:
    QtWidgets.QMessageBox.about(
        window,
        "About VDR-TCA Explorer",
        f"<p><b>VDR-TCA Explorer {__version__}</b></p>"
        "<p>A laboratory for the velocity dependent randomization traffic cellular automaton: "
        "watch it live, step it forwards and back exactly, sweep densities and export every "
        "figure and its data.</p>"
        "<p>The model and the experiments are those of S. Maerivoet and B. De Moor, "
        "<i>Advancing density waves and phase transitions in a velocity dependent "
        "randomization traffic cellular automaton</i>, Physical Review E 70, 016101 (2004), "
        "arXiv:cond-mat/0304126.</p>"
        "<p>Keyboard shortcuts: Help → Keyboard shortcuts (F1).</p>" + plugin_lines(),
    )
