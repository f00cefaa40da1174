"""The live view's frames: what the window draws from the live buffer, and when.

:class:`Frames` owns the display timer, the selected vehicle (its trajectory in the diagram, its
record in the inspector, its pointer on the ring) and the schedule: the diagram, and the ring
road while it is visible, at display rate; the numbers and the
inspector at 10 Hz while running; one strip chart in turn at 5 Hz, each in a paint of its own
after the diagram's; everything at once when paused or stepping; the Local measurements tab,
while shown, as the detectors' readings come (at most twice a second while running). It reads the
:class:`~vdrgui.workers.buffer.LiveBuffer` (copies under its lock) and draws into the views it is given.
"""

from __future__ import annotations

import time

import numpy as np
from PySide6 import QtCore

from engine import models
from engine.measure.diagram import trajectory, vehicle_index
from engine.measure.observables import SERIES, m2_segments

from ..docks.readouts import ReadoutDock
from ..widgets.fields import shown
from ..workers.buffer import SERIES_NAMES


def rate_text(steps, stats: dict, fps: int) -> str:
    """The status bar's rate: the steps run per second (``steps``: (clock, step) over the last
    second), what the engine could run (``stats``: its steps and busy seconds), the frames per
    second. "engine 3,114 steps/s when busy" beside 38 fps at 60 steps/s read like a wrong rate."""
    run = 0.0
    if len(steps) >= 2 and steps[-1][0] > steps[0][0]:
        run = (steps[-1][1] - steps[0][1]) / (steps[-1][0] - steps[0][0])
    could = stats["steps"] / stats["busy_s"] if stats["busy_s"] > 0 else 0
    return f"{run:,.0f} steps/s (the engine could do {could:,.0f}) · {fps} fps"


def entered_at(path: np.ndarray) -> np.ndarray:
    """An open road's trajectory (engine.measure.diagram.trajectory, its cell in each row, -1
    where unknown) cut where it entered: followed back past cell 0 it would wrap to the road's
    end (a higher cell the step before), which no vehicle of an open road came from."""
    path = np.asarray(path).copy()
    known = (path[:-1] >= 0) & (path[1:] >= 0)
    wrapped = np.flatnonzero(known & (path[:-1] > path[1:]))
    if wrapped.size:
        path[: wrapped[-1] + 1] = -1
    return path


