"""The model zoo (engine.kernels.zoo): every model's kernel against its pure-Python twin bit for bit, the
invariants every model keeps, and the exact results the literature gives (docs/models.md).

Statistical tolerances are a multiple of the standard error measured from independent replicas
(never tuned to a value): a check fails when the kernel is off by more than four standard errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine import models
from engine.kernels import zoo_naive
from engine.measure.measurement import Measurement
from engine.runs import run
from engine.simulation import Simulation, derive_streams, initial_state

ZOO = [m.id for m in models.MODELS.values() if m.rule is not None]


def _naive_run(params, steps):
    """The twin's trajectory: positions, speeds and aux after each step, and each step's distance."""
    m = models.of(params)
    twin = zoo_naive
    x, v = (a.tolist() for a in initial_state(params))
    aux = [0] * len(x)
    _, key = derive_streams(params.seed)
    prm = dict(params.values)
    out = []
    for t in range(1, steps + 1):
        x, v, aux, _, dist = twin.step(
            m.rule, x, v, aux, params.cells, params.length, params.vmax, prm, int(key), t, params.rng
        )
        out.append((list(x), list(v), list(aux), sum(dist)))
    return out


def _cases():
    for mid in ZOO:
        m = models.get(mid)
        k = 0.9 / m.length
        for density in (0.1 / m.length, 0.35 / m.length, k):
            for rng in ("fast", "reference"):
                yield mid, density, rng


def _extra(mid):
    """Parameters that make the rules' branches fire often on a small ring."""
    return {
        "stca": {"p": 0.5},
        "stca-cc": {"p": 0.5},
        "vdr-cc": {"p0": 0.7, "p": 0.2},
        "fi": {"p": 0.5},
        "tt-mod": {"p": 0.3, "p_t": 0.5},
        "toca": {"headway": 1.2, "p_ac": 0.8, "p_dc": 0.7},
        "bjh": {"p": 0.2, "p_s": 0.6},
        "tasep": {"p": 0.3},
        "er": {"p": 0.3},
        "hs": {"p": 0.2},
        "bl": {"p_b": 0.9, "p0": 0.5, "p": 0.2},
        "kkw": {"p": 0.2, "p0": 0.4, "p_a1": 0.3, "p_a2": 0.2, "v_p": 5, "k_sync": 1.5},
    }.get(mid, {})


@pytest.mark.parametrize(("mid", "density", "rng"), list(_cases()))
def test_the_kernel_matches_its_twin_bit_for_bit(mid, density, rng):
    m = models.get(mid)
    cells = 120 * m.length if m.length > 1 else 100
    vmax = {"hs": 15, "bl": 8, "kkw": 12}.get(mid)
    kw = {"vmax": vmax} if vmax else {}
    params = m.create(cells, density=density, seed=11, rng=rng, **kw, **_extra(mid))
    steps = 40
    sim = Simulation(params)
    expected = _naive_run(params, steps)
    for t in range(steps):
        series = sim.advance(1)
        x, v, aux, dist = expected[t]
        assert sim.positions.tolist() == x, f"positions differ at step {t + 1}"
        assert sim.speeds.tolist() == v, f"speeds differ at step {t + 1}"
        assert sim.aux.tolist() == aux, f"aux differs at step {t + 1}"
        assert series[0, 0] == dist


@pytest.mark.parametrize("variant", ["published", "tcaplus"])
@pytest.mark.parametrize("mid", ["bl", "kkw"])
def test_the_tcaplus_variants_match_their_twins(mid, variant):
    m = models.get(mid)
    params = m.create(100 * m.length, density=0.5 / m.length, vmax=10, seed=5, variant=variant, **_extra(mid))
    sim = Simulation(params)
    expected = _naive_run(params, 30)
    sim.advance(30)
    assert sim.positions.tolist() == expected[-1][0] and sim.speeds.tolist() == expected[-1][1]


