"""The exact oracle (engine.oracle.chain): the enumeration itself against closed forms, then every
model of one or several cells on a tiny ring against its kernel's long runs, within 4 standard
errors (8 replicas of 10^5 steps; their spread gives the error)."""

import math

import numpy as np
import pytest

from engine.measure.measurement import Measurement
from engine.models import MODELS, ModelParameters
from engine.oracle import chain
from engine.runs import run
from engine.simulation import Simulation


def test_the_outcomes_of_a_step_have_their_exact_probabilities():
    # Two draws, one compared with 0.3 then 0.1 (nested), one split into thirds by int(3 xi).
    def step(draw):
        a, b = draw(0, 1, 0), draw(0, 1, 1)
        first = "low" if a < 0.1 else "mid" if a < 0.3 else "high"
        return first, int(b * 3)

    out = chain.outcomes(step)
    assert len(out) == 9 and math.isclose(sum(out.values()), 1.0, abs_tol=1e-15)
    assert out["low", 0] == pytest.approx(0.1 / 3, abs=1e-15)
    assert out["mid", 2] == pytest.approx(0.2 / 3, abs=1e-15)
    assert out["high", 1] == pytest.approx(0.7 / 3, abs=1e-15)
    # the same counter is the same draw: decided once
    assert chain.outcomes(lambda draw: (draw(0, 1, 5) < 0.5, draw(0, 1, 5) < 0.5)) == {
        (True, True): 0.5,
        (False, False): 0.5,
    }


def test_the_random_sequential_tasep_on_a_ring_has_its_uniform_measure():
    """Its stationary measure on a ring is uniform: a picked vehicle has a free cell ahead with
    probability (L - N) / (L - 1), so the flow is N (L - N) (1 - p) / (L (L - 1)) exactly."""
    for cells, n, p in ((9, 3, 0.0), (8, 2, 0.3), (7, 3, 0.5)):
        params = MODELS["tasep"].create(cells, vehicles=n, seed=1, p=p)
        assert dict(params.values)["update"] == "random-sequential"
        expected = n * (cells - n) * (1 - p) / (cells * (cells - 1))
        assert chain.exact(params).flow == pytest.approx(expected, abs=1e-12)


#: (model, K, N, parameters): each with noise, on a ring small enough for its chain.
CASES = [
    ("vdr-tca", 8, 3, {"vmax": 3, "p0": 0.5, "p": 0.2}),
    ("vdr-tca", 10, 4, {"vmax": 2, "p0": 0.5, "p": 0.01}),
    ("stca", 9, 4, {"vmax": 2, "p": 0.3}),
    ("stca-cc", 9, 3, {}),
    ("vdr-cc", 9, 3, {}),
    ("tt-mod", 9, 3, {}),
    ("toca", 9, 3, {}),
    ("bjh", 8, 3, {}),
    ("tasep", 9, 3, {"p": 0.25}),
    ("er", 9, 3, {}),
    ("ve", 9, 3, {}),
    ("hs", 14, 3, {"p": 0.1}),
    ("bl", 16, 2, {}),
    ("kkw", 32, 2, {}),
    ("fi", 9, 3, {}),
]


@pytest.mark.parametrize("model, cells, n, extra", CASES, ids=[f"{c[0]}-K{c[1]}-N{c[2]}" for c in CASES])
def test_each_models_kernel_agrees_with_its_exact_chain(model, cells, n, extra):
    params = MODELS[model].create(cells, vehicles=n, seed=3, **extra)
    exact = chain.exact(params)
    assert math.isclose(sum(exact.speed_distribution), 1.0, abs_tol=1e-9)
    runs = [run(params.with_changes(seed=s), Measurement(1000, 100_000, distributions=False)) for s in range(8)]
    for name, value in (("flow", exact.flow), ("speed", exact.speed), ("stopped_fraction", exact.stopped_fraction)):
        got = np.array([getattr(r.summary, name) for r in runs])
        se = got.std(ddof=1) / math.sqrt(len(got))
        assert abs(got.mean() - value) <= 4 * se + 1e-12, (name, got.mean(), value, se)


def test_a_slowly_mixing_chain_is_solved_exactly():
    """Helbing-Schreckenberg at its default p = 0.001 mixes too slowly for power iteration; its
    matrix squared is exact: the same answer as power iteration where both converge."""
    slow = chain.exact(MODELS["hs"].create(14, vehicles=3, seed=3))
    assert math.isclose(sum(slow.speed_distribution), 1.0, abs_tol=1e-9)
    params = MODELS["vdr-tca"].create(8, vehicles=3, seed=3, vmax=3, p0=0.5, p=0.2)
    squared = chain.exact(params)
    iterated = chain.exact(params, max_iterations=1_000_000, dense=False)
    assert squared.flow == pytest.approx(iterated.flow, abs=1e-10)


def test_a_ring_too_large_is_refused():
    with pytest.raises(ValueError, match="tiny rings"):
        chain.exact(ModelParameters.create(40, vehicles=12, p0=0.5, p=0.2))


DETERMINISTIC = [
    ("ca184", 10, 4, {}),
    ("nasch-det", 10, 3, {}),
    ("tt", 10, 4, {}),
    ("cochinos", 10, 3, {}),
    ("tasep", 9, 3, {"p": 0.0, "update": "backward-sequential"}),
    ("vdr-tca", 10, 3, {"p0": 0.0, "p": 0.0}),
]


@pytest.mark.parametrize("model, cells, n, extra", DETERMINISTIC, ids=[c[0] for c in DETERMINISTIC])
@pytest.mark.parametrize("init", ["random", "homogeneous", "jam"])
def test_a_deterministic_model_s_kernel_runs_its_exact_cycle(model, cells, n, extra, init):
    """Without noise the chain is the orbit of the start: the kernel comes back to its state after
    exactly the oracle's period, and its distance and stopped vehicles over whole cycles are the
    cycle's, exactly (integers)."""
    params = MODELS[model].create(cells, vehicles=n, seed=5, init=init, **extra)
    exact = chain.exact(params)
    assert exact.period is not None and exact.period >= 1
    sim = Simulation(params)
    if exact.preperiod:
        sim.advance(exact.preperiod, series=False)

    def shape():  # the configuration up to a translation: its (speed, gap) sequence's least rotation
        gaps = (np.roll(sim.positions, -1) - sim.positions - params.length) % cells
        seq = list(zip(sim.speeds.tolist(), gaps.tolist(), strict=True))
        return min(tuple(seq[k:] + seq[:k]) for k in range(len(seq)))

    start = shape()
    series = sim.advance(3 * exact.period, segments=1)
    assert shape() == start
    steps = 3 * exact.period
    assert series[:, 0].sum() == round(exact.flow * cells * steps)
    assert math.isclose(series[:, 0].sum() / (cells * steps), exact.flow, rel_tol=1e-12, abs_tol=1e-15)
    assert series[:, 1].sum() == round(exact.stopped_fraction * n * steps)
