"""The live run's detectors, without widgets: what they measured, kept for the views
(:class:`DetectorReadings`), and the one copy of what they measure with its edits
(:class:`DetectorController`).

The readings are the latest complete windows, tile rows and crossing records, and the window
still filling.

The live worker reads the engine's :class:`engine.measure.detectors.Detectors` after each chunk (the new
complete windows and the one still filling), hands them here (:meth:`DetectorReadings.publish`)
and has the engine forget the complete ones (``Detectors.forget_complete``), so memory stays
bounded however long the run: the last :attr:`~DetectorReadings.WINDOWS` windows,
:attr:`~DetectorReadings.TILE_ROWS` tile rows and :attr:`~DetectorReadings.RECORDS` records are
kept. Every number is the engine's, stored as it gave it (no physics here); the lock is held only
to copy.

Every view that shows or places detectors goes through :class:`DetectorController`: the
Detectors dock, the time-space diagram (Ctrl+click; thin lines at the boundaries) and the ring
road view (``place(cell)`` from its ``cell_clicked``, ``set_detectors`` from
``detectors_changed``). The live worker attaches the spec (``LiveController.set_detectors``) and
answers with what it measures, which is what :attr:`DetectorController.spec` holds.
"""

from __future__ import annotations

import threading

import numpy as np
from PySide6 import QtCore

from engine.measure.detectors import DetectorSpec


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


class DetectorController(QtCore.QObject):
    """Signals
    -------
    detectors_changed(list)
        The cell boundaries measured now (after the worker has attached them), in detector order.
    spec_changed(object)
        The :class:`engine.measure.detectors.DetectorSpec` measured now (None: none).
    notice(str)
        Something to tell the user (detectors dropped at a reset, a place refused).
    readings_changed()
        New readings in the live controller's ``local`` buffer, at most 4 times a second.
    refused(name, reason)
        The live simulation refused the spec (engine.schema.ParameterError: on an open road its
        tiles, or a detector at the entry); nothing is measured.
    """

    detectors_changed = QtCore.Signal(list)
    spec_changed = QtCore.Signal(object)
    notice = QtCore.Signal(str)
    readings_changed = QtCore.Signal()
    refused = QtCore.Signal(str, str)

    REDRAW_MS = 250

    def __init__(self, live, parent=None):
        """``live``: the :class:`vdrgui.workers.live.LiveController` (its ``params``, ``local``,
        ``set_detectors`` and ``detectors_changed``)."""
        super().__init__(parent)
        self.live = live
        self.spec: DetectorSpec | None = None  # what the worker measures
        self._wanted: DetectorSpec | None = None  # what was sent last (edits build on it)
        self._version = -1
        live.detectors_changed.connect(self._answered)
        live.detectors_refused.connect(self._refused)
        self.timer = QtCore.QTimer(self)
        self.timer.setInterval(self.REDRAW_MS)
        self.timer.timeout.connect(self._poll)
        self.timer.start()

    @property
    def local(self):
        """The readings buffer (:class:`vdrgui.workers.detectors.DetectorReadings`)."""
        return self.live.local

    @property
    def cells(self) -> int | None:
        params = self.live.params
        return params.cells if params is not None else None

    def positions(self) -> list[int]:
        """The boundaries asked for last (measured once the worker answers)."""
        return list(self._wanted.positions) if self._wanted is not None else []

    # -- edits -------------------------------------------------------------------------------
    def apply(self, spec: DetectorSpec | None) -> None:
        """Measure ``spec`` from now on (None or an empty spec: nothing). Raises ParameterError
        naming the field when it does not fit the live ring; nothing is sent then."""
        if spec is not None and spec.empty:
            spec = None
        if spec is not None and self.cells is not None:
            spec.check(self.cells)
        self._wanted = spec
        self.live.set_detectors(spec)

    def _with_positions(self, positions) -> DetectorSpec | None:
        base = self._wanted or DetectorSpec()
        spec = DetectorSpec(tuple(positions), base.window, base.tiles, base.records and bool(positions), base.edie)
        return None if spec.empty else spec

    def place(self, cell: int) -> bool:
        """A detector at the boundary at the upstream edge of ``cell`` (between cells cell - 1
        and cell; taken modulo the ring). False (and a notice) when one is there already."""
        cells = self.cells
        if cells is None:
            return False
        b = int(cell) % cells
        if b in self.positions():
            self.notice.emit(f"There is a detector at boundary {b} already.")
            return False
        self.apply(self._with_positions([*self.positions(), b]))
        return True

    def move(self, index: int, cell: int) -> None:
        """Detector ``index`` to the boundary of ``cell``; raises ParameterError (detectors)."""
        positions = self.positions()
        positions[index] = int(cell)
        self.apply(self._with_positions(positions))

    def remove(self, indices) -> None:
        """Remove the detectors numbered ``indices``."""
        drop = set(indices)
        self.apply(self._with_positions([b for i, b in enumerate(self.positions()) if i not in drop]))

    # -- answers -----------------------------------------------------------------------------
    def _answered(self, spec, dropped: str):
        self.spec = spec
        if dropped:
            self._wanted = spec  # the worker fitted it to the ring: edits go on from that
        self.spec_changed.emit(spec)
        self.detectors_changed.emit(list(spec.positions) if spec is not None else [])
        if dropped:
            self.notice.emit(f"Detectors: {dropped}.")
        self._version = -1

    def _refused(self, name: str, reason: str):
        self.refused.emit(name, reason)
        self.notice.emit("Detectors not measured: the Detectors dock says why.")

    def _poll(self):
        version = self.local.version
        if version != self._version:
            self._version = version
            self.readings_changed.emit()

