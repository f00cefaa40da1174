"""Where a density sweep's tasks run: one interface, :class:`Backend`, over the local thread pool
of :func:`engine.sweep.runner.run_sweep` (:class:`ThreadBackend`, the default, no dependency) and
Dask distributed (:class:`DaskBackend`: an embedded ``LocalCluster`` from :func:`local_cluster`,
or a running scheduler from :func:`connect`).

Every backend runs the same independent :class:`~engine.sweep.spec.PointTask`\\ s, each with its
own seed (``point_seed``), and adds each (curve, point, replica) to the result once: the
:class:`~engine.sweep.result.SweepResult` is the same, bit for bit, whatever the backend, the
number of workers, the order the tasks finish in and the retries after a lost worker. The
callbacks are those of ``run_sweep``: ``progress(done_work, total_work)``, ``should_stop()``,
``on_point(PointResult)``, and ``on_event(text)`` (something a person may want to know that changes no
number: a Dask worker lost), never two at a time. :func:`open_backend` makes any of them from its
kind and value, as the command line's options and the app's Compute setting name them.

Dask is an optional extra (``pip install 'vdr-tca-explorer[dask]'``), imported only when a Dask
backend is made: this module imports without it.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import logging
import socket
import struct
import time
import uuid
import warnings
from collections.abc import Callable, Sequence

from engine.runs import Cancelled
from engine.schema import BACKEND_OPTIONS, ParameterError, check_address, check_local_workers, shown
from engine.sweep import words
from engine.sweep.result import PointResult, SweepResult
from engine.sweep.runner import default_threads, run_point, run_sweep
from engine.sweep.spec import PointTask, SweepSpec, run_order

#: Vehicle-updates one worker does per second, every observable measured (docs/performance.md,
#: a conservative figure): only for sizing the bundles, never for a result.
UPDATES_PER_SECOND = 3e8
#: Seconds of work one Dask task (a bundle of points) aims at: Dask's overhead per task is of the
#: order of a millisecond, so bundles of about a second keep it under a percent.
BUNDLE_SECONDS = 1.0
#: At least this many bundles per worker when the sweep is small, so that the workers share it.
BUNDLES_PER_WORKER = 8
#: How often a running bundle asks whether the sweep was cancelled (seconds; one round trip to
#: the scheduler each time), and how often the client looks for finished bundles.
STOP_CHECK_INTERVAL = 0.25
POLL_INTERVAL = 0.01
#: The environment of an embedded cluster's worker processes: one thread each.
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
#: An embedded scheduler without a dashboard still serves its health and metrics pages, by default
#: on port 8787 (a warning, then another port, when that is taken): on a free port of loopback.
QUIET_SCHEDULER = {"dashboard_address": "127.0.0.1:0"}



def install_extra_command(extra: str) -> str:
    """The command that installs the package's optional ``extra`` into this very installation:
    from a checkout set up by scripts/setup.sh, that script with the extra (it keeps the venv
    and its stamp right); else this interpreter's own pip (a bare ``pip`` may be another
    Python's, and the package may not be on the package index under its name)."""
    import shlex
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    setup = root / "scripts" / "setup.sh"
    if setup.is_file() and (root / "pyproject.toml").is_file():
        return f"{shlex.quote(str(setup))} --extras {extra}"
    return f"{shlex.quote(sys.executable)} -m pip install 'vdr-tca-explorer[{extra}]'"


#: How to install Dask for this installation (see :func:`install_extra_command`).
DASK_EXTRA = install_extra_command("dask")


class BackendError(RuntimeError):
    """A backend cannot be made: Dask is missing, a scheduler cannot be reached."""


