"""The body of the app's sweep worker process (:func:`serve_one_sweep`) and the one-way pipe it
reports over (:class:`PipeOutbox`).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import os
import pickle
import queue
import threading

from .. import kernels
from .runner import lower_thread_priority, run_sweep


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
    waits for ``pickle.dumps((spec, threads))`` on ``inbox`` (None: exit) and runs it, putting
    ``("progress", done, total)``, ``("point", PointResult)`` and finally ``("done",
    SweepResult)`` or ``("failed", message)`` on ``outbox``. ``stop`` (an Event) cancels it between
    chunks (the partial result is still sent), or the wait for a sweep; so does the end of the
    process that started this one. ``inbox``: a queue; ``outbox``: anything with ``put`` (the app
    passes a :class:`PipeOutbox`).
    """
    lower_thread_priority(nice)  # before any thread starts: they all inherit it
    parent = os.getppid()

    def stopping() -> bool:
        return stop.is_set() or os.getppid() != parent  # asked to, or orphaned

    kernels.warm_up()
    while True:
        try:
            order = inbox.get(timeout=0.2)
            break
        except queue.Empty:
            if stopping():
                return
    if order is None:
        return
    try:
        spec, threads = pickle.loads(order)
        result = run_sweep(
            spec,
            threads=threads,
            progress=lambda d, t: outbox.put(("progress", d, t)),
            should_stop=stopping,
            on_point=lambda r: outbox.put(("point", r)),
            progress_interval=0.05,
        )
    except Exception as exc:  # reported by the other process, never a crash
        outbox.put(("failed", f"{type(exc).__name__}: {exc}"))
        return
    if os.getppid() != parent:  # nobody left to read it
        return
    outbox.put(("done", result))
