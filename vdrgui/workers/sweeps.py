"""The app's density sweeps, without widgets: :class:`SweepController` owns the sweep shown (its
job, its partial or whole result, what it is called), the jobs of earlier sweeps still ending, the
spare worker process, and the 4 Hz redraw throttle; the window connects its signals to the views.

A sweep runs in a worker process of its own (:func:`engine.compute.process.serve_one_sweep`, on
every core there, or on Dask from there: the Sweep dock's Compute setting): its threads would otherwise compete with the window's thread for the GIL, and a
low-priority thread that has been handed the GIL holds the window up until the scheduler runs it
(a live run next to a sweep fell to 45 frames/s with 40 ms stalls). A :class:`SweepJob` (the
worker contract of :mod:`vdrgui.workers.jobs`) relays the process's messages. Importing and loading the
kernels takes a process about 0.7 s: once a sweep ends, a spare process is started for the next
one. The engine checks the stop flag between chunks, so Cancel takes effect within a fraction of
a second. Every signal of a job carries the job: the controller drops what an old job sends.
:class:`CheckJob` is the Compute setting's connection check, off the GUI thread.

Imports no widgets.
"""

from __future__ import annotations

import multiprocessing
import pickle
import threading
import time

from PySide6 import QtCore

from engine import Kind
from engine.compute import backends
from engine.compute.process import PipeOutbox, serve_one_sweep
from engine.sweep.result import SweepResult
from engine.sweep.spec import SweepSpec

from .jobs import Job, JobFailed

_CONTEXT = multiprocessing.get_context("spawn")  # never fork a process that runs Qt
#: Seconds a cancel waits for a Dask backend still opening in the worker process before it ends
#: the process (nothing has run yet).
OPEN_CANCEL_WAIT = 1.0


class _WorkerProcess:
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


class WorkerProcesses:
    """Where a sweep job gets its worker process: the spare one if there is one, else a new one.
    Used from the jobs' threads."""

    def __init__(self):
        self._spare: _WorkerProcess | None = None
        self._lock = threading.Lock()
        self._closed = False

    def take(self) -> _WorkerProcess:
        with self._lock:
            spare, self._spare = self._spare, None
        return spare if spare is not None and spare.process.is_alive() else _WorkerProcess()

    def prepare_spare(self) -> None:
        """Have a process ready for the next sweep (started once a sweep ends, so that its
        start-up does not compete with the sweep); none once closed."""
        with self._lock:
            if not self._closed and (self._spare is None or not self._spare.process.is_alive()):
                self._spare = _WorkerProcess()

    def close(self) -> None:
        """Let the spare process go (the window is closing)."""
        with self._lock:
            self._closed = True
            spare, self._spare = self._spare, None
        if spare is not None:
            spare.process.terminate()  # idle or still loading: nothing to lose
            spare.process.join(timeout=2)


