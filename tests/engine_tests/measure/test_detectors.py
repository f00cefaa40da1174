"""Local measurements (engine.measure.detectors): exact identities between the point detectors, Edie's
tiles and the global measurements, a straightforward recount of the crossings from the recorded
trajectory, and the statistics of point measurements against the global ones (with tolerances
from the measured spread of independent windows, never tuned)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine import models
from engine.measure.detectors import (
    LOCAL_TABLES,
    DetectorSpec,
    density_from_occupancy,
    merge_windows,
    parse_positions,
    parse_tiles,
)
from engine.schema import ParameterError
from engine.simulation import Simulation

# (model, density, own parameters): single-cell, multi-cell, several hops per step, moved != speed
CASES = [
    ("vdr-tca", 0.2, {"p0": 0.5, "p": 0.1}),
    ("stca", 0.12, {"p": 0.3}),
    ("hs", 0.15, {}),
    ("kkw", 0.04, {}),
    ("tasep", 0.3, {"p": 0.0}),  # random-sequential: a vehicle may hop several cells in a step
    ("cochinos", 0.2, {}),
]


def _sim(mid, density, own, cells=240, seed=5, warm=200):
    m = models.get(mid)
    cells = cells * m.length // 2 if m.length > 1 else cells
    params = m.create(cells, density=density, seed=seed, **own)
    sim = Simulation(params)
    sim.advance(warm, series=False)
    return sim


def trace_crossings(x0, trace, length, cells, boundary):
    """(step, vehicle) of every crossing of ``boundary`` in a recorded trajectory, by unwrapping
    each front's path cell by cell: the straightforward count the kernels are checked against."""
    out = []
    prev = np.asarray(x0, np.int64)
    for s, cur in enumerate(np.asarray(trace, np.int64), start=1):
        for i in range(prev.size):
            moved = int((cur[i] - prev[i]) % cells)
            front = int(prev[i]) + length - 1
            for y in range(front + 1, front + moved + 1):  # the cells the front enters
                if y % cells == boundary:
                    out.append((s, i))
        prev = cur
    return out


def _trajectory(sim, steps):
    """The positions after each of the next ``steps`` steps of a twin of ``sim`` (same model, seed
    and time: the same run), stepped one by one."""
    twin = Simulation(sim.params)
    if sim.time:
        twin.advance(sim.time, series=False)
    assert np.array_equal(twin.positions, sim.positions)
    rows = []
    for _ in range(steps):
        twin.advance(1, series=False)
        rows.append(twin.positions)
    return np.array(rows)


@pytest.mark.parametrize("mid,density,own", CASES)
def test_crossings_at_every_boundary_sum_to_the_distance_travelled(mid, density, own):
    sim = _sim(mid, density, own)
    cells = sim.params.cells
    det = sim.attach_detectors(DetectorSpec(tuple(range(cells)), window=50))
    series = sim.advance(150)
    pts = det.points()
    assert pts["count"].sum() == series[:, 0].sum() > 0
    # per window, too
    per_window = pts["count"].reshape(3, cells).sum(axis=1)
    assert per_window.tolist() == series[:, 0].reshape(3, 50).sum(axis=1).tolist()


@pytest.mark.parametrize("mid,density,own", CASES)
def test_occupancy_at_every_cell_averages_to_the_covered_fraction(mid, density, own):
    sim = _sim(mid, density, own)
    p = sim.params
    det = sim.attach_detectors(DetectorSpec(tuple(range(p.cells)), window=40))
    sim.advance(80, series=False)
    occ = det.points()["occupancy"].reshape(2, p.cells)
    # every state covers N * length cells: k for single-cell vehicles, k * length otherwise
    assert occ.mean(axis=1) == pytest.approx([p.vehicles * p.length / p.cells] * 2, rel=1e-12)
    assert 0 <= occ.min() and occ.max() <= 1 and occ.std() > 0


