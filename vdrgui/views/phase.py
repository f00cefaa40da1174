"""The *Phase diagram* tab: the map of one derived value over the two parameters (engine.sweep.phase),
cells filling in as they finish, and the fundamental diagram of the cell clicked.

A phase diagram's runs are one ordinary density sweep (``PhaseSpec.sweep``), run by the window's
:class:`~vdrgui.workers.sweeps.SweepController` like any other: its points come here as the
sweep job's ``partial`` signals (:meth:`PhaseView.watch`) and feed an
:class:`engine.sweep.phase.PhaseMaps`, which reduces each cell once its runs are done; the map is
redrawn when the controller says the result has changed (at most 4 times a second). Every number
shown comes from ``engine.sweep.phase`` (the maps, ``cell_values``, ``cell_sweep``) and the panels of
:mod:`vdrgui.plots.panels`; the exports are the files of ``vdr-tca phase`` (``engine.sweep.phase.write_phase``).
"""

from __future__ import annotations

import math

import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from engine import models
from engine.files.atomic import AtomicOutputs
from engine.files.bundles import write_phase
from engine.files.phase import save_phase_bytes
from engine.sweep.derived import OPEN_PHASES
from engine.sweep.phase import QUANTITIES, PhaseMaps, cell_sweep, quantity

from .. import export
from ..plots.axes import SharedLegend
from ..plots.panels import CellPanel, PhaseMapPanel, nearest_curve_point
from ..widgets.clipping import text_problems
from ..widgets.notes import empty_or_content


def _quantity_text(q) -> str:
    return f"{q.label} [{q.unit}]"


def value_text(name: str, value: float) -> str:
    """A cell's value of quantity ``name`` as the view shows it."""
    q = quantity(name)
    if not math.isfinite(value):
        return "not defined"
    if name == "phase":  # an open road's: its name
        return OPEN_PHASES[int(value)]
    if q.unit == "count":
        return f"{value:.0f}"
    return f"{value:.0f} {q.unit}" if abs(value) >= 100 else f"{value:.3f} {q.unit}"


class _Graphics(pg.GraphicsLayoutWidget):
    def __init__(self, name: str):
        super().__init__()
        self.setObjectName(name)
        self.setBackground("w")