class SweepJob(Job):
    """One sweep, relayed from its worker process: ``started`` with the empty result (every
    point's seed; made in the job's thread, it takes seconds for the largest sweeps), ``opened``
    with where it runs (``Backend.describe()`` with ``threads``, a scheduler's ``address``),
    ``progress``, ``partial`` per point (a :class:`~engine.sweep.result.PointResult`), ``notice``
    (a Dask worker lost: its runs are done again elsewhere, nothing failed), ``returned`` with the
    :class:`~engine.sweep.result.SweepResult` (complete, or what ran before a cancel).

    ``backend``: where the worker process runs it, as ``engine.compute.backends.open_backend``
    takes it: ``("threads", None)`` (every core), ``("dask-local", N)``, ``("dask-scheduler",
    ADDRESS)``."""

    opened = QtCore.Signal(object, object)  # job, where (a dict)
    notice = QtCore.Signal(object, str)  # job, text

    def __init__(self, spec: SweepSpec, name: str, processes: WorkerProcesses, backend=("threads", None), parent=None):
        super().__init__(f"vdr-sweep-{name}", parent)
        self.spec, self.backend = spec, tuple(backend)
        self._processes = processes
        self._worker: _WorkerProcess | None = None

    def work(self) -> SweepResult:
        self.started.emit(self, SweepResult.empty(self.spec))
        try:
            order = pickle.dumps((self.spec, self.backend))
        except Exception as exc:
            raise JobFailed(f"the sweep cannot be sent to its worker process: {exc}") from exc
        try:
            self._worker = worker = self._processes.take()
        except Exception as exc:  # no process could start (e.g. a script without a main guard)
            raise JobFailed(
                f"the sweep's worker process could not start: {type(exc).__name__}: {exc}"
            ) from exc
        worker.inbox.put(order)
        opened, stop_since = self.backend[0] == "threads", None
        while True:
            if self.stop_requested.is_set():
                worker.stop.set()
                stop_since = stop_since or time.monotonic()
                if not opened and time.monotonic() - stop_since > OPEN_CANCEL_WAIT:
                    # Still starting a cluster or reaching a scheduler, which cannot be
                    # interrupted: nothing has run, so end the process (its Dask workers exit
                    # with it) rather than hold the window up for it.
                    worker.process.terminate()
                    return SweepResult.empty(self.spec)
            try:
                if not worker.reader.poll(0.05):
                    continue
                message = worker.reader.recv()
            except (EOFError, OSError) as exc:  # it ended without its last message
                raise JobFailed("the sweep's worker process ended unexpectedly") from exc
            if message[0] == "progress":
                self.progress.emit(self, message[1], message[2])
            elif message[0] == "point":
                self.partial.emit(self, message[1])
            elif message[0] == "backend":
                opened = True
                self.opened.emit(self, message[1])
            elif message[0] == "event":
                self.notice.emit(self, message[1])
            elif message[0] == "failed":
                raise JobFailed(message[1])
            else:
                return message[1]

    def release(self) -> None:
        worker, self._worker = self._worker, None
        if worker is not None:
            worker.process.join(timeout=5)
            if worker.process.is_alive():
                worker.process.terminate()
            worker.reader.close()
        if not self.stop_requested.is_set():  # not after a cancel (or the window closing)
            self._processes.prepare_spare()


