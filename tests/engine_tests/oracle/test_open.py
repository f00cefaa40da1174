"""The exact oracle on open roads (engine.oracle.chain.exact_road / exact_open) and the closed forms it
checks (engine.oracle.exact): the two-state chain of one cell, conservation, the random-sequential
TASEP's exact finite-L current (Derrida, Evans, Hakim and Pasquier 1993), and the parallel and
backward-ordered TASEPs' large-L phases in this lab's convention (de Gier and Nienhuis 1999; Evans,
Rajewsky and Speer 1999; Rajewsky, Santen, Schadschneider and Schreckenberg 1998)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.kernels import open_naive
from engine.models import MODELS, ModelParameters
from engine.oracle import chain
from engine.oracle.exact import (
    backward_ring_current,
    backward_tasep_phase,
    dehp_current,
    parallel_ring_current,
    parallel_tasep_phase,
    tasep_phase,
)

_road = open_naive.road


RS = {"p": 0.0, "update": "random-sequential"}
BACKWARD = {"p": 0.25, "update": "backward-sequential"}


def _parallel(p):
    return {"p": p, "update": "parallel"}


def test_one_cell_is_the_two_state_chain():
    """L = 1, parallel TASEP: empty -> occupied with probability alpha; occupied -> empty with
    probability beta q (no entry while the cell was occupied), so J = entry = exit = alpha beta q /
    (alpha + beta q), and a vehicle is at speed 1 only in the step it entered: P(v = 1) = beta q."""
    for alpha, beta, p in ((0.3, 0.8, 0.25), (1.0, 1.0, 0.0), (0.7, 0.2, 0.5)):
        b = beta * (1 - p)
        expected = alpha * b / (alpha + b)
        for speeds in (True, False):
            e = chain.exact_road("tasep", _parallel(p), 1, _road(alpha, beta), speeds=speeds)
            assert e.states == (3 if speeds and b < 1 else 2)
            for value in (e.current, e.entry_rate, e.exit_rate):
                assert value == pytest.approx(expected, abs=1e-14)
            assert e.density == pytest.approx(alpha / (alpha + b), abs=1e-14) == e.profile[0]
        assert e.speed_distribution[0] != e.speed_distribution[0]  # speeds=False: unknown (NaN)
        e = chain.exact_road("tasep", _parallel(p), 1, _road(alpha, beta))
        assert e.speed_distribution[1] == pytest.approx(b, abs=1e-14)
    # random-sequential: two picks a step, rates alpha and beta: J = alpha beta / (alpha + beta)
    e = chain.exact_road("tasep", RS, 1, _road(0.3, 0.6))
    assert e.current == pytest.approx(0.3 * 0.6 / 0.9, abs=1e-14)


#: (name, rule, prm, vmax, length, L, road): every kind of step on a tiny road.
CONSERVING = [
    ("stca", "stca", {"p": 0.3}, 2, 1, 4, _road(0.6, 0.7)),
    ("vdr", "vdr", {"p_by_speed": (0.5, 0.2, 0.2)}, 2, 1, 4, _road(0.8, 0.5, entry_speed="gap")),
    ("bjh", "bjh", {"p": 0.2, "p_s": 0.5}, 2, 1, 4, _road(0.5, 0.9)),
    ("cochinos", "cochinos", {}, 2, 1, 5, _road(0.5, 0.5)),
    ("hs", "hs", {"p": 0.2, "lam": 0.7}, 3, 2, 6, _road(0.7, 0.6)),
    ("er", "er", {"p": 0.2}, 2, 1, 4, _road(0.6, 0.6)),
    ("backward", "tasep", {"p": 0.25, "update": "backward-sequential"}, 1, 1, 5, _road(0.6, 0.4)),
    ("random", "tasep", {"p": 0.25, "update": "random-sequential"}, 1, 1, 4, _road(0.6, 0.4)),
    ("light", "stca", {"p": 0.2}, 2, 1, 5, _road(0.6, 0.8, light=(3, 2, 3, 1))),
    ("zone", "stca", {"p": 0.2}, 2, 1, 5, _road(0.6, 0.8, zone=(1, 3, 1))),
]


@pytest.mark.parametrize(
    "name, rule, prm, vmax, length, cells, road", CONSERVING, ids=[c[0] for c in CONSERVING]
)
def test_what_enters_leaves_and_is_the_current(name, rule, prm, vmax, length, cells, road):
    """Stationary: entry rate = exit rate, and each vehicle crosses the L boundaries 1 .. L once
    (length - 1 of them as it enters), so J = exit rate; the profile's mass is length x density."""
    e = chain.exact_road(rule, prm, cells, road, vmax=vmax, length=length)
    assert e.entry_rate == pytest.approx(e.exit_rate, abs=1e-12)
    assert e.current == pytest.approx(e.exit_rate, abs=1e-12)
    assert e.current > 0.01
    assert sum(e.profile) == pytest.approx(length * e.density * cells, abs=1e-12)
    assert sum(e.speed_distribution) == pytest.approx(1.0, abs=1e-12)


