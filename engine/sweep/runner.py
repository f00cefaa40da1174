"""Running a density sweep: one task (:func:`run_point`), or every task of a spec on a pool of
threads (:func:`run_sweep`) with the ``progress``, ``should_stop`` and ``on_point`` callbacks shared
by the command line, the app's worker process and the tests.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed

from engine.measure.detectors import DetectorSpec
from engine.runs import Cancelled, run
from engine.schema import ParameterError
from engine.sweep import words
from engine.sweep.result import PointResult, SweepResult
from engine.sweep.spec import PointTask, SweepSpec, run_order


def run_point(task: PointTask, should_stop=None, on_chunk=None) -> PointResult:
    """Run one task (``should_stop`` / ``on_chunk`` as in :func:`engine.runs.run`)."""
    local = None if task.local_tiles is None else DetectorSpec(tiles=task.local_tiles)
    result = run(
        task.params, task.measurement, should_stop=should_stop, on_chunk=on_chunk, detectors=local, road=task.road
    )
    tiles = None
    if local is not None:
        t = result.detectors.tiles()
        tiles = (t["density"], t["flow"])
    return PointResult(task.curve, task.point, task.replica, task.params, result.summary, tiles)


def default_threads() -> int:
    return os.cpu_count() or 1


#: Vehicle-updates one core runs per second in a sweep, every observable measured and the set-up
#: of each run included, and the share of that kept by each further core (docs/performance.md:
#: 0.98-1.08e9 on one worker, 1.46 times that on two threads): for estimates only, never a result.
UPDATES_PER_CORE = 1e9
PARALLEL_EFFICIENCY = 0.75
#: A sweep estimated to take at least this long is announced before it starts (vdr-tca).
ANNOUNCE_SECONDS = 10.0


def estimate(spec: SweepSpec, workers: int | None = None) -> dict:
    """What ``spec`` costs, from its sizes alone: ``runs``, ``updates`` (the vehicle-updates of
    every run's transient and measured steps) and ``seconds`` on ``workers`` cores (default:
    every core) at :data:`UPDATES_PER_CORE` (:func:`estimate_sizes`); on an open road, whose
    vehicles vary, each run counted as a full road's (PointTask.work)."""
    vehicles = spec.vehicles
    if spec.open:
        vehicles = (spec.base.cells // spec.base.length,) * len(vehicles)
    return estimate_sizes(len(spec.curves), vehicles, spec.measurement, spec.replicas, workers)


def estimate_sizes(curves: int, vehicles, measurement, replicas: int = 1, workers: int | None = None) -> dict:
    """:func:`estimate` of a sweep of ``curves`` curves over the vehicle counts ``vehicles``
    (nothing built: a phase diagram's dock asks it as one types)."""
    steps = measurement.transient + measurement.steps
    runs = curves * len(vehicles) * replicas
    updates = curves * replicas * sum(max(int(n), 1) for n in vehicles) * steps
    workers = max(1, workers or default_threads())
    seconds = updates / (UPDATES_PER_CORE * (1 + (workers - 1) * PARALLEL_EFFICIENCY))
    return {"runs": int(runs), "updates": int(updates), "workers": workers, "seconds": seconds}


def estimate_text(est: dict) -> str:
    """``3,600 runs, 4.4e+09 vehicle-updates: about 4 s on 2 cores (an estimate at 1e9 a core a
    second)``: the rate is :data:`UPDATES_PER_CORE`, measured on a 2-core machine, not on this one."""
    s = est["seconds"]
    took = "under a second" if s < 1 else f"{s:.0f} s" if s < 120 else f"{s / 60:.0f} min" if s < 7200 else f"{s / 3600:.1f} h"
    cores = f"{est['workers']} core{'s' if est['workers'] != 1 else ''}"
    rate = f"an estimate at {UPDATES_PER_CORE:.2g} a core a second"
    took = took if s < 1 else f"about {took}"
    return f"{est['runs']:,} runs, {est['updates']:.2g} vehicle-updates: {took} on {cores} ({rate})"


def run_sweep(
    spec: SweepSpec,
    *,
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    on_point: Callable[[PointResult], None] | None = None,
    progress_interval: float = 0.1,
    worker_nice: int = 0,
) -> SweepResult:
    """Run every task of ``spec`` on a pool of ``threads`` threads (default: all cores).

    The kernels release the GIL, so threads run in parallel. Results do not depend on ``threads``;
    they depend on ``spec.kernel`` (``ensemble``: the runs it takes go 64 to a word, ``auto``:
    the words that pay, engine.sweep.words.plan; the others run on the scalar kernel).

    Parameters
    ----------
    progress : callable(done_work, total_work), optional
        Called at most every ``progress_interval`` seconds and once at the end, with the
        vehicle-updates done so far and in total.
    should_stop : callable() -> bool, optional
        Checked between chunks; when it returns True the sweep stops within one chunk per thread
        and returns the partial result (``completed`` tells which runs finished).
    worker_nice : int
        Lower the scheduling priority of the threads that run the tasks by this nice increment
        (Linux; ignored elsewhere), so that an interactive thread sharing the cores stays
        responsive -- the app passes 10. The calling thread is never lowered (a thread cannot
        raise its priority again). Results do not change.
    on_point : callable(PointResult), optional
        Called as each run finishes.

    Callbacks are called from the pool's threads, never two at a time.
    """
    threads = default_threads() if threads is None else int(threads)
    if threads < 1:
        raise ParameterError("threads", f"must be >= 1, got {threads}")
    t_start = time.perf_counter()
    packed, tasks = words.plan(spec)
    result = SweepResult.empty(spec)
    total = sum(t.work for t in tasks) + sum(w.work for w in packed)
    run = _SweepRun(result, total, progress, should_stop, on_point, progress_interval)
    ordered = run_order([*packed, *tasks], spec.group)  # (a word's place: its first run's)
    if threads == 1 and worker_nice <= 0:
        for task in ordered:
            try:
                run.job(task)
            except Cancelled:
                break
    else:
        _run_on_threads(ordered, run, threads, worker_nice)
    run.report()
    result.elapsed = time.perf_counter() - t_start
    return result


class _SweepRun:
    """What a sweep's threads share: the result they fill, the work done, the stop flag and the
    callbacks, which are called one at a time."""

    def __init__(self, result, total_work, progress, should_stop, on_point, progress_interval):
        self.result, self.total_work = result, total_work
        self._progress, self._should_stop, self._on_point = progress, should_stop, on_point
        self._interval = progress_interval
        self.lock = threading.Lock()
        self.stop_event = threading.Event()
        self.done, self._last = 0, 0.0

    def stopping(self) -> bool:
        if self.stop_event.is_set():
            return True
        if self._should_stop is not None and self._should_stop():
            self.stop_event.set()
            return True
        return False

    def on_chunk(self, work: int) -> None:
        with self.lock:
            self.done += work
            now = time.perf_counter()
            if self._progress is not None and now - self._last >= self._interval:
                self._last = now
                self._progress(min(self.done, self.total_work), self.total_work)

    def job(self, task: PointTask | words.WordTask) -> None:
        if isinstance(task, words.WordTask):
            done = words.run_word(task, should_stop=self.stopping, on_chunk=self.on_chunk)
        else:
            done = [run_point(task, should_stop=self.stopping, on_chunk=self.on_chunk)]
        with self.lock:
            for res in done:
                self.result.add(res)
                if self._on_point is not None:
                    self._on_point(res)

    def report(self) -> None:
        if self._progress is not None:
            self._progress(min(self.done, self.total_work), self.total_work)


def _run_on_threads(ordered, run: _SweepRun, threads: int, worker_nice: int) -> None:
    """The tasks on a pool of ``threads`` threads at ``worker_nice``, in their order; an error
    or Ctrl-C in the waiting thread stops the running tasks within a chunk and the queued ones
    never start."""

    def lower_priority():
        lower_thread_priority(worker_nice)

    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="vdr-sweep", initializer=lower_priority) as pool:
        futures = [pool.submit(run.job, t) for t in ordered]
        # as_completed waits on every future once (concurrent.futures.wait in a loop waits on
        # all pending ones each time: quadratic, and a phase diagram's 10^4-10^5 runs spent
        # more time there, holding the GIL, than in the kernels).
        try:
            for f in as_completed(futures):
                if not f.cancelled():
                    exc = f.exception()
                    if exc is not None and not isinstance(exc, Cancelled):
                        raise exc
                if run.stop_event.is_set():
                    for p in futures:
                        p.cancel()
                    break
        except BaseException:
            run.stop_event.set()
            for p in futures:
                p.cancel()
            raise


def lower_thread_priority(by: int) -> None:
    """Raise the calling thread's nice value by ``by`` (Linux; threads it starts inherit it)."""
    if by > 0 and sys.platform.startswith("linux"):
        try:  # on Linux, PRIO_PROCESS with a thread id sets that thread's nice value
            tid = threading.get_native_id()
            os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + by)
        except OSError:
            pass