class Frames(QtCore.QObject):
    """Redraws the canvas, the readouts, the inspector and the status texts from the live buffer.

    ``chart_redrawn(waiting)``: a strip chart was redrawn; ``waiting``: the diagram's next frame
    waits for that chart's paint (never for a hidden chart, nor for one whose paint never came).
    """

    chart_redrawn = QtCore.Signal(bool)

    def __init__(
        self, controller, canvas, legend, readouts, inspector, status_time, status_rate, parent=None, ring=None,
        local=None,
    ):  # fmt: skip
        super().__init__(parent)
        self.controller, self.canvas, self.legend = controller, canvas, legend
        self.ring = ring  # the ring road view (vdrgui.docks.ring), drawn while it is visible
        self.local = local  # the Local measurements tab (vdrgui.views.local), drawn while shown
        self._local_drawn = 0.0  # when the local tab was drawn last
        self.readouts, self.inspector = readouts, inspector
        self.status_time, self.status_rate = status_time, status_rate
        # As wide as the rate's text gets (a fast model's): the bar is not laid out at each change.
        sample = rate_text([(0.0, 0), (1.0, 100_000)], {"steps": 9_999_999, "busy_s": 1.0}, 60)
        status_rate.setMinimumWidth(status_rate.fontMetrics().horizontalAdvance(sample) + 8)
        self.selected: int | None = None  # the vehicle followed (its index now)
        #: On an open road the indices shift as vehicles enter: the one followed is known by its
        #: place from the front among every vehicle that ever was on the road (the exited ones
        #: first; vehicles never overtake), exact but for an on-ramp's merges ahead of it.
        self._from_front: int | None = None
        self.segments = 10  # L of the live M2 readout
        self.drawn = 0  # frames drawn so far (benchmarks count them)
        self._version = -1  # the buffer's version drawn last (-1: draw at the next tick)
        self._frames: list[float] = []  # when the frames of the last second were drawn
        self._steps: list[tuple[float, int]] = []  # (when, the step drawn) over the last second
        self._slow_refresh = 0.0
        self._chart_tick = False  # a strip chart on every other 10 Hz tick
        self._chart_after_paint = False  # a chart to redraw once the diagram's frame is painted
        self._chart_in_flight: float | None = None  # a chart redrawn, its paint not yet done
        self._chart_waited = None  # ... that chart
        self._charts_unpainted: set = set()  # charts whose last paint never came (scrolled away)
        canvas.painted.connect(self._diagram_painted)
        for chart in (readouts.flow_plot, readouts.speed_plot):
            chart.painted.connect(lambda chart=chart: self._chart_painted(chart))
        canvas.cell_clicked.connect(self.select_at)
        if ring is not None:
            ring.cell_clicked.connect(lambda cell: self.select_near(cell, ring.click_tolerance))
        canvas.follow_changed.connect(self.redraw_soon)
        canvas.plot.getViewBox().sigRangeChanged.connect(self._view_moved)
        controller.running_changed.connect(self._running_changed)
        controller.reset_done.connect(self._reset_done)
        # The display follows the engine at up to 66 frames/s: a precise 15 ms timer (a coarse
        # one may fire 5 % late, below 60 frames/s); a frame's work takes about half of it.
        self.timer = QtCore.QTimer(self)
        self.timer.setObjectName("displayTimer")
        self.timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
        self.timer.setInterval(15)
        self.timer.timeout.connect(self.refresh)
        self.timer.start()

    def show_local_now(self, *_):
        self._local_drawn = 0.0
        self.show_local()

    def show_local(self, *_):
        """The local maps and points from the detectors' readings (when their tab is shown; at
        most twice a second while running: a redraw of the six plots takes some 40 ms)."""
        if not self.local.isVisible():
            return
        now = time.perf_counter()
        if self.controller.running and now - self._local_drawn < 0.5:
            return
        self._local_drawn = now
        local = self.controller.local
        spec, params, _origin, _time = local.state()
        here = None
        series = self.controller.buffer.series(last=ReadoutDock.WINDOW)
        if params is not None and series.shape[0]:
            flow, speed = (np.nanmean(series[:, 1 + list(SERIES).index(n)]) for n in ("flow", "speed"))
            density = params.density
            if self.controller.buffer.road.open:  # (its vehicles vary: their mean over the window)
                density = np.nanmean(series[:, SERIES_NAMES.index("vehicles")]) / params.cells
            here = (density, flow, speed)
        points = local.points(last=self.local.POINT_WINDOWS)
        self.local.show_readings(spec, params, points, local.tiles(), here)

    def redraw_soon(self, *_):
        """Redraw at the next display tick even if the model has not moved (it may be paused)."""
        self._version = -1

    def set_real_units(self, on: bool):
        self.canvas.set_real_units(on)
        self.redraw_soon()

    def select_vehicle(self, index: int | None):
        self.selected = index
        self._from_front = None
        if index is not None and self.controller.buffer.road.open:
            n, exited = self.controller.buffer.counts()
            self._from_front = exited + n - 1 - index
        self.redraw_soon()

    def _follow_on_open_road(self, f) -> None:
        """The index now of the vehicle followed on an open road (see :attr:`_from_front`):
        None once it has left."""
        if self._from_front is None:
            return
        index = len(f.positions) - 1 - (self._from_front - f.crossed[1])
        self.selected = index if 0 <= index < len(f.positions) else None
        if self.selected is None:
            self._from_front = None

    def select_at(self, step: int, cell: int):
        """Select the vehicle at ``cell`` in ``step`` (-1: now), found by following the diagram
        forward from there."""
        buf = self.controller.buffer
        t, x, v, _ = buf.state()
        length = buf.params.length if buf.params is not None else 1
        cells = buf.params.cells if buf.params is not None else 1
        if step < 0 or step >= t:
            self.select_vehicle(vehicle_index(x, cell, length, cells))
            return
        rows, first = buf.rows(step, t)
        if rows.shape[0] == 0 or rows[0, min(cell // buf.factor, rows.shape[1] - 1)] == 0 or buf.factor > 1:
            return
        # Any cell of a vehicle is followed to a cell of the same vehicle now (engine.measure.diagram).
        path = trajectory(rows, 0, cell, buf.params.vmax)
        if path[-1] >= 0:
            self.select_vehicle(vehicle_index(x, int(path[-1]), length, cells))

    def select_near(self, cell: int, tolerance: int = 0):
        """Select the vehicle at ``cell`` now, or the nearest one within ``tolerance`` cells (a
        click on a ring of more cells than pixels); nothing changes if there is none."""
        buf = self.controller.buffer
        _t, x, _v, _ = buf.state()
        if buf.params is None or x.size == 0:
            return
        length, cells = buf.params.length, buf.params.cells
        index = vehicle_index(x, cell, length, cells)
        if index is None and tolerance > 0:
            rear = np.asarray(x, np.int64)
            ahead = (rear - cell) % cells  # cells from the click to a vehicle's rear
            behind = (cell - (rear + length - 1)) % cells  # ... back to its front
            distance = np.minimum(ahead, behind)
            nearest = int(np.argmin(distance))
            index = nearest if distance[nearest] <= tolerance else None
        if index is not None:
            self.select_vehicle(index)

    def _view_moved(self, *_):
        if not self.canvas.follow:
            self.redraw_soon()

    def _running_changed(self, running: bool):
        self._steps = []  # the rate counts from here
        if not running:
            self.status_rate.setText("")  # no frames/s while paused
        self.redraw_soon()  # the readouts' paused/running form, even if no step comes

    def _reset_done(self, params):
        self._steps = []  # (the steps start again)
        self.segments = m2_segments(params.cells)
        self.selected = 0 if params.vehicles else None  # the inspector always shows somebody
        opened = self.controller.buffer.road.open
        self._from_front = None
        if opened:  # the vehicles after the transient: the most upstream one followed, if any
            n, exited = self.controller.buffer.counts()
            self.selected = 0 if n else None
            self._from_front = exited + n - 1 if n else None
        self.readouts.set_open(opened, params.cells)
        factor = self.controller.buffer.factor
        model = models.of(params)
        self.canvas.configure(params.cells, params.vmax, factor, model.cell_length_m)
        if self.ring is not None:
            self.ring.configure(params.cells, params.vmax, factor, params.length, straight=opened)
        self.legend.set_vmax(params.vmax, factor, model)
        self.readouts.set_model(model.cell_length_m)
        self.inspector.set_model(model)
        self.redraw_soon()

    def refresh(self):
        """One display tick: draw what is new in the buffer, each part at its own rate."""
        now = time.perf_counter()
        if self._chart_in_flight is not None:
            if now - self._chart_in_flight < 0.1:
                return  # the diagram's next frame waits for the chart's paint (see _chart_painted)
            self._chart_in_flight = None  # not painted (out of the dock's view): no more waiting
            self._charts_unpainted.add(self._chart_waited)
        buf = self.controller.buffer
        if buf.params is None or buf.version == self._version:
            return
        self._version = buf.version
        f = buf.snapshot(self.canvas.visible_range)
        opened = buf.road.open
        if opened:
            self._follow_on_open_road(f)
        t, x, v, record, rows, first = f.time, f.positions, f.speeds, f.record, f.rows, f.first_step
        canvas = self.canvas
        if (f.params.cells, f.params.vmax, f.factor) != (canvas.cells, canvas.vmax, canvas.factor):
            # a reset not yet announced
            canvas.configure(f.params.cells, f.params.vmax, f.factor, models.of(f.params).cell_length_m)
        canvas.show_rows(rows, first, t)
        canvas.show_road(buf.road, first, rows.shape[0], t)
        if f.current is not None:
            canvas.show_configuration(f.current)
            if self.ring is not None and shown(self.ring):
                self.ring.configure(f.params.cells, f.params.vmax, f.factor, f.params.length, straight=opened)
                selected = self.selected if self.selected is not None and self.selected < len(x) else None
                self.ring.show_state(f.current, x, selected)
                self.ring.show_road(buf.road, t)
        self._show_trajectory(f)
        self.drawn += 1
        now = time.perf_counter()
        self._frames = [s for s in self._frames if now - s < 1.0] + [now]
        self._steps = [(c, step) for c, step in self._steps if now - c < 1.0] + [(now, t)]
        # The diagram follows at display rate; numbers and the inspector at 10 Hz while running,
        # the charts in turn at 5 Hz, each after a frame of the diagram (nobody reads faster, and
        # no frame does it all), at once when paused or stepping.
        running = self.controller.running
        if running and now - self._slow_refresh < 0.1:
            return
        self._slow_refresh = now
        if self._chart_after_paint:  # the diagram was not painted (window minimised, say)
            self._chart_after_paint = False
            self._next_chart()
        series = buf.series(last=ReadoutDock.WINDOW)
        if running:
            self.readouts.update_numbers(series, f.params.density, self.segments, f.crossed)
            # One chart every other tick: a chart's paint holds the diagram back by about 10 ms
            # (see _diagram_painted).
            self._chart_tick = not self._chart_tick
            if self._chart_tick and canvas.isVisible():
                self._chart_after_paint = True
            elif self._chart_tick:  # another tab is shown: no diagram paint to wait for
                self._next_chart()
        else:
            self.readouts.update_values(series, f.params.density, self.segments, f.crossed)
        if shown(self.inspector):
            self.inspector.show_state(
                f.params.cells, x, v, f.params.vmax, record, t, self.selected, f.params.length, open_road=opened
            )
        ramp = f.params.ramp
        self.status_time.setText(
            f"t = {t}" + (f" · p = {ramp.slowdown_probability(max(t, 1)):.3f}" if ramp is not None else "")
        )
        if running:
            stats = self.controller.stats
            self.status_rate.setText(rate_text(self._steps, stats, len(self._frames)))
            self.status_rate.setToolTip(
                "the steps the model runs per second, as many as the engine could at most (its "
                "speed while it computes), and the frames drawn per second"
            )
        else:
            self.status_rate.setText("")

    def _show_trajectory(self, f):
        """The selected vehicle followed back from where it is now: through the rows shown when
        they end now, and through every row since the first one shown when the view looks back
        while paused (a copy of up to the whole history: not at display rate while running)."""
        rows, first, x = f.rows, f.first_step, f.positions
        selected = self.selected if self.selected is not None and self.selected < len(x) else None
        if selected is None:
            self.canvas.clear_trajectory()
            return
        trace = None
        if f.factor == 1 and rows.shape[0]:
            if first + rows.shape[0] - 1 == f.time:
                trace = rows
            elif not self.controller.running:
                trace = self.controller.buffer.rows(first, f.time)[0]
        # A vehicle of several cells is followed by its front cell (engine.measure.diagram).
        cell = int(x[selected] + f.params.length - 1) % f.params.cells
        if trace is not None and trace.shape[0] and trace[-1, cell]:
            path = trajectory(trace, trace.shape[0] - 1, cell, f.params.vmax)[: rows.shape[0]]
            if self.controller.buffer.road.open:
                path = entered_at(path)
            self.canvas.show_trajectory(np.arange(first, first + rows.shape[0]), path, cell)
        else:
            self.canvas.show_trajectory(np.zeros(0, int), np.zeros(0, int), cell)

    def _diagram_painted(self):
        # A strip chart due is redrawn once the diagram's frame has been painted, and the
        # diagram's next frame once the chart has been painted: each in a paint of its own, so
        # that the two never add up in one stretch of the event loop (Qt paints everything
        # updated within a few ms of the first update together).
        if self._chart_after_paint:
            self._chart_after_paint = False
            self._chart_in_flight = time.perf_counter()
            # A real timer (1 ms), not a zero one: Qt runs those with the posted events, so the
            # chart's repaint would follow the diagram's in the same stretch after all.
            QtCore.QTimer.singleShot(1, self._next_chart)

    def _next_chart(self):
        charts = []
        if self.controller.buffer.params is not None:
            charts = self.readouts.update_chart(
                self.controller.buffer.series(last=ReadoutDock.WINDOW), one=True
            )
        waited = [c for c in charts if c.isVisible() and c not in self._charts_unpainted]
        if self.canvas.isVisible() and waited:
            self._chart_waited = waited[0]
        else:
            self._chart_in_flight = None  # no paint to wait for
        self.chart_redrawn.emit(self._chart_in_flight is not None)

    def _chart_painted(self, chart):
        self._charts_unpainted.discard(chart)
        if self._chart_in_flight is not None and chart is self._chart_waited:
            self._chart_in_flight = None
            QtCore.QTimer.singleShot(1, self.refresh)  # the frame held back for the chart
