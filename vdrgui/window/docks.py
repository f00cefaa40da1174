"""The window's docks and central tabs as tables: the one row a dock or a tab needs.

A dock's row (:class:`DockRow`) names the window attribute it is kept in, how it is made from the
window, its objectName and title, the side it docks at on a first launch (and View → Reset
layout), the dock it is tabbed behind there, and whether the View menu lists it (a dock sets
neither its objectName nor its title itself: the window gives it its row's). The window builds its docks from :data:`DOCKS` (:class:`~vdrgui.window.mainwindow.MainWindow`), the layout
arranges and sizes them (:mod:`vdrgui.window.layout`), the View menu lists them
(:mod:`vdrgui.window.menus`), and the display tests raise each in turn. A tab's row
(:class:`TabRow`) names its key (a kind of run, for the tabs that show runs), how it is made, its
full and short title, and whether it is shown from the start. To add a dock: its module in
``vdrgui/docks/`` and one row here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from PySide6 import QtCore, QtWidgets

from engine import Kind

from ..docks.detectors import DetectorDock
from ..docks.inspector import InspectorDock
from ..docks.parameters import ParameterDock
from ..docks.phase import PhaseDock
from ..docks.readouts import ReadoutDock
from ..docks.ring import RingDock
from ..docks.sweep import SweepDock
from ..views.local import LocalView
from ..views.phase import PhaseView
from ..views.results import ResultsView
from ..views.timespace import TimeSpacePage

LEFT = QtCore.Qt.DockWidgetArea.LeftDockWidgetArea
RIGHT = QtCore.Qt.DockWidgetArea.RightDockWidgetArea


@dataclass(frozen=True)
class DockRow:
    attr: str  # the window's attribute
    make: Callable[[QtWidgets.QMainWindow], QtWidgets.QDockWidget]
    name: str  # objectName (the saved layout and the View menu know the dock by it)
    title: str
    area: QtCore.Qt.DockWidgetArea
    tabbed_with: str | None = None  # the objectName of the dock it is tabbed behind
    in_view_menu: bool = True
    #: Tabbed only after a saved layout's restore (and when that layout did not place it): a tab
    #: group made before the restore has the window's minimum size applied to the restored
    #: geometry, which then no longer fits a small screen and is not restored.
    late: bool = False


#: The docks, in the order of the View menu; the first of each side is in front.
DOCKS = (
    DockRow("params_dock", lambda w: ParameterDock(w, live_params=lambda: w.controller.params,
                                                      live_road=lambda: w.controller.buffer.road),
            "parameterDock", "Parameters", LEFT),
    DockRow("sweep_dock", lambda w: SweepDock(w, settings=w.settings), "sweepDock", "Sweep", LEFT, "parameterDock"),
    DockRow("phase_dock", lambda w: PhaseDock(w), "phaseDock", "Phase", LEFT, "sweepDock"),
    DockRow("detector_dock", lambda w: DetectorDock(w.detectors, w), "detectorDock", "Detectors", LEFT, "phaseDock"),
    DockRow("readout_dock", lambda w: ReadoutDock(w), "readoutDock", "Readouts", RIGHT),
    DockRow("inspector_dock", lambda w: InspectorDock(w), "inspectorDock", "Lattice inspector", RIGHT),
    DockRow("ring_dock", lambda w: RingDock(w), "ringDock", "Ring road", RIGHT, "inspectorDock", late=True),
)  # fmt: skip


@dataclass(frozen=True)
class TabRow:
    key: str  # the window's key of the tab (``MainWindow.pages``): a kind of run, or a name
    make: Callable[[], QtWidgets.QWidget]
    title: str
    short: str  # the title when the full ones do not fit
    shown: bool = True  # False: shown once a run of its kind starts


#: The central tabs, left to right.
TABS = (
    TabRow("timespace", TimeSpacePage, "Time-space diagram", "Time-space"),
    TabRow(Kind.FUNDAMENTAL, lambda: ResultsView(Kind.FUNDAMENTAL), "Fundamental diagrams", "Fundamental"),
    TabRow(Kind.DISTRIBUTIONS, lambda: ResultsView(Kind.DISTRIBUTIONS), "Distributions", "Distributions"),
    TabRow(Kind.ORDER, lambda: ResultsView(Kind.ORDER), "Order parameters", "M1, M2"),
    TabRow("local", LocalView, "Local measurements", "Local"),
    # Shown once a phase diagram is started: six tabs do not fit the centre of a small screen.
    TabRow(Kind.PHASE, PhaseView, "Phase diagram", "Phase", shown=False),
)


ROW = {row.name: row for row in DOCKS}


def dock_named(window, name: str):
    """The window's dock of objectName ``name``."""
    return getattr(window, ROW[name].attr)


def docks_at(window, area) -> list:
    """The window's docks that dock at ``area`` on a first launch, in the table's order."""
    return [getattr(window, row.attr) for row in DOCKS if row.area == area]


def every_dock(window) -> list:
    return [getattr(window, row.attr) for row in DOCKS]