class SweepController(QtCore.QObject):
    """The sweep shown: started, opened from a file, cancelled; its result as it fills in.

    ``result_changed(filling_in)``: :attr:`result` is new or has new points; ``filling_in`` while
    points still come (a started sweep's empty result, then at most 4 times a second however fast
    they arrive), False for a whole result (a finished, cancelled or opened one). ``progress(done, total)``,
    ``finished(result)`` (complete, or cancelled with the points that ran), ``failed(message)``,
    ``opened(where)`` (the backend it runs on: :attr:`where`), ``notice(text)`` (a Dask worker
    lost): of the sweep shown only.
    """

    result_changed = QtCore.Signal(bool)
    progress = QtCore.Signal(object, object)  # done, total (Python ints: may exceed 2**31)
    finished = QtCore.Signal(object)  # SweepResult
    failed = QtCore.Signal(str)
    opened = QtCore.Signal(object)  # where (a dict)
    notice = QtCore.Signal(str)

    REDRAW_INTERVAL_S = 0.25  # a curve filling in is redrawn at most this often

    def __init__(self, parent=None):
        super().__init__(parent)
        #: The job of the sweep shown (None: none, or one opened from a file).
        self.job: SweepJob | None = None
        self.result: SweepResult | None = None
        self.kind, self.name, self.sections = Kind.FUNDAMENTAL, "", ()
        self._reported = False  # the job shown has returned or failed
        self._jobs: list[SweepJob] = []  # every job whose thread may still run
        self._processes = WorkerProcesses()
        self._redraw = QtCore.QTimer(self)
        self._redraw.setSingleShot(True)
        self._redraw.timeout.connect(self._redraw_now)
        self._drawn_at = float("-inf")

    @property
    def computing(self) -> bool:
        """A sweep is computing: not one that has reported and is only ending its thread, nor one
        cancelled and stopping within its chunk."""
        job = self.job
        return job is not None and not self._reported and not job.stop_requested.is_set()

    @property
    def redraw_pending(self) -> bool:
        return self._redraw.isActive()

    def start(
        self, spec: SweepSpec, kind: str, name: str = "", sections=(), backend=("threads", None), watch=None
    ) -> SweepJob:
        """Run a sweep in the background (a running one is cancelled: ask before) on ``backend``
        (see :class:`SweepJob`). Until its empty result comes, :attr:`result` is None and the
        views show what they showed. ``watch(job)`` is called before the job starts (a view
        connecting to its points misses none)."""
        self._show(None, kind, name, sections)
        job = SweepJob(spec, name or kind, self._processes, backend, parent=self)
        if watch is not None:
            watch(job)
        job.started.connect(self._job_started)
        job.opened.connect(self._job_opened)
        job.notice.connect(self._job_notice)
        job.progress.connect(self._job_progress)
        job.partial.connect(self._job_partial)
        job.returned.connect(self._job_returned)
        job.failed.connect(self._job_failed)
        self.job, self._reported = job, False
        self._jobs = [j for j in self._jobs if j.is_running()] + [job]
        job.start()
        return job

    def open(self, result: SweepResult, kind: str, name: str) -> None:
        """Show a saved sweep; a running one is cancelled and never draws over it."""
        self._show(result, kind, name, ())
        self.result_changed.emit(False)

    def cancel(self) -> None:
        """Stop the sweep shown within one chunk; it still returns the points that ran."""
        if self.job is not None:
            self.job.cancel()

    def shutdown(self) -> None:
        """Cancel every job and wait for it (each stops within a chunk), let the spare go."""
        for job in self._jobs:
            job.cancel()
        for job in self._jobs:
            job.wait()
        self._jobs = []
        self._redraw.stop()
        self._processes.close()

    def _show(self, result, kind, name, sections):
        if not self._reported:  # a sweep still computing stops; one that has returned is let be
            self.cancel()  # (it is releasing its process and readies the spare for the next)
        self.job = None
        self._redraw.stop()
        self.result, self.kind, self.name, self.sections = result, kind, name, tuple(sections)

    # -- the job's signals (an old job's are dropped) ---------------------------------------------
    def _job_started(self, job, empty):
        if job is self.job:
            self.result = empty
            self.result_changed.emit(True)  # its points are on their way

    def _job_opened(self, job, where):
        if job is self.job:
            if self.result is not None:
                self.result.backend = where  # the partial result's exports name it too
            self.opened.emit(where)

    def _job_progress(self, job, done, total):
        if job is self.job:
            self.progress.emit(done, total)

    def _job_notice(self, job, text: str):
        if job is self.job:
            self.notice.emit(text)

    def _job_partial(self, job, point):
        if job is not self.job or self.result is None:
            return
        self.result.add(point)
        if not self._redraw.isActive():
            wait = self._drawn_at + self.REDRAW_INTERVAL_S - time.perf_counter()
            self._redraw.start(round(1000 * max(0.0, wait)))

    def _redraw_now(self):
        self._drawn_at = time.perf_counter()
        self.result_changed.emit(True)

    def _job_returned(self, job, result):
        if job is self.job:
            self._reported = True
            self._redraw.stop()
            self.result = result
            self.result_changed.emit(False)
            self.finished.emit(result)

    def _job_failed(self, job, message):
        if job is self.job:
            self._reported = True
            self._redraw.stop()
            self.failed.emit(message)


class CheckJob(Job):
    """The Compute setting's connection check: ``returned`` with
    :func:`engine.compute.backends.check_scheduler`'s answer for ``address`` (workers, threads, the
    dashboard's link, the versions), or ``failed`` with its one-line reason. It waits at most
    ``timeout`` seconds (default ``engine.compute.backends.SCHEDULER_TIMEOUT``) for the scheduler,
    in its own thread."""

    def __init__(self, address: str, timeout: float | None = None, parent=None):
        super().__init__("vdr-check-scheduler", parent)
        self.address = address
        self.timeout = backends.SCHEDULER_TIMEOUT if timeout is None else timeout

    def work(self) -> dict:
        self.started.emit(self, None)
        try:
            return backends.check_scheduler(self.address, self.timeout)
        except backends.BackendError as exc:
            raise JobFailed(str(exc)) from None