class PhaseView(QtWidgets.QWidget):
    """Signals: ``point_clicked(curve, point)`` (a run of the phase's sweep, to open live) and
    ``export_requested(what)`` ('png', 'svg', 'csv')."""

    point_clicked = QtCore.Signal(int, int)
    export_requested = QtCore.Signal(str)
    #: The export dialogs' titles that are this tab's own (``vdrgui.window.files.VIEW_EXPORTS``).
    EXPORT_TITLES = {
        "csv": "Save the phase diagram (CSV, NAME.points.csv + JSON)",
        "sweep": "Save the whole phase diagram (re-opens without computing)",
    }

    EMPTY = (
        "No phase diagram yet.\n\nSet its two axes in the Phase dock (its tab is next to Sweep) and press "
        "Start, or pick Presets → Phase diagram (p0 × p): every cell is a density sweep from a free and "
        "from a jammed start, and the map fills in as the cells finish."
    )
    HINT = (
        "Grey: not computed yet; white: not defined for that cell. Click a cell to see its fundamental "
        "diagram; click a point of that diagram to open the run live."
    )
    CELL = "Click a cell of the map to see its fundamental diagram here."
    OPEN_CELL = "An open road's cell is one run: click a cell to open it live; its values are below the map."
    OPEN_HINT = (
        "Grey: not computed yet. An open road's cell is one run: click a cell for its values and to open "
        "it live. Its phase is maximal current where its current is within the tolerance of the map's "
        "largest, else low or high density by its bulk density (engine.sweep.derived.open_phases)."
    )

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setObjectName("results_phase")
        lay, self.empty, self.content, inner = empty_or_content(
            self, self.EMPTY, "resultsEmpty_phase", "resultsContent_phase"
        )
        self.title = QtWidgets.QLabel("", objectName="resultsTitle_phase")
        self.title.setWordWrap(True)
        self.title.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred)
        inner.addWidget(self.title)
        bar = QtWidgets.QHBoxLayout()
        bar.addWidget(QtWidgets.QLabel("Map of"))
        self.quantity = QtWidgets.QComboBox(objectName="phaseQuantity")
        self.quantity.setToolTip("the derived value the map shows (engine.sweep.phase; its meaning in the tooltip)")
        self._fill_quantities(QUANTITIES)
        # As wide as its longest choice: narrower, the one chosen was cut ("Capacity drop [veh/ste").
        self.quantity.setSizeAdjustPolicy(QtWidgets.QComboBox.SizeAdjustPolicy.AdjustToContents)
        self.quantity.currentIndexChanged.connect(lambda _i: (self.hover.setText(" "), self.redraw_map()))
        bar.addWidget(self.quantity)
        bar.addStretch(1)
        for what, text, tip in (
            ("png", "PNG…", "Export the map and the cell's diagram as PNG"),
            ("svg", "SVG…", "Export the map and the cell's diagram as SVG"),
            ("csv", "CSV…", "Export the phase diagram's data: the long CSV, NAME.points.csv and the JSON sidecar"),
            ("sweep", "Save…", "Save the whole phase diagram (.npz): File → Open saved sweep shows it again"),
        ):
            b = QtWidgets.QPushButton(text, objectName=f"export_phase_{what}", toolTip=tip)
            b.clicked.connect(lambda _c=False, w=what: self.export_requested.emit(w))
            bar.addWidget(b)
        inner.addLayout(bar)
        # The map at the left, the clicked cell's fundamental diagram at the right.
        self.plots = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal, objectName="phasePlots")
        self.plots.setChildrenCollapsible(False)
        self.map_graphics = _Graphics("phaseMapGraphics")
        self.plots.addWidget(self.map_graphics)
        self.cell_stack = QtWidgets.QStackedWidget(objectName="phaseCellStack")
        self.cell_hint = QtWidgets.QLabel(self.CELL, objectName="phaseCellHint")
        self.cell_hint.setWordWrap(True)
        self.cell_hint.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.cell_stack.addWidget(self.cell_hint)
        self.cell_graphics = _Graphics("phaseCellGraphics")
        self._panels = None  # (map, cell legend, cell): made when first needed (_built)
        self.cell_stack.addWidget(self.cell_graphics)
        self.plots.addWidget(self.cell_stack)
        self.plots.setStretchFactor(0, 1)
        self.plots.setStretchFactor(1, 1)
        inner.addWidget(self.plots, 1)
        self.hover = QtWidgets.QLabel(" ", objectName="phaseHover")
        inner.addWidget(self.hover)
        self.derived = QtWidgets.QLabel("", objectName="derived_phase")
        self.derived.setWordWrap(True)
        self.derived.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        inner.addWidget(self.derived)
        self.spec = None
        self.maps: PhaseMaps | None = None
        self.name = ""
        self.job = None  # the sweep job whose points fill the maps
        self.selected: tuple[int, int] | None = None
        self._cell = None  # the selected cell's branches (engine.sweep.phase.cell_sweep)
        self._map_stale = self._cell_stale = False
        self.map_graphics.scene().sigMouseMoved.connect(self._hovered)
        self.map_graphics.scene().sigMouseClicked.connect(self._map_clicked)
        self.cell_graphics.scene().sigMouseClicked.connect(self._cell_clicked)

    def _fill_quantities(self, quantities) -> None:
        """The map's choices: a ring's values, or an open road's (its phase first)."""
        if [self.quantity.itemData(i) for i in range(self.quantity.count())] == [q.name for q in quantities]:
            return
        blocked = self.quantity.blockSignals(True)
        self.quantity.clear()
        for q in quantities:
            self.quantity.addItem(_quantity_text(q), q.name)
            self.quantity.setItemData(self.quantity.count() - 1, q.meaning, QtCore.Qt.ItemDataRole.ToolTipRole)
        if "phase" in [q.name for q in quantities]:
            self.quantity.setCurrentIndex(self.quantity.findData("phase"))
        self.quantity.blockSignals(blocked)

    def _built(self):
        """The map's and the cell's plots, made when first needed (a sixth of the window's
        start-up otherwise, for a tab most sessions never open)."""
        if self._panels is None:
            self._panels = (
                PhaseMapPanel(self.map_graphics.ci.addPlot(row=0, col=0)),
                SharedLegend(self.cell_graphics.ci, row=0, colspan=1),
                CellPanel("flow", self.cell_graphics.ci.addPlot(row=1, col=0)),
            )
        return self._panels

    @property
    def map_panel(self) -> PhaseMapPanel:
        return self._built()[0]

    @property
    def cell_legend(self) -> SharedLegend:
        return self._built()[1]

    @property
    def cell_panel(self) -> CellPanel:
        return self._built()[2]

    def showEvent(self, event):
        self._built()  # shown empty, as it always was: the plots are there
        super().showEvent(event)

    #: From this width on the cell's diagram is beside the map, below it under this width.
    WIDE_PX = 900

    def resizeEvent(self, event):
        super().resizeEvent(event)
        wide = event.size().width() >= self.WIDE_PX
        orientation = QtCore.Qt.Orientation.Horizontal if wide else QtCore.Qt.Orientation.Vertical
        if self.plots.orientation() != orientation:
            self.plots.setOrientation(orientation)
            self.plots.setSizes([1, 1] if wide else [45, 55])  # the diagram's axes need the height

    # -- what is shown -----------------------------------------------------------------------
    @property
    def result(self):
        """The phase's sweep result (every cell's runs; partial while it runs), or None."""
        return None if self.maps is None else self.maps.result

    @property
    def kind(self) -> str:
        return self.quantity.currentData()

    def watch(self, spec, job, name: str = "") -> None:
        """Show the phase diagram ``spec`` whose sweep ``job`` (a SweepJob of ``spec.sweep``) runs:
        its points fill the maps in (an earlier job's are dropped)."""
        self.show_maps(PhaseMaps(spec), name)
        self.job = job
        if job is not None:
            job.partial.connect(self._partial)

    def show_maps(self, maps: PhaseMaps, name: str = "") -> None:
        """Show ``maps`` (its spec, result and finished cells) as they are."""
        new_axes = self.spec is None or (self.spec.x, self.spec.y) != (maps.spec.x, maps.spec.y)
        self.spec, self.maps, self.name, self.job = maps.spec, maps, name, None
        self._fill_quantities(maps.spec.quantities)
        self.cell_hint.setText(self.OPEN_CELL if maps.spec.open else self.CELL)
        self.cell_stack.setVisible(not maps.spec.open)  # (an open road's cell has no diagram: the map takes the width)
        if new_axes:
            self.selected = None
        self.empty.hide()
        self.content.show()
        self.map_panel.set_axes(maps.spec, self._label_of)
        self.redraw_map()
        self.redraw_cell()

    def _partial(self, job, point) -> None:
        if job is not self.job or self.maps is None:
            return
        done = self.maps.add(point)
        self._map_stale = self._map_stale or done is not None
        if self.selected is not None and self.spec.cell_of(point.curve)[:2] == self.selected:
            self._cell_stale = True

    def set_result(self, result, name: str = "", sections=(), filling_in: bool = False) -> None:
        """The sweep controller's result has changed (its ``result_changed``): while it fills in,
        redraw what new points changed; the whole result (finished or cancelled) replaces the
        points gathered, as ``vdr-tca phase`` reduces it."""
        if self.spec is None or result is None:
            return
        if filling_in:
            if self._map_stale:
                self.redraw_map()
            if self._cell_stale:
                self.redraw_cell()
            return
        if result.spec == self.spec.sweep:
            self.show_maps(PhaseMaps(self.spec, result), name or self.name)

    def _label_of(self, name: str) -> tuple[str, ...]:
        """An axis's titles, longest first: the parameter's label in the base model, then its name."""
        schema = models.of(self.spec.base).fields
        field = schema[name] if name in schema else None
        return (field.label, name) if field is not None and field.label != name else (name,)

    def redraw_map(self) -> None:
        if self.maps is None:
            return
        self._map_stale = False
        spec, maps = self.spec, self.maps
        q = quantity(self.kind)
        self.map_panel.update(maps.maps[q.name], maps.done, _quantity_text(q))
        # the phase-name layer: an open road's phases named on the map, whichever value it shows
        self.map_panel.name_regions(maps.maps["phase"] if spec.open else None, OPEN_PHASES)
        self.map_panel.select(self.selected)
        done, cells = int(maps.done.sum()), maps.done.size
        m = spec.measurement
        state = "" if done == cells else f" — {done} of {cells} cells done"
        model = models.of(spec.base).name
        where = (
            f"an open road of L = {spec.base.cells}, start {spec.vehicles[0]} vehicles"
            if spec.open
            else f"K = {spec.base.cells}"
        )
        points = "" if spec.open else f"starts {', '.join(spec.branches)}, {len(spec.vehicles)} densities, "
        self.title.setText(
            f"<b>{self.name or 'phase diagram'}</b>: {model}, {where}, {spec.x.name} × {spec.y.name} "
            f"({spec.shape[0]} × {spec.shape[1]} cells), {points}T0 = {m.transient}, T = {m.steps}, "
            f"{spec.replicas} replica(s){'' if spec.kernel == 'scalar' else f', {spec.kernel} kernel'}{state}"
        )
        self._show_derived()

    def select_cell(self, cell: tuple[int, int] | None) -> None:
        """Show the fundamental diagram of ``cell`` (ix, iy) beside the map."""
        self.selected = cell
        self.map_panel.select(cell)
        self.redraw_cell()

    def redraw_cell(self) -> None:
        self._cell_stale = False
        if self.maps is None or self.selected is None:
            self._cell = None
            self.cell_stack.setCurrentWidget(self.cell_hint)
            self._show_derived()
            return
        ix, iy = self.selected
        if self.spec.open:  # one run, no fundamental diagram: its values below, opened live by a click
            self._cell = None
            self.cell_stack.setCurrentWidget(self.cell_hint)
            self._show_derived()
            return
        self._cell = cell_sweep(self.maps.result, self.spec, ix, iy)
        done = bool(self.maps.done[ix, iy])
        values = {n: float(self.maps.maps[n][ix, iy]) for n in self.maps.maps} if done else None
        self.cell_stack.setCurrentWidget(self.cell_graphics)
        self.cell_panel.update(self._cell, values, filling_in=not done)
        self.cell_panel.plot.setTitle(self._cell_name(ix, iy), size="10pt", color="#202020")
        self.cell_legend.set_entries(self.cell_panel.legend_entries())
        self.cell_legend.fit(self.cell_graphics.width())
        self._show_derived()

    def _cell_name(self, ix: int, iy: int) -> str:
        s = self.spec
        return f"{s.x.name} = {s.x.values[ix]:g}, {s.y.name} = {s.y.values[iy]:g}"

    def derived_lines(self) -> list[str]:
        """The selected cell's values as the line under the map shows them (none without a
        selected cell)."""
        if self.selected is None or self.maps is None:
            return []
        ix, iy = self.selected
        if not self.maps.done[ix, iy]:
            return [f"{self._cell_name(ix, iy)}: still running (its curves fill in)"]
        values = {n: float(self.maps.maps[n][ix, iy]) for n in self.maps.maps}
        shown = ("capacity", "critical_density", "capacity_drop", "hysteresis_width", "wave_speed_kmh")
        if self.spec.open:
            shown = ("phase", "current", "density", "bulk_density", "entry_rate", "exit_rate")
        return [
            f"{self._cell_name(ix, iy)}: "
            + "; ".join(f"{quantity(n).label.lower()} {value_text(n, values[n])}" for n in shown)
        ]

    def _show_derived(self) -> None:
        hint = self.OPEN_HINT if self.spec is not None and self.spec.open else self.HINT
        self.derived.setText("\n".join([*self.derived_lines(), hint]))

    # -- interaction -------------------------------------------------------------------------
    def _hovered(self, pos) -> None:
        cell = None if self.maps is None else self.map_panel.cell_at(pos)
        if cell is None:
            self.hover.setText(" ")
            return
        if cell == self.selected:  # its values are in the line below: not said twice
            self.hover.setText(" ")
            return
        ix, iy = cell
        q = quantity(self.kind)
        if not self.maps.done[ix, iy]:
            value = "not computed yet"
        else:
            value = value_text(q.name, float(self.maps.maps[q.name][ix, iy]))
        self.hover.setText(f"{self._cell_name(ix, iy)}: {q.label.lower()} {value}")

    def _map_clicked(self, event) -> None:
        if self.maps is None or event.button() != QtCore.Qt.MouseButton.LeftButton:
            return
        cell = self.map_panel.cell_at(event.scenePos())
        if cell is not None:
            self.select_cell(cell)
            self._hovered(event.scenePos())
            if self.spec.open and self.maps.result.completed[self.spec.curve(*cell, 0), 0].any():
                self.point_clicked.emit(self.spec.curve(*cell, 0), 0)  # its one run, live

    def _cell_clicked(self, event) -> None:
        if self._cell is None or event.button() != QtCore.Qt.MouseButton.LeftButton:
            return
        pos = event.scenePos()
        plot = self.cell_panel.plot
        if not plot.sceneBoundingRect().contains(pos):
            return
        if event.double():
            self.cell_panel.reset_view()
            return
        hit = nearest_curve_point(self.cell_panel, self._cell, plot.getViewBox().mapSceneToView(pos))
        if hit is not None:
            self.point_clicked.emit(self.spec.curve(*self.selected, hit[0]), hit[1])

    # -- checks and exports ------------------------------------------------------------------
    def clipped_labels(self) -> list[dict]:
        """Text the plots draw themselves that is cut or overlaps (vdrgui.report)."""
        if not self.isVisible():
            return []
        return text_problems(self.map_graphics, self.objectName()) + text_problems(
            self.cell_graphics, self.objectName()
        )

    def write_png(self, path):
        with AtomicOutputs() as files:
            files.write_bytes(path, export.widget_png_bytes(self.plots))

    def write_svg(self, path):
        with AtomicOutputs() as files:
            files.write_bytes(path, export.widget_svg_bytes(self.plots, self.name or "phase diagram"))

    def write_sweep(self, path):
        """The whole phase diagram as a saved sweep (``vdr-tca phase --save``)."""
        with AtomicOutputs() as files:
            files.write_bytes(path, save_phase_bytes(self.spec, self.maps.result, self.name))

    def write_csv(self, path):
        """The files of ``vdr-tca phase --out PATH``: the long table, NAME.points.csv, the sidecar."""
        where = self.maps.result.backend  # where the app ran it (None: not recorded)
        with AtomicOutputs() as files:
            write_phase(files, path, self.spec, self.maps, None, where and where.get("threads"), backend=where)

