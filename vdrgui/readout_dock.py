"""Live readouts: k, mean speed, flow (lattice and real units), M1, M2, and strip charts."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6 import QtCore, QtWidgets

from engine import units

from .canvas import settle_view


class ChartView(pg.PlotWidget):
    """A strip chart that says when it has been repainted."""

    painted = QtCore.Signal()

    def paintEvent(self, event):
        super().paintEvent(event)
        self.painted.emit()


class ReadoutDock(QtWidgets.QDockWidget):
    """Shows the latest step's values and their mean over the charted window."""

    WINDOW = 2000  # steps shown in the strip charts and averaged

    def __init__(self, parent=None):
        super().__init__("Readouts", parent)
        self.setObjectName("readoutDock")
        body = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(body)
        grid = QtWidgets.QGridLayout()
        self.labels: dict[str, QtWidgets.QLabel] = {}
        heads = ["", "now", f"mean of last {self.WINDOW}", "real units"]
        for c, h in enumerate(heads):
            lab = QtWidgets.QLabel(f"<b>{h}</b>")
            grid.addWidget(lab, 0, c)
        rows = [
            ("step", "step t"),
            ("k", "density k"),
            ("speed", "mean speed v̄"),
            ("flow", "flow q"),
            ("m1", "M1"),
            ("m2", "M2"),
        ]
        for r, (key, text) in enumerate(rows, start=1):
            grid.addWidget(QtWidgets.QLabel(text), r, 0)
            for c, col in enumerate(("now", "mean", "real"), start=1):
                lab = QtWidgets.QLabel("–")
                lab.setObjectName(f"readout_{key}_{col}")
                # Fixed widths: a changing number must not re-layout the window 10 times a second.
                lab.setTextFormat(QtCore.Qt.TextFormat.PlainText)
                lab.setMinimumWidth(110 if col == "real" else 80)
                self.labels[f"{key}_{col}"] = lab
                grid.addWidget(lab, r, c)
        lay.addLayout(grid)
        self.flow_plot = ChartView(background="w", enableMenu=False)
        self.flow_plot.setObjectName("flowChart")
        self.speed_plot = ChartView(background="w", enableMenu=False)
        self.speed_plot.setObjectName("speedChart")
        for plot, label in ((self.flow_plot, "q"), (self.speed_plot, "v̄")):
            plot.setMinimumHeight(80)
            plot.setLabel("left", label)
            plot.setMenuEnabled(False)
            plot.setMouseEnabled(x=False, y=False)
            plot.getPlotItem().hideButtons()
            for ax in ("left", "bottom", "top", "right"):  # the hidden ones follow the view too
                plot.getAxis(ax).enableAutoSIPrefix(False)
            lay.addWidget(plot)
        self.speed_plot.setLabel("bottom", "step")
        self.flow_plot.setTitle("flow q [veh/step]", size="8pt")
        self.speed_plot.setTitle("mean speed v̄ [cells/step]", size="8pt")
        # Not x-linked: the two charts are redrawn in turn (see update_chart).
        self.flow_curve = self.flow_plot.plot(pen=pg.mkPen((30, 90, 205), width=1))
        self.speed_curve = self.speed_plot.plot(pen=pg.mkPen((200, 60, 20), width=1))
        for curve in (self.flow_curve, self.speed_curve):
            curve.setDownsampling(auto=True, method="peak")
            curve.setClipToView(True)
        lay.addStretch(1)
        scroll = QtWidgets.QScrollArea()
        scroll.setWidgetResizable(True)
        scroll.setWidget(body)
        self.setWidget(scroll)

    def update_values(self, series: np.ndarray, density: float, segments: int):
        """The numbers and both charts; ``series``: float64[n, 5] (step, flow, speed, m1, m2) of
        the recent steps."""
        self.update_numbers(series, density, segments)
        self.update_chart(series)

    def update_numbers(self, series: np.ndarray, density: float, segments: int):
        """The table of numbers only (``series`` as in :meth:`update_values`)."""
        if series.shape[0] == 0:
            for lab in self.labels.values():
                lab.setText("–")
            return
        last = series[-1]
        mean = np.nanmean(series, axis=0) if series.shape[0] else last
        f = lambda x, d=4: "–" if not np.isfinite(x) else f"{x:.{d}f}"  # noqa: E731
        self.labels["step_now"].setText(f"{int(last[0])}")
        self.labels["step_mean"].setText(f"{int(series[0, 0])}…{int(last[0])}")
        self.labels["step_real"].setText(f"{units.steps_to_seconds(last[0]):.0f} s")
        self.labels["k_now"].setText(f"{density:.4f}")
        self.labels["k_mean"].setText(f"{density:.4f}")
        self.labels["k_real"].setText(f"{units.density_per_km(density):.1f} veh/km")
        for key, col in (("flow", 1), ("speed", 2), ("m1", 3), ("m2", 4)):
            self.labels[f"{key}_now"].setText(f(last[col], 6 if key == "m2" else 4))
            self.labels[f"{key}_mean"].setText(f(mean[col], 6 if key == "m2" else 4))
        self.labels["flow_real"].setText(f"{f(units.flow_vph(mean[1]), 0)} veh/h")
        self.labels["speed_real"].setText(f"{f(units.speed_kmh(mean[2]), 1)} km/h")
        self.labels["m1_real"].setText("")
        self.labels["m2_real"].setText(f"L = {segments} segments")

    def update_chart(self, series: np.ndarray, one: bool = False) -> list[ChartView]:
        """Both charts, or with ``one`` only the next one in turn (while running: each costs
        several ms to repaint, and the window must not be held for long stretches). Returns the
        charts redrawn."""
        charts = ((self.flow_curve, self.flow_plot, 1), (self.speed_curve, self.speed_plot, 2))
        if one:
            self._turn = 1 - getattr(self, "_turn", 1)
            charts = charts[self._turn : self._turn + 1]
        for curve, plot, col in charts:
            curve.setData(series[:, 0], series[:, col])
            settle_view(plot.getViewBox())
        return [plot for _, plot, _ in charts]
