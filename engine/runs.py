"""A measured run: transient, then a measurement window, in chunks that can be cancelled.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from engine.measure.measurement import Measurement
from engine.measure.observables import Summary, Tally, series_table
from engine.models import ModelParameters
from engine.simulation import Simulation


class Cancelled(Exception):
    """Raised inside a run when its ``should_stop`` callable returned True between chunks."""


@dataclass(frozen=True)
class RunResult:
    """The result of :func:`run`.

    Attributes
    ----------
    params, measurement
        What produced it.
    summary : Summary
        Time averages and distributions over the measurement window.
    series : dict of str to float64[T], or None
        Per-step ``flow``, ``speed``, ``m1``, ``m2``, ``stopped_fraction`` (``keep_series``).
    steps : int64[T] or None
        Step numbers of the series rows (T0 + 1 .. T0 + T).
    history : uint8[H, K] or None
        The first H rows of the measurement window's time-space diagram (``history_rows``).
    detectors : engine.measure.detectors.Detectors or None
        The local measurements over the window (``detectors``): its windows count from T0.
    """

    params: ModelParameters
    measurement: Measurement
    summary: Summary
    series: dict | None = field(default=None, repr=False)
    steps: np.ndarray | None = field(default=None, repr=False)
    history: np.ndarray | None = field(default=None, repr=False)
    detectors: object = field(default=None, repr=False)


def run(
    params: ModelParameters,
    measurement: Measurement,
    *,
    keep_series: bool = False,
    history_rows: int = 0,
    should_stop: Callable[[], bool] | None = None,
    on_chunk: Callable[[int], None] | None = None,
    detectors=None,
    road=None,
    lane=None,
) -> RunResult:
    """Simulate ``measurement.transient`` steps, then measure ``measurement.steps`` steps.

    Parameters
    ----------
    keep_series : bool
        Keep the per-step series of the window.
    history_rows : int
        Keep the first ``history_rows`` rows of the window's time-space diagram (0: none).
    should_stop : callable, optional
        Checked between chunks; when it returns True, :class:`Cancelled` is raised.
    on_chunk : callable, optional
        Called after each chunk with the number of vehicle-updates it performed.
    detectors : engine.measure.detectors.DetectorSpec, optional
        Local measurements over the measurement window (point detectors, tiles, records).
    road : engine.models.road.Road, optional
        Bottlenecks (a traffic light, a slow zone), or an open road (``summary.road`` then has
        its density, entries, exits and density profile; the series its ``vehicles``,
        ``entered`` and ``exited``).
    lane : engine.simulation.WordLane, optional
        Run as that lane of an ensemble word (its noise): bit for bit the lane's run.
    """
    measurement = measurement.for_ring(params.cells)
    measurement.check(params)
    if detectors is not None:
        detectors.check(params.cells)
    history_rows = min(history_rows, measurement.steps)
    sim = Simulation(params, road=road, lane=lane)
    n = params.vehicles
    tally = Tally(
        params.vmax,
        params.cells,
        n,
        measurement.segments,
        measurement.time_gap == "post",
        measurement.distributions,
        open_road=sim.open_road,
    )
    chunks = _Chunks(should_stop, on_chunk, max(n, 1))
    while sim.time < measurement.transient:
        chunks.check_stop()
        m = min(sim.chunk_steps(), measurement.transient - sim.time)
        sim.advance(m, series=False)
        chunks.report(m)
    sim.record_history(history_rows)
    local = None if detectors is None else sim.attach_detectors(detectors)
    merged = sim.merged
    kept, history = _measure_window(sim, tally, measurement, history_rows, keep_series, chunks)
    tally.merged = sim.merged - merged
    table = steps = None
    if keep_series:
        counts = np.concatenate([k[0] for k in kept]) if kept else np.zeros((0, 4), np.int64)
        crossings = np.concatenate([k[1] for k in kept]) if sim.open_road and kept else None
        table = series_table(counts, n, params.cells, measurement.segments, crossings)
        steps = np.arange(measurement.transient + 1, measurement.transient + 1 + counts.shape[0])
    return RunResult(
        params=params,
        measurement=measurement,
        summary=tally.summary(measurement.time_gap),
        series=table,
        steps=steps,
        history=history,
        detectors=local,
    )


class _Chunks:
    """A run's checks between chunks: whether to stop (raises :class:`Cancelled`), and the work
    done (vehicle-updates) reported."""

    def __init__(self, should_stop, on_chunk, per_step: int):
        self._should_stop, self._on_chunk, self._per_step = should_stop, on_chunk, per_step

    def check_stop(self) -> None:
        if self._should_stop is not None and self._should_stop():
            raise Cancelled

    def report(self, steps: int) -> None:
        if self._on_chunk is not None:
            self._on_chunk(steps * self._per_step)


def _measure_window(sim, tally, measurement, history_rows, keep_series, chunks):
    """The measured window, chunk by chunk, into ``tally``: the per-step counts of each chunk
    (``keep_series``) and the diagram of its first ``history_rows`` steps."""
    kept, history = [], None
    end = measurement.transient + measurement.steps
    history_end = measurement.transient + history_rows
    while sim.time < end:
        chunks.check_stop()
        m = min(sim.chunk_steps(), end - sim.time)
        if sim.time < history_end:
            m = min(m, history_end - sim.time)  # stop at the last recorded row
        crossings = np.zeros((m, 3), np.int64) if tally.open_road else None
        series = sim.advance(
            m,
            joint_pre=tally.joint_pre,
            joint_post=tally.joint_post,
            segments=measurement.segments,
            boundary=crossings,
            profile=tally.profile,
        )
        tally.add_series(series)
        if crossings is not None:
            tally.add_boundary(crossings)
        if keep_series:
            kept.append((series, crossings))
        if history_rows and sim.time == history_end:
            history, _ = sim.history(history_rows)
            sim.record_history(0)
        chunks.report(m)
    return kept, history