class Backend:
    """Runs the tasks of a sweep somewhere; a context manager (``close`` at the end).

    Attributes
    ----------
    name : str
        What the sidecar records as ``backend``: ``threads``, ``dask-local`` or ``dask-scheduler``.
    """

    name = "backend"

    @property
    def workers(self) -> int:
        """How many tasks run at once (threads, or Dask workers)."""
        raise NotImplementedError

    @property
    def threads(self) -> int:
        """Threads over all workers (the sidecar's ``threads``)."""
        return self.workers

    def run(
        self,
        spec: SweepSpec,
        *,
        progress: Callable[[int, int], None] | None = None,
        should_stop: Callable[[], bool] | None = None,
        on_point: Callable[[PointResult], None] | None = None,
        progress_interval: float = 0.1,
        on_event: Callable[[str], None] | None = None,
    ) -> SweepResult:
        raise NotImplementedError

    def describe(self) -> dict:
        """The sidecar's fields about where the sweep ran."""
        return {"backend": self.name, "workers": self.workers}

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ThreadBackend(Backend):
    """The local thread pool of :func:`~engine.sweep.runner.run_sweep` (the default)."""

    name = "threads"

    def __init__(self, threads: int | None = None, worker_nice: int = 0):
        self._threads = default_threads() if threads is None else int(threads)
        if self._threads < 1:
            raise ParameterError("threads", f"must be >= 1, got {self._threads}")
        self.worker_nice = worker_nice

    @property
    def workers(self) -> int:
        return self._threads

    def run(self, spec, *, progress=None, should_stop=None, on_point=None, progress_interval=0.1, on_event=None):
        return run_sweep(
            spec, threads=self._threads, progress=progress, should_stop=should_stop, on_point=on_point,
            progress_interval=progress_interval, worker_nice=self.worker_nice,
        )  # fmt: skip


def _take(batch, ac, result, seen: set, work_of: dict, on_point) -> int:
    """The points of a batch of finished bundles into ``result`` (each run once, however often
    its bundle ran), a lost one handed back to the scheduler: the work the batch did."""
    work = 0
    for fut, res in batch:
        if fut.status == "error":
            raise fut.exception()
        if not isinstance(res, list):  # no result came
            if fut.status == "lost":  # its worker died before the result reached us:
                ac.add(fut)  # the scheduler computes it again
                continue
            raise BackendError(f"the sweep's task {fut.key} was {fut.status}")  # cancelled elsewhere
        for point in res:
            key = (point.curve, point.point, point.replica)
            if key in seen:  # never counted twice
                continue
            seen.add(key)
            result.add(point)
            if on_point is not None:
                on_point(point)
        work += work_of[fut.key]
    return work


def _release(client, futures, stop, ac) -> None:
    """Stop the bundles still queued or running (the stop event, then cancel) and release every
    key; quietly when the scheduler is gone."""
    pending = [f for f in futures if not f.done()]
    if pending:
        try:
            stop.set()
            client.cancel(pending)
        except Exception:  # the scheduler is gone: nothing left to stop
            pass
    ac.clear()
    try:
        client.cancel(futures)  # release every key
    except Exception:
        pass


# -- bundles -----------------------------------------------------------------------------------
def bundles(tasks: Sequence[PointTask | words.WordTask], target_work: float, group: int = 0) -> list[list]:
    """The tasks (and words) in their run order (``run_order``: largest first, by ``group`` of curves), in
    consecutive bundles of about ``target_work`` vehicle-updates each (a task larger than that is
    a bundle of its own). Every task is in exactly one bundle."""
    order = run_order(tasks, group)
    out: list[list[PointTask]] = []
    current: list[PointTask] = []
    work = 0
    for t in order:
        if current and work + t.work > target_work:
            out.append(current)
            current, work = [], 0
        current.append(t)
        work += t.work
    if current:
        out.append(current)
    return out


def bundle_target(tasks: Sequence[PointTask], workers: int, seconds: float = BUNDLE_SECONDS,
                  rate: float = UPDATES_PER_SECOND) -> float:  # fmt: skip
    """Vehicle-updates per bundle: about ``seconds`` of work, but small enough that every worker
    gets ``BUNDLES_PER_WORKER`` bundles of a small sweep."""
    total = sum(t.work for t in tasks)
    return max(1.0, min(seconds * rate, total / (BUNDLES_PER_WORKER * max(workers, 1))))


def run_bundle(tasks: Sequence[PointTask | words.WordTask], stop_name: str | None = None) -> list[PointResult]:
    """The Dask task: run each task (or word) of a bundle in turn (on a worker). ``stop_name``: the name of
    the sweep's ``distributed.Event``, asked every ``STOP_CHECK_INTERVAL`` s between chunks; once
    set, the bundle stops within a chunk and returns the runs it finished."""
    should_stop = None
    if stop_name is not None:
        should_stop = _StopFlag(stop_name)
    out = []
    for task in tasks:
        try:
            if isinstance(task, words.WordTask):
                out.extend(words.run_word(task, should_stop=should_stop))
            else:
                out.append(run_point(task, should_stop=should_stop))
        except Cancelled:
            break
    return out


