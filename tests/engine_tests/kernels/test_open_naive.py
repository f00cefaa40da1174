"""The open road's pure-Python twin (engine.kernels.open_naive) against the specification
(docs/conventions.md, "Open roads"): every rule of the zoo runs on it keeping its vehicles in order,
without overlap, at legal speeds, conserving them (n(t) = n(t - 1) + entered - exited) and the
distance (travelled = the change of the fronts' sum + L per exit); the limits alpha = 0 and beta = 0;
the ghost, the bottlenecks, the on-ramp and the draws' numbers."""

from __future__ import annotations

import pytest

from engine.kernels import open_naive
from engine.models import MODELS


def _rules():
    """(id, rule, prm, vmax, length, cells) of every model of the zoo (the TASEP in its three updates)
    and the VDR-TCA, on a road long enough for its vehicles."""
    out = []
    for mid, model in MODELS.items():
        params = model.create(60, vehicles=1, seed=1)
        if model.rule is None:
            out.append((mid, "vdr", {"p_by_speed": (0.5, 0.2, 0.2, 0.2, 0.2, 0.2)}, params.vmax, 1, 60))
            continue
        prm, length = dict(params.values), params.length
        cells = max(60, 12 * length)
        if model.rule == "tasep":
            for update in ("random-sequential", "backward-sequential", "parallel"):
                out.append((f"{mid}-{update}", "tasep", {**prm, "p": 0.25, "update": update}, 1, 1, cells))
        else:
            out.append((mid, model.rule, prm, params.vmax, length, cells))
    return out


RULES = _rules()
IDS = [r[0] for r in RULES]


_road = open_naive.road


def _check(x, v, cells, length, vmax):
    assert all(b - a >= length for a, b in zip(x, x[1:], strict=False)), x  # in order, no overlap
    assert not x or (x[0] >= 0 and x[-1] + length - 1 <= cells - 1), x
    assert all(0 <= s <= vmax for s in v), v


def _run(rule, prm, vmax, length, cells, road, steps, x=(), v=(), rng="fast", key=7):
    """Steps the twin, checking every state; returns the states and the per-step counts."""
    x, v, aux = list(x), list(v), [0] * len(x)
    states, counts = [], []
    for t in range(1, steps + 1):
        nx, nv, naux, travelled, entered, exited = open_naive.step(
            rule, x, v, aux, cells, length, vmax, prm, road, key, t, rng
        )
        _check(nx, nv, cells, length, vmax)
        assert len(nx) == len(nv) == len(naux) == len(x) + entered - exited
        if road.get("on_ramp") is None:  # every boundary crossed inside the road, once
            before, after = sum(c + length - 1 for c in x), sum(c + length - 1 for c in nx)
            assert travelled == after - before + cells * exited
        x, v, aux = nx, nv, naux
        states.append((x, v, aux))
        counts.append((travelled, entered, exited))
    return states, counts


@pytest.mark.parametrize("mid, rule, prm, vmax, length, cells", RULES, ids=IDS)
def test_every_rule_runs_in_order_conserving_vehicles_and_distance(mid, rule, prm, vmax, length, cells):
    for rng, alpha, beta in (("fast", 0.6, 0.7), ("reference", 1.0, 0.3)):
        states, counts = _run(rule, prm, vmax, length, cells, _road(alpha, beta), 300, rng=rng)
        entered = sum(c[1] for c in counts)
        exited = sum(c[2] for c in counts)
        assert entered > 0 and len(states[-1][0]) == entered - exited
    if rule not in ("tt",):  # (Takayasu-Takayasu's vehicles start from rest only with a gap of 2)
        assert exited > 0, mid


@pytest.mark.parametrize("mid, rule, prm, vmax, length, cells", RULES, ids=IDS)
def test_alpha_zero_empties_the_road_and_beta_zero_lets_nobody_out(mid, rule, prm, vmax, length, cells):
    start = list(range(0, cells - length + 1, 3 * length))
    speeds = [0] * len(start)
    states, counts = _run(rule, prm, vmax, length, cells, _road(0.0, 1.0), 600, start, speeds)
    assert all(c[1] == 0 for c in counts)
    if rule != "tt":  # (its vehicles at rest with a gap of one never start)
        assert states[-1][0] == [], mid
    states, counts = _run(rule, prm, vmax, length, cells, _road(1.0, 0.0), 400, start, speeds)
    assert all(c[2] == 0 for c in counts)
    assert len(states[-1][0]) > len(start)


def test_the_deterministic_rule_184_carries_half_a_vehicle_a_step():
    """CA-184 (vmax = 1, no noise), alpha = beta = 1: a vehicle enters every other step, so the
    road holds every other cell and J = travelled / L = 1/2 exactly, entered = exited every other
    step."""
    states, counts = _run("stca", {}, 1, 1, 10, _road(1.0, 1.0), 40)
    for travelled, entered, exited in counts[20:]:
        assert travelled == 5 and entered == exited
    assert len(states[-1][0]) == 5 and set(states[-1][1]) == {1}