@pytest.mark.parametrize("update", ["parallel", "backward-sequential"])
def test_the_other_tasep_schemes_match_their_twins(update):
    params = models.get("tasep").create(80, density=0.4, seed=2, p=0.25, update=update)
    sim = Simulation(params)
    expected = _naive_run(params, 30)
    sim.advance(30)
    assert sim.positions.tolist() == expected[-1][0]


@pytest.mark.parametrize("rng", ["fast", "reference"])
def test_the_stca_is_the_vdr_tca_with_p0_equal_to_p(rng):
    """One draw per vehicle, number i of the step: the zoo's STCA and the VDR kernel draw alike."""
    stca = models.get("stca").create(500, density=0.3, p=0.35, seed=9, rng=rng)
    vdr = models.get("vdr-tca").create(500, density=0.3, p0=0.35, p=0.35, seed=9, rng=rng)
    a, b = Simulation(stca), Simulation(vdr)
    sa, sb = a.advance(300), b.advance(300)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.speeds, b.speeds)
    assert np.array_equal(sa, sb)


@pytest.mark.parametrize("mid", ZOO)
def test_every_model_keeps_the_invariants(mid):
    """Vehicle count and order kept, 0 <= v <= vmax, no collision (every new gap >= 0; a vehicle
    moves at most its gap of state t unless the rule anticipates its leader's move or updates in
    sequence), mean gap (K - N len) / N, and the flow is the distance travelled (q = k v for the
    parallel rules)."""
    m = models.get(mid)
    cells = 200 * m.length
    params = m.create(cells, density=0.3 / m.length, seed=4, **_extra(mid))
    sim = Simulation(params)
    n, length = params.vehicles, params.length
    sequential = mid in ("er", "tasep", "cochinos")  # the flow is not the sum of the speeds
    anticipating = mid in ("bl", "ve", "er", "tasep")  # may move beyond the gap of state t
    for _ in range(200):
        x0, gaps0 = sim.positions, sim.space_gaps()
        series = sim.advance(1)
        x, v, gaps = sim.positions, sim.speeds, sim.space_gaps()
        assert x.size == n and ((v >= 0) & (v <= params.vmax)).all()
        moved = (x.astype(np.int64) - x0) % cells
        # No collision and no overtaking: each gap changes by what the leader moved minus what
        # the vehicle moved and stays >= 0 (the gaps then still sum to K - N len).
        assert (gaps0 + np.roll(moved, -1) - moved >= 0).all() and n > 1
        assert np.array_equal(gaps0 + np.roll(moved, -1) - moved, gaps)
        assert gaps.sum() == cells - n * length
        if not sequential and not anticipating:
            assert (moved <= gaps0).all(), "a vehicle moved beyond its gap"
        assert series[0, 0] == moved.sum()
        if not sequential:
            assert series[0, 0] == v.sum()


def _flow(params, transient, steps, replicas, root=0):
    """The flow (veh/step/cell) of independent replicas: their mean and its standard error."""
    flows = []
    for r in range(replicas):
        res = run(
            params.with_changes(seed=root + r), Measurement(transient=transient, steps=steps, segments=1)
        )
        flows.append(res.summary.flow)
    flows = np.array(flows)
    return flows.mean(), flows.std(ddof=1) / math.sqrt(replicas) if replicas > 1 else 0.0


@pytest.mark.parametrize("init", ["random", "jam", "homogeneous"])
@pytest.mark.parametrize("k", [0.1, 0.3, 0.5, 0.62, 0.9])
def test_rule_184_flows_min_k_1_minus_k_from_any_start(init, k):
    """Exact: after the transient (at most K steps on a ring of K cells) q = min(k, 1 - k)."""
    params = models.get("ca184").create(200, density=k, init=init, seed=1)
    res = run(params, Measurement(transient=200, steps=100, segments=1))
    n = params.vehicles
    assert res.summary.flow == pytest.approx(min(n, 200 - n) / 200, abs=1e-12)


