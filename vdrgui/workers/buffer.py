"""What the live worker produced, for the views to read: :class:`LiveBuffer` (the lock is held only
to copy arrays), its :class:`Frame`, and the :class:`Pacer` that keeps the worker to a rate.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from engine.measure.diagram import coarse_rows
from engine.measure.observables import OPEN_SERIES, SERIES
from engine.models import ModelParameters
from engine.models.road import NO_ROAD

#: The buffer's series columns: the step, the observables of SERIES, then an open road's
#: (OPEN_SERIES: the vehicles on the road, entered and exited in the step; NaN on a ring).
SERIES_NAMES = ("step", *SERIES, *OPEN_SERIES)

#: Widest row the display keeps at full resolution; wider lattices are shown coarse-grained.
MAX_DISPLAY_WIDTH = 4096


def display_factor(cells: int) -> int:
    return max(1, -(-cells // MAX_DISPLAY_WIDTH))


@dataclass(frozen=True)
class Frame:
    """What one redraw shows, copied from the buffer at one instant."""

    params: ModelParameters
    factor: int
    time: int
    positions: np.ndarray
    speeds: np.ndarray
    record: object
    rows: np.ndarray  # uint8[n, W]: steps first_step .. first_step + n - 1
    first_step: int
    current: np.ndarray | None  # the row of `time`
    crossed: tuple = (0, 0)  # an open road's vehicles entered and exited since the start


class LiveBuffer:
    """What the worker has produced, for the views: history rows, series, state, last record.

    Written by the worker, read by the GUI; every method takes the lock only to copy.
    """

    SERIES_CAPACITY = 20_000

    def __init__(self):
        self._lock = threading.Lock()
        self.version = 0
        self._setup(None, 1)

    def _setup(self, params: ModelParameters | None, rows: int):
        self.params = params
        cells = params.cells if params else 1
        self.factor = display_factor(cells)
        width = -(-cells // self.factor)
        self._rows = np.zeros((rows, width), np.uint8)
        self._first = 0  # earliest step whose row is valid
        self.time = 0
        self.reset_time = 0  # the step the last reset started from (its transient)
        self.positions = np.zeros(0, np.int32)
        self.speeds = np.zeros(0, np.int32)
        self.record = None  # StepRecord of the step that led to `time`, when known
        self.road = NO_ROAD  # the bottlenecks of the run shown (engine.models.road)
        self.lane = None  # the ensemble word's lane the run shown replays (engine.simulation.WordLane)
        self._series = np.full((self.SERIES_CAPACITY, len(SERIES_NAMES)), np.nan)  # SERIES_NAMES
        self.crossed = (0, 0)  # an open road's vehicles entered and exited since the start (Simulation.crossed)
        self._series_first = 1

    # -- worker side -------------------------------------------------------------------------
    def reset(
        self, params: ModelParameters, rows: int, time_now: int, row0: np.ndarray, x, v, road=None, lane=None,
        crossed=(0, 0),
    ):  # fmt: skip
        with self._lock:
            self._setup(params, rows)
            self.crossed = crossed
            self.road = road if road is not None else NO_ROAD
            self.lane = lane
            self.time = self._first = self.reset_time = time_now
            self._series_first = time_now + 1
            self._rows[time_now % rows] = coarse_rows(row0[None, :], self.factor)[0]
            self.positions, self.speeds = x, v
            self.version += 1

    @property
    def ring(self) -> np.ndarray:
        """The history rows themselves (uint8[H, W]), for a simulation to write into directly."""
        return self._rows

    def reserve(self, time_now: int, n: int):
        """Steps time_now + 1 .. time_now + n are about to be written into the ring: the rows they
        overwrite stop being readable before the writer starts."""
        with self._lock:
            self._first = max(self._first, time_now + n - self._rows.shape[0] + 1)

    def append(self, rows: np.ndarray | None, time_now: int, series: np.ndarray, x, v, record=None, crossed=(0, 0)):
        """Series of steps time_now - len(series) + 1 .. time_now (columns :data:`SERIES_NAMES`,
        or the first ones of them: a ring's), and their rows at display width (see
        :func:`coarse_rows`; None: they were already written into :attr:`ring` by the
        simulation); ``crossed``: an open road's entered and exited since the start."""
        n = series.shape[0]
        cap = self._rows.shape[0]
        idx = np.arange(time_now - n + 1, time_now + 1)
        with self._lock:
            if rows is not None:
                self._rows[idx[-cap:] % cap] = rows[-cap:]
            self._first = max(self._first, time_now - cap + 1)
            s_cap = self.SERIES_CAPACITY
            self._series[idx[-s_cap:] % s_cap, : series.shape[1]] = series[-s_cap:]
            self.time = time_now
            self.positions, self.speeds = x, v
            self.record = record
            self.crossed = crossed
            self.version += 1

    def truncate(self, time_now: int, x, v, record=None, crossed=(0, 0)):
        """Forget rows and series after ``time_now`` (after a step back)."""
        with self._lock:
            self.crossed = crossed
            self.time = time_now
            self._first = min(self._first, time_now)
            self.positions, self.speeds = x, v
            self.record = record
            self.version += 1

    def set_record(self, record):
        with self._lock:
            self.record = record
            self.version += 1

    def set_params(self, params: ModelParameters):
        """The model's parameters after a live change (the noise; the lattice is the same)."""
        with self._lock:
            self.params = params
            self.version += 1

    # -- GUI side ----------------------------------------------------------------------------
    def rows(self, first: int | None = None, last: int | None = None) -> tuple[np.ndarray, int]:
        """Copy of the valid rows between steps ``first`` and ``last`` (inclusive), and its first step."""
        with self._lock:
            lo = self._first if first is None else max(first, self._first)
            hi = self.time if last is None else min(last, self.time)
            if hi < lo:
                return np.zeros((0, self._rows.shape[1]), np.uint8), lo
            idx = np.arange(lo, hi + 1) % self._rows.shape[0]
            return self._rows[idx], lo

    def snapshot(self, visible_range):
        """One consistent view for a redraw, taken under a single lock.

        ``visible_range(time, first_valid) -> (lo, hi)`` chooses the steps to copy. Returns a
        :class:`Frame`.
        """
        with self._lock:
            t, first_valid = self.time, self._first
            lo, hi = visible_range(t, first_valid)
            lo, hi = max(lo, first_valid), min(hi, t)
            cap = self._rows.shape[0]
            rows = (
                self._rows[np.arange(lo, hi + 1) % cap]
                if hi >= lo
                else np.zeros((0, self._rows.shape[1]), np.uint8)
            )
            current = self._rows[t % cap].copy() if t >= first_valid else None
            return Frame(
                self.params,
                self.factor,
                t,
                self.positions.copy(),
                self.speeds.copy(),
                self.record,
                rows,
                lo,
                current,
                self.crossed,
            )

    def history_span(self) -> tuple[int, int]:
        with self._lock:
            return self._first, self.time

    def series(self, last: int | None = None) -> np.ndarray:
        """float64[n, 9]: the columns :data:`SERIES_NAMES` (the step, then the observables of
        engine.measure.observables.SERIES: flow, speed, m1, m2, stopped fraction; then an open
        road's vehicles, entered, exited, NaN on a ring), of the most recent steps."""
        with self._lock:
            s_cap = self.SERIES_CAPACITY
            first = max(self._series_first, self.time - s_cap + 1)
            if last is not None:
                first = max(first, self.time - last + 1)
            if self.time < first:
                return np.zeros((0, len(SERIES_NAMES)))
            return self._series[np.arange(first, self.time + 1) % s_cap].copy()

    def state(self):
        with self._lock:
            return self.time, self.positions.copy(), self.speeds.copy(), self.record

    def counts(self) -> tuple[int, int]:
        """The vehicles on the road now and (an open road's) those that have left since the start."""
        with self._lock:
            return int(self.positions.shape[0]), int(self.crossed[1])


