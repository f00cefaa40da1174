"""Live readouts: k, mean speed, flow (lattice and real units), M1, M2, and strip charts."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from engine import units

from ..plots.axes import nice_ticks, settle_view
from ..plots.style import plain_axis
from ..widgets.fields import Dock, DockScrollArea, dock_body
from ..workers.buffer import SERIES_NAMES

#: The readouts' rows of an open road alone (ReadoutDock.set_open), in place of a ring's M1 and M2
#: (the dock keeps its height: on a small screen its charts would scroll away; the series
#: export keeps M1 and M2).
OPEN_ROWS = ("vehicles", "entered", "exited")
RING_ROWS = ("m1", "m2")
#: Where an open road's columns are in the live series (vdrgui.workers.buffer.SERIES_NAMES).
OPEN_COLUMN = {name: SERIES_NAMES.index(name) for name in OPEN_ROWS}


class ChartAxis(pg.AxisItem):
    """A strip chart's axis: labels at least ``spacing_px`` apart, at least two of them (with
    ``steps``: whole step numbers as far apart as the longest is wide, never 1.12102e+08, never
    two alike)."""

    def __init__(self, orientation, spacing_px: float = 20.0, steps: bool = False, **kw):
        super().__init__(orientation, **kw)
        self.spacing_px, self.steps = spacing_px, steps

    def tickSpacing(self, minVal, maxVal, size):
        span = maxVal - minVal
        if not (np.isfinite(span) and span > 0 and size > 0):
            return super().tickSpacing(minVal, maxVal, size)
        apart = self.spacing_px
        if self.steps:  # the longest label and a gap of two digits
            digits = len(f"{max(abs(minVal), abs(maxVal)):.0f}") + 2
            font = self.style["tickFont"] or self.font()
            apart = QtGui.QFontMetricsF(font).horizontalAdvance("0" * digits)
        major, minor = tick_spacing(minVal, maxVal, size, apart)
        if self.steps:
            major, minor = max(major, 1.0), max(minor, 1.0)
        return [(major, 0.0), (minor, 0.0)]

    def tickStrings(self, values, scale, spacing):
        if self.steps:
            return [f"{round(v):d}" for v in values]
        return super().tickStrings(values, scale, spacing)


def tick_spacing(lo: float, hi: float, size: float, apart: float) -> tuple[float, float]:
    """Major and minor spacing (1, 2 or 5 x 10^n) for labels over ``lo`` .. ``hi`` drawn on
    ``size`` pixels: labels at least ``apart`` pixels apart, about one per 2.5 ``apart``, and at
    least two whole labels (not cut at an end) when that spacing allows it."""
    span = hi - lo
    wanted = max(2, int(size // (2.5 * apart)))
    margin = 0.5 * apart / size * span  # a label centred nearer an end than this is cut
    top = math.ceil(math.log10(span))
    best = None
    for e in range(top, top - 4, -1):
        for m in (5, 2, 1):
            step = m * 10.0**e
            if step / span * size < apart:  # denser than that: labels would touch
                return best or nice_ticks(span, size / apart)
            best = step, step / (4 if m == 2 else 5)
            if math.floor((hi - margin) / step) - math.ceil((lo + margin) / step) + 1 >= wanted:
                return best
    return best


class ChartView(pg.PlotWidget):
    """A strip chart that says when it has been repainted."""

    painted = QtCore.Signal()

    def paintEvent(self, event):
        super().paintEvent(event)
        self.painted.emit()


def _width(label: QtWidgets.QLabel, samples) -> int:
    """Pixels for the widest of ``samples`` in ``label``'s font."""
    fm = label.fontMetrics()
    return max(fm.horizontalAdvance(s) for s in samples) + 2 * label.margin() + 2


def _time_text(steps: float) -> str:
    """Model time in real units: seconds, or days from 10^6 s on (at most "115740.7 d" for 10^10
    steps)."""
    seconds = units.steps_to_seconds(steps)
    return f"{seconds:.0f} s" if seconds < 1e6 else f"{seconds / 86400:.1f} d"


