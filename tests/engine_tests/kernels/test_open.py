"""The open road's kernel (engine.kernels.open; docs/conventions.md, "Open roads"): its invariants for
every model, its bookkeeping (chunks, rewind, the detailed step), its boundaries' limits, and exact
results it must reproduce within the statistics of long runs with fixed seeds.

The bit-for-bit comparison with the pure-Python twin and the exact oracle are in
tests/engine_tests/oracle/."""

from __future__ import annotations

import numpy as np
import pytest

from engine.measure.measurement import Measurement
from engine.models.registry import MODELS, check_road
from engine.models.road import OnRamp, OpenEnds, Road, TrafficLight, parse_road
from engine.runs import run
from engine.schema import ParameterError
from engine.simulation import Simulation

ALL = tuple(MODELS)


def _open(model_id, cells=120, vehicles=10, alpha=0.6, beta=0.7, entry="vmax", seed=3, ramp=None, **kw):
    m = MODELS[model_id]
    params = m.create(cells * m.length, vehicles=vehicles, seed=seed, **kw)
    return Simulation(params, road=Road(ends=OpenEnds(alpha, beta, entry), on_ramp=ramp), rewind_steps=64)


def _check_state(sim):
    p = sim.params
    x, v = sim.positions.astype(np.int64), sim.speeds
    assert x.shape == v.shape == (sim.vehicles,)
    if x.size:
        assert x.min() >= 0 and x.max() + p.length <= p.cells, "a vehicle off the road"
        assert (np.diff(x) >= p.length).all(), "out of order or overlapping"
        assert v.min() >= 0 and v.max() <= p.vmax


@pytest.mark.parametrize("model_id", ALL)
@pytest.mark.parametrize("entry", ["vmax", "gap"])
def test_every_model_keeps_its_vehicles_in_order_and_counts_every_crossing(model_id, entry):
    sim = _open(model_id, entry=entry, ramp=OnRamp(40 * MODELS[model_id].length, 60 * MODELS[model_id].length, 0.3))
    before = sim.vehicles
    crossed = 0
    for chunk in (1, 37, 100, 162):
        counts = np.zeros((chunk, 3), np.int64)
        sim.advance(chunk, boundary=counts)
        n = before + np.cumsum(counts[:, 0] - counts[:, 1])
        assert (n == counts[:, 2]).all(), "vehicles(t) != vehicles(t - 1) + entered - exited"
        before = int(counts[-1, 2])
        crossed += int(counts[:, 0].sum())
        _check_state(sim)
    assert sim.vehicles == before
    assert crossed > 20 and sim.crossed[1] > 0, "nothing entered or left: the test tests nothing"


@pytest.mark.parametrize("model_id", ["vdr-tca", "tasep", "er", "bl", "cochinos"])
def test_chunks_and_rewind_give_the_same_road_bit_for_bit(model_id):
    extra = {"update": "random-sequential"} if model_id == "tasep" else {}
    a, b = _open(model_id, **extra), _open(model_id, **extra)
    a.advance(300)
    for _ in range(3):
        b.advance(100)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.speeds, b.speeds)
    assert a.crossed == b.crossed
    x, v, crossed = a.positions, a.speeds, a.crossed
    a.advance(40)
    assert a.step_back(40) == 40
    assert np.array_equal(a.positions, x) and np.array_equal(a.speeds, v) and a.crossed == crossed
    record, _ = a.step_detailed()
    b.advance(1)
    left = record.position_after + a.params.length - 1 >= a.params.cells
    kept = record.position_after[~left]
    assert np.array_equal(b.positions[b.vehicles - kept.size :], kept), "the record's positions are the step's"
    assert b.vehicles == kept.size + record.entered


@pytest.mark.parametrize("model_id", ALL)
def test_nothing_enters_at_alpha_zero_and_nothing_leaves_at_beta_zero(model_id):
    full = _open(model_id, vehicles=30, alpha=0.0, beta=1.0)
    counts = np.zeros((400, 3), np.int64)
    full.advance(400, boundary=counts)
    assert counts[:, 0].sum() == 0 and counts[:, 1].sum() > 0
    shut = _open(model_id, vehicles=30, alpha=1.0, beta=0.0)
    counts = np.zeros((400, 3), np.int64)
    shut.advance(400, boundary=counts)
    assert counts[:, 1].sum() == 0 and counts[:, 0].sum() > 0


