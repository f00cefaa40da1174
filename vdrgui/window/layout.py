"""The main window's layout: its geometry and dock state in QSettings (restored only if they fit
this screen), the first launch's dock sizes, and each dock side keeping its share of the width
when the window is resized (Qt gives a change of width to the centre alone).

QSettings holds the layout and the folder last used in a file dialog, never model parameters.
"""

from __future__ import annotations

import os

from PySide6 import QtCore, QtWidgets

from .docks import DOCKS, LEFT, RIGHT, ROW, dock_named, docks_at, every_dock


def open_settings() -> QtCore.QSettings:
    """The app's settings; ``VDRGUI_SETTINGS`` names an ini file instead (tests, portable use)."""
    path = os.environ.get("VDRGUI_SETTINGS")
    if path:
        return QtCore.QSettings(path, QtCore.QSettings.Format.IniFormat)
    return QtCore.QSettings("VDR-TCA", "Explorer")


class WindowLayout:
    """Restores and saves ``window``'s layout and keeps its docks' shares; the window calls
    :meth:`shown` from its ``showEvent`` and :meth:`resized` from its ``resizeEvent``.

    ``size``: a size asked for (``vdrgui --size``); None: the default size fitted to the screen.
    """

    def __init__(self, window: QtWidgets.QMainWindow, settings: QtCore.QSettings, size=None):
        self.window, self.settings = window, settings
        self._shares: dict | None = None  # dock area: (its share of the window's width, width set)
        self._wait_for_maximise = False
        geom = settings.value("window/geometry")
        state = settings.value("window/state")
        self._default = state is None
        restored = geom is not None and window.restoreGeometry(geom)
        if size is not None:
            window.resize(*size)
        elif not restored or not self._fits_screen():
            # A layout saved on a larger screen is not restored as is: the docks' sizes would
            # push the status bar and the dock tabs off this one.
            window.setWindowState(QtCore.Qt.WindowState.WindowNoState)
            window.resize(self.default_size())
            self._default = True
            state = None
        if state is not None:
            window.restoreState(state)
        #: No saved layout was restored: the window's own arrangement of its docks applies.
        self.is_default = self._default
        self._state = b"" if state is None else bytes(state)

    def placed(self, name: str) -> bool:
        """Whether the restored layout placed the dock ``name`` (a layout saved before that
        dock existed did not: the window arranges it as on a first launch)."""
        return name.encode("utf-16-be") in self._state  # Qt saves objectNames as UTF-16

    def tab_late_docks(self) -> None:
        """After the restore: the docks tabbed late (``DockRow.late``: the ring road behind the
        inspector) tabbed as on a first launch, unless the restored layout placed them."""
        for row in DOCKS:
            if row.late and (self.is_default or not self.placed(row.name)):
                front = dock_named(self.window, row.tabbed_with)
                self.window.tabifyDockWidget(front, getattr(self.window, row.attr))
                front.raise_()

    def default_size(self) -> QtCore.QSize:
        """1280 x 800, or less so that the window and its frame fit the screen's free area."""
        area = self.window.screen().availableGeometry()
        # The window manager's frame is not known before the first show: leave room for it.
        return QtCore.QSize(min(1280, area.width() - 16), min(800, area.height() - 40))

    def _fits_screen(self) -> bool:
        area = self.window.screen().availableGeometry()
        frame = self.window.frameGeometry()
        return frame.width() <= area.width() and frame.height() <= area.height()

    def save(self) -> None:
        self.settings.setValue("window/geometry", self.window.saveGeometry())
        self.settings.setValue("window/state", self.window.saveState())
        self.settings.sync()

    def shown(self) -> None:
        w = self.window
        if self._shares is None:  # the first show
            self._shares = {}
            # A restored layout shown maximised: the window manager's first resize brings the
            # window to the size whose dock widths were saved; nothing to scale then.
            full = QtCore.Qt.WindowState.WindowMaximized | QtCore.Qt.WindowState.WindowFullScreen
            self._wait_for_maximise = bool(w.windowState() & full) and not self._default
        if not self._default:
            return
        self._default = False
        self.first_launch_sizes()

    def first_launch_sizes(self) -> None:
        """The first launch's dock sizes: the height and width shared sensibly (also View →
        Reset layout)."""
        w = self.window
        if self._shares:
            self._shares.clear()  # (the shares set by hand go with the layout)
        width, height = w.width(), w.height()
        # The parameters as wide as their fields want (every label beside its field) if that is
        # at most 27 % of the width (the forms' 340 pixels of a 1280-pixel window; on a smaller
        # screen every label goes above its field); the readouts and inspector about a third.
        left, right = docks_at(w, LEFT)[0], docks_at(w, RIGHT)[0]
        wanted = max(d.widget().sizeHint().width() for d in docks_at(w, LEFT))
        bar = w.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
        w.resizeDocks(
            [left, right],
            [min(wanted + bar, round(0.27 * width)), round(0.31 * width)],
            QtCore.Qt.Orientation.Horizontal,
        )
        # The readouts as tall as they need (numbers and both charts), the inspector the rest.
        readouts = w.readout_dock.widget().widget().sizeHint().height()
        column = w.readout_dock.height() + w.inspector_dock.height() or height
        readouts = min(readouts + 4, column // 2)
        w.resizeDocks(
            [w.readout_dock, w.inspector_dock], [readouts, column - readouts], QtCore.Qt.Orientation.Vertical
        )

    def resized(self, event) -> None:
        """Each dock side keeps its share of the width: Qt would give the change to the centre
        alone, and the docks would stay narrow in a maximised window (and be saved so)."""
        w = self.window
        old, new = event.oldSize().width(), event.size().width()
        if old <= 0 or new == old or not w.isVisible() or self._shares is None:
            return
        if self._wait_for_maximise:  # the first resize after a maximised show: see shown
            self._wait_for_maximise = False
            if new > old:
                return
        resized = []  # (area, dock, share)
        docks = every_dock(w)
        for area in (LEFT, RIGHT):
            shown = [d for d in docks if w.dockWidgetArea(d) == area and d.isVisible() and not d.isFloating()]
            if not shown:
                continue
            dock = shown[0]
            before = dock.width()  # Qt kept it as it was, or:
            seen = dock.width_before_window
            if seen is not None and seen[0] == new and seen[1] > 0:  # Qt changed it just now
                before = seen[1]
            share, width_set = self._shares.get(area, (None, None))
            if share is None or abs(before - width_set) > 1:  # resized by hand since
                share = before / old
            resized.append((area, dock, share))
        if resized:
            widths = [round(share * new) for *_, share in resized]
            w.resizeDocks([dock for _, dock, _ in resized], widths, QtCore.Qt.Orientation.Horizontal)
            # The widths the layout gives them (less than asked when the centre is at its least):
            # kept, so that a dock squeezed so keeps its share, and one resized by hand is seen.
            w.layout().activate()
            for area, dock, share in resized:
                self._shares[area] = (share, dock.width())

    def reset(self) -> None:
        """View → Reset layout: the docks and toolbar as on a first launch, sized as then."""
        w = self.window
        arrange_docks(w)
        w.addToolBar(QtCore.Qt.ToolBarArea.TopToolBarArea, w.toolbar)
        w.toolbar.show()
        w.layout().activate()  # (the docks placed before they are sized)
        self.first_launch_sizes()
        QtCore.QTimer.singleShot(0, self.hide_stale_tab_bars)

    def hide_stale_tab_bars(self) -> None:
        """Qt's layout leaves a dock tab bar it made while the docks were being arranged shown,
        though no dock group uses it (behind the docks, unseen, but a window report finds it cut
        across): a bar with no dock right under it is hidden (Qt shows a bar again when it uses it)."""
        w = self.window
        docks = [d for d in w.findChildren(QtWidgets.QDockWidget) if d.isVisible() and not d.isFloating()]
        for bar in w.findChildren(QtWidgets.QTabBar, options=QtCore.Qt.FindChildOption.FindDirectChildrenOnly):
            g = bar.geometry()
            used = any(
                abs(d.geometry().top() - g.bottom() - 1) <= 3 and d.geometry().left() - 3 <= g.left() <= d.geometry().right()
                for d in docks
            )
            if bar.isVisible() and not used:
                bar.hide()


def arrange_docks(w: QtWidgets.QMainWindow, late: bool = True) -> None:
    """The first launch's arrangement of the window ``w``'s docks (:data:`DOCKS`): each at its
    side, tabbed behind the dock its row names (Parameters | Sweep | Phase | Detectors at the
    left, Parameters in front; the readouts above the inspector at the right) and, with ``late``,
    the docks tabbed late too (the ring road behind the inspector); every dock shown and docked
    (the first launch, and View → Reset layout)."""

    def place(dock, area):
        if dock.isFloating():
            dock.setFloating(False)
        w.addDockWidget(area, dock)
        if w.isVisible() and not dock.isVisible():  # (closed by hand; not while building)
            dock.show()

    fronts = []  # the first dock of each tab group, raised
    for row in DOCKS:
        dock = getattr(w, row.attr)
        place(dock, row.area)
        if row.tabbed_with is not None and (late or not row.late):
            w.tabifyDockWidget(dock_named(w, row.tabbed_with), dock)
            front = row
            while front.tabbed_with is not None:
                front = ROW[front.tabbed_with]
            if front not in fronts:
                fronts.append(front)
    for front in fronts:
        getattr(w, front.attr).raise_()