class ReadoutDock(Dock):
    """Shows the latest step's values and their mean over the charted window."""

    WINDOW = 2000  # steps shown in the strip charts and averaged

    # The widest text each column shows: every label is given that width once, so a changing
    # number never re-lays out the window (10 times a second while running).
    NOW_SAMPLES = ("0.000000", "–")  # M2 with six decimals
    MEAN_SAMPLES = ("0.000000",)
    REAL_SAMPLES = ("133.3 veh/km", "3600 veh/h", "999.9 km/h", "999999 s", "999999.9 d", "L = 10", "Σ 99999999")
    STEP_SAMPLES = ("0000000000",)  # the step, up to 10^10, across the now and mean columns

    def __init__(self, parent=None):
        super().__init__(parent)
        body, lay = dock_body("readoutBody", 4)
        grid = QtWidgets.QGridLayout()
        grid.setHorizontalSpacing(6)
        grid.setVerticalSpacing(2)
        self.labels: dict[str, QtWidgets.QLabel] = {}
        self.cell_m = units.CELL_LENGTH_M  # metres per cell of the model shown (set_model)
        bold = QtGui.QFont(body.font())
        bold.setBold(True)
        for col, text, span, tip in (
            (1, "now", 1, "the last step"),
            (
                2,
                f"mean of the last {self.WINDOW}",
                2,
                f"the mean over the last {self.WINDOW} steps, and in real units",
            ),
        ):
            head = QtWidgets.QLabel(text)
            head.setObjectName(f"readoutHead_{col}")
            head.setFont(bold)  # a font, not <b>: the label measures the text it draws
            head.setToolTip(tip)
            grid.addWidget(head, 0, col, 1, span)
        rows = [
            ("step", "step t", "the step shown; its time in seconds (1 step = 1 s)"),
            ("k", "density k", "vehicles per cell; per km (7.5 m cells)"),
            ("speed", "speed v̄", "mean speed, cells per step; km/h"),
            ("flow", "flow q", "vehicles per step passing a point; per hour"),
            ("m1", "M1", "order parameter M1 = (1/K) Σ η_i η_i+1"),
            ("m2", "M2", "order parameter M2 over L segments (L = 10, or the largest divisor of K below)"),
            # an open road's (set_open shows them)
            ("vehicles", "on the road n", "open road: the vehicles on the road (its L cells)"),
            ("entered", "entered", "open road: vehicles that entered in the step (at the entry or the on-ramp), "
             "per step over the window, and in all since the start (Σ)"),
            ("exited", "exited", "open road: vehicles that left past the road's end in the step, per step "
             "over the window, and in all since the start (Σ)"),
        ]
        self.names: dict[str, QtWidgets.QLabel] = {}
        for r, (key, text, tip) in enumerate(rows, start=1):
            name = QtWidgets.QLabel(text)
            name.setObjectName(f"readoutName_{key}")
            name.setToolTip(tip)
            self.names[key] = name
            grid.addWidget(name, r, 0)
            columns = [
                ("now", self.NOW_SAMPLES, 1),
                ("mean", self.MEAN_SAMPLES, 1),
                ("real", self.REAL_SAMPLES, 1),
            ]
            if key == "step":  # the step takes the now and mean columns (the header says the mean's)
                columns = [("now", self.STEP_SAMPLES, 2), ("real", self.REAL_SAMPLES, 1)]
            c = 1
            for col, samples, span in columns:
                lab = QtWidgets.QLabel("–")
                lab.setObjectName(f"readout_{key}_{col}")
                lab.setTextFormat(QtCore.Qt.TextFormat.PlainText)
                # A fixed size: a changing number must not re-layout the window 10 times a second
                # (nor even the dock: a widget of fixed size does not ask its layout again).
                lab.setFixedSize(_width(lab, samples), lab.sizeHint().height())
                self.labels[f"{key}_{col}"] = lab
                grid.addWidget(lab, r, c, 1, span)
                c += span
        grid.setColumnStretch(4, 1)  # spare width to the right of the numbers (no column of its own)
        lay.addLayout(grid)
        self.flow_plot = self._chart("flowChart", "flow q [veh/step]", x_labels=False)
        self.speed_plot = self._chart("speedChart", "mean speed v̄ [cells/step]", x_labels=True)
        lay.addWidget(self.flow_plot, 1)
        lay.addWidget(self.speed_plot, 1)
        # Not x-linked: the two charts are redrawn in turn (see update_chart); each is given the
        # same x range explicitly instead.
        self.flow_curve = self.flow_plot.plot(pen=pg.mkPen((30, 90, 205), width=1), antialias=True)
        self.speed_curve = self.speed_plot.plot(pen=pg.mkPen((200, 60, 20), width=1), antialias=True)
        for curve in (self.flow_curve, self.speed_curve):
            curve.setDownsampling(auto=True, method="peak")
            curve.setClipToView(True)
        self.open_road = False
        self._tips = {key: self.names[key].toolTip() for key in self.names}
        # An open road's rows are one more than the ring's they replace: the charts give up that
        # row's height between them (the dock is as tall as on a ring; on 1366 x 768 it just fits).
        self._chart_heights = {c: c.minimumHeight() for c in (self.flow_plot, self.speed_plot)}
        self._row_px = self.names["step"].sizeHint().height() + grid.verticalSpacing()
        self.set_open(False)
        self._turn = 1
        self._pair: np.ndarray | None = None  # the rows the first chart of a turn pair showed
        self.setWidget(DockScrollArea(body))

    def _chart(self, name: str, title: str, x_labels: bool) -> ChartView:
        plot = ChartView(
            background="w",
            enableMenu=False,
            axisItems={
                "left": ChartAxis("left", spacing_px=1.15 * QtGui.QFontMetrics(self.font()).height()),
                "bottom": ChartAxis("bottom", steps=True),
            },
        )
        plot.setObjectName(name)
        plot.setMenuEnabled(False)
        plot.setMouseEnabled(x=False, y=False)
        item = plot.getPlotItem()
        item.hideButtons()
        for ax in ("left", "bottom", "top", "right"):  # the hidden ones follow the view too
            plain_axis(plot.getAxis(ax))
        # Both charts' views start at the same x: a fixed axis width (no re-layout either when
        # the labels change from 0.8 to 0.25).
        left = plot.getAxis("left")
        left.setWidth(QtGui.QFontMetrics(plot.font()).horizontalAdvance("0.0000") + 12)
        bottom = plot.getAxis("bottom")
        if not x_labels:  # the same steps as the chart below: ticks only, labelled there
            bottom.setStyle(showValues=False)
        plot.setTitle(title, size="8pt")
        item.layout.setContentsMargins(2, 2, 8, 2)  # room for the last step label at the right
        view_px = 2 * plot.fontMetrics().height() + 20  # three labels on the left without crowding
        plot.setMinimumHeight(view_px + 22 + (bottom.height() if x_labels else 8))
        plot.setMinimumWidth(160)
        vb = plot.getViewBox()
        vb.enableAutoRange(x=False, y=True)
        return plot

    def set_model(self, cell_m: float):
        """Real units for a model of cells of ``cell_m`` metres (engine.models: Model.cell_length_m)."""
        self.cell_m = cell_m
        self.names["k"].setToolTip(f"vehicles per cell; per km ({cell_m:g} m cells)")

    def set_open(self, on: bool, cells: int = 1):
        """The rows of an open road of ``cells`` cells (the vehicles on it, entered, exited)
        in place of a ring's M1 and M2, or not; its density is then the vehicles on the road
        over L, and the flow its current."""
        self.open_road, self.cells = bool(on), max(1, int(cells))
        for keys, shown in ((OPEN_ROWS, self.open_road), (RING_ROWS, not self.open_road)):
            for key in keys:
                for widget in (self.names[key], *(self.labels[f"{key}_{c}"] for c in ("now", "mean", "real"))):
                    widget.setVisible(shown)
        extra = (len(OPEN_ROWS) - len(RING_ROWS)) * self._row_px if self.open_road else 0
        for chart, height in self._chart_heights.items():
            chart.setMinimumHeight(height - -(-extra // 2))
        self.names["k"].setToolTip(
            self._tips["k"] + ("; open road: the vehicles on the road over its L cells" if on else "")
        )
        self.names["flow"].setToolTip(
            self._tips["flow"] + ("; open road: the current J through the road (its mean over the boundaries)" if on else "")
        )

    def update_values(self, series: np.ndarray, density: float, segments: int, crossed=(0, 0)):
        """The numbers and both charts; ``series``: float64[n, 9] (the columns of
        vdrgui.workers.buffer.SERIES_NAMES: step, flow, speed, m1, m2, stopped, then an open
        road's vehicles, entered, exited) of the recent steps."""
        self.update_numbers(series, density, segments, crossed)
        self.update_chart(series)

    def update_numbers(self, series: np.ndarray, density: float, segments: int, crossed=(0, 0)):
        """The table of numbers only (``series`` as in :meth:`update_values`; ``density``: a
        ring's; on an open road it is read from the vehicles on the road, ``crossed``: the
        vehicles entered and exited since the start)."""
        if series.shape[0] == 0:
            for lab in self.labels.values():
                lab.setText("–")
            return
        last = series[-1]
        with warnings.catch_warnings():  # (a column of NaN: a ring's open-road columns)
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(series, axis=0) if series.shape[0] else last
        f = lambda x, d=4: "–" if not np.isfinite(x) else f"{x:.{d}f}"  # noqa: E731
        self.labels["step_now"].setText(f"{int(last[0])}")
        self.labels["step_real"].setText(_time_text(last[0]))
        k_now = k_mean = density
        if self.open_road and series.shape[1] > OPEN_COLUMN["exited"]:
            n_col, in_col, out_col = (OPEN_COLUMN[n] for n in ("vehicles", "entered", "exited"))
            k_now, k_mean = last[n_col] / self.cells, mean[n_col] / self.cells
            self.labels["vehicles_now"].setText(f(last[n_col], 0))
            self.labels["vehicles_mean"].setText(f(mean[n_col], 1))
            self.labels["vehicles_real"].setText("")
            for key, col, total in (("entered", in_col, crossed[0]), ("exited", out_col, crossed[1])):
                self.labels[f"{key}_now"].setText(f(last[col], 0))
                self.labels[f"{key}_mean"].setText(f(mean[col]))
                self.labels[f"{key}_real"].setText(f"Σ {total}")
        self.labels["k_now"].setText(f(k_now))
        self.labels["k_mean"].setText(f(k_mean))
        self.labels["k_real"].setText(f"{f(units.density_per_km(k_mean, self.cell_m), 1)} veh/km")
        for key, col in (("flow", 1), ("speed", 2), ("m1", 3), ("m2", 4)):
            self.labels[f"{key}_now"].setText(f(last[col], 6 if key == "m2" else 4))
            self.labels[f"{key}_mean"].setText(f(mean[col], 6 if key == "m2" else 4))
        self.labels["flow_real"].setText(f"{f(units.flow_vph(mean[1]), 0)} veh/h")
        self.labels["speed_real"].setText(f"{f(units.speed_kmh(mean[2], self.cell_m), 1)} km/h")
        self.labels["m1_real"].setText("")
        self.labels["m2_real"].setText(f"L = {segments}")

    def update_chart(self, series: np.ndarray, one: bool = False) -> list[ChartView]:
        """Both charts, or with ``one`` only the next one in turn (while running: each costs
        several ms to repaint, and the window must not be held for long stretches). Returns the
        charts redrawn.

        Both charts show the same steps: the second chart of a turn is given the rows the first
        was given (the newer ``series`` waits for the next turn), and each chart's x range is
        set to exactly the steps of its rows. Between the two redraws of a pair the first chart
        is one turn ahead; x-linked charts would repaint each other, in one stretch."""
        charts = ((self.flow_curve, self.flow_plot, 1), (self.speed_curve, self.speed_plot, 2))
        rows = series
        if one:
            self._turn = 1 - self._turn
            charts = charts[self._turn : self._turn + 1]
            pair = self._pair
            if self._turn == 0 or pair is None or pair.shape[0] == 0 or series.shape[0] == 0:
                self._pair = series
            elif series[-1, 0] >= pair[-1, 0]:  # (not after a reset to an earlier step)
                rows = pair
        else:
            self._pair = series
        for curve, plot, col in charts:
            curve.setData(rows[:, 0], rows[:, col])
            vb = plot.getViewBox()
            # No rows (a reset, paused): the old run's steps go too, not only its curve.
            first, last = (float(rows[0, 0]), float(rows[-1, 0])) if rows.shape[0] else (0.0, 1.0)
            vb.setXRange(first, max(last, first + 1.0), padding=0)
            settle_view(vb)
        return [plot for _, plot, _ in charts]