def _stationary(model_id, cells, alpha, beta, steps, seed=11, **kw):
    m = MODELS[model_id]
    params = m.create(cells, vehicles=0, seed=seed, **kw)
    r = run(params, Measurement(20 * cells, steps), road=Road(ends=OpenEnds(alpha, beta)), keep_series=True)
    flow = r.series["flow"]
    batches = flow[: flow.size // 50 * 50].reshape(50, -1).mean(axis=1)
    return r.summary, batches.std(ddof=1) / np.sqrt(batches.size)


@pytest.mark.parametrize(("model_id", "kw"), [("stca", {}), ("vdr-tca", {"p0": 0.5, "p": 0.1}), ("bjh", {})])
def test_in_a_stationary_state_the_current_is_the_entry_and_exit_rate(model_id, kw):
    summary, se = _stationary(model_id, 200, 0.4, 0.8, 40_000, **kw)
    road = summary.road
    # the entries and exits of a window differ from its mean current by at most a road's load
    # (the vehicles on it at the window's two ends) over the window: far below 4 standard errors
    for rate in (road.entry_rate, road.exit_rate):
        assert abs(rate - summary.flow) < 4 * se + summary.cells / summary.steps
    assert abs(road.profile.mean() - road.density) < 1e-12


def test_the_random_sequential_tasep_at_alpha_beta_one_has_dehp_s_exact_current():
    # J_L = (L + 2) / (2 (2L + 1)) (Derrida, Evans, Hakim, Pasquier 1993); L = 10: 2/7
    summary, se = _stationary("tasep", 10, 1.0, 1.0, 400_000, update="random-sequential", p=0.0, vmax=1)
    exact = 12 / 42
    assert abs(summary.flow - exact) < 4 * se, (summary.flow, exact, se)
    assert se < 0.002  # (the tolerance is a real one)


def test_the_random_sequential_tasep_s_low_density_current_is_alpha_one_minus_alpha():
    # large L: J = alpha (1 - alpha) in the low-density phase (alpha < beta, alpha < 1/2), the
    # finite-size correction exponentially small in L
    summary, se = _stationary("tasep", 100, 0.2, 0.8, 60_000, update="random-sequential", p=0.0, vmax=1)
    assert abs(summary.flow - 0.16) < 4 * se + 1e-4, (summary.flow, se)
    assert abs(summary.road.profile[40:60].mean() - 0.2) < 0.02  # its bulk density alpha


def test_the_parallel_tasep_without_noise_carries_alpha_over_one_plus_alpha():
    # q = 1, beta = 1: a vehicle at cell 0 always moves on, and nothing ever blocks one further on,
    # so cell 0 alone is a two-state chain (empty -> full with alpha, full -> empty with 1)
    for alpha in (0.2, 0.7):
        summary, se = _stationary("tasep", 60, alpha, 1.0, 20_000, update="parallel", p=0.0, vmax=1)
        assert abs(summary.flow - alpha / (1 + alpha)) < 4 * se + 60 / 20_000, (alpha, summary.flow)


def test_a_red_light_on_an_open_road_holds_every_vehicle():
    params = MODELS["stca"].create(200, vehicles=0, seed=5)
    sim = Simulation(params, road=Road(TrafficLight(100, red=300, green=1), ends=OpenEnds(0.5, 1.0)))
    sim.advance(290)
    assert sim.vehicles > 0 and (sim.positions < 100).all(), "a vehicle passed the red light"


def test_an_on_ramp_adds_its_vehicles_downstream():
    params = MODELS["stca"].create(400, vehicles=0, seed=5)
    r = run(params, Measurement(4000, 20_000), road=Road(ends=OpenEnds(0.1, 1.0), on_ramp=OnRamp(200, 220, 0.1)))
    profile = r.summary.road.profile
    assert r.summary.road.entry_rate > 0.1 + 0.05  # the entry's and the ramp's
    assert profile[300:380].mean() > 1.5 * profile[20:180].mean()  # denser past the ramp


@pytest.mark.parametrize(
    ("texts", "name"),
    [
        ({"road": "open", "alpha": 1.5}, "alpha"),
        ({"road": "open", "beta": float("nan")}, "beta"),
        ({"road": "open", "entry_speed": "fast"}, "entry_speed"),
        ({"road": "ring", "on_ramp": "1:5:0.1"}, "on_ramp"),
        ({"road": "open", "on_ramp": "1:5"}, "on_ramp"),
        ({"road": "open", "on_ramp": "1:5:2"}, "on_ramp"),
        ({"road": "square"}, "road"),
    ],
)
def test_bad_open_road_values_are_refused_naming_them(texts, name):
    with pytest.raises(ParameterError) as exc:
        parse_road("", "", **texts)
    assert exc.value.name == name


def test_an_on_ramp_off_the_road_and_a_wrapping_slow_zone_are_refused():
    params = MODELS["stca"].create(100, vehicles=0)
    for road, name in (
        (parse_road("", "", road="open", on_ramp="90:120:0.1"), "on_ramp"),
        (parse_road("", "90:10:2", road="open"), "slow_zone"),
    ):
        with pytest.raises(ParameterError) as exc:
            check_road(road, params)
        assert exc.value.name == name


def test_the_vdr_tca_s_own_hot_loop_on_an_open_road_is_its_zoo_rule_bit_for_bit():
    # a light that is never red sends the run through engine.kernels.zoo's copy of the rule
    params = MODELS["vdr-tca"].create(300, vehicles=20, seed=9, p0=0.5, p=0.2)
    never_red = TrafficLight(150, red=0, green=1)
    runs = [
        Simulation(params, road=Road(light, ends=OpenEnds(0.5, 0.6, entry)))
        for entry in ("vmax", "gap")
        for light in (None, never_red)
    ]
    shape = (params.vmax + 1, params.cells)
    seen = []
    for sim in runs:
        counts, joint = np.zeros((2000, 3), np.int64), np.zeros(shape, np.int64)
        series = sim.advance(2000, boundary=counts, joint_pre=joint)
        seen.append((sim.positions.tolist(), sim.speeds.tolist(), counts.tolist(), joint.tolist(), series.tolist()))
    assert seen[0] == seen[1] and seen[2] == seen[3]
    assert seen[0] != seen[2]  # (the entry speed matters: the comparison is not between copies of nothing)


def test_an_on_ramp_caps_the_upstream_flow_at_a_plateau():
    # Diedrich et al. 2000: past some inflow the ramp's merges hold the upstream flow at a plateau
    # that depends on the ramp's rate; below it the upstream flow is the entry's
    def upstream(alpha, rate):
        params = MODELS["stca"].create(600, vehicles=0, seed=8, p=0.25)
        road = Road(ends=OpenEnds(alpha, 1.0), on_ramp=OnRamp(400, 420, rate))
        r = run(params, Measurement(12_000, 30_000), road=road)
        return r.summary.road.upstream_rate, r.summary.road.merged / r.summary.steps

    low = upstream(0.1, 0.2)
    high = [upstream(a, 0.2) for a in (0.5, 0.7, 0.9)]
    flows = [h[0] for h in high]
    assert low[0] < min(flows) - 0.1  # a small inflow passes: below the plateau
    assert max(flows) - min(flows) < 0.02, flows  # a plateau over alpha
    weaker = upstream(0.9, 0.05)
    assert weaker[0] > max(flows) + 0.02  # a weaker ramp leaves more to the upstream flow
    assert all(h[1] > 0.02 for h in high)


def test_the_nasch_model_s_maximal_current_phase_carries_the_ring_s_capacity():
    # Cheybani et al. 2001: for vmax = 5 and p above p_c an open road with large alpha and beta is in
    # a maximal-current phase: its current does not depend on them, and it is the ring's capacity at
    # the same p. The ring's capacity: the top of a parabola through its flows around the maximum
    # (k = 0.07 .. 0.10), 4 seeds. Near the NaSch model's sharp maximum that estimate is itself
    # uncertain by about 1 % (the best point of the grid lies 0.8 % above the parabola's top): the
    # tolerance. Measured: 0.3223 +- 0.0005 against 0.3251 +- 0.0007.
    cells, p = 1000, 0.5

    def ring_flow(k, seed):
        params = MODELS["stca"].create(cells, density=float(k), seed=seed, p=p)
        return run(params, Measurement(5000, 20_000)).summary.flow

    ks = np.arange(0.07, 0.1001, 0.005)
    tops = []
    for seed in range(4):
        a, b, c = np.polyfit(ks, [ring_flow(k, seed) for k in ks], 2)
        tops.append(c - b * b / (4 * a))
    capacity = np.mean(tops)

    def open_flow(alpha, beta):
        flows = []
        for seed in range(4):
            params = MODELS["stca"].create(cells, vehicles=0, seed=seed, p=p)
            road = Road(ends=OpenEnds(alpha, beta))
            flows.append(run(params, Measurement(20_000, 40_000), road=road).summary.flow)
        return np.mean(flows), np.std(flows, ddof=1) / 2

    current, se = open_flow(1.0, 1.0)
    assert abs(current - capacity) < 0.01 * capacity, (current, capacity)
    for alpha, beta in ((0.7, 1.0), (1.0, 0.97)):  # in the phase (its exit side ends near beta = 0.95): the same current
        other, other_se = open_flow(alpha, beta)
        assert abs(other - current) < 4 * np.hypot(se, other_se), (alpha, beta, other, current)


@pytest.mark.parametrize(
    ("model_id", "kw"),
    [
        ("stca", {}),
        ("vdr-tca", {"p0": 0.5, "p": 0.1}),
        ("cochinos", {}),
        ("bl", {}),
        ("er", {}),
        ("tasep", {"update": "random-sequential", "p": 0.2}),
        ("tasep", {"update": "backward-sequential", "p": 0.3}),
    ],
)
def test_point_detectors_on_an_open_road_count_every_crossing(model_id, kw):
    # between two detectors (or a detector and an end) the vehicles whose front lies there change
    # by the crossings in less the crossings out, exactly: over the whole window and every step
    from engine.measure.detectors import DetectorSpec

    m = MODELS[model_id]
    cells = 150 * m.length
    bounds = (m.length, 50 * m.length, 51 * m.length, 149 * m.length)
    params = m.create(cells, vehicles=20, seed=4, **kw)
    sim = Simulation(params, road=Road(ends=OpenEnds(0.7, 0.8), on_ramp=None))
    sim.advance(300)
    det = sim.attach_detectors(DetectorSpec(bounds, window=10_000))

    def fronts_between():
        fronts = sim.positions + params.length - 1
        edges = (0, *bounds, cells)
        return np.array([((fronts >= a) & (fronts < b)).sum() for a, b in zip(edges[:-1], edges[1:], strict=True)])

    before = fronts_between()
    counts = np.zeros((2000, 3), np.int64)
    sim.advance(2000, boundary=counts)
    after = fronts_between()
    crossed = det.points()["count"]
    into = np.array([counts[:, 0].sum() - sim.merged, *crossed])  # the entry, then each detector
    out = np.array([*crossed, counts[:, 1].sum()])  # each detector, then the exit
    assert crossed.min() > 100, crossed
    assert (after - before == into - out).all(), (after - before, into - out)


def test_the_entry_s_boundary_is_refused_as_a_detector_on_an_open_road():
    from engine.measure.detectors import DetectorSpec

    sim = _open("stca")
    with pytest.raises(ParameterError) as exc:
        sim.attach_detectors(DetectorSpec((0, 10)))
    assert exc.value.name == "detectors"


@pytest.mark.parametrize("model_id", ["stca", "vdr-tca", "er", "hs"])
@pytest.mark.parametrize("edie", ["exact", "sampled"])
def test_edie_s_tiles_on_an_open_road_add_up_to_the_road_s_totals(model_id, edie):
    # exact: the tiles' distances add up to the distance travelled inside the road (a vehicle
    # that leaves counts up to the road's end); sampled: their vehicle-steps to the vehicles on the
    # road after each step, less those that entered in it (placed after the moves)
    from engine.measure.detectors import DetectorSpec

    m = MODELS[model_id]
    cells = 120 * m.length
    sim = Simulation(m.create(cells, vehicles=10, seed=6), road=Road(ends=OpenEnds(0.6, 0.8)))
    sim.advance(200)
    det = sim.attach_detectors(DetectorSpec((), tiles=(7 * m.length, 25), edie=edie))
    counts = np.zeros((500, 3), np.int64)
    series = sim.advance(500, boundary=counts, segments=1)
    tiles = det.tiles()
    assert counts[:, 1].sum() > 20  # (vehicles left the road: the end is tested)
    if edie == "exact":
        inside = series[:, 0].sum() - counts[:, 0].sum() * (m.length - 1)
        assert tiles["distance"].sum() == pytest.approx(inside, abs=1e-6)
    else:
        assert tiles["time_spent"].sum() == pytest.approx((counts[:, 2] - counts[:, 0]).sum(), abs=1e-6)


@pytest.mark.parametrize(
    ("update", "alpha", "beta"),
    [
        ("parallel", 0.2, 0.9),  # low density
        ("parallel", 0.9, 0.2),  # high density (the exit's b = beta q = 0.15)
        ("parallel", 0.9, 0.95),  # maximal current
        ("backward-sequential", 0.2, 0.9),
        ("backward-sequential", 0.9, 0.2),
    ],
)
def test_a_long_tasep_road_has_its_exact_large_l_phase(update, alpha, beta):
    # the closed forms the oracle confirms on small L (engine.oracle.exact, docs/models.md), here on
    # L = 200 with the kernel: the current within 4 standard errors plus the finite-size excess the
    # maximal-current phase keeps (of order 1/L: 0.0025 allowed at L = 200), and the bulk density
    from engine.oracle.exact import backward_tasep_phase, parallel_tasep_phase

    p = 0.25
    phase, current, bulk = (parallel_tasep_phase if update == "parallel" else backward_tasep_phase)(alpha, beta, p)
    summary, se = _stationary("tasep", 200, alpha, beta, 60_000, update=update, p=p)
    finite = 0.0025 if phase == "MC" else 0.0
    assert abs(summary.flow - current) < 4 * se + finite, (phase, summary.flow, current, se)
    if phase != "MC":  # (the maximal-current profile still decays as a power law in the middle)
        assert abs(summary.road.profile[80:120].mean() - bulk) < 0.02, (phase, bulk)