def test_the_on_ramp_adds_what_leaves_beyond_it():
    """alpha = 0: every vehicle comes from the on-ramp, so the exit rate is the merge rate."""
    e = chain.exact_road("stca", {"p": 0.2}, 6, _road(0.0, 0.9, on_ramp=(2, 4, 0.5)), vmax=2)
    assert e.entry_rate == pytest.approx(e.exit_rate, abs=1e-12) and e.exit_rate > 0.05
    assert e.profile[0] == e.profile[1] == 0.0


#: (name, rule, prm, vmax, length, L, road, steps per batch) the twin runs against its exact chain.
RUNS = [
    ("light", "stca", {"p": 0.3}, 2, 1, 5, _road(0.6, 0.8, light=(3, 2, 3, 1)), 2000),
    (
        "random-sequential",
        "tasep",
        {"p": 0.25, "update": "random-sequential"},
        1,
        1,
        4,
        _road(0.6, 0.4),
        1000,
    ),
    ("backward", "tasep", BACKWARD, 1, 1, 5, _road(0.7, 0.5), 1000),
    ("hs-ramp", "hs", {"p": 0.2, "lam": 0.7}, 3, 2, 7, _road(0.4, 0.6, on_ramp=(2, 5, 0.3)), 1000),
]


@pytest.mark.parametrize("name, rule, prm, vmax, length, cells, road, steps", RUNS, ids=[r[0] for r in RUNS])
def test_the_exact_chain_is_what_the_twin_runs(name, rule, prm, vmax, length, cells, road, steps):
    """The oracle's chain (with a light, the phase in the state; the random-sequential TASEP's, the
    chain of one pick) against the twin's whole steps on the fast stream: 20 batches, the current
    and the density within 4 standard errors of their means."""
    exact = chain.exact_road(rule, prm, cells, road, vmax=vmax, length=length)
    x, v, aux, batches = [], [], [], []
    t = 0
    for _ in range(20):
        moved = on_road = 0
        for _ in range(steps):
            t += 1
            x, v, aux, travelled, _, _ = open_naive.step(
                rule, x, v, aux, cells, length, vmax, prm, road, 11, t
            )
            moved += travelled
            on_road += len(x)
        batches.append((moved / steps / cells, on_road / steps / cells))
    got = np.array(batches)
    for k, value in enumerate((exact.current, exact.density)):
        assert abs(got[:, k].mean() - value) <= 4 * got[:, k].std(ddof=1) / math.sqrt(len(got)), (k, value)


def test_exact_open_takes_a_models_parameters():
    tasep = MODELS["tasep"].create(4, vehicles=1, p=0.0)
    assert chain.exact_open(tasep, _road(0.4, 0.7)).current == pytest.approx(
        dehp_current(4, 0.4, 0.7), abs=1e-13
    )
    vdr = ModelParameters.create(4, vehicles=1, vmax=2, p0=0.5, p=0.2)
    direct = chain.exact_road("vdr", {"p_by_speed": (0.5, 0.2, 0.2)}, 4, _road(0.5, 0.5), vmax=2)
    assert chain.exact_open(vdr, _road(0.5, 0.5)) == direct


def test_speeds_may_be_left_out_only_where_the_step_ignores_them():
    with pytest.raises(ValueError, match="reads the speeds"):
        chain.exact_road("stca", {"p": 0.2}, 3, _road(0.5, 0.5), vmax=2, speeds=False)


#: (alpha, beta): the low density (alpha < 1/2, alpha < beta), high density, maximal current phases,
#: the coexistence line, alpha + beta = 1 (where the measure is a product one) and alpha = beta = 1.
DEHP_RATES = (
    (0.2, 0.6),
    (0.45, 0.9),
    (0.7, 0.3),
    (0.9, 0.15),
    (0.8, 0.9),
    (0.5, 0.5),
    (0.3, 0.3),
    (0.35, 0.65),
    (1.0, 1.0),
)


