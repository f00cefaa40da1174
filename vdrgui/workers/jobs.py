"""The worker contract: background work in a thread of its own, seen by the GUI through six signals.

Every worker of the app (a sweep's :class:`~vdrgui.workers.sweeps.SweepJob`, the live
:class:`~vdrgui.workers.live.LiveWorker`) is a :class:`Job`. Its signals are emitted in the job's thread
and delivered queued to receivers in the GUI thread; each carries the job first, so a controller
drops what an old job sends (an old job's results can never mix into a new one's):

================================  ===============================================================
``started(job, initial)``         the work has begun and takes commands or a cancel; ``initial``
                                  is what it starts from (a sweep: its empty result, every seed;
                                  live: None, the kernels are loaded)
``progress(job, done, total)``    how far it is (Python ints: a sweep's work exceeds 2**31)
``partial(job, part)``            a part of the result, before the whole (a sweep: one point)
``returned(job, result)``         the work ended with ``result`` (after a cancel: what it has)
``failed(job, message)``          it could not be done; one line for a person first (the live
                                  worker: one command failed, it goes on)
``finished(job)``                 the last signal, after ``returned`` or ``failed``; its
                                  resources are released, its thread ends
================================  ===============================================================

:meth:`Job.cancel` asks the work to stop (it checks :attr:`Job.stop_requested` between chunks).
No widget lives here.
"""

from __future__ import annotations

import threading
import traceback

from PySide6 import QtCore


class JobFailed(Exception):
    """Raised by :meth:`Job.work` when it cannot be done: the message is what ``failed`` says."""


class _JobThread(QtCore.QThread):
    def __init__(self, job: Job):
        super().__init__(job)
        self._job = job

    def run(self):
        self._job._run()


class Job(QtCore.QObject):
    """Background work: :meth:`work` runs in a thread of its own (named ``name``) once
    :meth:`start` is called. The object itself lives in the thread that made it (the GUI's)."""

    started = QtCore.Signal(object, object)  # job, what the work starts from (or None)
    progress = QtCore.Signal(object, object, object)  # job, done, total (may exceed 2**31)
    partial = QtCore.Signal(object, object)  # job, a part of the result
    returned = QtCore.Signal(object, object)  # job, the result
    failed = QtCore.Signal(object, str)  # job, message
    finished = QtCore.Signal(object)  # job: nothing more comes from it

    def __init__(self, name: str, parent=None):
        super().__init__(parent)
        #: Set by :meth:`cancel`; the work checks it between chunks.
        self.stop_requested = threading.Event()
        self._thread = _JobThread(self)
        self._thread.setObjectName(name)

    def start(self) -> None:
        self._thread.start()

    def cancel(self) -> None:
        self.stop_requested.set()

    def is_running(self) -> bool:
        """The job's thread has not ended (it may have reported and be releasing what it holds)."""
        return self._thread.isRunning()

    def wait(self, timeout_ms: int | None = None) -> bool:
        """Wait for the job's thread to end (by default as long as it takes); True if it ended."""
        return self._thread.wait() if timeout_ms is None else self._thread.wait(timeout_ms)

    def work(self):
        """The work, in the job's thread: emits ``started``, then ``progress`` and ``partial`` as
        it goes; returns the result or raises (:class:`JobFailed` for a message of its own)."""
        raise NotImplementedError

    def release(self) -> None:
        """Let go of what the work held (processes, pipes), after its result was reported."""

    def _run(self):
        try:
            try:
                result = self.work()
            except JobFailed as exc:
                self.failed.emit(self, str(exc))
            except Exception as exc:
                self.failed.emit(self, f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
            else:
                self.returned.emit(self, result)
            finally:
                self.release()
        finally:
            self.finished.emit(self)