@pytest.mark.parametrize("vmax", [2, 5])
@pytest.mark.parametrize("k", [0.05, 0.12, 0.3, 0.7])
def test_the_deterministic_nasch_flows_min_vmax_k_1_minus_k(vmax, k):
    """Exact in the long-time limit, from a random start: min(vmax k, 1 - k)."""
    params = models.get("nasch-det").create(300, density=k, vmax=vmax, seed=2)
    res = run(params, Measurement(transient=3000, steps=200, segments=1))
    n = params.vehicles
    assert res.summary.flow == pytest.approx(min(vmax * n, 300 - n) / 300, abs=1e-12)


@pytest.mark.parametrize(("p", "k"), [(0.25, 0.2), (0.5, 0.5), (0.75, 0.3)])
def test_nasch_with_vmax_1_has_the_exact_flow(p, k):
    """Parallel NaSch, vmax = 1 (TASEP, parallel update, hop probability 1 - p): q = (1 - sqrt(1 -
    4 (1 - p) k (1 - k))) / 2 on an infinite ring; K = 2000 is within 1e-3 of it (the finite-ring
    correction is O(1/K)), far below the statistical error bar checked here."""
    params = models.get("tasep").create(2000, density=k, p=p, update="parallel")
    mean, se = _flow(params, 2000, 4000, 6)
    exact = 0.5 * (1 - math.sqrt(1 - 4 * (1 - p) * k * (1 - k)))
    assert abs(mean - exact) < 4 * se + 1e-3, (mean, se, exact)


@pytest.mark.parametrize("k", [0.2, 0.5, 0.8])
def test_random_sequential_tasep_flows_n_k_minus_n_over_k_k_minus_1(k):
    """Exact on a ring of K cells (uniform stationary measure): q = N (K - N) / (K (K - 1))."""
    params = models.get("tasep").create(100, density=k)
    mean, se = _flow(params, 1000, 10000, 6)
    n, cells = params.vehicles, params.cells
    exact = n * (cells - n) / (cells * (cells - 1))
    assert abs(mean - exact) < 4 * se, (mean, se, exact)


@pytest.mark.parametrize("k", [0.2, 0.5])
def test_backward_sequential_tasep_flows_as_rajewsky_et_al(k):
    """Backward-ordered sequential update with hop probability q: J = q k (1 - k) / (1 - q k)
    (Rajewsky et al. 1998, infinite ring; K = 1000 here)."""
    q = 0.6
    params = models.get("tasep").create(1000, density=k, p=1 - q, update="backward-sequential")
    mean, se = _flow(params, 2000, 4000, 6)
    exact = q * k * (1 - k) / (1 - q * k)
    assert abs(mean - exact) < 4 * se + 2e-3, (mean, se, exact)


@pytest.mark.parametrize("k", [0.2, 0.3, 0.5, 0.8])
def test_fukui_ishibashi_flows_1_minus_k_at_high_density(k):
    """Exact for k >= 1 / vmax: every gap is below vmax after the transient, no delay acts and
    q = 1 - k (Wang et al. 1998)."""
    params = models.get("fi").create(500, density=k, p=0.5, seed=3)
    res = run(params, Measurement(transient=2000, steps=500, segments=1))
    n = params.vehicles
    assert res.summary.flow == pytest.approx((500 - n) / 500, abs=1e-12)


def test_the_original_takayasu_takayasu_rule_is_bistable():
    """At k = 1/2 a jam of stopped vehicles each with one empty cell ahead never starts (q = 0),
    while the same density moving at v = 1 flows at q = k forever."""
    m = models.get("tt")
    params = m.create(100, vehicles=50, init="homogeneous", v0="zero")
    frozen = run(params, Measurement(transient=0, steps=500, segments=1))
    moving = run(params.with_changes(v0="vmax"), Measurement(transient=0, steps=500, segments=1))
    assert frozen.summary.flow == 0.0
    assert moving.summary.flow == pytest.approx(0.5, abs=1e-12)