def test_the_random_sequential_tasep_has_dehps_exact_current():
    """J_L = Z_{L-1} / Z_L (DEHP 1993) for L = 1 .. 8 in every phase: the oracle (L + 1 picks a step,
    its chain solved by a dense linear solve) equals it to rounding, 1e-12."""
    for cells in range(1, 9):
        assert dehp_current(cells, 1.0, 1.0) == pytest.approx((cells + 2) / (2 * (2 * cells + 1)), rel=1e-14)
        for alpha, beta in DEHP_RATES:
            e = chain.exact_road("tasep", RS, cells, _road(alpha, beta), speeds=False)
            assert e.current == pytest.approx(dehp_current(cells, alpha, beta), abs=1e-12), (
                cells,
                alpha,
                beta,
            )
            assert e.exit_rate == pytest.approx(e.current, abs=1e-12)
    # the chain of one pick is the step's: the whole steps' chain (L = 2: 3**3 site choices a step) agrees
    rs = {"p": 0.25, "update": "random-sequential"}
    for road in (_road(0.3, 0.8), _road(0.9, 0.2, entry_speed="gap")):
        picks = chain.exact_road("tasep", rs, 2, road)
        steps = chain.exact_road("tasep", rs, 2, road, by_pick=False)
        for name in ("current", "density", "entry_rate", "exit_rate", "speed"):
            assert getattr(picks, name) == pytest.approx(getattr(steps, name), abs=1e-12), name
        assert picks.profile == pytest.approx(steps.profile, abs=1e-12)
    # with the speeds in the state (3**L states): the same current
    e = chain.exact_road("tasep", RS, 6, _road(0.2, 0.6))
    assert e.states == 3**6 and e.current == pytest.approx(dehp_current(6, 0.2, 0.6), abs=1e-12)


def test_dehps_current_approaches_the_three_phases():
    """L -> infinity: alpha (1 - alpha), beta (1 - beta), 1/4. In LD and HD the corrections decay
    exponentially, about as (4 r (1 - r))^L with r the rate that sets the phase (at most 0.84 here:
    0.84^150 ~ 1e-11); in MC as 1/L, and never above alpha = beta = 1's (the current grows with both
    rates): (L + 2) / (2 (2 L + 1)) - 1/4 = 3 / (4 (2 L + 1))."""
    assert tasep_phase(0.2, 0.6) == ("LD", pytest.approx(0.16), 0.2)
    assert tasep_phase(0.7, 0.3) == ("HD", pytest.approx(0.21), pytest.approx(0.7))
    assert tasep_phase(0.8, 0.5) == ("MC", 0.25, 0.5)
    assert tasep_phase(0.3, 0.3)[0] == "LD/HD"
    for alpha, beta in ((0.2, 0.6), (0.7, 0.3), (0.1, 0.9), (0.9, 0.3)):
        assert dehp_current(150, alpha, beta) == pytest.approx(tasep_phase(alpha, beta)[1], abs=1e-9)
    for alpha, beta in ((1.0, 1.0), (0.8, 0.6), (0.5, 0.7)):
        gap = dehp_current(150, alpha, beta) - 0.25
        assert 0 < gap < 3 / (4 * 301) + 1e-12


#: (alpha, beta) of the parallel TASEP at p = 0.25 (q = 3/4, s = 1/2: a_c = 1/2, beta_c = 2/3), each
#: deep in its phase, with J_L - J within TOLERANCE at L = 10 (measured: 3.1e-7 and 1.0e-7).
PARALLEL_LD_HD = ((0.2, 0.9), (0.9, 0.2))


def test_the_parallel_tasep_approaches_its_low_and_high_density_phases_exponentially():
    """In this lab's convention the front vehicle leaves with probability b = beta q: HD has
    J = b (q - b) / (q - b^2), LD J = alpha (q - alpha) / (q - alpha^2) (de Gier-Nienhuis, ERS). The
    oracle's J_L approaches them geometrically (each two cells more at least 3 times closer) to
    within 1e-5 at L = 8 (measured 1.4e-6 and 8.1e-7), where the same formula with beta instead of
    b is 0.03 off."""
    p, q = 0.25, 0.75
    for alpha, beta in PARALLEL_LD_HD:
        name, current, rho = parallel_tasep_phase(alpha, beta, p)
        assert name == ("LD" if alpha < beta else "HD")
        off = [
            abs(
                chain.exact_road("tasep", _parallel(p), L, _road(alpha, beta), speeds=False).current - current
            )
            for L in (2, 4, 6, 8)
        ]
        assert all(b < a / 3 for a, b in zip(off, off[1:], strict=False)) and off[-1] < 1e-5, off
        # the bulk density is the ring's at that current
        assert parallel_ring_current(rho, p) == pytest.approx(current, abs=1e-12)
    wrong = 0.2 * (q - 0.2) / (q - 0.04)  # HD with beta, not beta q
    assert abs(wrong - parallel_tasep_phase(0.9, 0.2, p)[1]) > 0.03


