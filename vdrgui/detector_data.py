"""What the live run's detectors measured, kept for the views: the latest complete windows, tile
rows and crossing records, and the window still filling.

The live worker reads the engine's :class:`engine.measure.detectors.Detectors` after each chunk (the new
complete windows and the one still filling), hands them here (:meth:`DetectorReadings.publish`)
and has the engine forget the complete ones (``Detectors.forget_complete``), so memory stays
bounded however long the run: the last :attr:`~DetectorReadings.WINDOWS` windows,
:attr:`~DetectorReadings.TILE_ROWS` tile rows and :attr:`~DetectorReadings.RECORDS` records are
kept. Every number is the engine's, stored as it gave it (no physics here); the lock is held only
to copy. No Qt.
"""

from __future__ import annotations

import threading

import numpy as np


class _Rows:
    """The last ``capacity`` rows of a table of columns (name -> array whose first axis is the
    row), appended to in order."""

    def __init__(self, capacity: int):
        self.capacity = capacity
        self.total = 0  # rows appended so far
        self._cols: dict[str, np.ndarray] = {}

    def append(self, table: dict[str, np.ndarray]) -> None:
        n = len(next(iter(table.values()))) if table else 0
        if n == 0:
            return
        if not self._cols:
            self._cols = {k: np.zeros((self.capacity,) + np.shape(v)[1:], np.asarray(v).dtype) for k, v in table.items()}
        idx = np.arange(self.total, self.total + n)[-self.capacity :] % self.capacity
        for k, col in self._cols.items():
            col[idx] = np.asarray(table[k])[-self.capacity :]
        self.total += n

    def read(self, last: int | None = None) -> dict[str, np.ndarray] | None:
        kept = min(self.total, self.capacity)
        if last is not None:
            kept = min(kept, last)
        if not self._cols:
            return None
        idx = np.arange(self.total - kept, self.total) % self.capacity
        return {k: col[idx] for k, col in self._cols.items()}


def _concat(a: dict | None, b: dict | None) -> dict | None:
    if a is None or b is None:
        return a if b is None else b
    return {k: np.concatenate([a[k], b[k]]) for k in a}


class DetectorReadings:
    """The detectors' readings of the live run, written by the worker, read by the GUI.

    ``spec`` is the :class:`engine.measure.detectors.DetectorSpec` measured (None: none), ``origin`` the
    step the measurement started from (after the attach, a reset, a step back), ``time`` the
    step measured last, ``version`` grows with every change.
    """

    WINDOWS = 4000  # complete windows kept (of every detector)
    TILE_ROWS = 2000  # complete rows of tiles kept
    RECORDS = 100_000  # crossing records kept

    def __init__(self):
        self._lock = threading.Lock()
        self.version = 0
        self._setup(None, None, 0)

    def _setup(self, spec, params, origin: int):
        self.spec, self.params, self.origin, self.time = spec, params, origin, origin
        ndet = len(spec.positions) if spec is not None else 0
        self.detectors = ndet
        self._points = _Rows(self.WINDOWS)  # one row per window: columns [ndet] (sums [ndet, 6])
        self._partial_points: dict | None = None
        self._tiles = _Rows(self.TILE_ROWS)  # one row per tile row: columns [cell tiles]
        self._partial_tiles: dict | None = None
        self._records = _Rows(self.RECORDS)

    # -- worker side -------------------------------------------------------------------------
    def restart(self, spec, params, origin: int) -> None:
        """Measuring ``spec`` (None: nothing) on the ring of ``params`` from step ``origin`` on:
        everything kept before is forgotten."""
        with self._lock:
            self._setup(spec, params, origin)
            self.version += 1

    def publish(self, points: dict | None, tiles: dict | None, records: dict | None, time: int) -> None:
        """The readings since the last call (``Detectors.points()``, ``tiles()``, ``records()``
        before ``forget_complete``): new complete windows and tile rows are kept, the one still
        filling replaces the last one's."""
        spec = self.spec
        if spec is None:
            return
        with self._lock:
            ndet = self.detectors
            if points is not None and ndet:
                windows = len(points["detector"]) // ndet
                by_window = {k: np.asarray(v).reshape((windows, ndet) + np.shape(v)[1:]) for k, v in points.items()}
                complete = by_window["window_steps"][:, 0] == spec.window
                self._points.append({k: v[complete] for k, v in by_window.items()})
                self._partial_points = {k: v[~complete] for k, v in by_window.items()} if not complete.all() else None
            if tiles is not None and spec.tiles is not None:
                complete = np.asarray(tiles["window_steps"])[:, 0] == spec.tiles[1]
                self._tiles.append({k: np.asarray(v)[complete] for k, v in tiles.items()})
                self._partial_tiles = {k: np.asarray(v)[~complete] for k, v in tiles.items()} if not complete.all() else None
            if records is not None and spec.records:
                self._records.append(records)
            self.time = time
            self.version += 1

    # -- GUI side ----------------------------------------------------------------------------
    def points(self, last: int | None = None, partial: bool = False) -> dict[str, np.ndarray] | None:
        """The readings of the last ``last`` complete windows kept (all: None), as
        ``Detectors.points()`` gives them (one row per window and detector, window by window);
        ``partial``: the window still filling too. None without detectors."""
        with self._lock:
            if self.spec is None or not self.detectors:
                return None
            out = self._points.read(last)
            if partial:
                out = _concat(out, self._partial_points)
            if out is None:
                return None
            return {k: v.reshape((-1,) + v.shape[2:]).copy() for k, v in out.items()}

    def latest(self) -> dict[str, np.ndarray] | None:
        """The last complete window's readings (one row per detector), or None before the first."""
        return self.points(last=1)

    def windows_kept(self) -> tuple[int, int]:
        """(complete windows measured since the origin, how many of them are kept)."""
        with self._lock:
            return self._points.total, min(self._points.total, self._points.capacity)

    def tiles(self, partial: bool = True) -> dict[str, np.ndarray] | None:
        """The tile rows kept as 2-D arrays [time tile, cell tile] (``Detectors.tiles()``'s
        columns), the row still filling last unless ``partial`` is False; None without tiles."""
        with self._lock:
            if self.spec is None or self.spec.tiles is None:
                return None
            out = self._tiles.read()
            if partial:
                out = _concat(out, self._partial_tiles)
            return None if out is None else {k: v.copy() for k, v in out.items()}

    def records(self) -> dict[str, np.ndarray] | None:
        """The crossing records kept (``Detectors.records()``'s columns), None without them."""
        with self._lock:
            if self.spec is None or not self.spec.records:
                return None
            out = self._records.read()
            return None if out is None else {k: v.copy() for k, v in out.items()}

    def state(self):
        """(spec, params, origin, time) at one instant."""
        with self._lock:
            return self.spec, self.params, self.origin, self.time