def test_kkw_keeps_any_gap_in_its_synchronisation_band_without_noise():
    """Noise off (p = p0 = p_a = 0): a ring of vehicles at equal speed v with every gap between v
    (safe) and k v (the synchronisation range, D - d) is stationary, whatever the gaps are: the
    band of homogeneous states of the three-phase theory."""
    rng = np.random.default_rng(0)
    v, n = 10, 50
    gaps = rng.integers(v, int(2.55 * v) + 1, size=n)
    cells = int(gaps.sum()) + n * 15
    params = models.get("kkw").create(cells, vehicles=n, p=0.0, p0=0.0, p_a1=0.0, p_a2=0.0)
    x = np.concatenate([[0], np.cumsum(gaps[:-1] + 15)])
    sim = Simulation(params)
    sim.set_state(x, np.full(n, v))
    sim.advance(500, series=False)
    assert (sim.speeds == v).all() and np.array_equal(sim.space_gaps(), gaps)
    # One gap beyond the band: that vehicle accelerates, and the stationarity is gone.
    wide = gaps.copy()
    wide[0] += int(2.55 * v) + 1 - wide[0]
    wide[1] -= wide.sum() - gaps.sum()
    sim.set_state(np.concatenate([[0], np.cumsum(wide[:-1] + 15)]), np.full(n, v))
    sim.advance(1, series=False)
    assert sim.speeds[0] == v + 1


@pytest.mark.parametrize("mid", ZOO)
def test_a_detailed_step_is_the_same_step_and_names_the_models_cases(mid):
    """The inspector's step (the rules compiled with the per-vehicle record) moves the vehicles
    exactly as the plain step, records the gaps of state t (the parallel rules), and names a
    case of the model for every vehicle."""
    m = models.get(mid)
    params = m.create(100 * m.length, density=0.4 / m.length, seed=8, **_extra(mid))
    plain, detailed = Simulation(params), Simulation(params)
    for _ in range(30):
        gaps = detailed.space_gaps()
        plain.advance(1)
        record, _ = detailed.step_detailed(segments=1)
        assert np.array_equal(plain.positions, detailed.positions)
        assert np.array_equal(plain.speeds, detailed.speeds)
        assert set(record.case_labels()) <= set(m.cases)
        if mid not in ("er", "tasep"):  # the sequential updates record the live gap
            assert np.array_equal(record.space_gap, gaps)
        assert np.isnan(record.p_prime).all() and ((record.xi >= 0) & (record.xi < 1)).all()


def test_the_rules_branches_are_the_published_tables():
    """Emmerich-Rank's gap-velocity matrix and Helbing-Schreckenberg's optimal velocity, as the
    kernels compute them (branches), entry by entry against the tables (engine.kernels.zoo)."""
    from engine.kernels import zoo, zoo_naive

    for g in range(11):
        for v in range(6):
            assert min(v, zoo._er_cap(g)) == zoo.ER_MATRIX[g, v] == zoo_naive.ER_MATRIX[g][v]
    for g in range(80):
        assert zoo._hs_optimal(g) == zoo.HS_OPTIMAL[min(g, 37)] == zoo_naive.hs_optimal(g)


