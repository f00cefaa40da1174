"""Sweeps: seeds, parallel determinism, progress, cancel, partial results, save and re-open."""

import os
import pickle
import sys
import threading

import numpy as np
import pytest

from engine.files import saved, strict, tables
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.runs import run
from engine.schema import ParameterError
from engine.sweep.runner import run_point, run_sweep
from engine.sweep.spec import Curve, SweepSpec, parse_densities, point_seed


def _spec(**kw):
    base = ModelParameters.create(200, vehicles=0, p0=0.5, p=0.2, seed=99)
    args = dict(
        vehicles=(20, 60, 100, 140),
        measurement=Measurement(100, 400),
        curves=(Curve("a", (("p", 0.2),)), Curve("b", (("p", 0.6),))),
        replicas=2,
    )
    args.update(kw)
    return SweepSpec(base, **args)


def test_the_seeds_are_computed_once_and_travel_with_the_spec():
    from engine.sweep.result import SweepResult

    spec = _spec()
    seeds = spec.seeds
    assert seeds.shape == (2, 4, 2) and not seeds.flags.writeable
    for c, j, r in np.ndindex(seeds.shape):
        assert int(seeds[c, j, r]) == point_seed(99, c, j, r)
    assert {(t.curve, t.point, t.replica): t.params.seed for t in spec.tasks()} == {
        idx: int(seeds[idx]) for idx in np.ndindex(seeds.shape)
    }
    assert np.array_equal(SweepResult.empty(spec).seeds, seeds)
    sent = pickle.loads(pickle.dumps(spec))  # to the app's worker process: not computed again
    assert "seeds" in vars(sent) and np.array_equal(sent.seeds, seeds) and sent == spec


def test_tasks_are_picklable_and_rerunnable_from_their_seed():
    spec = _spec()
    tasks = spec.tasks()
    assert len(tasks) == 2 * 4 * 2
    assert len({t.params.seed for t in tasks}) == len(tasks)
    t = pickle.loads(pickle.dumps(tasks[5]))
    assert t.params.seed == point_seed(99, t.curve, t.point, t.replica)
    # A point re-run on its own (from its parameters and seed) gives the sweep's numbers.
    res = run_sweep(spec, threads=2)
    alone = run(t.params, t.measurement).summary
    assert res.scalars["flow"][t.curve, t.point, t.replica] == alone.flow
    assert run_point(t).summary.m2 == alone.m2


def test_results_do_not_depend_on_thread_count():
    a, b = run_sweep(_spec(), threads=1), run_sweep(_spec(), threads=2)
    for name in a.scalars:
        assert np.array_equal(a.scalars[name], b.scalars[name], equal_nan=True)
    assert np.array_equal(a.time_gap_counts, b.time_gap_counts)
    assert a.complete and b.complete


def test_progress_and_on_point_in_order():
    seen, progress = [], []
    res = run_sweep(
        _spec(),
        threads=2,
        on_point=lambda r: seen.append((r.curve, r.point, r.replica)),
        progress=lambda d, t: progress.append((d, t)),
        progress_interval=0.0,
    )
    assert sorted(seen) == sorted({(c, p, r) for c in range(2) for p in range(4) for r in range(2)})
    done = [d for d, _ in progress]
    assert done == sorted(done) and progress[-1][0] == progress[-1][1]
    assert res.completed.all()


def test_cancel_stops_quickly_and_keeps_finished_points():
    stop = threading.Event()
    spec = _spec(measurement=Measurement(0, 200_000), vehicles=(20, 40, 60, 80, 100, 120))
    finished = []

    def on_point(r):
        finished.append(r)
        stop.set()

    res = run_sweep(spec, threads=2, should_stop=stop.is_set, on_point=on_point)
    assert not res.complete
    assert res.completed.sum() == len(finished) >= 1
    c, p, r = finished[0].curve, finished[0].point, finished[0].replica
    assert res.completed[c, p, r] and np.isfinite(res.scalars["flow"][c, p, r])
    assert np.all(np.isnan(res.scalars["flow"][~res.completed]))


def test_save_and_reopen(tmp_path):
    res = run_sweep(_spec(), threads=2)
    path = tmp_path / "sweep.npz"
    path.write_bytes(saved.save_sweep_bytes(res))
    back = saved.load_sweep(path)
    assert back.spec == res.spec
    assert tables.sweep_csv(back) == tables.sweep_csv(res)
    assert tables.histogram_csv(back) == tables.histogram_csv(res)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a saved VDR-TCA sweep"):
        saved.load_sweep(tmp_path / "junk.npz")


def test_spec_validation_and_density_specs():
    assert parse_densities("0:1:3") == (0.0, 0.5, 1.0)
    assert parse_densities("0.1, 0.2") == (0.1, 0.2)
    for bad in ("", "a", "0:1", "0:1:0", "0:2:3", "-0.1"):
        with pytest.raises(ParameterError):
            parse_densities(bad)
    with pytest.raises(ParameterError):
        _spec(vehicles=(300,))
    with pytest.raises(ParameterError):
        _spec(replicas=0)
    with pytest.raises(ParameterError):
        _spec(measurement=Measurement(10, 10, segments=7))
    with pytest.raises(ParameterError):
        run_sweep(_spec(), threads=0)


def test_sem_and_means_with_replicas():
    res = run_sweep(_spec(), threads=2)
    flow = res.scalars["flow"]
    assert np.allclose(res.mean("flow"), flow.mean(axis=2))
    assert np.allclose(res.sem("flow"), flow.std(axis=2, ddof=1) / np.sqrt(2))
    probs = res.probabilities("speed")
    assert np.allclose(probs.sum(axis=2), 1.0)