class _StopFlag:
    """``should_stop`` on a worker: whether the sweep's Event is set, asked at most every
    ``STOP_CHECK_INTERVAL`` seconds."""

    def __init__(self, name: str):
        self.name = name
        self.event = None
        self.last = time.monotonic()
        self.stopped = False

    def __call__(self) -> bool:
        if self.stopped:
            return True
        now = time.monotonic()
        if now - self.last < STOP_CHECK_INTERVAL:
            return False
        self.last = now
        try:
            if self.event is None:
                from distributed import Event

                self.event = Event(self.name)
            self.stopped = bool(self.event.is_set())
        except Exception:  # no scheduler to ask (a test's plain call): go on
            self.stopped = False
        return self.stopped


def _engine_version() -> str:
    """On a worker: the version of the engine it runs (:func:`check_versions`)."""
    from engine import __version__

    return __version__


#: The packages whose versions must be the same on the client, the scheduler and the workers.
VERSIONED_PACKAGES = ("dask", "distributed")


def check_versions(client, option: str = "--scheduler") -> None:
    """Refuse a cluster that runs other versions than this process: ``dask`` and ``distributed``
    on the scheduler and every worker (``client.get_versions``), and the engine's ``__version__``
    on every worker (``client.run``). Raises :class:`BackendError`, one line naming both versions
    and where the other one runs; workers that join later are not checked."""
    from engine import __version__

    try:
        versions = client.get_versions(check=False)
    except Exception as exc:
        raise BackendError(f"{option}: cannot ask the cluster its versions: {_first_line(exc)}") from None
    ours = versions.get("client", {}).get("packages", {})
    places = [("the scheduler", versions.get("scheduler") or {})]
    places += [(f"the worker {addr}", info or {}) for addr, info in sorted((versions.get("workers") or {}).items())]
    for package in VERSIONED_PACKAGES:
        for where, info in places:
            theirs = (info.get("packages") or {}).get(package)
            if theirs != ours.get(package):
                raise BackendError(
                    f"{option}: {where} runs {package} {theirs}, this process {package} {ours.get(package)}; "
                    "install the same versions on both"
                )
    try:
        engines = client.run(_engine_version)
    except Exception as exc:
        raise BackendError(f"{option}: the workers cannot run the engine: {_first_line(exc)}") from None
    for addr, theirs in sorted(engines.items()):
        if theirs != __version__:
            raise BackendError(
                f"{option}: the worker {addr} runs vdr-tca-explorer {theirs}, this process {__version__}; "
                "install the same version on the workers"
            )


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0]}" if text else type(exc).__name__


# -- Dask ----------------------------------------------------------------------------------------
def _import_distributed(option: str = "dask"):
    try:
        import distributed
    except ImportError as exc:
        raise BackendError(f"{option}: needs Dask, an optional extra: {DASK_EXTRA} ({exc})") from None
    return distributed


