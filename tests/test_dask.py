"""The Dask backend (engine.sweep.backends): the same results, bit for bit, as the local threads
whatever the worker count, the bundling, a cancel or a lost worker; the command line's
--local-cluster and --scheduler; the engine without Dask."""

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from distributed import Client, LocalCluster

from engine import cli
from engine.observables import SCALARS
from engine.parameters import Measurement, ModelParameters
from engine.sweep import backends
from engine.sweep.result import SweepResult
from engine.sweep.runner import run_sweep
from engine.sweep.spec import SweepSpec, parse_families


def _spec(vehicles=(5, 20, 40, 60, 80), steps=1500, replicas=2, cells=100):
    base = ModelParameters.create(cells, vehicles=0, p0=0.5, p=0.1, seed=11)
    return SweepSpec(
        base, tuple(vehicles), Measurement(transient=100, steps=steps), curves=parse_families(["p=0.1,0.6"]),
        replicas=replicas,
    )  # fmt: skip


def _assert_same(a: SweepResult, b: SweepResult) -> None:
    for name in SCALARS:
        assert np.array_equal(a.scalars[name], b.scalars[name], equal_nan=True), name
    for name in ("seeds", "speed_counts", "space_gap_counts", "time_gap_counts", "completed"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(
        processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None,
        scheduler_kwargs=backends.QUIET_SCHEDULER, protocol="tcp",  # an address --scheduler takes
    ) as c:  # fmt: skip
        yield c


@pytest.fixture
def backend(cluster):
    client = Client(cluster, set_as_default=False)
    b = backends.DaskBackend(client, name="dask-local", owned=(client,))
    yield b
    b.close()


@pytest.fixture(scope="module")
def reference():
    """The local threads' result of :func:`_spec`, and its runs by (curve, point, replica)."""
    points = {}
    res = run_sweep(_spec(), threads=2, on_point=lambda p: points.__setitem__((p.curve, p.point, p.replica), p))
    assert res.complete
    return res, points


def test_bundles_hold_every_task_once_largest_first():
    tasks = _spec().tasks()
    for target in (1, 1e5, 3e5, 1e12):
        groups = backends.bundles(tasks, target)
        flat = [t for g in groups for t in g]
        assert sorted((t.curve, t.point, t.replica) for t in flat) == sorted(
            (t.curve, t.point, t.replica) for t in tasks
        )
        assert [t.work for t in flat] == sorted((t.work for t in tasks), reverse=True)
        assert all(sum(t.work for t in g) <= target or len(g) == 1 for g in groups)
    assert len(backends.bundles(tasks, 1)) == len(tasks)
    assert len(backends.bundles(tasks, 1e12)) == 1


def test_one_and_two_workers_and_any_bundling_give_the_threads_result(reference, backend, cluster):
    expected, _ = reference
    seen = []
    two = backend.run(_spec(), on_point=seen.append)
    _assert_same(expected, two)
    assert len(seen) == expected.completed.size  # each run once
    assert len({(p.curve, p.point, p.replica) for p in seen}) == len(seen)
    assert backend.describe() == {"backend": "dask-local", "workers": 2}
    # every task a bundle of its own, and everything in one bundle
    for seconds in (1e-9, 1e9):
        backend.bundle_seconds = seconds
        _assert_same(expected, backend.run(_spec()))
    with backends.local_cluster(1, processes=False) as one:
        assert one.describe() == {"backend": "dask-local", "workers": 1}
        _assert_same(expected, one.run(_spec()))


def test_a_scheduler_by_address_gives_the_same_and_close_leaves_it_running(reference, cluster):
    expected, _ = reference
    progress = []
    with backends.connect(cluster.scheduler_address) as remote:
        assert remote.name == "dask-scheduler"
        _assert_same(expected, remote.run(_spec(), progress=lambda d, t: progress.append((d, t))))
    total = sum(t.work for t in _spec().tasks())
    assert progress[-1] == (total, total)
    assert all(d <= t == total for d, t in progress)
    assert [d for d, _ in progress] == sorted(d for d, _ in progress)
    with Client(cluster.scheduler_address, set_as_default=False) as c:  # still there
        assert len(c.nthreads()) == 2


def test_cancel_stops_the_sweep_and_keeps_a_consistent_partial_result(reference, backend):
    _, points = reference
    backend.bundle_seconds = 1e-9  # one task per bundle: most are still queued after the first
    seen = []
    res = backend.run(_spec(), on_point=seen.append, should_stop=lambda: bool(seen))
    assert seen and not res.complete
    assert res.completed.sum() == len(seen) < res.completed.size
    partial = SweepResult.empty(_spec())  # what the same runs give when added from the threads'
    for p in seen:
        partial.add(points[p.curve, p.point, p.replica])
    _assert_same(partial, res)
    for name in SCALARS:  # the runs that never ran stay NaN
        assert np.isnan(res.scalars[name][~res.completed]).all()
    # nothing left running or queued: the next sweep on the same workers is whole
    _assert_same(reference[0], backend.run(_spec()))


def test_a_worker_killed_mid_sweep_has_its_tasks_run_again_elsewhere():
    spec = _spec(vehicles=(30, 40, 50, 60, 70, 80), steps=40_000, replicas=1)
    expected = run_sweep(spec, threads=2)
    with LocalCluster(
        processes=True, n_workers=2, threads_per_worker=1, dashboard_address=None, env=backends.WORKER_ENV,
        scheduler_kwargs=backends.QUIET_SCHEDULER,
    ) as cluster, Client(cluster, set_as_default=False) as client:  # fmt: skip
        b = backends.DaskBackend(client, name="dask-local", bundle_seconds=1e-9)
        pids = sorted(client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids
        seen, killed = [], []

        def on_point(p):
            seen.append(p)
            if not killed:  # the other bundles are running or queued on both workers
                os.kill(pids[0], signal.SIGKILL)
                killed.append(len(seen))

        res = b.run(spec, on_point=on_point)
        assert killed == [1]
        assert pids[0] not in client.run(os.getpid).values()  # that worker was lost
    _assert_same(expected, res)
    assert len(seen) == len({(p.curve, p.point, p.replica) for p in seen}) == expected.completed.size


SWEEP = ["sweep", "--cells", "100", "--densities", "0.05:0.8:5", "--replicas", "2", "--transient", "100",
         "--steps", "1000", "--p0", "0.5", "--p", "0.1", "--family", "p=0.1,0.6"]  # fmt: skip


def _cli(argv, capsys):
    code = cli.main(argv)
    return code, capsys.readouterr().err


def _differences(a: dict, b: dict) -> set:
    return {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}


def test_local_cluster_and_scheduler_csv_byte_identical_to_threads(tmp_path, capsys, cluster):
    out = {name: tmp_path / f"{name}.csv" for name in ("threads", "local", "remote")}
    assert _cli([*SWEEP, "--out", str(out["threads"])], capsys) == (0, "")
    assert _cli([*SWEEP, "--local-cluster", "2", "--out", str(out["local"])], capsys)[0] == 0
    assert _cli([*SWEEP, "--scheduler", cluster.scheduler_address, "--out", str(out["remote"])], capsys)[0] == 0
    csv = {name: p.read_bytes() for name, p in out.items()}
    assert csv["threads"] == csv["local"] == csv["remote"]
    doc = {name: json.loads(p.with_suffix(".json").read_text()) for name, p in out.items()}
    assert doc["threads"]["backend"] == "threads" and doc["threads"]["workers"] == doc["threads"]["threads"]
    assert (doc["local"]["backend"], doc["local"]["workers"]) == ("dask-local", 2)
    assert (doc["remote"]["backend"], doc["remote"]["workers"]) == ("dask-scheduler", 2)
    timing = {"created", "command", "elapsed_s", "files", "backend", "workers", "threads"}
    assert _differences(doc["threads"], doc["local"]) <= timing
    assert _differences(doc["threads"], doc["remote"]) <= timing
    assert doc["threads"]["seeds"] == doc["local"]["seeds"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--local-cluster", "0"], "--local-cluster: must be an integer in [1, 1024], got 0"),
        (["--local-cluster", "2", "--threads", "2"], "--threads: not with --local-cluster"),
        (["--local-cluster", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler: not allowed with"),
        (["--scheduler", "localhost"], "--scheduler: expected tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:70000"], "--scheduler: expected tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:{free}"], "--scheduler: cannot reach tcp://127.0.0.1:{free}: "),
    ],
)
def test_bad_backend_options_are_one_line_exit_2_nothing_written(extra, message, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli, "SCHEDULER_TIMEOUT", 0.5)
    free = _free_port()
    extra = [x.format(free=free) for x in extra]
    code, err = _cli([*SWEEP, *extra, "--out", str(tmp_path / "x.csv")], capsys)
    assert code == 2, err
    assert err.startswith(f"vdr-tca: error: {message.format(free=free)}"), err
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_experiment_on_a_local_cluster_writes_the_same_data(tmp_path, capsys, cluster):
    for name, extra in (("threads", []), ("remote", ["--scheduler", cluster.scheduler_address])):
        assert _cli(["experiment", "m1", "--scale", "0.002", *extra, "--out", str(tmp_path / name)], capsys)[0] == 0
    assert (tmp_path / "threads/m1.csv").read_bytes() == (tmp_path / "remote/m1.csv").read_bytes()
    doc = json.loads((tmp_path / "remote/m1.json").read_text())
    assert (doc["backend"], doc["workers"]) == ("dask-scheduler", 2)


def test_the_engine_runs_without_dask(tmp_path):
    """With dask and distributed unimportable: the engine and the command line import and sweep
    on threads; asking for Dask is a one-line refusal naming the extra."""
    code = textwrap.dedent(
        f"""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("dask", "distributed"):
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        from engine import cli
        from engine.sweep import backends
        argv = {SWEEP!r}
        assert cli.main([*argv, "--out", {str(tmp_path / "a.csv")!r}]) == 0
        assert cli.main([*argv, "--local-cluster", "2", "--out", {str(tmp_path / "b.csv")!r}]) == 2
        try:
            backends.local_cluster(2)
        except backends.BackendError as exc:
            assert "vdr-tca-explorer[dask]" in str(exc), exc
        else:
            raise AssertionError("no BackendError")
        assert not any(m.split(".")[0] in ("dask", "distributed") for m in sys.modules)
        """
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "--local-cluster: needs Dask, an optional extra: pip install 'vdr-tca-explorer[dask]'" in p.stderr
    assert (tmp_path / "a.csv").exists() and not (tmp_path / "b.csv").exists()
