"""The live run's detectors, without widgets: the one copy of what they measure, the edits
(place, move, remove, a whole spec), and the 4 Hz notice of new readings.

Every view that shows or places detectors goes through :class:`DetectorController`: the
Detectors dock, the time-space diagram (Ctrl+click; thin lines at the boundaries) and the ring
road view (``place(cell)`` from its ``cell_clicked``, ``set_detectors`` from
``detectors_changed``). The live worker attaches the spec (``LiveController.set_detectors``) and
answers with what it measures, which is what :attr:`DetectorController.spec` holds.
"""

from __future__ import annotations

from PySide6 import QtCore

from engine.measure.detectors import DetectorSpec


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
    """

    detectors_changed = QtCore.Signal(list)
    spec_changed = QtCore.Signal(object)
    notice = QtCore.Signal(str)
    readings_changed = QtCore.Signal()

    REDRAW_MS = 250

    def __init__(self, live, parent=None):
        """``live``: the :class:`vdrgui.live.LiveController` (its ``params``, ``local``,
        ``set_detectors`` and ``detectors_changed``)."""
        super().__init__(parent)
        self.live = live
        self.spec: DetectorSpec | None = None  # what the worker measures
        self._wanted: DetectorSpec | None = None  # what was sent last (edits build on it)
        self._version = -1
        live.detectors_changed.connect(self._answered)
        self.timer = QtCore.QTimer(self)
        self.timer.setInterval(self.REDRAW_MS)
        self.timer.timeout.connect(self._poll)
        self.timer.start()

    @property
    def local(self):
        """The readings buffer (:class:`vdrgui.detector_data.DetectorReadings`)."""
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

    def _poll(self):
        version = self.local.version
        if version != self._version:
            self._version = version
            self.readings_changed.emit()

