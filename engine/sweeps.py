"""Density sweeps: families of curves, replicas, per-point seeds, parallel execution.

A sweep is a list of independent, picklable :class:`PointTask` s (curve, point, replica), each with
its own seed derived from the root seed, so the same sweep gives the same numbers on any number of
threads, in any order, on a process pool or a cluster, and any point can be re-run on its own.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
import os
import pickle
import queue
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .observables import SCALARS, SPACE_GAP_CLASSES, TIME_GAP_CLASSES, Summary, speed_classes
from .parameters import (
    MAX_VMAX,
    Measurement,
    ModelParameters,
    ParameterError,
    _choice,
    _int,
    _probability,
    shown,
    vehicles_for_density,
)
from .run import Cancelled, run

#: At most this many densities (points) in a sweep.
MAX_POINTS = 1_000_000
#: At most this many runs (curves x points x replicas) in one sweep: every run costs about 3 kB of
#: bookkeeping (its task, seed, future and result) and 1 ms of set-up before and besides its steps,
#: so this bounds those to about 0.6 GB and a few minutes.
MAX_RUNS = 200_000


def point_seed(root_seed: int, curve: int, point: int, replica: int) -> int:
    """The seed of one sweep point: ``SeedSequence(root_seed, spawn_key=(curve, point, replica))``."""
    ss = np.random.SeedSequence(root_seed, spawn_key=(curve, point, replica))
    return int(ss.generate_state(1, np.uint64)[0])


def parse_densities(spec: str) -> tuple[float, ...]:
    """``start:stop:count`` (inclusive, like ``numpy.linspace``) or a comma list of densities."""
    text = spec.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            if not 1 <= count <= MAX_POINTS:
                raise ParameterError("densities", f"count must be in [1, {MAX_POINTS}], got {shown(count)}")
            for k in (start, stop):
                if not math.isfinite(k) or not 0.0 <= k <= 1.0:
                    raise ParameterError("densities", f"densities must be in [0, 1], got {k:g}")
            values = tuple(float(x) for x in np.linspace(start, stop, count))
        else:
            values = tuple(float(x) for x in text.split(","))
    except ParameterError:
        raise
    except ValueError:
        raise ParameterError(
            "densities", f"expected START:STOP:COUNT or a comma list of numbers, got {spec!r}"
        ) from None
    for k in values:
        if not math.isfinite(k) or not 0.0 <= k <= 1.0:
            raise ParameterError("densities", f"densities must be in [0, 1], got {k:g}")
    return values


def parse_vehicles(text: str, cells: int) -> tuple[int, ...]:
    """A comma list of vehicle counts, each in [0, cells]."""
    try:
        values = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise ParameterError("vehicles", f"expected comma-separated integers, got {shown(text)}") from None
    if len(values) > MAX_POINTS:
        raise ParameterError("vehicles", f"at most {MAX_POINTS} vehicle counts, got {len(values)}")
    for n in values:
        if not 0 <= n <= cells:
            raise ParameterError("vehicles", f"must be integers in [0, {cells}], got {shown(n)}")
    return values


_FAMILY_TYPES = {"p": float, "p0": float, "vmax": int, "init": str}
#: The parameters a family of curves may vary (``--family NAME=...``, a curve's ``changes``).
FAMILY_KEYS = tuple(_FAMILY_TYPES)


def check_family_value(name: str, value):
    """A family member's value, validated like the option that sets it (:class:`ParameterError`
    named after that parameter): p and p0 in [0, 1], vmax an integer in [1, 30], init a start."""
    if name in ("p", "p0"):
        return _probability(name, value)
    if name == "vmax":
        return _int("vmax", value, 1, MAX_VMAX)
    if name == "init":
        from .parameters import INITIAL_CONDITIONS

        return _choice("init", value, INITIAL_CONDITIONS)
    raise ParameterError("curves", f"a family varies one of {', '.join(FAMILY_KEYS)}, not {shown(name)}")


def parse_families(families: Sequence[str]) -> tuple[Curve, ...]:
    """Curves from ``NAME=V1,V2,...`` items (NAME in p, p0, vmax, init); several items sweep
    their product. No items: one curve with no changes."""
    if not families:
        return (Curve(""),)
    axes = []
    for item in families:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or name not in _FAMILY_TYPES or not values.strip():
            raise ParameterError(
                "curves", f"expected NAME=V1,V2,... with NAME in p, p0, vmax, init; got {shown(item)}"
            )
        if any(name == axis[0][0] for axis in axes):
            raise ParameterError("curves", f"{name} is given twice; give all its values in one --family")
        axis = []
        for text in values.split(","):
            try:
                value = _FAMILY_TYPES[name](text.strip())
            except ValueError:
                raise ParameterError("curves", f"bad value in {shown(item)}") from None
            try:
                axis.append((name, check_family_value(name, value)))
            except ParameterError as exc:
                raise ParameterError(
                    "curves", f"{name}={text.strip()}: {exc.reason} (as for --{name})"
                ) from None
        axes.append(axis)
    count = math.prod(len(axis) for axis in axes)
    if count > MAX_RUNS:
        raise ParameterError(
            "curves", f"{count} curves (the product of the families), over the limit of {MAX_RUNS}"
        )
    curves = [()]
    for axis in axes:  # the product of all families
        curves = [c + (kv,) for c in curves for kv in axis]
    return tuple(Curve(", ".join(f"{k}={v}" for k, v in c), c) for c in curves)


@dataclass(frozen=True)
class Curve:
    """One family member of a sweep: changes applied to the base parameters, and a legend label."""

    label: str
    changes: tuple = ()  # ((name, value), ...) accepted by ModelParameters.with_changes

    def apply(self, base: ModelParameters) -> ModelParameters:
        return base.with_changes(**dict(self.changes)) if self.changes else base


@dataclass(frozen=True)
class SweepSpec:
    """A density sweep.

    Attributes
    ----------
    base : ModelParameters
        Lattice, noise, initial condition; ``base.seed`` is the root seed, ``base.vehicles`` is
        ignored.
    vehicles : tuple of int
        N of every point (density k = N / K).
    measurement : Measurement
    curves : tuple of Curve
        The family; one curve without changes by default.
    replicas : int
        Independent runs per point.
    """

    base: ModelParameters
    vehicles: tuple
    measurement: Measurement = field(default_factory=Measurement)
    curves: tuple = (Curve(""),)
    replicas: int = 1

    def __post_init__(self):
        if not isinstance(self.base, ModelParameters):
            raise ParameterError("cells", f"base must be ModelParameters, got {shown(self.base)}")
        if not isinstance(self.measurement, Measurement):
            raise ParameterError("steps", f"measurement must be a Measurement, got {shown(self.measurement)}")
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        object.__setattr__(self, "curves", tuple(self.curves))
        if not self.vehicles:
            raise ParameterError("densities", "a sweep needs at least one density")
        if len(self.vehicles) > MAX_POINTS:
            raise ParameterError("densities", f"at most {MAX_POINTS} densities, got {len(self.vehicles)}")
        cells = self.base.cells
        object.__setattr__(self, "vehicles", tuple(_int("vehicles", n, 0, cells) for n in self.vehicles))
        if not self.curves:
            raise ParameterError("curves", "a sweep needs at least one curve")
        if (
            not isinstance(self.replicas, int)
            or isinstance(self.replicas, bool)
            or not (1 <= self.replicas <= 10_000)
        ):
            raise ParameterError("replicas", f"must be an integer in [1, 10000], got {shown(self.replicas)}")
        runs = len(self.curves) * len(self.vehicles) * self.replicas
        if runs > MAX_RUNS:
            # name what made it large: the replicas, else the family, else the densities
            name = "replicas" if self.replicas > 1 else "curves" if len(self.curves) > 1 else "densities"
            raise ParameterError(
                name,
                f"{len(self.curves)} curve(s) x {len(self.vehicles)} densities x {self.replicas} replica(s)"
                f" = {runs} runs, over the limit of {MAX_RUNS} runs per sweep",
            )
        for c in self.curves:
            if not isinstance(c, Curve):
                raise ParameterError("curves", f"must be Curve objects, got {shown(c)}")
            try:
                params = c.apply(self.base)
            except ParameterError as exc:
                raise ParameterError("curves", f"{c.label or 'a curve'}: {exc}") from None
            self.measurement.check(params)

    @classmethod
    def from_densities(cls, base: ModelParameters, densities: Sequence[float], **kwargs) -> SweepSpec:
        return cls(base, tuple(vehicles_for_density(k, base.cells) for k in densities), **kwargs)

    @property
    def densities(self) -> np.ndarray:
        return np.array(self.vehicles, np.float64) / self.base.cells

    def curve_params(self, curve: int) -> ModelParameters:
        return self.curves[curve].apply(self.base)

    def tasks(self) -> list[PointTask]:
        """Every (curve, point, replica) as an independent task, in a fixed order."""
        out = []
        for c in range(len(self.curves)):
            cp = self.curve_params(c)
            for j, n in enumerate(self.vehicles):
                for r in range(self.replicas):
                    seed = point_seed(self.base.seed, c, j, r)
                    params = cp.with_changes(vehicles=n, seed=seed)
                    out.append(PointTask(c, j, r, params, self.measurement))
        return out


@dataclass(frozen=True)
class PointTask:
    """One run of a sweep; picklable, self-contained."""

    curve: int
    point: int
    replica: int
    params: ModelParameters
    measurement: Measurement

    @property
    def work(self) -> int:
        """Vehicle-updates this task performs (for progress and remaining-time estimates)."""
        m = self.measurement
        return max(self.params.vehicles, 1) * (m.transient + m.steps)


@dataclass(frozen=True)
class PointResult:
    curve: int
    point: int
    replica: int
    params: ModelParameters
    summary: Summary


def run_point(task: PointTask, should_stop=None, on_chunk=None) -> PointResult:
    """Run one task (``should_stop`` / ``on_chunk`` as in :func:`engine.run.run`)."""
    result = run(task.params, task.measurement, should_stop=should_stop, on_chunk=on_chunk)
    return PointResult(task.curve, task.point, task.replica, task.params, result.summary)


@dataclass
class SweepResult:
    """Everything a sweep measured, as plain arrays (C curves, P points, R replicas).

    Attributes
    ----------
    spec : SweepSpec
    scalars : dict of str to float64[C, P, R]
        Every statistic of ``engine.observables.SCALARS`` per run (NaN where not run).
    seeds : uint64[C, P, R]
        The seed of every run.
    speed_counts : int64[C, P, vmax_max + 1]
        Speed-class counts pooled over replicas.
    space_gap_counts : int64[C, P, 11], time_gap_counts : int64[C, P, 12]
        Space-gap and time-gap class counts pooled over replicas.
    completed : bool[C, P, R]
        Which runs finished (all True unless the sweep was cancelled).
    elapsed : float
        Wall time in seconds.
    """

    spec: SweepSpec
    scalars: dict
    seeds: np.ndarray
    speed_counts: np.ndarray
    space_gap_counts: np.ndarray
    time_gap_counts: np.ndarray
    completed: np.ndarray
    elapsed: float = 0.0

    @classmethod
    def empty(cls, spec: SweepSpec) -> SweepResult:
        c, p, r = len(spec.curves), len(spec.vehicles), spec.replicas
        vmax = max(spec.curve_params(i).vmax for i in range(c))
        seeds = np.zeros((c, p, r), np.uint64)
        root = spec.base.seed
        for i in range(c):  # the seeds of spec.tasks(), without building every task's parameters
            for j in range(p):
                for k in range(r):
                    seeds[i, j, k] = point_seed(root, i, j, k)
        return cls(
            spec=spec,
            scalars={name: np.full((c, p, r), np.nan) for name in SCALARS},
            seeds=seeds,
            speed_counts=np.zeros((c, p, vmax + 1), np.int64),
            space_gap_counts=np.zeros((c, p, len(SPACE_GAP_CLASSES)), np.int64),
            time_gap_counts=np.zeros((c, p, len(TIME_GAP_CLASSES)), np.int64),
            completed=np.zeros((c, p, r), bool),
        )

    def add(self, res: PointResult) -> None:
        c, j, r = res.curve, res.point, res.replica
        s = res.summary
        for name in SCALARS:
            self.scalars[name][c, j, r] = getattr(s, name)
        self.speed_counts[c, j, : s.speed_counts.size] += s.speed_counts
        self.space_gap_counts[c, j] += s.space_gap_counts
        self.time_gap_counts[c, j] += s.time_gap_counts
        self.completed[c, j, r] = True

    @property
    def complete(self) -> bool:
        return bool(self.completed.all())

    @property
    def densities(self) -> np.ndarray:
        return self.spec.densities

    def mean(self, name: str) -> np.ndarray:
        """float64[C, P]: the replica mean of a statistic (NaN for points with no finished run)."""
        a = self.scalars[name]
        done = self.completed
        with np.errstate(invalid="ignore"):
            total = np.where(done, a, 0.0).sum(axis=2)
            count = done.sum(axis=2)
            return np.where(count > 0, total / np.maximum(count, 1), np.nan)

    def sem(self, name: str) -> np.ndarray:
        """float64[C, P]: standard error of the replica mean (NaN with fewer than 2 replicas)."""
        a = np.where(self.completed, self.scalars[name], np.nan)
        count = self.completed.sum(axis=2)
        with np.errstate(invalid="ignore"), _quiet():
            sd = np.nanstd(a, axis=2, ddof=1)
        return np.where(count > 1, sd / np.sqrt(np.maximum(count, 1)), np.nan)

    def probabilities(self, quantity: str) -> np.ndarray:
        """float64[C, P, classes]: class probabilities of 'speed', 'space_gap' or 'time_gap'."""
        counts = {
            "speed": self.speed_counts,
            "space_gap": self.space_gap_counts,
            "time_gap": self.time_gap_counts,
        }[quantity]
        total = counts.sum(axis=2, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, counts / np.maximum(total, 1), np.nan)

    def classes(self, quantity: str) -> tuple[str, ...]:
        if quantity == "speed":
            return speed_classes(self.speed_counts.shape[2] - 1)
        return SPACE_GAP_CLASSES if quantity == "space_gap" else TIME_GAP_CLASSES


class _quiet:
    """Silence numpy's 'degrees of freedom' RuntimeWarning for all-NaN slices."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