class Pacer:
    """Steps due at a fixed rate: those that should have run since the pace started, less those
    run. Keeps the rate exact over a long run; a backlog of more than 0.1 s (a slow chunk, a
    busy machine) is dropped rather than made up in a burst. Restarted whenever the model stops
    running or the rate changes, so no earlier run leaves a debt or a credit behind."""

    def __init__(self, rate: float | None = None):
        self.rate = rate
        self.restart()

    def set_rate(self, rate: float | None):
        self.rate = rate
        self.restart()

    def restart(self):
        self._start: float | None = None  # the time the first step is due
        self._done = 0

    def _owed(self, now: float) -> float:
        if self._start is None:
            self._start = now
        return (now - self._start) * self.rate + 1 - self._done

    def due(self, now: float) -> int:
        """Steps to run now (the first one at once)."""
        owed = self._owed(now)
        cap = self.rate * 0.1 + 1
        if owed > cap:  # behind by more than 0.1 s: forget the rest
            self._start += (owed - cap) / self.rate
            owed = cap
        return int(owed + 1e-9)  # a step due at this instant is due, whatever the rounding

    def ran(self, n: int):
        self._done += n

    def wait(self, now: float) -> float:
        """Seconds until the next step is due."""
        return max(0.0, (1 - self._owed(now)) / self.rate)