class DaskBackend(Backend):
    """Sweeps on a Dask ``Client``: each bundle of tasks (about ``bundle_seconds`` of work) is one
    Dask task, submitted with an explicit key, ``pure=False`` and ``retries``; results are added
    as the bundles complete. A cancel sets the sweep's ``distributed.Event`` (running bundles stop
    within a chunk) and cancels every future not done (queued bundles never start).

    Made by :func:`local_cluster` or :func:`connect`, or around a client of your own
    (``DaskBackend(client)``: ``close`` then leaves the client and its cluster open unless
    ``owned`` lists them).
    """

    def __init__(
        self,
        client,
        *,
        name: str = "dask-scheduler",
        owned: Sequence = (),
        bundle_seconds: float = BUNDLE_SECONDS,
        updates_per_second: float = UPDATES_PER_SECOND,
        retries: int = 1,
        warm: bool = True,
    ):
        self.client = client
        self.name = name
        self._owned = list(owned)
        self.bundle_seconds = bundle_seconds
        self.updates_per_second = updates_per_second
        self.retries = retries
        self._warmed: set[bool] = set()
        self._warm = warm
        if warm:
            self.warm(zoo=False)

    @property
    def workers(self) -> int:
        return len(self.client.nthreads())

    @property
    def threads(self) -> int:
        return int(sum(self.client.nthreads().values()))

    def warm(self, zoo: bool) -> None:
        """Load the kernels on every worker (``zoo``: the other models' too): the
        :class:`~engine.compute.dask_plugins.WarmUp` plugin, so that the workers that join later
        are warmed too, or, if the scheduler refuses it, ``client.run`` on the workers of now."""
        if zoo not in self._warmed:
            from engine.compute.dask_plugins import register_warm_up, warm_kernels

            if not register_warm_up(self.client, zoo):
                self.client.run(warm_kernels, zoo)
            self._warmed.add(zoo)

    def describe(self) -> dict:
        """The sidecar's fields, and a scheduler's ``dashboard`` link when it serves one."""
        out = super().describe()
        if self.name == "dask-scheduler":  # (an embedded cluster has none: QUIET_SCHEDULER)
            if not hasattr(self, "_dashboard"):
                self._dashboard = _dashboard_link(self.client)
            if self._dashboard:
                out["dashboard"] = self._dashboard
        return out

    def run(self, spec, *, progress=None, should_stop=None, on_point=None, progress_interval=0.1, on_event=None):
        """``on_event(text)``: a worker was lost (its tasks run again on the others)."""
        from distributed import Event, as_completed

        t_start = time.perf_counter()
        client = self.client
        packed, tasks = words.plan(spec)  # a word of the ensemble kernel is a bundle of its own
        result = SweepResult.empty(spec)
        total_work = sum(t.work for t in tasks) + sum(w.work for w in packed)
        if self._warm and any(t.params.model != "vdr-tca" for t in tasks):
            self.warm(zoo=True)
        units = [*packed, *tasks]
        target = bundle_target(units, self.workers, self.bundle_seconds, self.updates_per_second)
        groups = bundles(units, target, spec.group)
        token = uuid.uuid4().hex[:12]
        stop_name = f"vdr-sweep-stop-{token}"
        stop = Event(stop_name, client=client)
        futures = []
        work_of = {}
        for i, group in enumerate(groups):
            f = client.submit(
                run_bundle, group, stop_name, key=f"vdr-sweep-{token}-{i:06d}", pure=False,
                retries=self.retries, priority=len(groups) - i,
            )  # fmt: skip
            futures.append(f)
            work_of[f.key] = sum(t.work for t in group)
        done_work = 0
        last = 0.0
        seen: set[tuple[int, int, int]] = set()
        ac = as_completed(futures, loop=client.loop, with_results=True)
        watch = _WorkerWatch(client, on_event) if on_event is not None else None
        try:
            while not ac.is_empty():
                if should_stop is not None and should_stop():
                    break
                if watch is not None:
                    watch.check()
                batch = ac.next_batch(block=False)
                if not batch:
                    time.sleep(POLL_INTERVAL)
                    continue
                done_work += _take(batch, ac, result, seen, work_of, on_point)
                now = time.perf_counter()
                if progress is not None and now - last >= progress_interval:
                    last = now
                    progress(min(done_work, total_work), total_work)
            else:
                if watch is not None:  # a worker lost since the last look
                    watch.check(now=True)
        finally:  # done, cancelled, or an error (Ctrl-C in a callback): nothing more runs
            _release(client, futures, stop, ac)
        if progress is not None:
            progress(min(done_work, total_work), total_work)
        result.elapsed = time.perf_counter() - t_start
        return result

    def close(self) -> None:
        for thing in reversed(self._owned):
            try:
                thing.close()
            except Exception:
                pass
        self._owned = []


def local_cluster(n_workers: int, *, processes: bool = True, **kwargs) -> DaskBackend:
    """A Dask backend on an embedded ``LocalCluster`` of ``n_workers`` workers, one thread each
    (``processes``: worker processes with ``WORKER_ENV``; False: threads of this process), no
    dashboard; at most as many as this machine takes (``engine.schema.local_worker_limit``: its
    cores and memory). ``kwargs`` go to :class:`DaskBackend`. ``close`` shuts the cluster down."""
    if isinstance(n_workers, bool) or not isinstance(n_workers, int):
        raise ParameterError("local_cluster", f"must be an integer, got {shown(n_workers)}")
    check_local_workers("local_cluster", n_workers)
    distributed = _import_distributed("--local-cluster")
    extra = {"env": dict(WORKER_ENV)} if processes else {}
    cluster = distributed.LocalCluster(
        n_workers=n_workers, threads_per_worker=1, processes=processes, dashboard_address=None,
        scheduler_kwargs=QUIET_SCHEDULER, silence_logs=logging.ERROR, **extra,
    )  # fmt: skip
    try:
        client = distributed.Client(cluster, set_as_default=False)
    except BaseException:
        cluster.close()
        raise
    try:
        return DaskBackend(client, name="dask-local", owned=(cluster, client), **kwargs)
    except BaseException:
        client.close()
        cluster.close()
        raise