@pytest.mark.parametrize("mid,density,own", CASES)
def test_counts_equal_the_crossings_in_the_recorded_trajectory(mid, density, own):
    sim = _sim(mid, density, own, cells=120)
    p = sim.params
    bounds = (0, 1, 7, p.cells // 2, p.cells - 1)
    x0, t0 = sim.positions, sim.time
    trace = _trajectory(sim, 60)
    det = sim.attach_detectors(DetectorSpec(bounds, window=13, records=True))
    sim.advance(60, series=False)
    pts = det.points()
    records = det.records()
    for d, b in enumerate(bounds):
        expected = [(t0 + s, i) for s, i in trace_crossings(x0, trace, p.length, p.cells, b)]
        got = [(s, i) for dd, s, i in zip(records["detector"], records["step"], records["vehicle"], strict=True) if dd == d]
        assert got == expected
        counts = pts["count"][pts["detector"] == d]
        steps = np.array([s - t0 for s, _ in expected])
        assert counts.tolist() == [int(((steps > 13 * j) & (steps <= 13 * (j + 1))).sum()) for j in range(5)]
    assert pts["window_steps"].reshape(5, -1)[:, 0].tolist() == [13, 13, 13, 13, 8]


@pytest.mark.parametrize("mid,density,own", CASES)
@pytest.mark.parametrize("edie", ["exact", "sampled"])
def test_edie_over_the_whole_ring_and_window_is_the_global_measurement(mid, density, own, edie):
    sim = _sim(mid, density, own)
    p = sim.params
    det = sim.attach_detectors(DetectorSpec(tiles=(p.cells, 90), edie=edie))
    series = sim.advance(90)
    tiles = det.tiles()
    assert tiles["density"].shape == (1, 1)
    assert tiles["density"][0, 0] == pytest.approx(p.vehicles / p.cells, rel=1e-12)
    assert tiles["flow"][0, 0] == pytest.approx(series[:, 0].sum() / (p.cells * 90), rel=1e-12)


@pytest.mark.parametrize("mid,density,own", CASES[:3] + CASES[4:5])
@pytest.mark.parametrize("edie", ["exact", "sampled"])
def test_tiles_add_up_to_the_whole(mid, density, own, edie):
    sim = _sim(mid, density, own)
    p = sim.params
    width = 37  # does not divide K: the last column is narrower
    det = sim.attach_detectors(DetectorSpec(tiles=(width, 25), edie=edie))
    series = sim.advance(110)
    t = det.tiles()
    assert t["tile_cells"][0, -1] == p.cells - width * (t["tile_cells"].shape[1] - 1) < width
    assert t["window_steps"][:, 0].tolist() == [25, 25, 25, 25, 10]
    assert t["time_spent"].sum() == pytest.approx(p.vehicles * 110, rel=1e-12)
    assert t["distance"].sum() == series[:, 0].sum()
    per_row = t["time_spent"].sum(axis=1)
    assert per_row == pytest.approx(p.vehicles * t["window_steps"][:, 0], rel=1e-12)
    moving = t["time_spent"] > 0
    assert np.allclose(t["speed"][moving], t["distance"][moving] / t["time_spent"][moving])
    assert np.isnan(t["speed"][~moving]).all()


def test_exact_and_sampled_edie_differ_locally_but_agree_on_long_windows():
    sim = _sim("stca", 0.1, {"p": 0.2}, cells=400)
    twin = _sim("stca", 0.1, {"p": 0.2}, cells=400)
    p = sim.params
    exact = sim.attach_detectors(DetectorSpec(tiles=(20, 10)))
    sampled = twin.attach_detectors(DetectorSpec(tiles=(20, 10), edie="sampled"))
    sim.advance(2000, series=False)
    twin.advance(2000, series=False)
    a, b = exact.tiles(), sampled.tiles()
    assert not np.allclose(a["flow"], b["flow"])  # a tile is crossed in part: they differ
    # summed over each column's 2000 steps, both count the same vehicles up to the edges
    col_a, col_b = a["distance"].sum(axis=0), b["distance"].sum(axis=0)
    assert np.abs(col_a - col_b).max() <= p.vehicles * p.vmax  # one boundary crossing each
    assert np.allclose(col_a.sum(), col_b.sum())


def test_headways_and_time_gaps_of_the_records():
    sim = _sim("stca", 0.1, {"p": 0.2}, cells=300)
    det = sim.attach_detectors(DetectorSpec((150,), window=500, records=True))
    sim.advance(500, series=False)
    r = det.records()
    pts = det.points()
    assert len(r["time"]) == pts["count"].sum() > 20
    assert np.isnan(r["headway"][0]) and not np.isnan(r["headway"][1:]).any()
    assert np.allclose(np.diff(r["time"]), r["headway"][1:])
    assert (r["headway"][1:] > 0).all()
    # crossing times lie in their step, at the fraction of the path that reaches the boundary
    assert ((r["time"] > r["step"] - 1) & (r["time"] <= r["step"])).all()
    # the time gap is the headway minus the previous vehicle's 1 / speed (its body of one cell)
    assert np.allclose(r["time_gap"][1:], r["headway"][1:] - 1.0 / r["speed"][:-1])
    # each crosser's vehicle is the one behind the previous one (no overtaking on a ring)
    n = sim.params.vehicles
    assert ((r["vehicle"][:-1] - r["vehicle"][1:]) % n == 1).all()
    assert (r["gap"] >= 0).all() and (r["speed"] >= 1).all()


def test_merged_windows_equal_one_longer_window():
    a = _sim("vdr-tca", 0.18, {"p0": 0.5, "p": 0.2}, seed=9)
    b = _sim("vdr-tca", 0.18, {"p0": 0.5, "p": 0.2}, seed=9)
    bounds = (10, 100, 200)
    da = a.attach_detectors(DetectorSpec(bounds, window=30))
    db = b.attach_detectors(DetectorSpec(bounds, window=90))
    a.advance(270, series=False)
    b.advance(270, series=False)
    merged, direct = merge_windows(da.points(), 3), db.points()
    for name in ("window_start", "window_steps", "count", "occupancy"):
        assert merged[name].tolist() == direct[name].tolist()
    for name in ("flow", "time_mean_speed", "space_mean_speed", "speed_variance", "density"):
        assert merged[name] == pytest.approx(direct[name], rel=1e-12, nan_ok=True)
    # a flow-weighted mean, not the plain mean of the windows' speeds
    p = da.points()
    plain = np.nanmean(p["time_mean_speed"].reshape(9, 3)[:3], axis=0)
    weighted = merged["time_mean_speed"][:3]
    assert not np.allclose(plain, weighted)


def test_readings_follow_the_simulation_through_chunks_and_step_back():
    sim = _sim("stca", 0.12, {"p": 0.3})
    twin = _sim("stca", 0.12, {"p": 0.3})
    spec = DetectorSpec((3, 77), window=25, tiles=(40, 25))
    a, b = sim.attach_detectors(spec), twin.attach_detectors(spec)
    sim.advance(100, series=False)
    for _ in range(100):  # step by step gives what one call gives
        twin.advance(1, series=False)
    assert a.points()["count"].tolist() == b.points()["count"].tolist()
    assert np.array_equal(a.tiles()["distance"], b.tiles()["distance"])
    rewinding = Simulation(sim.params, rewind_steps=50)
    d = rewinding.attach_detectors(spec)
    rewinding.advance(60, series=False)
    rewinding.step_back(10)
    assert d.time == d.origin == 50 and d.points()["count"].size == 0  # restarted there


def test_readings_read_and_forgotten_chunk_by_chunk_add_up_to_the_whole():
    # A live view reads the complete windows after each chunk and has them forgotten: what it
    # collects equals what a Detectors that forgets nothing measures, and memory stays bounded.
    spec = DetectorSpec((3, 77, 200), window=25, tiles=(40, 30), records=True)
    sim, twin = _sim("vdr-tca", 0.2, {"p0": 0.5, "p": 0.1}), _sim("vdr-tca", 0.2, {"p0": 0.5, "p": 0.1})
    live, whole = sim.attach_detectors(spec), twin.attach_detectors(spec)
    points, tiles, records = [], [], []
    for n in (7, 25, 1, 60, 13, 200, 95):
        sim.advance(n, series=False)
        p, t = live.points(complete_only=True), live.tiles()
        points.append(p)
        done = t["window_steps"][:, 0] == spec.tiles[1]
        tiles.append(t["distance"][done])
        records.append(live.records())
        live.forget_complete()
        assert live._acc.shape[0] <= 2 and live._tts.shape[0] <= 2
    twin.advance(401, series=False)
    full = whole.points(complete_only=True)
    for name in ("count", "window_start", "position", "occupancy", "space_mean_speed"):
        got = np.concatenate([p[name] for p in points])
        assert np.array_equal(got, full[name], equal_nan=True), name
    assert np.array_equal(np.concatenate(tiles), whole.tiles()["distance"][:13])  # 401 // 30 rows
    assert np.array_equal(np.concatenate([r["time"] for r in records]), whole.records()["time"], equal_nan=True)
    last = live.points()  # the window still filling, as the whole one has it
    assert np.array_equal(last["count"], whole.points()["count"][-3:])


def test_space_mean_speed_at_the_detectors_is_the_speed_of_the_moving_vehicles():
    # Exact: over every boundary each vehicle-step with displacement d gives d crossings of speed d,
    # so the pooled harmonic mean is sum(d) / (moving vehicle-steps), and the time-mean speed is
    # E[d^2] / E[d] over the moving vehicles (Wardrop's relation, exactly, for this pooling).
    sim = _sim("vdr-tca", 0.25, {"p0": 0.5, "p": 0.2})  # congested: many stopped vehicles
    cells, n = sim.params.cells, sim.params.vehicles
    x0 = sim.positions
    trace = _trajectory(sim, 400)
    det = sim.attach_detectors(DetectorSpec(tuple(range(cells)), window=400))
    series = sim.advance(400)
    moved = (np.diff(np.vstack([x0, trace]).astype(np.int64), axis=0) % cells).ravel()
    movers = moved[moved > 0]
    sums = det.points()["sums"].sum(axis=0)
    harmonic = sums[0] / sums[2]
    time_mean = sums[1] / sums[0]
    assert harmonic == pytest.approx(movers.mean(), rel=1e-12)
    assert time_mean == pytest.approx(movers.mean() + movers.var() / movers.mean(), rel=1e-12)
    stopped = series[:, 1].sum() / (n * 400)
    global_speed = series[:, 0].sum() / (n * 400)
    assert stopped > 0.2
    assert harmonic == pytest.approx(global_speed / (1 - stopped), rel=1e-12)


def _batch_error(values):
    """The standard error of the mean of independent windows' values."""
    values = np.asarray(values)
    return values.std(ddof=1) / math.sqrt(values.size)


def test_a_point_detector_in_free_flow_measures_the_global_space_mean_speed():
    # STCA at low density (p = 0.2): stationary free flow, no vehicle ever stops, so the harmonic
    # mean at one boundary estimates the global space-mean speed; windows of 2000 steps are
    # independent enough that their spread gives the error (4 standard errors).
    sim = _sim("stca", 0.05, {"p": 0.2}, cells=1000, warm=2000)
    det = sim.attach_detectors(DetectorSpec((500,), window=2000))
    series = sim.advance(40_000)
    assert series[:, 1].sum() == 0  # nobody stopped
    pts = det.points()
    n = sim.params.vehicles
    global_speed = series[:, 0].sum() / (n * series.shape[0])
    local = pts["space_mean_speed"]
    error = _batch_error(local)
    assert abs(local.mean() - global_speed) < 4 * error
    assert error < 0.01  # the check is sharp: the speed is about 4.8 cells/step


def test_wardrop_relation_at_one_detector():
    # Wardrop: v_t = v_s + sigma_s^2 / v_s, with v_s and sigma_s^2 the mean and variance of the
    # speeds in space (the moving vehicles': a point detector sees no other). VDR-TCA in the
    # congested state: speeds spread over 1 .. 5. The space distribution comes from the whole
    # trajectory, the time-mean speed from one detector; tolerance from the windows' spread.
    sim = _sim("vdr-tca", 0.2, {"p0": 0.5, "p": 0.3}, cells=600, warm=2000)
    cells = sim.params.cells
    x0 = sim.positions.astype(np.int64)
    trace = _trajectory(sim, 40_000).astype(np.int64)
    moved = np.diff(np.vstack([x0, trace]), axis=0) % cells
    counts = np.bincount(moved.ravel(), minlength=sim.params.vmax + 1).astype(float)
    det = sim.attach_detectors(DetectorSpec((300,), window=2000))
    sim.advance(40_000, series=False)
    d = np.arange(counts.size)
    p = counts[1:] / counts[1:].sum()
    v_s = (d[1:] * p).sum()
    var_s = ((d[1:] - v_s) ** 2 * p).sum()
    assert var_s > 0.5  # a real spread of speeds, so the term matters
    pts = det.points()
    v_t = pts["time_mean_speed"]
    error = _batch_error(v_t)
    assert abs(v_t.mean() - (v_s + var_s / v_s)) < 4 * error
    assert abs(v_t.mean() - v_s) > 8 * error  # and v_s alone would fail


def test_parsing_and_refusals():
    assert parse_positions("0, 5,9", 10) == (0, 5, 9)
    assert parse_positions("evenly:14", 300) == tuple(d * 300 // 14 + 10 for d in range(14))
    assert parse_tiles("50x60") == (50, 60) and parse_tiles("10×5") == (10, 5)
    for text, cells in (("3,3", 10), ("10", 10), ("-1", 10), ("a", 10), ("", 10), ("evenly:0", 10), ("evenly:11", 10)):
        with pytest.raises(ParameterError) as e:
            parse_positions(text, cells)
        assert e.value.name == "detectors"
    for text in ("50", "0x5", "ax5", "5x"):
        with pytest.raises(ParameterError) as e:
            parse_tiles(text)
        assert e.value.name == "tiles"
    with pytest.raises(ParameterError) as e:
        DetectorSpec((1,), window=0).check(10)
    assert e.value.name == "detector_window"
    with pytest.raises(ParameterError) as e:
        DetectorSpec(tiles=(11, 5)).check(10)
    assert e.value.name == "tiles"
    with pytest.raises(ParameterError) as e:
        DetectorSpec(edie="nope").check(10)
    assert e.value.name == "edie"


def test_a_lone_vehicle():
    p = models.get("stca").create(50, vehicles=1, p=0.0)
    sim = Simulation(p)
    sim.advance(5, series=False)  # at vmax by now
    det = sim.attach_detectors(DetectorSpec((0, 25), window=10, records=True))
    series = sim.advance(20)
    assert series[:, 0].sum() == 20 * p.vmax == 100  # two laps: every boundary crossed twice
    assert det.points()["count"].reshape(2, 2).sum(axis=0).tolist() == [2, 2]
    r = det.records()
    assert (r["gap"] == 49).all() and (r["speed"] == p.vmax).all()
    assert np.allclose(r["headway"][2:], 10.0)  # a lap of 50 cells at 5 cells/step


@pytest.mark.parametrize("mid, density, own", CASES[:4])
def test_the_occupancy_estimate_of_the_density_over_every_cell_is_the_global_density(mid, density, own):
    sim = _sim(mid, density, own)
    p = sim.params
    det = sim.attach_detectors(DetectorSpec(tuple(range(p.cells)), window=50))
    sim.advance(50, series=False)
    k = density_from_occupancy(det.points()["occupancy"], p.length)
    assert k.mean() == pytest.approx(p.vehicles / p.cells, rel=1e-12)


def test_each_local_table_is_one_row_its_spec_field_option_readings_and_columns_agree():
    """LOCAL_TABLES, one row per kind: its DetectorSpec field asks for it, its option is one of
    ``vdr-tca run``'s, its readings (a Detectors method) give every one of its columns, row for
    row; without readings it has its columns and no rows."""
    import argparse
    import dataclasses

    from engine.cli import build_parser

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    run_options = {o for a in sub.choices["run"]._actions for o in a.option_strings}
    assert list(LOCAL_TABLES) == ["detectors", "tiles", "vehicles"]  # (their files' names)
    sim = _sim("vdr-tca", 0.2, {"p0": 0.5, "p": 0.1}, cells=120, warm=10)
    spec = DetectorSpec(positions=(10, 70), window=20, tiles=(40, 20), records=True)
    sim.attach_detectors(spec)
    sim.advance(50, series=False)
    for t in LOCAL_TABLES.values():
        assert t.spec_field in {f.name for f in dataclasses.fields(DetectorSpec)}, t.name
        assert t.option in run_options, t.name
        assert t.measured(spec) and not t.measured(DetectorSpec()) and not t.measured(None), t.name
        table = t.rows(getattr(sim.detectors, t.reading)(), sim.params)
        lengths = {len(np.ravel(table[c])) for c in t.columns}
        assert len(lengths) == 1 and lengths.pop() > 0, t.name
        empty = t.rows(None, sim.params)
        assert list(empty) == list(t.columns) and all(len(v) == 0 for v in empty.values()), t.name
