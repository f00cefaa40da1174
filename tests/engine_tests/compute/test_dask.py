"""The Dask backend (engine.compute.backends): the same results, bit for bit, as the local threads
whatever the worker count, the bundling, a cancel or a lost worker; the command line's
--local-cluster and --scheduler; the engine without Dask."""

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from distributed import Client

from engine import cli
from engine.compute import backends
from engine.measure.measurement import Measurement
from engine.measure.observables import SCALARS
from engine.models import ModelParameters
from engine.schema import local_worker_limit
from engine.sweep.result import SweepResult
from engine.sweep.runner import run_sweep
from engine.sweep.spec import SweepSpec, parse_families
from tests.dask_clusters import local_cluster
from tests.sweep_checks import assert_same as _assert_same
from tests.sweep_checks import free_port as _free_port


def _spec(vehicles=(5, 20, 40, 60, 80), steps=1500, replicas=2, cells=100):
    """Runs of the scalar kernel, one task each (``auto`` would put these 20 runs with
    distributions into one word of the ensemble kernel: one task)."""
    base = ModelParameters.create(cells, vehicles=0, p0=0.5, p=0.1, seed=11)
    return SweepSpec(
        base, tuple(vehicles), Measurement(transient=100, steps=steps), curves=parse_families(["p=0.1,0.6"]),
        replicas=replicas, kernel="scalar",
    )  # fmt: skip




@pytest.fixture(scope="module")
def cluster():
    with local_cluster(protocol="tcp") as c:  # an address --scheduler takes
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


@pytest.mark.parametrize("kernel", ["ensemble", "auto"])
def test_the_ensemble_kernels_words_on_dask_give_the_threads_result(backend, kernel):
    """A word of 64 runs is one Dask task: the same numbers as on the threads, bit for bit, each
    run once; a cancel keeps a consistent partial result, whole words."""
    from dataclasses import replace

    from engine.sweep import words

    spec = replace(
        _spec(vehicles=tuple(range(5, 95, 3)), replicas=3), measurement=Measurement(100, 400, distributions=False),
        kernel=kernel,
    )
    packed, rest = words.plan(spec)
    assert packed and len(packed[0].tasks) == 64  # (auto: this ring of 100 cells pays)
    expected = run_sweep(spec, threads=2)
    seen = []
    _assert_same(expected, backend.run(spec, on_point=seen.append))
    assert len({(p.curve, p.point, p.replica) for p in seen}) == len(seen) == expected.completed.size
    backend.bundle_seconds = 1e-9
    seen = []
    partial = backend.run(spec, on_point=seen.append, should_stop=lambda: bool(seen))
    assert seen and not partial.complete and partial.completed.sum() == len(seen)
    for name in SCALARS:  # the runs that ran are the threads', the others NaN
        done = partial.completed
        assert np.array_equal(partial.scalars[name][done], expected.scalars[name][done], equal_nan=True)
        assert np.isnan(partial.scalars[name][~done]).all()


def test_an_open_roads_sweep_and_phase_diagram_on_dask_give_the_threads_result(backend):
    """The open road travels with every task (its rates per point and curve): a sweep over alpha
    in a family over beta, and an (alpha, beta) map, the threads' bit for bit, the open road's
    statistics included."""
    from engine.models import get
    from engine.models.road import OpenEnds, Road
    from engine.sweep.phase import PhaseMaps, PhaseSpec, parse_axis

    road = Road(ends=OpenEnds(0.5, 0.5))
    base = get("tasep").create(60, vehicles=0, seed=4)
    m = Measurement(transient=100, steps=300, distributions=False)
    spec = SweepSpec(base, (0,), m, curves=parse_families(["beta=0.3,0.9"]), road=road, rate="alpha",
                     rates=(0.1, 0.5, 0.9), replicas=2, kernel="scalar")  # fmt: skip
    expected = run_sweep(spec, threads=2)
    assert "bulk_density" in expected.scalars
    _assert_same(expected, backend.run(spec))
    phase = PhaseSpec(base, (0,), parse_axis("alpha=0.2,0.8"), parse_axis("beta=0.2,0.8"), m,
                      branches=("homogeneous",), road=road, kernel="scalar")  # fmt: skip
    threads, dask = PhaseMaps(phase, run_sweep(phase.sweep, threads=2)), PhaseMaps(phase, backend.run(phase.sweep))
    for name, values in threads.maps.items():
        assert np.array_equal(values, dask.maps[name], equal_nan=True), name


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
    with local_cluster(processes=True) as cluster, Client(cluster, set_as_default=False) as client:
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