def default_threads() -> int:
    return os.cpu_count() or 1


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

    The kernels release the GIL, so threads run in parallel. Results do not depend on ``threads``.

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
    tasks = spec.tasks()
    result = SweepResult.empty(spec)
    total_work = sum(t.work for t in tasks)
    lock = threading.Lock()
    stop_event = threading.Event()
    state = {"done": 0, "last": 0.0}

    def stopping() -> bool:
        if stop_event.is_set():
            return True
        if should_stop is not None and should_stop():
            stop_event.set()
            return True
        return False

    def on_chunk(work: int) -> None:
        with lock:
            state["done"] += work
            now = time.perf_counter()
            if progress is not None and now - state["last"] >= progress_interval:
                state["last"] = now
                progress(min(state["done"], total_work), total_work)

    def job(task: PointTask) -> PointResult:
        res = run_point(task, should_stop=stopping, on_chunk=on_chunk)
        with lock:
            result.add(res)
            if on_point is not None:
                on_point(res)
        return res

    def lower_priority():
        lower_thread_priority(worker_nice)

    if threads == 1 and worker_nice <= 0:
        for task in tasks:
            try:
                job(task)
            except Cancelled:
                break
    else:
        with ThreadPoolExecutor(
            max_workers=threads, thread_name_prefix="vdr-sweep", initializer=lower_priority
        ) as pool:
            # Largest tasks first keeps both cores busy to the end.
            order = sorted(tasks, key=lambda t: -t.work)
            pending = {pool.submit(job, t) for t in order}
            try:
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in done:
                        if f.cancelled():
                            continue
                        exc = f.exception()
                        if exc is not None and not isinstance(exc, Cancelled):
                            raise exc
                    if stop_event.is_set():
                        for p in pending:
                            p.cancel()
            except BaseException:
                # An error, or Ctrl-C in the waiting thread: the running tasks stop within a
                # chunk and the queued ones never start.
                stop_event.set()
                for p in pending:
                    p.cancel()
                raise
    if progress is not None:
        progress(min(state["done"], total_work), total_work)
    result.elapsed = time.perf_counter() - t_start
    return result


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


def lower_thread_priority(by: int) -> None:
    """Raise the calling thread's nice value by ``by`` (Linux; threads it starts inherit it)."""
    if by > 0 and sys.platform.startswith("linux"):
        try:  # on Linux, PRIO_PROCESS with a thread id sets that thread's nice value
            tid = threading.get_native_id()
            os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + by)
        except OSError:
            pass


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