def test_the_ghost_blocks_or_frees_the_front_vehicle():
    # a vehicle at the last cell: blocked exit (beta = 0) keeps it at rest, an open one (beta = 1) lets it out
    for beta, expected in ((0.0, ([9], [0], 0, 0)), (1.0, ([], [], 1, 1))):
        x, v, _, travelled, _, exited = open_naive.step(
            "stca", [9], [5], [0], 10, 1, 5, {}, _road(0.0, beta), 1, 1
        )
        assert (x, v, travelled, exited) == expected
    # the front vehicle of a multi-cell model stops with its front at the last cell when blocked
    x, v, *_ = open_naive.step("hs", [3], [4], [0], 10, 2, 15, {"p": 0.0, "lam": 0.7}, _road(0.0, 0.0), 1, 1)
    assert x[0] + 2 - 1 <= 9
    # the entry: cells 0 .. length - 1 must be empty in state t - 1; at "gap" speed it enters at min(vmax, gap)
    x, v, _, _, entered, _ = open_naive.step("stca", [1], [0], [0], 10, 1, 5, {}, _road(1.0, 0.0), 1, 1)
    assert entered == 1 and x == [0, 2] and v == [5, 1]
    x, v, _, _, entered, _ = open_naive.step(
        "stca", [1], [0], [0], 10, 1, 5, {}, _road(1.0, 0.0, entry_speed="gap"), 1, 1
    )
    assert entered == 1 and x == [0, 2] and v == [1, 1]
    x, _, _, _, entered, _ = open_naive.step("stca", [0], [0], [0], 10, 1, 5, {}, _road(1.0, 0.0), 1, 1)
    assert entered == 0 and x == [1]


def test_the_bottlenecks_bound_the_gaps():
    # red for ever at boundary 5: nobody's front passes cell 4, whatever the rates
    light = _road(1.0, 1.0, light=(5, 10**6, 1, 0))
    states, counts = _run("stca", {"p": 0.2}, 5, 1, 12, light, 60)
    assert all(max(s[0], default=0) <= 4 for s in states) and sum(c[2] for c in counts) == 0
    assert states[-1][0] == [0, 1, 2, 3, 4]  # the queue fills the road up to the line
    # a slow zone 3 .. 8 at vmax 1: a vehicle whose front is there moves at most one cell a step
    zone = _road(0.0, 1.0, zone=(3, 8, 1))
    x, v, *_ = open_naive.step("stca", [0, 4], [5, 5], [0, 0], 12, 1, 5, {}, zone, 1, 1)
    assert x == [3, 5] and v == [3, 1]


def test_the_on_ramp_merges_into_the_longest_gap_of_its_section():
    ramp = _road(0.0, 0.0, on_ramp=(2, 12, 1.0))
    # state t is [6, 13]; the section's empty runs: cells 2 .. 5 and 7 .. 11: it merges mid-way into the latter
    x, v, _, _, entered, _ = open_naive.step("stca", [5, 13], [0, 0], [0, 0], 14, 1, 5, {}, ramp, 1, 1)
    assert entered == 1 and x == [6, 9, 13] and v == [1, 3, 0]
    # a run too short for the vehicle's length: nobody merges; rate 0: nobody either
    x, *_, entered, _ = open_naive.step(
        "hs",
        [3, 5],
        [0, 0],
        [0, 0],
        8,
        2,
        15,
        {"p": 0.0, "lam": 0.7},
        _road(0.0, 0.0, on_ramp=(2, 7, 1.0)),
        1,
        1,
    )
    assert entered == 0
    states, counts = _run("stca", {"p": 0.1}, 5, 1, 40, _road(0.0, 1.0, on_ramp=(10, 20, 0.5)), 200)
    assert sum(c[1] for c in counts) > 20 and all(x[0] >= 10 for x, _, _ in states if x)


def test_the_draws_are_the_specifications_numbers():
    """Parallel rules: vehicle i's d-th uniform is number d (n + 1) + i, the boundary draws
    2**32 - 1 (exit), - 2 (entry), - 3 (on-ramp); random-sequential pick j: j, L + 1 + j, 2 (L + 1) + j."""
    used = []

    def stream(key, t, counter):
        used.append(counter)
        return 0.5

    road = _road(1.0, 1.0, on_ramp=(5, 9, 1.0))
    open_naive.step(
        "tt-mod", [2, 4, 12], [0, 1, 2], [0, 0, 0], 14, 1, 5, {"p": 0.3, "p_t": 0.5}, road, 0, 1, stream
    )
    vehicles = {c for c in used if c < 2**31}
    assert vehicles <= {0, 1, 2, 4, 5, 6} and {4, 5, 6} <= vehicles  # d = 1: 1 * (3 + 1) + i
    assert {2**32 - 1, 2**32 - 2, 2**32 - 3} <= set(used)
    used.clear()
    prm = {"p": 0.3, "update": "random-sequential"}
    open_naive.step("tasep", [1, 3], [1, 1], [0, 0], 4, 1, 1, prm, _road(0.5, 0.5), 0, 1, stream)
    assert set(used) <= set(range(3 * 5)) and set(range(5)) <= set(used)
