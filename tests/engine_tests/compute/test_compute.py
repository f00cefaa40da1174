"""One factory for the compute backends (engine.compute.backends.open_backend), the app's connection
check (check_scheduler) and the app's sweep worker process on any backend (serve_one_sweep): its
refusals are one line, a lost Dask worker is said and changes no number."""

import os
import pickle
import queue
import signal
import threading

import pytest
from distributed import Client

from engine.compute import backends
from engine.compute.process import serve_one_sweep
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.schema import local_worker_limit
from engine.sweep.runner import run_sweep
from engine.sweep.spec import SweepSpec, parse_families
from tests.dask_clusters import local_cluster
from tests.sweep_checks import assert_same as _assert_same
from tests.sweep_checks import free_port as _free_port


def _spec(vehicles=(5, 20, 40), steps=500, replicas=1, cells=100):
    base = ModelParameters.create(cells, vehicles=0, p0=0.5, p=0.1, seed=11)
    return SweepSpec(
        base, tuple(vehicles), Measurement(transient=100, steps=steps), curves=parse_families(["p=0.1,0.6"]),
        replicas=replicas,
    )  # fmt: skip






@pytest.fixture(scope="module")
def cluster():
    with local_cluster(protocol="tcp") as c:
        yield c


class Outbox:
    """What serve_one_sweep puts, in order; ``on_put`` sees each message as it comes."""

    def __init__(self, on_put=None):
        self.messages, self.on_put = [], on_put

    def put(self, message):
        self.messages.append(message)
        if self.on_put is not None:
            self.on_put(message)

    def kinds(self):
        return [m[0] for m in self.messages]


def _serve(spec, backend, outbox=None):
    inbox = queue.Queue()
    inbox.put(pickle.dumps((spec, backend)))
    outbox = outbox or Outbox()
    serve_one_sweep(inbox, outbox, threading.Event())
    return outbox


@pytest.mark.parametrize(
    "kind, value, message",
    [
        ("threads", 0, "threads: must be >= 1, got 0"),
        ("dask-local", 0, f"workers: must be an integer in [1, {local_worker_limit()[0]}], got 0"),
        ("dask-scheduler", "localhost:8786", "expected tcp://HOST:PORT (port 1 ... 65535), got 'localhost:8786'"),
        ("dask-scheduler", "tcp://127.0.0.1:{free}", "cannot reach tcp://127.0.0.1:{free}: "),
        ("slurm", 2, "unknown compute backend 'slurm' (one of threads, dask-local, dask-scheduler)"),
    ],
)
def test_open_backend_refuses_in_one_line_without_an_option(kind, value, message):
    free = _free_port()
    if isinstance(value, str):
        value = value.format(free=free)
    with pytest.raises(backends.BackendError) as info:
        backends.open_backend(kind, value, timeout=0.5)
    text = str(info.value)
    assert text.startswith(message.format(free=free)), text
    assert "\n" not in text and not text.startswith("--")


def test_open_backend_makes_each_kind(cluster):
    with backends.open_backend("threads", 2) as b:
        assert b.describe() == {"backend": "threads", "workers": 2}
    with backends.open_backend("dask-scheduler", f"  {cluster.scheduler_address} ") as b:
        # no bokeh where this scheduler runs: Dask names a port, but serves no dashboard there
        assert b.describe() == {"backend": "dask-scheduler", "workers": 2}
        assert b.threads == 2


def test_check_scheduler_names_the_workers_threads_and_versions(cluster):
    info = backends.check_scheduler(cluster.scheduler_address, timeout=5)
    assert info == {
        "address": cluster.scheduler_address, "workers": 2, "threads": 2, "dashboard": None, "versions": "ok",
    }  # fmt: skip
    with Client(cluster.scheduler_address, set_as_default=False) as c:  # the check left it running
        assert len(c.nthreads()) == 2


def test_version_differences_name_each_package():
    here = {"dask": "1", "numba": "0.60", "vdr-tca-explorer": "0.6.0", "bokeh": None}
    versions = {
        "client": {"packages": here},
        "scheduler": {"packages": {**here, "numba": None, "bokeh": "3.4"}},  # the scheduler runs no kernel
        "workers": {"a": {"packages": here}, "b": {"packages": {**here, "vdr-tca-explorer": "0.5.0"}}},
    }
    assert backends._version_differences(versions) == "versions differ: vdr-tca-explorer 0.6.0 here, 0.5.0 there"
    versions["workers"]["b"]["packages"] = here
    assert backends._version_differences(versions) == "ok"


def test_serve_one_sweep_runs_on_a_scheduler_and_names_it(cluster):
    expected = run_sweep(_spec(), threads=2)
    out = _serve(_spec(), ("dask-scheduler", cluster.scheduler_address))
    kinds = out.kinds()
    assert kinds[0] == "backend" and kinds[-1] == "done" and "failed" not in kinds
    where = {"backend": "dask-scheduler", "workers": 2, "threads": 2, "address": cluster.scheduler_address}
    assert out.messages[0][1] == where
    result = out.messages[-1][1]
    _assert_same(expected, result)
    assert result.backend == where
    assert kinds.count("point") == expected.completed.size


def test_serve_one_sweep_reports_an_unreachable_scheduler_in_one_line(monkeypatch):
    monkeypatch.setattr(backends, "SCHEDULER_TIMEOUT", 0.5)
    free = _free_port()
    out = _serve(_spec(), ("dask-scheduler", f"tcp://127.0.0.1:{free}"))
    assert out.kinds() == ["failed"]
    message = out.messages[0][1]
    assert message.startswith(f"cannot reach tcp://127.0.0.1:{free}: "), message
    assert "\n" not in message
    out = _serve(_spec(), ("dask-scheduler", "tcp://nowhere"))
    assert out.messages == [("failed", "expected tcp://HOST:PORT (port 1 ... 65535), got 'tcp://nowhere'")]


def test_a_lost_worker_is_an_event_and_the_sweep_still_gives_the_threads_result():
    spec = _spec(vehicles=(30, 40, 50, 60, 70, 80), steps=40_000)
    expected = run_sweep(spec, threads=2)
    with local_cluster(processes=True) as cluster, Client(cluster, set_as_default=False) as client:
        pids = sorted(client.run(os.getpid).values())
        killed = []

        def kill_one(message):
            if message[0] == "point" and not killed:  # the other bundles run or wait on both workers
                os.kill(pids[0], signal.SIGKILL)
                killed.append(1)

        out = _serve(spec, ("dask-scheduler", cluster.scheduler_address), Outbox(kill_one))
    assert killed
    kinds = out.kinds()
    assert kinds[-1] == "done" and "failed" not in kinds
    assert ("event", backends.LOST_WORKER) in out.messages
    _assert_same(expected, out.messages[-1][1])
    points = [m[1] for m in out.messages if m[0] == "point"]
    assert len(points) == len({(p.curve, p.point, p.replica) for p in points}) == expected.completed.size
