"""Density sweeps in the background: one QThread per job, progress and partial results as signals.

The sweep itself runs in a worker process (:func:`engine.sweep.runner.run_sweep` on every core there):
its threads would otherwise compete with the window's thread for the GIL, and a low-priority
thread that has been handed the GIL holds the window up until the scheduler runs it (a live run
next to a sweep fell to 45 frames/s with 40 ms stalls). The job's thread relays the process's
messages as Qt signals. Importing and loading the kernels takes a process about 0.7 s: once a
sweep ends, a spare process is started for the next one. The engine checks the stop flag between
chunks, so Cancel takes effect within a fraction of a second. Every signal carries the job, so
results of an old job can never be mixed into a new one.
"""

from __future__ import annotations

import multiprocessing
import pickle
import threading
import time

from PySide6 import QtCore

from engine.sweep.process import PipeOutbox, serve_one_sweep
from engine.sweep.result import SweepResult
from engine.sweep.spec import SweepSpec

from .live import THREADS

_CONTEXT = multiprocessing.get_context("spawn")  # never fork a process that runs Qt


class _Worker:
    """A started worker process: its order queue, its messages' pipe, its stop event."""

    def __init__(self):
        self.inbox, self.stop = _CONTEXT.Queue(), _CONTEXT.Event()
        self.reader, writer = _CONTEXT.Pipe(duplex=False)
        self.process = _CONTEXT.Process(
            target=serve_one_sweep,
            args=(self.inbox, PipeOutbox(writer), self.stop, 10),  # nice +10: the window first
            name="vdr-sweep",
            daemon=True,
        )
        self.process.start()
        writer.close()  # the worker's alone: its end reads as EOF when it dies


_spare: _Worker | None = None
_spare_lock = threading.Lock()


def _take_worker() -> _Worker:
    """The spare worker process if there is one, else a new one."""
    global _spare
    with _spare_lock:
        worker = _spare if _spare is not None and _spare.process.is_alive() else _Worker()
        _spare = None
    return worker


def _start_spare() -> None:
    """Have a worker process ready for the next sweep (started once a sweep ends, so that its
    start-up does not compete with the sweep)."""
    global _spare
    with _spare_lock:
        if _spare is None or not _spare.process.is_alive():
            _spare = _Worker()


def shutdown_spare() -> None:
    """Let the spare worker process go (the application is closing)."""
    global _spare
    with _spare_lock:
        if _spare is not None:
            _spare.process.terminate()  # idle or still loading: nothing to lose
            _spare.process.join(timeout=2)
            _spare = None


class SweepJob(QtCore.QThread):
    """Runs one sweep. Signals are emitted from the job's thread and queued to the GUI."""

    prepared = QtCore.Signal(object, object)  # job, the empty SweepResult (seeds; before any point)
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
        self.prepared.emit(self, SweepResult.empty(self.spec))
        try:
            order = pickle.dumps((self.spec, self.threads))
        except Exception as exc:  # a spec that cannot travel to the worker process
            self.reported = True
            self.failed.emit(self, f"the sweep cannot be sent to its worker process: {exc}")
            return
        try:
            worker = _take_worker()
        except Exception as exc:  # no process could be started (e.g. a script without a main guard)
            self.reported = True
            self.failed.emit(self, f"the sweep's worker process could not start: {type(exc).__name__}: {exc}")
            return
        worker.inbox.put(order)
        try:
            while True:
                if self._stop.is_set():
                    worker.stop.set()
                try:
                    if not worker.reader.poll(0.05):
                        continue
                    message = worker.reader.recv()
                except (EOFError, OSError):  # it ended without its last message
                    self.reported = True
                    self.failed.emit(self, "the sweep's worker process ended unexpectedly")
                    return
                kind = message[0]
                if kind == "progress":
                    self.progressed.emit(self, message[1], message[2])
                elif kind == "point":
                    self.point_done.emit(self, message[1])
                elif kind == "failed":
                    self.reported = True
                    self.failed.emit(self, message[1])
                    return
                else:
                    self.result = message[1]
                    self.reported = True
                    self.done.emit(self, self.result)
                    return
        finally:
            worker.process.join(timeout=5)
            if worker.process.is_alive():
                worker.process.terminate()
            worker.reader.close()
            if not self._stop.is_set():  # not after a cancel (or the window closing)
                _start_spare()