def connect(address: str, *, timeout: float = 5.0, **kwargs) -> DaskBackend:
    """A Dask backend on the scheduler at ``address`` (``tcp://HOST:PORT``). Raises
    :class:`BackendError` when it cannot be reached within ``timeout`` seconds, has no worker, or
    runs other versions of dask, distributed or the engine (:func:`check_versions`). ``close``
    closes the client, never the scheduler."""
    distributed = _import_distributed("--scheduler")
    security = _tls_security(distributed, address)
    probe_scheduler(address, timeout)
    client = _quiet_client(distributed, address, timeout, security)
    try:
        if not client.nthreads():
            client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        client.close()
        raise BackendError(f"--scheduler: {address} has no worker ({type(exc).__name__})") from None
    try:
        check_versions(client, "--scheduler")
        return DaskBackend(client, name="dask-scheduler", owned=(client,), **kwargs)
    except BaseException:
        client.close()
        raise


#: Bytes a Dask handshake may have (the first message a scheduler sends: a few hundred).
_HANDSHAKE_MAX = 1 << 20
#: Seconds an HTTP server has to answer a request, once the peer said nothing of its own.
_HTTP_WAIT = 1.0


def _host_port(address: str) -> tuple[str, int]:
    rest = address.split("://", 1)[1]
    host, _, port = rest.rpartition(":")
    return host.strip("[]"), int(port)


def probe_scheduler(address: str, timeout: float = 5.0) -> None:
    """Before Dask is handed ``address``: connect with a plain socket (at most ``timeout``
    seconds) and, for ``tcp://``, read what answers (at most ``timeout`` seconds): a Dask
    scheduler sends its handshake first (a length-prefixed message naming its pickle protocol and
    compressions). Anything else is a :class:`BackendError`, one line saying what answered (a
    refusal, no answer to connecting, an HTTP server, bytes that are not Dask's, silence), so that
    Dask never waits on, nor allocates for, a peer that is not a scheduler. ``tls://`` is only
    connected to (its server speaks after the client's TLS hello)."""
    host, port = _host_port(address)
    wait = f"{timeout:g} s"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise BackendError(f"--scheduler: cannot reach {address}: no answer to connecting within {wait}") from None
    except OSError as exc:  # refused, no such host, no route
        reason = exc.strerror or _first_line(exc)
        raise BackendError(f"--scheduler: cannot reach {address}: {reason}") from None
    except (UnicodeError, ValueError):  # a host name no resolver takes (a label over 63 characters)
        raise BackendError(f"--scheduler: cannot reach {address}: not a valid host name") from None
    try:
        if address.startswith("tls://"):
            return
        sock.settimeout(timeout)
        try:
            head = _read_exactly(sock, 8)
        except TimeoutError:
            head = None
        if head is None:  # silent: maybe a server that waits for a request (HTTP)
            try:
                sock.settimeout(_HTTP_WAIT)
                sock.sendall(b"GET / HTTP/1.0\r\n\r\n")
                reply = sock.recv(5)
            except OSError:
                reply = b""
            if reply.startswith(b"HTTP"):
                raise BackendError(
                    f"--scheduler: {address} answered, but not as a Dask scheduler (it speaks HTTP: "
                    "a dashboard or a web server? a scheduler's port is usually 8786)"
                )
            raise BackendError(
                f"--scheduler: {address} accepted the connection and never answered within {wait}: not a Dask scheduler"
            )
        size = struct.unpack("<Q", head)[0] if len(head) == 8 else 0
        body = b""
        if 16 <= size <= _HANDSHAKE_MAX:
            try:
                body = _read_exactly(sock, size - 8)
            except TimeoutError:
                body = b""
        if not (b"pickle-protocol" in body or b"compression" in body):
            what = "it speaks HTTP" if head.startswith(b"HTTP") else (
                "bytes that are not Dask's handshake" if head else "it closed the connection"
            )
            raise BackendError(f"--scheduler: {address} answered, but not as a Dask scheduler ({what})")
    finally:
        sock.close()


