"""Density sweeps in the background: one QThread per job, progress and partial results as signals.

The job calls :func:`engine.sweeps.run_sweep` (which uses every core); the engine checks the job's
stop flag between chunks, so Cancel takes effect within a fraction of a second. Every signal
carries the job, so results of an old job can never be mixed into a new one.
"""

from __future__ import annotations

import threading
import time

from PySide6 import QtCore

from engine.sweeps import SweepResult, SweepSpec, run_sweep

from .live import THREADS


class SweepJob(QtCore.QThread):
    """Runs one sweep. Signals are emitted from the job's thread and queued to the GUI."""

    progressed = QtCore.Signal(object, object, object)  # job, done work, total work (may exceed 2**31)
    point_done = QtCore.Signal(object, object)  # job, PointResult
    done = QtCore.Signal(object, object)  # job, SweepResult (complete or cancelled)
    failed = QtCore.Signal(object, str)  # job, message

    def __init__(self, spec: SweepSpec, kind: str, name: str = "", threads: int | None = None, parent=None):
        super().__init__(parent)
        self.setObjectName(f"vdr-sweep-{name or kind}")
        THREADS.add(self)
        self.spec, self.kind, self.name, self.threads = spec, kind, name, threads
        self._stop = threading.Event()
        self.started_at = 0.0
        self.result: SweepResult | None = None
        self.reported = False  # done or failed has been emitted (the thread may still be ending)

    def cancel(self):
        self._stop.set()

    @property
    def cancelled(self) -> bool:
        return self._stop.is_set()

    def run(self):
        self.started_at = time.perf_counter()
        try:
            self.result = run_sweep(
                self.spec,
                threads=self.threads,
                worker_nice=10,  # the window keeps priority over the sweep's threads
                progress=lambda d, t: self.progressed.emit(self, d, t),
                should_stop=self._stop.is_set,
                on_point=lambda r: self.point_done.emit(self, r),
                progress_interval=0.05,
            )
        except Exception as exc:  # reported in the GUI, never a crash
            self.reported = True
            self.failed.emit(self, f"{type(exc).__name__}: {exc}")
            return
        self.reported = True
        self.done.emit(self, self.result)