@pytest.mark.parametrize(
    "extra, message",
    [
        (["--local-cluster", "0"], f"--local-cluster: must be an integer in [1, {local_worker_limit()[0]}], got 0"),
        (["--local-cluster", "2", "--threads", "2"], "--threads: not with --local-cluster"),
        (["--local-cluster", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler: not allowed with"),
        (["--scheduler", "localhost"], "--scheduler: expected tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:70000"], "--scheduler: expected tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:{free}"], "--scheduler: cannot reach tcp://127.0.0.1:{free}: "),
    ],
)
def test_bad_backend_options_are_one_line_exit_2_nothing_written(extra, message, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(backends, "SCHEDULER_TIMEOUT", 0.5)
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
        from engine.compute import backends
        argv = {SWEEP!r}
        assert cli.main([*argv, "--out", {str(tmp_path / "a.csv")!r}]) == 0
        assert cli.main([*argv, "--local-cluster", "2", "--out", {str(tmp_path / "b.csv")!r}]) == 2
        try:
            backends.local_cluster(2)
        except backends.BackendError as exc:
            assert backends.DASK_EXTRA in str(exc), exc
        else:
            raise AssertionError("no BackendError")
        assert not any(m.split(".")[0] in ("dask", "distributed") for m in sys.modules)
        """
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    from engine.compute.backends import DASK_EXTRA

    assert DASK_EXTRA.endswith("scripts/setup.sh --extras dask")  # (a checkout: its own set-up)
    assert f"--local-cluster: needs Dask, an optional extra: {DASK_EXTRA}\n" in p.stderr
    assert (tmp_path / "a.csv").exists() and not (tmp_path / "b.csv").exists()


# -- the warm-up plugin and the version check --------------------------------------------------
def _warmed(client, name, n, timeout=60.0) -> dict:
    """Each worker's ``warmed`` of the plugin ``name`` (None: it has none), once ``n`` workers
    report True."""
    from engine.compute.dask_plugins import warm_state

    deadline = time.monotonic() + timeout
    while True:
        state = {w: s.get(name) for w, s in client.run(warm_state).items()}
        if len(state) >= n and all(v is True for v in state.values()) or time.monotonic() > deadline:
            return state
        time.sleep(0.1)


def test_the_warm_up_plugin_warms_the_workers_that_join_later(reference):
    from engine.compute.dask_plugins import plugin_name

    with local_cluster(1) as cluster, Client(cluster, set_as_default=False) as client:
        b = backends.DaskBackend(client, name="dask-local")
        assert list(_warmed(client, plugin_name(False), 1).values()) == [True]
        cluster.scale(2)  # a worker that joins after the backend was made
        client.wait_for_workers(2, timeout=30)
        state = _warmed(client, plugin_name(False), 2)
        assert len(state) == 2 and all(v is True for v in state.values()), state
        # No zoo yet: one look (a registered plugin says False until warmed; None: there is none).
        assert _warmed(client, plugin_name(True), 0, timeout=0) == dict.fromkeys(state)
        b.warm(zoo=True)
        assert all(v is True for v in _warmed(client, plugin_name(True), 2).values())
        _assert_same(reference[0], b.run(_spec()))


def test_a_scheduler_that_refuses_the_plugin_is_warmed_by_client_run(reference, cluster, monkeypatch):
    from engine.compute import dask_plugins

    monkeypatch.setattr(dask_plugins, "register_warm_up", lambda client, zoo: False)
    with Client(cluster, set_as_default=False) as client:
        b = backends.DaskBackend(client, name="dask-local")
        assert b._warmed == {False}
        _assert_same(reference[0], b.run(_spec()))


def test_check_versions_names_both_versions():
    """The comparison itself, on what ``get_versions`` and ``run`` return."""

    class Fake:
        def __init__(self, worker_dask, engine):
            self.worker_dask, self.engine = worker_dask, engine

        def get_versions(self, check=False):
            ours = {"dask": "2026.11.0", "distributed": "2026.11.0"}
            return {
                "client": {"packages": ours}, "scheduler": {"packages": dict(ours)},
                "workers": {"tcp://w:1": {"packages": {**ours, "dask": self.worker_dask}}},
            }  # fmt: skip

        def run(self, function):
            return {"tcp://w:1": self.engine}

    from engine import __version__

    backends.check_versions(Fake("2026.11.0", __version__))  # the same: nothing said
    with pytest.raises(backends.BackendError) as e:
        backends.check_versions(Fake("2025.1.0", __version__))
    assert str(e.value) == (
        "--scheduler: the worker tcp://w:1 runs dask 2025.1.0, this process dask 2026.11.0; install the same "
        "versions on both"
    )
    with pytest.raises(backends.BackendError) as e:
        backends.check_versions(Fake("2026.11.0", "0.0.1"))
    assert str(e.value) == (
        f"--scheduler: the worker tcp://w:1 runs vdr-tca-explorer 0.0.1, this process {__version__}; install the "
        "same version on the workers"
    )


# -- a scheduler and workers started as a user starts them (dask scheduler, dask worker) -----------
BIN = os.path.dirname(sys.executable)
DASK = os.path.join(BIN, "dask")
VDR_TCA = os.path.join(BIN, "vdr-tca")


def _stop(procs) -> None:
    """Stop every process group started (SIGTERM, then SIGKILL after 10 s)."""
    for p in procs:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)


@contextlib.contextmanager
def _dask_processes(tmp_path, workers=2):
    """``dask scheduler`` on a free loopback port and ``workers`` ``dask worker`` processes (one
    thread each, WORKER_ENV), each in a process group of its own; yields the address and a
    function that starts one more worker (``env``: more of its environment, ``args``: more
    options). Everything is stopped at the end, whatever happened."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []

    def start(args, name, env=None):
        log = open(tmp_path / f"{name}.log", "w")
        try:
            procs.append(subprocess.Popen(
                args, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True,
                env={**os.environ, **(env or {})},
            ))  # fmt: skip
        finally:
            log.close()

    def add_worker(env=None, args=()):
        start(
            [DASK, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard", *args],
            f"worker{len(procs)}", {**backends.WORKER_ENV, **(env or {})},
        )  # fmt: skip

    try:
        start([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], "scheduler")
        for _ in range(workers):
            add_worker()
        yield address, add_worker, procs
    finally:
        _stop(procs)


def _wait_for_workers(address, n, procs, tmp_path, timeout=120.0) -> None:
    deadline = time.monotonic() + timeout
    client = None
    try:
        while client is None or len(client.nthreads()) < n:
            dead = [p.args[1] for p in procs if p.poll() is not None]
            logs = " | ".join(f.read_text()[-300:] for f in sorted(tmp_path.glob("*.log")))
            assert not dead, f"{dead} exited: {logs}"
            assert time.monotonic() < deadline, f"no {n} workers at {address} after {timeout} s: {logs}"
            if client is None:
                with contextlib.suppress(OSError):
                    client = Client(address, timeout=2, set_as_default=False)
            time.sleep(0.2)
    finally:
        if client is not None:
            client.close()


E2E_SWEEP = [*SWEEP[:2], "200", *SWEEP[3:]]


@pytest.mark.slow
def test_scheduler_and_workers_as_processes_give_the_local_csv_byte_for_byte(tmp_path):
    """What scripts/dask-e2e.sh does: ``dask scheduler``, two ``dask worker`` processes, the
    sweep on them from another process (``vdr-tca sweep --scheduler``) and on the local threads."""
    with _dask_processes(tmp_path) as (address, _, procs):
        _wait_for_workers(address, 2, procs, tmp_path)
        for name, extra in (("A", ["--scheduler", address]), ("B", [])):
            p = subprocess.run(
                [VDR_TCA, *E2E_SWEEP, *extra, "--out", str(tmp_path / f"{name}.csv")], capture_output=True,
                text=True, timeout=300,
            )  # fmt: skip
            assert p.returncode == 0, p.stderr
        doc = json.loads((tmp_path / "A.json").read_text())
        assert (doc["backend"], doc["workers"]) == ("dask-scheduler", 2)
    a, b = (tmp_path / "A.csv").read_bytes(), (tmp_path / "B.csv").read_bytes()
    assert a == b and a.count(b"\n") == 1 + 5 * 2  # the header, 5 densities x 2 curves
    assert all(p.returncode is not None for p in procs)  # all stopped


@pytest.mark.slow
def test_a_worker_that_joins_a_running_scheduler_later_is_warmed(tmp_path):
    from engine.compute.dask_plugins import plugin_name

    spec = _spec(cells=200)
    with _dask_processes(tmp_path, workers=1) as (address, add_worker, procs):
        _wait_for_workers(address, 1, procs, tmp_path)
        with backends.connect(address, timeout=30) as b:
            first = _warmed(b.client, plugin_name(False), 1)
            add_worker()
            _wait_for_workers(address, 2, procs, tmp_path)
            state = _warmed(b.client, plugin_name(False), 2)
            assert len(state) == 2 and all(v is True for v in state.values()), state
            assert set(first) < set(state)
            pids = b.client.run(os.getpid)
            assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()
            _assert_same(run_sweep(spec, threads=2), b.run(spec))


_FAKE_ENGINE = "import engine\nengine.__version__ = '0.0.0+other'\n"
_FAKE_DASK = """import distributed.versions as v
real = v.__dict__.setdefault("real_version", v.version)  # (a preload may run twice)
v.version = lambda pkg: "2000.1.0" if pkg == "dask" else real(pkg)
v._version_cached.cache_clear()
"""


@pytest.mark.slow
def test_workers_of_other_versions_are_refused_naming_both(tmp_path, capsys):
    from engine import __version__

    (tmp_path / "fake_engine.py").write_text(_FAKE_ENGINE)
    (tmp_path / "fake_dask.py").write_text(_FAKE_DASK)
    with _dask_processes(tmp_path, workers=0) as (address, add_worker, procs):
        add_worker(args=["--preload", str(tmp_path / "fake_engine.py")])
        _wait_for_workers(address, 1, procs, tmp_path)
        with pytest.raises(backends.BackendError, match=r"^--scheduler: the worker tcp://127\.0\.0\.1:\d+ runs "
                           rf"vdr-tca-explorer 0\.0\.0\+other, this process {__version__}; "):  # fmt: skip
            backends.connect(address, timeout=30)
        code, err = _cli([*SWEEP, "--scheduler", address, "--out", str(tmp_path / "x.csv")], capsys)
        assert code == 2 and err.count("\n") == 1 and "runs vdr-tca-explorer 0.0.0+other" in err, err
        add_worker(args=["--preload", str(tmp_path / "fake_dask.py")])
        _wait_for_workers(address, 2, procs, tmp_path)
        with pytest.raises(backends.BackendError, match=r"runs dask 2000\.1\.0, this process dask 2026\.11\.0"):
            backends.connect(address, timeout=30)
    assert not (tmp_path / "x.csv").exists()


# -- vdr-tca cluster (dask-jobqueue): no batch system on this machine ------------------------------
def _cluster(argv, capsys):
    code = cli.main(["cluster", *argv])
    out, err = capsys.readouterr()
    return code, out, err


JOB = ["--cores", "4", "--memory", "8GB", "--account", "proj1", "--queue", "short", "--jobs", "3"]


@pytest.mark.parametrize(
    "system, walltime, extra, directives",
    [
        ("slurm", "02:00:00", "--gres=gpu:1", ["#SBATCH -n 1", "#SBATCH --cpus-per-task=4", "#SBATCH --mem=8G",
                                                "#SBATCH -t 02:00:00", "#SBATCH -A proj1", "#SBATCH -p short",
                                                "#SBATCH --gres=gpu:1"]),
        ("pbs", "02:00:00", "-l place=excl", ["#PBS -l select=1:ncpus=4:mem=7630MB", "#PBS -l walltime=02:00:00",
                                              "#PBS -A proj1", "#PBS -q short", "#PBS -l place=excl"]),
        ("sge", "02:00:00", "-pe smp 4", ["#$ -l h_rt=02:00:00", "#$ -P proj1", "#$ -q short", "#$ -pe smp 4"]),
        ("lsf", "02:00", "-R rusage[mem=2000]", ["#BSUB -n 4", "#BSUB -W 02:00", '#BSUB -P "proj1"',
                                                 "#BSUB -q short", "#BSUB -R rusage[mem=2000]"]),
    ],
)  # fmt: skip
def test_cluster_dry_run_prints_the_job_script(system, walltime, extra, directives, capsys):
    code, out, err = _cluster([system, "--dry-run", *JOB, "--walltime", walltime, "--job-extra", extra], capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "#!/usr/bin/env bash"
    missing = [d for d in directives if d not in lines]
    assert not missing, out
    exports = [f"export {k}={v}" for k, v in backends.WORKER_ENV.items()]
    assert all(e in lines for e in exports), out
    (command,) = [line for line in lines if "distributed.cli.dask_worker" in line]
    assert lines.index(command) > max(lines.index(e) for e in exports)  # the environment first
    words = command.split()
    assert words[:3] == [sys.executable, "-m", "distributed.cli.dask_worker"]
    assert re.fullmatch(r"tcp://[^:]+:\d+", words[3]), command
    option = {words[i]: words[i + 1] for i in range(4, len(words) - 1) if words[i].startswith("--")}
    assert (option["--nthreads"], option["--nworkers"]) == ("1", "4")  # one thread per worker process
    assert err == "vdr-tca: cluster: dry run: the script of each of 3 job(s), with this run's scheduler address; nothing submitted\n"


def test_cluster_options_over_a_config_file_yaml_or_toml(tmp_path, capsys):
    (tmp_path / "jq.yaml").write_text(textwrap.dedent("""\
        jobqueue:
          slurm:
            cores: 8
            memory: 32GB
            walltime: "04:00:00"
            account: fromconfig
            job-script-prologue:
              - source /home/me/vdr/.venv/bin/activate
            job-extra-directives:
              - --exclusive
        """))  # fmt: skip
    (tmp_path / "jq.toml").write_text('[jobqueue.slurm]\ncores = 2\nmemory = "4GB"\nqueue = "debug"\n')
    code, out, err = _cluster(["slurm", "--dry-run", "--config", str(tmp_path / "jq.yaml"), "--processes", "2",
                               "--account", "fromoption", "--job-extra=--gres=gpu:1"], capsys)  # fmt: skip
    assert code == 0, err
    lines = out.splitlines()
    for d in ("#SBATCH --cpus-per-task=8", "#SBATCH --mem=30G", "#SBATCH -t 04:00:00", "#SBATCH -A fromoption"):
        assert d in lines, out
    assert lines.index("#SBATCH --exclusive") < lines.index("#SBATCH --gres=gpu:1")  # the config's, then ours
    assert lines.index("source /home/me/vdr/.venv/bin/activate") < lines.index("export NUMBA_NUM_THREADS=1")
    assert "--nthreads 4 " in out and "--nworkers 2 " in out
    code, out, err = _cluster(["slurm", "--dry-run", "--config", str(tmp_path / "jq.toml")], capsys)
    assert code == 0, err
    assert "#SBATCH -p debug" in out and "#SBATCH --cpus-per-task=2" in out and "--nworkers 2 " in out
    assert "fromconfig" not in out and "--exclusive" not in out  # the config of a command is gone after it
    import dask

    assert dask.config.get("jobqueue.slurm.cores", None) is None


@pytest.mark.parametrize(
    "argv, message",
    [
        ([], "SYSTEM: required"),
        (["slurmx"], "SYSTEM: unknown 'slurmx'; choose from slurm, pbs, sge, lsf"),
        (["slurm", "--dry-run", "--memory", "1GB"], "--cores: required: the cores of each job (or jobqueue.slurm.cores"),
        (["slurm", "--dry-run", "--cores", "2"], "--memory: required: the memory of each job, e.g. 16GB"),
        (["slurm", "--dry-run", "--cores", "0", "--memory", "1GB"], "--cores: must be an integer in [1, 4096], got 0"),
        (["slurm", "--dry-run", "--cores", "2", "--memory", "12"], "--memory: expected an amount with a unit"),
        (["slurm", "--dry-run", "--cores", "4", "--memory", "1GB", "--processes", "3"],
         "--processes: must divide --cores (4), got 3"),
        (["lsf", "--dry-run", "--cores", "2", "--memory", "1GB", "--walltime", "01:00:00"],
         "--walltime: expected HH:MM for lsf, got '01:00:00'"),
        (["slurm", "--dry-run", "--cores", "2", "--memory", "1GB", "--queue", "a b"],
         "--queue: expected letters, digits and _ . @ + : - only, got 'a b'"),
        (["slurm", "--dry-run", "--cores", "2", "--memory", "1GB", "--job-extra", "a\nb"],
         "--job-extra: expected one line of text"),
        (["slurm", "--dry-run", "--cores", "2", "--memory", "1GB", "--jobs", "0"],
         "--jobs: must be an integer in [1, 10000], got 0"),
        (["slurm", "--dry-run", "--cores", "2", "--memory", "1GB", "--config", "/no/such.yaml"],
         "--config: cannot read /no/such.yaml: No such file or directory"),
        (["slurm", "--cores", "2", "--memory", "1GB"], "SYSTEM: sbatch is not on PATH: run vdr-tca cluster slurm on a "
         "login node of the slurm cluster (--dry-run prints the job script)"),
    ],
)  # fmt: skip
def test_bad_cluster_options_are_one_line_exit_2(argv, message, capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # no batch system's commands
    code, out, err = _cluster(argv, capsys)
    assert code == 2, err
    assert err.startswith(f"vdr-tca: error: {message}"), err
    assert err.count("\n") == 1 and out == ""


def test_cluster_without_dask_jobqueue_names_the_extra_and_the_others_never_import_it(tmp_path):
    code = textwrap.dedent(
        f"""
        import sys
        from engine import cli
        assert cli.main([*{SWEEP!r}, "--local-cluster", "1", "--out", {str(tmp_path / "a.csv")!r}]) == 0
        assert "dask_jobqueue" not in sys.modules
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] == "dask_jobqueue":
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        assert cli.main(["cluster", "slurm", "--dry-run", "--cores", "1", "--memory", "1GB"]) == 2
        """
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stderr == (
        "vdr-tca: error: cluster: needs dask-jobqueue, an optional extra: pip install 'vdr-tca-explorer[cluster]'\n"
    )


_FAKE_SBATCH = """#!{python}
# A stand-in for SLURM's sbatch, for this test alone: runs the job script here, in a session of
# its own, and answers as sbatch does.
import os, shutil, subprocess, sys
where = os.environ["FAKE_SLURM"]
n = len(os.listdir(where))
script = shutil.copy(sys.argv[1], os.path.join(where, f"job{{n}}.sh"))  # jobqueue deletes its own
with open(os.path.join(where, f"job{{n}}.log"), "w") as log:
    p = subprocess.Popen(["bash", script], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                         start_new_session=True)
print(f"Submitted batch job {{p.pid}}")
"""
_FAKE_SCANCEL = """#!{python}
# The stand-in's scancel: the job's process group is stopped, and the job's id noted.
import os, signal, sys
with open(os.path.join(os.environ["FAKE_SLURM"], "cancelled"), "a") as f:
    f.write(sys.argv[1] + "\\n")
try:
    os.killpg(int(sys.argv[1]), signal.SIGTERM)
except ProcessLookupError:
    pass
"""


def _gone(pgid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_cluster_slurm_with_a_stand_in_sbatch_serves_sweeps_until_ctrl_c_cancels_its_jobs(tmp_path):
    """``vdr-tca cluster slurm`` as it runs on a login node, with sbatch and scancel replaced by
    stand-ins that run the job script on this machine (there is no SLURM here): the job's workers
    connect, are warmed, run a sweep from another process byte for byte like the threads; Ctrl-C
    cancels the job (scancel) and exits 0."""
    from engine.compute.dask_plugins import plugin_name, warm_state

    fake, jobs = tmp_path / "bin", tmp_path / "jobs"
    fake.mkdir()
    jobs.mkdir()
    for name, text in (("sbatch", _FAKE_SBATCH), ("scancel", _FAKE_SCANCEL)):
        (fake / name).write_text(text.format(python=sys.executable))
        (fake / name).chmod(0o755)
    env = {**os.environ, "PATH": f"{fake}{os.pathsep}{os.environ['PATH']}", "FAKE_SLURM": str(jobs)}
    env["DASK_CONFIG"] = str(tmp_path / "no-config")  # the user's own jobqueue.yaml left out
    with open(tmp_path / "cluster.err", "w") as err_file:
        proc = subprocess.Popen(
            [VDR_TCA, "cluster", "slurm", "--cores", "2", "--memory", "2GB", "--jobs", "1", "--interface", "lo",
             "--walltime", "00:10:00"],
            stdout=subprocess.PIPE, stderr=err_file, stdin=subprocess.DEVNULL, text=True, env=env,
            start_new_session=True,
        )  # fmt: skip
    job_pids = []
    try:
        address = proc.stdout.readline().strip()  # the first line: the scheduler's address
        assert re.fullmatch(r"tcp://127\.0\.0\.1:\d+", address), (address, (tmp_path / "cluster.err").read_text())
        (script,) = jobs.glob("job*.sh")
        assert "#SBATCH --cpus-per-task=2" in script.read_text() and "export NUMBA_NUM_THREADS=1" in script.read_text()
        _wait_for_workers(address, 2, [proc], tmp_path)
        with Client(address, set_as_default=False) as c:
            deadline = time.monotonic() + 60
            while not all(s.get(plugin_name(False)) for s in c.run(warm_state).values()):
                assert time.monotonic() < deadline, c.run(warm_state)
                time.sleep(0.2)
            job_pids = sorted({os.getpgid(pid) for pid in c.run(os.getpid).values()})
        assert len(job_pids) == 1 and job_pids[0] != os.getpgid(proc.pid)  # both workers in the job
        for name, extra in (("A", ["--scheduler", address]), ("B", [])):
            p = subprocess.run(
                [VDR_TCA, *E2E_SWEEP, *extra, "--out", str(tmp_path / f"{name}.csv")], capture_output=True,
                text=True, timeout=300, env=env,
            )  # fmt: skip
            assert p.returncode == 0, p.stderr
        assert (tmp_path / "A.csv").read_bytes() == (tmp_path / "B.csv").read_bytes()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0
        err = (tmp_path / "cluster.err").read_text()
        assert "1 slurm job(s) of 2 worker(s) submitted" in err and "2 worker(s) connected" in err, err
        assert err.endswith("vdr-tca: cluster: stopped; its jobs are cancelled\n"), err
        assert (jobs / "cancelled").read_text().split() == [str(job_pids[0])]
        assert _gone(job_pids[0], 30)  # the job's workers stopped
    finally:
        _stop([proc])
        proc.stdout.close()
        for pgid in job_pids:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pgid, signal.SIGKILL)


def test_a_refused_submission_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    """A submit command that fails (a stand-in sbatch answering as SLURM does to a bad account):
    the command's own error on one line, exit 1, nothing left running."""
    fake = tmp_path / "sbatch"
    fake.write_text('#!/bin/sh\necho "sbatch: error: Invalid account or account/partition combination specified" >&2\nexit 1\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    code, out, err = _cluster(["slurm", "--cores", "1", "--memory", "1GB", "--account", "nope", "--jobs", "2"], capsys)
    assert (code, out) == (1, "")
    assert err == (
        "vdr-tca: error: failed: cluster: the job submission failed: sbatch: error: Invalid account or "
        "account/partition combination specified\n"
    )