def _read_exactly(sock, n: int) -> bytes:
    """Up to ``n`` bytes (fewer when the peer closes); TimeoutError when nothing more comes in time."""
    out = bytearray()
    while len(out) < n:
        chunk = sock.recv(n - len(out))
        if not chunk:
            break
        out += chunk
    return bytes(out)


def _tls_security(distributed, address: str):
    """For ``tls://``, Dask's TLS settings (its config's ``distributed.comm.tls``), else None;
    a :class:`BackendError` when they are missing (Dask would fail deep inside)."""
    if not address.startswith("tls://"):
        return None
    try:
        security = distributed.Security()
        context = security.get_connection_args("client").get("ssl_context")
    except Exception as exc:
        raise BackendError(f"--scheduler: {address}: Dask's TLS settings cannot be used: {_first_line(exc)}") from None
    if context is None:
        raise BackendError(
            f"--scheduler: {address}: tls:// needs Dask's TLS settings (distributed.comm.tls.ca-file, "
            ".client.cert and .client.key in the Dask config); none are set"
        )
    return security


def _quiet_client(distributed, address: str, timeout: float, security):
    """``distributed.Client(address)``, or a :class:`BackendError` (``cannot reach``, one line)
    whatever it raised (OSError, TimeoutError, ValueError, what a strange peer provokes); the
    half-made client is then collected at once, its ``__del__`` (which tries to close what never
    opened, a traceback seconds later) kept off stderr."""
    import gc
    import sys
    import threading

    extra = {"security": security} if security is not None else {}
    made: dict = {}

    def make():
        try:
            with warnings.catch_warnings():  # its table of versions: check_versions says it in one line
                warnings.simplefilter("ignore", distributed.versions.VersionMismatchWarning)
                made["client"] = distributed.Client(address, timeout=timeout, set_as_default=False, **extra)
        except Exception as exc:
            made["failure"] = _first_line(exc)

    # Dask's own timeout is not kept by a peer that sends a handshake and then nothing: a deadline
    # of our own (the thread, if it ever ends, drops what it made).
    maker = threading.Thread(target=make, name="vdr-dask-connect", daemon=True)
    maker.start()
    maker.join(2 * timeout)
    if "client" in made:
        return made["client"]
    failure = made.get("failure") or f"it began Dask's handshake and did not finish it within {2 * timeout:g} s"
    # Out of the handler: the traceback, which held the half-made client, is gone.
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _info: None
    try:
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise BackendError(f"--scheduler: cannot reach {address}: {failure}")


# -- one factory, and the app's connection check ---------------------------------------------------
#: Seconds a scheduler has to answer (``--scheduler``, the app's Compute setting and its Check).
SCHEDULER_TIMEOUT = 5.0
#: What ``on_event`` says when a worker has gone mid-sweep.
LOST_WORKER = "a worker was lost; its tasks run again elsewhere"
#: How often a sweep with ``on_event`` asks the scheduler which workers it has (seconds).
WATCH_INTERVAL = 0.5
#: The packages whose versions the scheduler must share with this process (as Dask checks them);
#: the workers must share every one, the engine's and Numba's too (they run the kernels).
_SCHEDULER_PACKAGES = ("python", "dask", "distributed", "cloudpickle", "tornado", "toolz", "lz4")
_ENGINE_PACKAGES = ("vdr-tca-explorer", "numba")


def dask_installed() -> bool:
    """Whether the optional Dask extra is there (without importing it)."""
    import importlib.util

    try:
        return importlib.util.find_spec("distributed") is not None
    except (ImportError, ValueError):
        return False


