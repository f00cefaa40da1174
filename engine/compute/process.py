"""The body of the app's sweep worker process (:func:`serve_one_sweep`) and the one-way pipe it
reports over (:class:`PipeOutbox`).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import queue
import threading

from engine.compute import backends
from engine.compute.backends import BackendError, open_backend
from engine.kernels import vdr
from engine.sweep.runner import lower_thread_priority


class PipeOutbox:
    """``put`` for :func:`serve_one_sweep` over the sending end of a one-way multiprocessing Pipe.

    Each message is sent whole (a lock: the sweep's threads report concurrently), and nothing is
    sent once the reader is gone. Unlike a multiprocessing Queue, the reader holds no writing end:
    when this process dies, even in the middle of a message, the reader gets EOFError at once.
    """

    def __init__(self, connection):
        self.connection = connection
        self._lock = threading.Lock()
        self.closed = False

    def __getstate__(self):
        return {"connection": self.connection}

    def __setstate__(self, state):
        self.__init__(state["connection"])

    def put(self, message) -> None:
        with self._lock:
            if self.closed:
                return
            try:
                self.connection.send(message)
            except OSError:  # the reader has gone (BrokenPipeError)
                self.closed = True


def serve_one_sweep(inbox, outbox, stop, nice: int = 0) -> None:
    """The body of a worker process that runs one sweep for another process (the app's).

    Lowers its priority by ``nice`` (every thread it starts inherits it), loads the kernels, then
    waits for ``pickle.dumps((spec, (kind, value)))`` on ``inbox`` (None: exit): the sweep and
    where to run it, as :func:`~engine.compute.backends.open_backend` takes it (``("threads",
    None)``: every core here). It opens that backend, puts ``("backend", where)`` (its
    ``describe()`` with ``threads``, and a scheduler's ``address``), then ``("progress", done, total)``, ``("point",
    PointResult)``, ``("event", text)`` (a Dask worker lost: not a failure) and finally ``("done",
    SweepResult)`` (its ``backend`` is ``where``) or ``("failed", message)`` (one line: a backend
    that cannot be opened says why) on ``outbox``, and closes the backend. ``stop`` (an Event)
    cancels it between chunks (the partial result is still sent), or the wait for a sweep; so
    does the end of the process that started this one. ``inbox``: a queue; ``outbox``: anything
    with ``put`` (the app passes a :class:`PipeOutbox`).
    """
    lower_thread_priority(nice)  # before any thread starts: they all inherit it
    parent = os.getppid()

    def stopping() -> bool:
        return stop.is_set() or os.getppid() != parent  # asked to, or orphaned

    vdr.warm_up()
    while True:
        try:
            order = inbox.get(timeout=0.2)
            break
        except queue.Empty:
            if stopping():
                return
    if order is None:
        return
    backend = None
    try:
        spec, (kind, value) = pickle.loads(order)
        if kind == "dask-local":
            # The app starts this process as a daemon (it dies with the app), and a daemon may not
            # start processes: the cluster's workers are this process's to shut down (and they
            # exit when it dies, by Dask's own pipe to their parent).
            multiprocessing.current_process().daemon = False
        backend = open_backend(kind, value, timeout=backends.SCHEDULER_TIMEOUT)
        where = {**backend.describe(), "threads": backend.threads}
        if kind == "dask-scheduler":
            where["address"] = value.strip()
        outbox.put(("backend", where))
        result = backend.run(
            spec,
            progress=lambda d, t: outbox.put(("progress", d, t)),
            should_stop=stopping,
            on_point=lambda r: outbox.put(("point", r)),
            progress_interval=0.05,
            on_event=lambda text: outbox.put(("event", text)),
        )
        result.backend = where
    except BackendError as exc:  # one line that says why (a scheduler that does not answer)
        outbox.put(("failed", str(exc)))
        _close(backend)
        return
    except Exception as exc:  # reported by the other process, never a crash
        outbox.put(("failed", f"{type(exc).__name__}: {exc}"))
        _close(backend)
        return
    if os.getppid() != parent:  # nobody left to read it
        _close(backend)
        return
    outbox.put(("done", result))
    _close(backend)  # after the result: an embedded cluster takes a second to shut down


def _close(backend) -> None:
    if backend is not None:
        try:
            backend.close()
        except Exception:  # (a scheduler gone): nothing left to release
            pass
