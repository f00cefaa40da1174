"""The views of sweep results: fundamental diagrams, distributions, order parameters.

Each view draws a :class:`~engine.sweep.result.SweepResult` with the shared panels of
:mod:`vdrgui.plots.panels`, shows the derived values under the plots, and exports what it shows: the
picture as PNG or SVG and the data behind it (CSV + JSON sidecar) from the same result object.
"""

from __future__ import annotations

from pathlib import Path

import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from engine import Kind
from engine.files.atomic import AtomicOutputs
from engine.files.bundles import write_sweep
from engine.files.saved import save_sweep_bytes
from engine.kinds import TITLES
from engine.measure import analysis
from engine.sweep import derived

from .. import export
from ..plots.axes import SharedLegend, settle_view
from ..plots.figure import default_section, legend_entries, sweep_words
from ..plots.panels import DistributionPanel, FundamentalPanel, OrderPanel, SectionPanel, nearest_curve_point
from ..widgets.clipping import text_problems
from ..widgets.notes import empty_or_content


class _Graphics(pg.GraphicsLayoutWidget):
    """The views' plots; ``before_resize(width)`` runs before the layout takes the new size (the
    legend's columns are fitted there: after it, a legend too wide for the new size would hold
    the layout wider than the widget)."""

    before_resize = None

    def resizeEvent(self, ev):
        if self.before_resize is not None:
            self.before_resize(ev.size().width())
        super().resizeEvent(ev)