def open_backend(kind: str, value=None, *, timeout: float | None = None, **kwargs) -> Backend:
    """The backend ``kind`` with ``value``: ``("threads", N | None)`` (None: every core),
    ``("dask-local", N)`` (an embedded cluster of N worker processes), ``("dask-scheduler",
    "tcp://HOST:PORT")`` (a running scheduler, which has ``timeout`` seconds to answer, by default
    ``SCHEDULER_TIMEOUT``).
    ``kwargs`` go to the backend. Raises :class:`BackendError`, one line, the reason alone (the
    command line puts the option before it: ``BACKEND_OPTIONS``)."""
    if kind not in BACKEND_OPTIONS:
        raise BackendError(f"unknown compute backend {shown(kind)} (one of {', '.join(BACKEND_OPTIONS)})")
    try:
        if kind == "threads":
            return ThreadBackend(value, **kwargs)
        if kind == "dask-local":
            return local_cluster(value, **kwargs)
        wait = SCHEDULER_TIMEOUT if timeout is None else timeout
        return connect(check_address("scheduler", value), timeout=wait, **kwargs)
    except ParameterError as exc:
        subject = {"threads": "threads: ", "local_cluster": "workers: "}.get(exc.name, "")
        raise BackendError(subject + exc.reason) from None
    except BackendError as exc:
        raise BackendError(_reason(exc)) from None


def check_scheduler(address: str, timeout: float | None = None) -> dict:
    """What the Dask scheduler at ``address`` offers a sweep (the app's Check): ``{"address",
    "workers", "threads", "dashboard": its link or None, "versions": "ok" or which packages differ
    from this process's}``. Raises :class:`BackendError`, one line: a malformed address, Dask
    missing, no answer or no worker within ``timeout`` seconds (by default ``SCHEDULER_TIMEOUT``)
    each: connecting, then waiting for a worker, so up to about twice that."""
    backend = open_backend("dask-scheduler", address, timeout=timeout, warm=False)
    try:
        client = backend.client
        nthreads = client.nthreads()
        versions = client.get_versions(packages=[*_ENGINE_PACKAGES, "bokeh"])
        return {
            "address": address.strip(),
            "workers": len(nthreads),
            "threads": int(sum(nthreads.values())),
            "dashboard": _dashboard_link(client, versions),
            "versions": _version_differences(versions),
        }
    except (OSError, TimeoutError) as exc:
        raise BackendError(f"{address.strip()} stopped answering: {_first_line(exc)}") from None
    finally:
        backend.close()


class _WorkerWatch:
    """``on_event(LOST_WORKER)`` when a worker the scheduler had is gone (a worker restarted by its
    nanny comes back under another address), asked at most every ``WATCH_INTERVAL`` seconds."""

    def __init__(self, client, on_event: Callable[[str], None]):
        self.client, self.on_event = client, on_event
        self.known = set(client.nthreads())
        self.last = time.monotonic()

    def check(self, now: bool = False) -> None:
        t = time.monotonic()
        if not now and t - self.last < WATCH_INTERVAL:
            return
        self.last = t
        try:
            current = set(self.client.nthreads())
        except Exception:  # the scheduler is busy or gone: the sweep's own wait says so
            return
        gone = len(self.known - current)
        self.known = current
        if gone == 1:
            self.on_event(LOST_WORKER)
        elif gone:
            self.on_event(f"{gone} workers were lost; their tasks run again elsewhere")


def _dashboard_link(client, versions=None) -> str | None:
    """The scheduler's dashboard, or None when it serves none (without bokeh where the scheduler
    runs, Dask still names a port whose pages are missing)."""
    try:
        if versions is None:
            versions = client.get_versions(packages=["bokeh"])
        if not (versions.get("scheduler") or {}).get("packages", {}).get("bokeh"):
            return None
        return client.dashboard_link or None
    except Exception:
        return None


def _version_differences(versions: dict) -> str:
    """``"ok"``, or one line naming each package whose version differs between this process and
    the scheduler or a worker (a worker running another engine could give other numbers)."""
    here = versions["client"]["packages"]
    scheduler = (versions.get("scheduler") or {}).get("packages") or {}
    workers = [(w or {}).get("packages") or {} for w in (versions.get("workers") or {}).values()]
    out = []
    for pkg, mine in here.items():
        if pkg == "bokeh":
            continue
        theirs = {w.get(pkg) for w in workers}
        if pkg in _SCHEDULER_PACKAGES:
            theirs.add(scheduler.get(pkg))
        other = sorted(str(v) if v else "missing" for v in theirs if v != mine)
        if other:
            out.append(f"{pkg} {mine or 'missing'} here, {' / '.join(other)} there")
    return "ok" if not out else "versions differ: " + "; ".join(out)


def _reason(exc: BackendError) -> str:
    """A backend's refusal without the command line's option before it."""
    text = str(exc)
    for option in (*BACKEND_OPTIONS.values(), "dask"):
        if text.startswith(option + ": "):
            return text[len(option) + 2 :]
    return text