def test_particles_and_holes_are_symmetric_where_the_entry_matches_the_exit():
    """Exchanging particles and holes and the road's ends maps the entry alpha to the exit: the
    profile is rho(x) = 1 - rho(L - 1 - x) exactly when alpha = beta (random-sequential) and when
    alpha = beta q (parallel: the exit is beta q, not beta), and only then."""
    for rule_prm, alpha, beta, exact in (
        (RS, 0.4, 0.4, True),
        (RS, 1.0, 1.0, True),
        (_parallel(0.25), 0.3, 0.4, True),  # b = 0.4 * 0.75 = alpha
        (_parallel(0.25), 0.4, 0.4, False),
    ):
        rho = chain.exact_road("tasep", rule_prm, 6, _road(alpha, beta), speeds=False).profile
        mirror = max(abs(rho[x] - (1 - rho[5 - x])) for x in range(6))
        assert (mirror < 1e-12) == exact, (rule_prm, alpha, beta, mirror)


def test_the_parallel_tasep_has_its_maximal_current_phase():
    """MC (alpha >= a_c = 1 - s, beta q >= a_c): J = (1 - s) / 2, the ring's capacity; the finite-L
    currents approach it as c / L: a fit J_L = J + c / L + d / L^2 through L = 6, 8, 10 gives J
    within 2e-3 of 1/4 at p = 0.25 (measured 7e-4), where the current of L = 10 is still 0.025 above it."""
    p = 0.25
    assert parallel_tasep_phase(0.9, 0.9, p) == ("MC", 0.25, 0.5)
    assert parallel_ring_current(0.5, p) == pytest.approx(0.25, abs=1e-15)
    assert parallel_tasep_phase(0.5, 2 / 3 + 1e-9, p)[0] == "MC"
    assert parallel_tasep_phase(0.5, 2 / 3 - 1e-6, p)[0] == "HD"
    assert parallel_tasep_phase(0.5 - 1e-6, 0.9, p)[0] == "LD"
    sizes = (6, 8, 10)
    currents = [
        chain.exact_road("tasep", _parallel(p), L, _road(0.9, 0.9), speeds=False).current for L in sizes
    ]
    fit = np.linalg.solve([[1, 1 / L, 1 / L**2] for L in sizes], currents)
    assert abs(fit[0] - 0.25) < 2e-3 and currents[-1] - 0.25 > 0.02, (fit, currents)


def test_the_backward_ordered_tasep_has_its_phases():
    """What the oracle shows (docs/models.md): the backward-ordered TASEP with the entry on the live
    state and the exit b = beta q has LD J = alpha (q - alpha) / (q (1 - alpha)), HD the same of b
    (converging geometrically: within 1e-5 at L = 8, measured 2e-6), and MC J_max = (1 - sqrt(1 - q))^2 / q: the fit
    J + c / L + d / L^2 through L = 6, 8, 10 at alpha = beta = 1 within 2e-3 of it (measured 4e-4),
    where J_10 is still 0.05 above."""
    p = 0.25
    for alpha, beta in ((0.2, 0.9), (0.9, 0.2)):
        name, current, rho = backward_tasep_phase(alpha, beta, p)
        assert name == ("LD" if alpha < beta else "HD")
        assert backward_ring_current(rho, p) == pytest.approx(current, abs=1e-12)
        off = [
            abs(chain.exact_road("tasep", BACKWARD, L, _road(alpha, beta), speeds=False).current - current)
            for L in (4, 6, 8)
        ]
        assert off[2] < off[1] < off[0] and off[-1] < 1e-5, off
    name, j_max, rho = backward_tasep_phase(1.0, 1.0, p)
    assert name == "MC" and j_max == pytest.approx(1 / 3) and rho == pytest.approx(2 / 3)
    assert backward_ring_current(rho, p) == pytest.approx(j_max, abs=1e-12)
    sizes = (6, 8, 10)
    currents = [chain.exact_road("tasep", BACKWARD, L, _road(1.0, 1.0), speeds=False).current for L in sizes]
    fit = np.linalg.solve([[1, 1 / L, 1 / L**2] for L in sizes], currents)
    assert abs(fit[0] - j_max) < 2e-3 and currents[-1] - j_max > 0.05, (fit, currents)