class ResultsView(QtWidgets.QWidget):
    """Signals: ``point_clicked(curve, point)`` (open that run live), ``export_requested(str)``."""

    point_clicked = QtCore.Signal(int, int)
    export_requested = QtCore.Signal(str)  # 'png', 'svg', 'csv', 'sweep'
    #: The export dialogs' titles that are this tab's own (none: ``vdrgui.window.files.VIEW_EXPORTS``).
    EXPORT_TITLES: dict[str, str] = {}

    #: What an empty view says (before any sweep).
    EMPTY = (
        "No results yet.\n\nStart a sweep in the Sweep dock (its tab is next to Parameters), or pick "
        "one of the paper's figures from the Presets menu: the results appear here."
    )

    #: A sweep of each kind, in words.
    SWEEP_OF = {
        Kind.FUNDAMENTAL: "a fundamental-diagram sweep",
        Kind.DISTRIBUTIONS: "a distributions sweep",
        Kind.ORDER: "an order-parameter sweep",
    }
    #: The presets that are an experiment of each kind (the Presets menu's name of one).
    PRESET_OF = {Kind.FUNDAMENTAL: "fd-normal", Kind.DISTRIBUTIONS: "hist-normal", Kind.ORDER: "m1"}

    def empty_text(self, other_kind: str, name: str = "", measured_distributions: bool = False) -> str:
        """What this view says when it has no result of its own and the last run was a sweep of
        ``other_kind`` (or ``Kind.PHASE``, a phase diagram) named ``name``: what that run did not
        give this view, and how to get it (for every pair of kinds)."""
        last = f"The last sweep{f' ({name})' if name else ''}"
        if other_kind == Kind.PHASE:
            did = f"{last} was a phase diagram (its tab: Phase)"
        else:
            did = f"{last} was {self.SWEEP_OF[other_kind]}"
        how = (
            f'choose Experiment "{TITLES[self.kind].choice}" in the Sweep dock and Start, or pick '
            f'"{self.PRESET_OF[self.kind]}" from the Presets menu.'
        )
        if self.kind == Kind.DISTRIBUTIONS:
            if measured_distributions:
                return (
                    f"No distributions sweep yet.\n\n{did}: its distributions are drawn here only "
                    f"for a distributions sweep. To see them, {how}"
                )
            return (
                f"No distributions yet.\n\n{did} and measured no distributions. To see them, turn "
                f"Distributions on (measure) and {how}"
            )
        if self.kind == Kind.ORDER:
            return f"No order parameters yet.\n\n{did}: M1 and M2 are drawn for {self.SWEEP_OF[Kind.ORDER]}. To see them, {how}"
        return f"No fundamental diagram yet.\n\n{did}: it is drawn for {self.SWEEP_OF[Kind.FUNDAMENTAL]}. To see it, {how}"

    def note_other_run(self, other_kind: str, name: str = "", measured_distributions: bool = False) -> None:
        """A run of another kind ended (or started): a view still without a result of its own
        says why it is empty and what it needs, instead of "No results yet"."""
        if self.result is None and other_kind != self.kind:
            self.empty.setText(self.empty_text(other_kind, name, measured_distributions))

    def __init__(self, kind: str, parent=None):
        super().__init__(parent)
        self.kind = kind
        self.setObjectName(f"results_{kind}")
        # Before any result: a message saying what to do, no empty axes.
        lay, self.empty, self.content, inner = empty_or_content(
            self, self.EMPTY, f"resultsEmpty_{kind}", f"resultsContent_{kind}"
        )
        # The title on a line of its own (wrapped when narrow), the controls under it: side by
        # side, the controls left the title a few letters on a narrow screen.
        self.title = QtWidgets.QLabel("")
        self.title.setObjectName(f"resultsTitle_{kind}")
        self.title.setWordWrap(True)
        self.title.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred)
        inner.addWidget(self.title)
        bar = QtWidgets.QHBoxLayout()
        self.curve_combo = QtWidgets.QComboBox()
        self.curve_combo.setObjectName(f"curveCombo_{kind}")
        self.curve_combo.setToolTip("which curve of the family the maps show")
        self.curve_combo.setVisible(kind == Kind.DISTRIBUTIONS)
        self.curve_combo.currentIndexChanged.connect(lambda _i: self.redraw())
        bar.addWidget(self.curve_combo)
        self.units = QtWidgets.QCheckBox("veh/h, km/h")
        self.units.setObjectName(f"units_{kind}")
        self.units.setToolTip("flow in vehicles/h and speed in km/h (else per step and cells/step)")
        self.units.setVisible(kind == Kind.FUNDAMENTAL)
        self.units.toggled.connect(self._set_units)
        bar.addWidget(self.units)
        bar.addStretch(1)
        for what, text in (("png", "PNG…"), ("svg", "SVG…"), ("csv", "CSV…"), ("sweep", "Save results…")):
            b = QtWidgets.QPushButton(text)
            b.setObjectName(f"export_{kind}_{what}")
            b.setToolTip(
                {
                    "png": "Export the plots as PNG",
                    "svg": "Export the plots as SVG",
                    "csv": "Export the data behind the plots (CSV + JSON)",
                    "sweep": "Save the whole sweep to re-open later",
                }[what]
            )
            b.clicked.connect(lambda _c=False, w=what: self.export_requested.emit(w))
            bar.addWidget(b)
        inner.addLayout(bar)
        self.graphics = _Graphics()
        self.graphics.before_resize = self._fit_legend
        self.graphics.setObjectName(f"graphics_{kind}")
        self.graphics.setBackground("w")
        inner.addWidget(self.graphics, 1)
        self.derived = QtWidgets.QLabel("")
        self.derived.setObjectName(f"derived_{kind}")
        self.derived.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
        self.derived.setWordWrap(True)
        inner.addWidget(self.derived)
        self.result = None
        self.name = ""
        self.sections: list[float] = []
        self.panels: list = []
        self.maps: list = []
        self.section_panels: list = []
        self.legend: SharedLegend | None = None
        # The plots are built when first needed (given a result): a dozen pyqtgraph plots cost
        # half a second, which would delay the window at launch.
        self._built = False
        self._stale = False  # a redraw skipped while hidden
        self._filling_in = False  # the last redraw's: a sweep filling in (or one stopped)
        self.graphics.scene().sigMouseClicked.connect(self._clicked)

    def showEvent(self, event):
        if self.result is not None:
            self.ensure_built()
        if self._stale:  # skipped while filling in (a finished sweep is drawn at once)
            self.redraw(filling_in=True)
        super().showEvent(event)

    def ensure_built(self):
        if not self._built:
            self._built = True
            self._build()

    def _build(self):
        ci = self.graphics.ci
        # One legend for the panels (they show the same curves), in a row above them: inside a
        # plot it would lie on the data.
        self.legend = SharedLegend(ci, row=0, colspan=3 if self.kind == Kind.DISTRIBUTIONS else 2)
        if self.kind == Kind.FUNDAMENTAL:
            self.panels = [
                FundamentalPanel("flow", ci.addPlot(row=1, col=0)),
                FundamentalPanel("speed", ci.addPlot(row=1, col=1)),
            ]
        elif self.kind == Kind.ORDER:
            self.panels = [
                OrderPanel("m1", ci.addPlot(row=1, col=0)),
                OrderPanel("m2", ci.addPlot(row=1, col=1)),
            ]
        else:
            self.maps = [
                DistributionPanel(q, ci.addPlot(row=1, col=i))
                for i, q in enumerate(("speed", "space_gap", "time_gap"))
            ]
            self.section_panels = [
                SectionPanel(q, ci.addPlot(row=2, col=i))
                for i, q in enumerate(("speed", "space_gap", "time_gap"))
            ]
            ci.layout.setRowStretchFactor(1, 3)
            ci.layout.setRowStretchFactor(2, 2)
            self.panels = self.maps + self.section_panels
            self.legend.set_entries(DistributionPanel.map_legend_entries())
        self._fit_legend(self.graphics.width())

    def _fit_legend(self, width: int):
        if self.legend is not None:
            self.legend.fit(width)

    def _set_units(self, on: bool):
        self.ensure_built()
        for p in self.panels:
            if isinstance(p, FundamentalPanel):
                p.set_real_units(on)
        self.redraw()

    def set_result(self, result, name: str = "", sections=(), filling_in: bool = False):
        """Show a (possibly partial) sweep result. ``filling_in``: the sweep is still running
        and will call again soon, so one panel per call is enough (they take turns)."""
        first = self.result is None or self.result.spec != result.spec
        self.result, self.name = result, name
        self.empty.hide()
        self.content.show()
        self.ensure_built()
        if sections:
            self.sections = list(sections)
        elif first:
            self.sections = []
        if first and self.kind == Kind.DISTRIBUTIONS:
            self.curve_combo.blockSignals(True)
            self.curve_combo.clear()
            for i, c in enumerate(result.spec.curves):
                self.curve_combo.addItem(c.label or f"curve {i}")
            self.curve_combo.blockSignals(False)
        # A new sweep is drawn in every panel at once (none keeps the last sweep's curves); its
        # points as they come, one panel per call.
        self.redraw(one_panel=filling_in and not first, filling_in=filling_in)

    def redraw(self, one_panel: bool = False, filling_in: bool | None = None):
        """Draw the result: with ``one_panel`` (a sweep filling in) only the next panel in turn,
        and nothing while hidden; ``filling_in`` (default: ``one_panel``) holds the views still."""
        r = self.result
        if r is None:
            return
        filling_in = one_panel if filling_in is None else filling_in
        if filling_in and not self.isVisible():
            self._stale = True  # a sweep filling in behind another tab: drawn when shown
            return
        self._stale = False
        done, total = int(r.completed.sum()), r.completed.size
        state = "" if done == total else f" — {done} of {total} runs"
        self.title.setText(f"<b>{self.name or 'sweep'}</b>: {sweep_words(r.spec)}{state}")
        if self.kind == Kind.DISTRIBUTIONS:
            curve = max(0, self.curve_combo.currentIndex())
            for p in self.maps:
                p.update(r, curve)
            if not self.sections:
                self.sections = [default_section(r)]
            self.show_sections(self.sections[0])
            self.derived.setText("\n".join(self.derived_lines()))
        else:
            # Derived values (capacity, wave speed, regimes) are drawn once the sweep is done:
            # on partial curves they would jump about, and redrawing them is the slow part.
            finished = done == total
            panels = self.panels
            if one_panel and len(panels) > 1:
                # While the curves fill in, one panel per redraw, in turn: all of them at once
                # would hold the window for one long stretch.
                self._turn = (getattr(self, "_turn", -1) + 1) % len(panels)
                panels = panels[self._turn : self._turn + 1]
            for p in panels:
                p.update(r, with_derived=finished, filling_in=filling_in)
            self._filling_in = filling_in
            self.legend.set_entries(legend_entries(self.panels))
            self.derived.setText("\n".join(self.derived_lines()))
        for vb in self.graphics.scene().items():
            if isinstance(vb, pg.ViewBox):
                settle_view(vb)

    #: The plots of a view whose derived values it shows (engine.sweep.derived).
    PLOTS = {Kind.FUNDAMENTAL: ("kq", "kv"), Kind.ORDER: ("m1", "m2")}

    def derived_lines(self) -> list[str]:
        """The lines under the plots, also the sidecar's ``derived``: the sweep's derived values
        (engine.sweep.derived, once every run is done; else why there are none), then how to use
        the plots."""
        r = self.result
        if self.kind == Kind.DISTRIBUTIONS:
            return [
                "Click a map to choose the density of the histograms below (the dashed green line); "
                "double-click to open that run live."
            ]
        done, total = int(r.completed.sum()), r.completed.size
        if r.spec.open:  # (a density sweep's derived values: none on an open road)
            texts = [f"The current J and the mean density against {r.spec.rate or 'the start'}, one curve per family member."]
        elif done == total:
            texts = derived.lines(r, self.PLOTS[self.kind])
        elif self._filling_in:
            texts = ["Derived values (capacity, wave speed, regimes) appear when the sweep is done."]
        else:  # cancelled (or a saved partial sweep): it will not be done
            texts = [
                f"Stopped with {done} of {total} runs: derived values (capacity, wave speed, "
                "regimes) need every point; start the sweep again to see them."
            ]
        # (no derived value: an empty line first, as the text under the plots has always had)
        text = "\n".join(texts) + "\nClick a point to open that run live; double-click to show the whole plot again."
        return text.splitlines()

    def show_sections(self, k: float):
        r = self.result
        curve = max(0, self.curve_combo.currentIndex())
        for m, s in zip(self.maps, self.section_panels, strict=True):
            actual = s.update(r, k, curve)
            m.show_section(actual)

    # -- interaction -------------------------------------------------------------------------
    def _clicked(self, event):
        if self.result is None or event.button() != QtCore.Qt.MouseButton.LeftButton:
            return
        pos = event.scenePos()
        if event.double() and self.kind != Kind.DISTRIBUTIONS:
            for p in self.panels:  # the "A" button is hidden: this brings the whole plot back
                if p.plot.sceneBoundingRect().contains(pos):
                    p.reset_view()
            return
        if self.kind == Kind.DISTRIBUTIONS:
            for m in self.maps:
                if m.plot.sceneBoundingRect().contains(pos):
                    k = float(m.plot.getViewBox().mapSceneToView(pos).x())
                    if event.double():  # open the run at that density live
                        j = analysis.nearest_point(self.result.densities, k)
                        if self.result.completed[max(0, self.curve_combo.currentIndex()), j].any():
                            self.point_clicked.emit(max(0, self.curve_combo.currentIndex()), j)
                        return
                    self.sections = [k]
                    self.show_sections(k)
                    return
            return
        for p in self.panels:
            if not p.plot.sceneBoundingRect().contains(pos):
                continue
            hit = self.nearest_point(p, p.plot.getViewBox().mapSceneToView(pos))
            if hit is not None:
                self.point_clicked.emit(*hit)
            return

    def nearest_point(self, panel, view_pos) -> tuple[int, int] | None:
        """(curve, point) nearest to a position in the panel's view, within 3 % of the view."""
        return nearest_curve_point(panel, self.result, view_pos)

    # -- checks ------------------------------------------------------------------------------
    def clipped_labels(self) -> list[dict]:
        """Text the plots draw themselves (titles, axis and tick labels, legend entries, labels
        in the plots) that is cut, overlaps other text or lies on the data (vdrgui.report);
        empty axes where a view has nothing to show count too."""
        if not self.isVisible():
            return []
        out = text_problems(self.graphics, self.objectName())
        if self.result is None and self.graphics.isVisible():
            out.append(
                {
                    "objectName": self.graphics.objectName(),
                    "class": type(self.graphics).__name__,
                    "text": self.title.text(),
                    "needed": 0,
                    "available": 0,
                    "what": "empty axes shown before there is a result",
                }
            )
        return out

    # -- export ------------------------------------------------------------------------------
    def write_png(self, path):
        with AtomicOutputs() as files:
            files.write_bytes(path, export.widget_png_bytes(self.graphics))

    def write_svg(self, path):
        with AtomicOutputs() as files:
            files.write_bytes(path, export.widget_svg_bytes(self.graphics, self.name or self.kind))

    def write_csv(self, path):
        """The data behind the view: the sweep table (and for distributions ``*-hist.csv``)."""
        r = self.result
        where = r.backend  # where the app ran it (None: a sweep saved before that was recorded)
        hist = self.kind == Kind.DISTRIBUTIONS
        with AtomicOutputs() as files:
            write_sweep(
                files, Path(path), r, self.kind, None, where and where.get("threads"), backend=where,
                histograms=hist, table_beside=hist, extra={"figure": self.name, "view": self.kind},
                derived=self.derived_lines(),
            )  # fmt: skip

    def write_sweep(self, path):
        with AtomicOutputs() as files:
            files.write_bytes(path, save_sweep_bytes(self.result, {"kind": self.kind, "name": self.name}))