def test_an_error_stops_the_other_tasks():
    # When a callback (or Ctrl-C in the waiting thread) raises, queued tasks never start and
    # running ones stop within a chunk: no task finishes after the error.
    calls = []

    def on_point(r):
        calls.append(r)
        raise RuntimeError("stop here")

    spec = _spec(measurement=Measurement(0, 300_000), vehicles=(20, 40, 60, 80, 100, 120))
    assert len(spec.tasks()) == 24
    with pytest.raises(RuntimeError, match="stop here"):
        run_sweep(spec, threads=2, on_point=on_point)
    # At most one run per worker thread can finish around the error (the other thread's run may
    # have just completed); without the stop all 24 would.
    assert 1 <= len(calls) <= 2


def test_sidecars_are_strict_json(tmp_path):
    import json

    spec = _spec(vehicles=(0, 50))  # k = 0: speeds and medians are NaN
    res = run_sweep(spec, threads=1)
    text = strict.json_text(tables.sweep_sidecar(res))

    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    doc = json.loads(text, parse_constant=refuse)
    assert doc["vehicles"] == [0, 50]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="thread nice values are Linux only")
def test_worker_nice_lowers_the_workers_and_changes_no_result():
    def nice():
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    base = nice()
    for threads in (2, 1):
        seen = set()
        res = run_sweep(
            _spec(), threads=threads, worker_nice=5, on_point=lambda r, seen=seen: seen.add(nice())
        )
        assert seen == {min(base + 5, 19)}
        assert nice() == base  # the calling thread is untouched, one thread or several
    plain = run_sweep(_spec(), threads=2)
    for name in res.scalars:
        assert np.array_equal(res.scalars[name], plain.scalars[name], equal_nan=True)


def _serve(order, stop_first=False):
    """Run serve_one_sweep in this process with plain queues; returns its messages."""
    import queue

    from engine.compute.process import serve_one_sweep

    inbox, outbox, stop = queue.Queue(), queue.Queue(), threading.Event()
    if stop_first:
        stop.set()
    inbox.put(order if order is None else pickle.dumps(order))
    serve_one_sweep(inbox, outbox, stop)
    messages = []
    while not outbox.empty():
        messages.append(outbox.get())
    return messages


def test_a_sweep_served_for_another_process_reports_everything():
    # The app runs its sweeps in a worker process (no GIL shared with the window): the worker
    # sends every point as it finishes, progress, and the same result as run_sweep.
    spec = _spec()
    messages = _serve((spec, ("threads", 2)))  # the sweep and where to run it (open_backend)
    kinds = [m[0] for m in messages]
    assert kinds[-1] == "done" and kinds.count("point") == len(spec.tasks()) and "progress" in kinds
    assert messages[0] == ("backend", {"backend": "threads", "workers": 2, "threads": 2})
    assert messages[-1][1].backend == messages[0][1]
    result = pickle.loads(pickle.dumps(messages[-1][1]))  # it travels pickled
    expected = run_sweep(spec, threads=1)
    for name in ("flow", "speed", "m1", "m2"):
        assert np.array_equal(result.scalars[name], expected.scalars[name])
    assert np.array_equal(result.speed_counts, expected.speed_counts)
    # Cancelled before it starts: a partial (empty) result, still reported.
    messages = _serve((spec, ("threads", 1)), stop_first=True)
    assert messages[-1][0] == "done" and not messages[-1][1].completed.any()
    # A failure comes back as a message, not an exception.
    messages = _serve((None, ("threads", 1)))
    assert [m[0] for m in messages] == ["backend", "failed"]
    assert _serve((spec, 1)) == [("failed", "TypeError: cannot unpack non-iterable int object")]
    assert _serve(None) == []  # dismissed


def test_a_waiting_sweep_worker_leaves_when_stopped():
    import queue

    from engine.compute.process import serve_one_sweep

    inbox, outbox, stop = queue.Queue(), queue.Queue(), threading.Event()
    stop.set()  # nothing sent and asked to stop: it must not wait forever
    serve_one_sweep(inbox, outbox, stop)
    assert outbox.empty()
    inbox.put(b"not a pickle")
    serve_one_sweep(inbox, outbox, threading.Event())
    assert outbox.get()[0] == "failed"


def test_pipe_outbox_sends_whole_messages_and_outlives_its_reader():
    import multiprocessing

    from engine.compute.process import PipeOutbox

    reader, writer = multiprocessing.Pipe(duplex=False)
    box = PipeOutbox(writer)
    assert set(box.__getstate__()) == {"connection"}  # travels without its lock (not picklable)
    big = np.arange(200_000)

    def send(k):
        for j in range(20):
            box.put(("point", k, j, big))

    threads = [threading.Thread(target=send, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    got = [reader.recv() for _ in range(80)]  # read while they write: the pipe holds 64 KB
    for t in threads:
        t.join()
    assert sorted((m[1], m[2]) for m in got) == [(k, j) for k in range(4) for j in range(20)]
    assert all(np.array_equal(m[3], big) for m in got)
    reader.close()
    box.put(("done", None))  # nobody reads any more: dropped, no exception
    assert box.closed


def test_time_left_waits_for_the_rate_and_counts_from_the_first_report():
    from engine.sweep.progress import TimeLeft

    left = TimeLeft()
    assert left(106.0, 1, 100) is None  # the first report, 6 s after the start: no rate yet
    assert left(107.0, 11, 100) is None  # 1 s of measuring: too soon
    assert left(108.0, 21, 100) == pytest.approx(7.9)  # 20 % in 2 s: 79 % left at 10 %/s
    assert TimeLeft()(0.0, 0, 0) is None