@pytest.mark.parametrize("mid", ["vdr-tca", "stca", "bl"])
def test_tcaplus_homogeneous_start_is_a_platoon_at_low_density_and_fills_at_high(mid):
    """TCA+'s 'homogeneous': a vehicle every vmax + length cells from cell 0 while they fit, so
    below k = 1 / (vmax + length) a platoon at the start of the ring; above, the regular ones
    plus the surplus at random free places, never overlapping."""
    m = models.get(mid)
    length = m.length
    cells = 300 * length
    vmax = 5
    spacing = vmax + length
    few = m.create(cells, vehicles=10, vmax=vmax, init="tcaplus")
    x, _ = initial_state(few)
    assert x.tolist() == [i * spacing for i in range(10)]
    many = cells // spacing + 17
    x, v = initial_state(m.create(cells, vehicles=many, vmax=vmax, init="tcaplus", seed=3))
    regular = set(range(0, (cells // spacing) * spacing, spacing))
    assert regular <= set(x.tolist()) and x.size == many and (v == vmax).all()
    gaps = (np.roll(x, -1) - x) % cells
    assert (gaps >= length).all() and (np.diff(x) > 0).all()


@pytest.mark.parametrize("mid", ["bl", "bjh", "tasep"])
def test_step_back_and_chunking_are_exact_for_a_zoo_model(mid):
    """A model with per-vehicle state (the brake light, BJH's wait) and a random-sequential one:
    chunked or not, and after stepping back, the trajectory is the same bit for bit."""
    m = models.get(mid)
    params = m.create(100 * m.length, density=0.4 / m.length, seed=6, **_extra(mid))
    whole, chunked = Simulation(params), Simulation(params, rewind_steps=600, checkpoint_interval=64)
    whole.advance(300)
    for n in (1, 7, 92, 200):
        chunked.advance(n)
    assert chunked.time == 300
    assert np.array_equal(whole.positions, chunked.positions) and np.array_equal(whole.aux, chunked.aux)
    chunked.step_back(123)
    again = Simulation(params)
    again.advance(177)
    assert np.array_equal(again.positions, chunked.positions) and np.array_equal(again.speeds, chunked.speeds)
    assert np.array_equal(again.aux, chunked.aux)


@pytest.mark.parametrize("mid", ["hs", "bl", "kkw"])
def test_a_long_vehicle_is_followed_through_the_diagram_by_its_front_cell(mid):
    """engine.measure.diagram follows a vehicle of several cells by its front: every step of the
    trajectory read back from the diagram is the vehicle's front cell in the simulation."""
    from engine.measure import diagram

    m = models.get(mid)
    params = m.create(300 * m.length, density=0.4 / m.length, seed=2, init="jam")  # jams and free flow
    sim = Simulation(params, history_rows=200)
    fronts = [(sim.positions + params.length - 1) % params.cells]
    for _ in range(250):
        sim.advance(1, series=False)
        fronts.append((sim.positions + params.length - 1) % params.cells)
    rows, first = sim.history()
    fronts = np.array(fronts)[first:]
    assert rows.shape[0] == fronts.shape[0] == 200
    for vehicle in (0, 7, params.vehicles - 1):
        path = diagram.trajectory(rows, rows.shape[0] - 1, int(fronts[-1, vehicle]), params.vmax)
        assert np.array_equal(path, fronts[:, vehicle]), vehicle


def test_any_cell_of_a_long_vehicle_is_followed_to_the_same_vehicle():
    """A click on any cell of a long vehicle in a past row finds that vehicle now: each of its
    cells, followed forward through the diagram, lands on one of its cells in the last row."""
    from engine.measure import diagram

    m = models.get("kkw")
    params = m.create(300 * m.length, density=0.4 / m.length, seed=4, init="jam")
    sim = Simulation(params, history_rows=150)
    x0 = None
    for step in range(149):
        sim.advance(1, series=False)
        if step == 0:
            x0 = sim.positions
    rows, first = sim.history()
    assert first == 0
    x_now = sim.positions
    for vehicle in (0, 13, params.vehicles - 1):
        for offset in range(params.length):
            cell = int((x0[vehicle] + offset) % params.cells)
            path = diagram.trajectory(rows, 1, cell, params.vmax)
            assert (int(path[-1]) - x_now[vehicle]) % params.cells < params.length, (vehicle, offset)
            assert diagram.vehicle_index(x_now, int(path[-1]), params.length, params.cells) == vehicle
