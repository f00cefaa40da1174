"""The scalar kernel's word stream: lane r of an ensemble word re-run alone on the scalar kernel
(engine.simulation.WordLane) is that lane's run, bit for bit: end state, window sums, summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.ensemble import words
from engine.ensemble.kernel import BLOCK
from engine.kernels import vdr, vdr_naive
from engine.measure.measurement import Measurement
from engine.measure.observables import SCALARS
from engine.models import ModelParameters
from engine.models.road import parse_road
from engine.runs import run
from engine.schema import ParameterError
from engine.simulation import Simulation, WordLane, derive_streams
from tests.engine_tests.ensemble.test_ensemble import _lanes


def _same_summary(a, b) -> bool:
    for name in SCALARS:
        x, y = getattr(a, name), getattr(b, name)
        if not (x == y or (math.isnan(x) and math.isnan(y))):
            return False
    return all(
        np.array_equal(getattr(a, n), getattr(b, n)) for n in ("speed_counts", "space_gap_counts", "time_gap_counts")
    )


def _scalar_lane(params, measurement, word_seed, lane):
    """The lane on the scalar kernel: its end state (ascending cells) and its summary."""
    m = measurement.for_ring(params.cells)
    sim = Simulation(params, lane=WordLane(word_seed, lane))
    sim.advance(m.transient + m.steps, series=False)
    order = np.argsort(sim.positions)
    summary = run(params, measurement, lane=WordLane(word_seed, lane)).summary
    return sim.positions[order], sim.speeds[order], summary


@pytest.mark.parametrize(
    "cells, vmax, seed, noise",
    [
        (30, 1, 1, None),
        (61, 5, 2, (0.5, 0.01)),
        (BLOCK - 1, 2, 3, None),
        (BLOCK + 7, 3, 4, (0.5, 0.01)),
        (2 * BLOCK + 1, 5, 5, None),
        (400, 4, 6, (0.2, 0.3)),
        (12, 5, 7, (0.5, 0.5)),
    ],
)
def test_a_lane_on_the_scalar_kernel_is_the_ensemble_lane_bit_for_bit(cells, vmax, seed, noise):
    """Every lane of a full word (every start, mixed or the paper's noise, rings below a block,
    across its edges, vmax 1 to 5): the scalar run on its word stream ends in the same state
    and gives the same summary as the lane in the word."""
    rng = np.random.default_rng(seed)
    lanes = _lanes(cells, vmax, rng, 64, noise)
    measurement = Measurement(13, 17, segments=1, distributions=False)
    word_seed = 4242 + seed
    sums, planes = words.run_sums(lanes, measurement, word_seed)
    summaries = words.run_word(lanes, measurement, word_seed)
    for r in (0, 1, 31, 32, 33, 62, 63, int(rng.integers(2, 62))):
        x, v, summary = _scalar_lane(lanes[r], measurement, word_seed, r)
        xk, vk = words.unpack(planes, cells, r)
        assert list(x) == list(xk) and list(v) == list(vk), r
        assert _same_summary(summary, summaries[r]), r


def test_the_paper_noise_with_every_statistic_and_a_lane_alone_in_an_empty_word():
    """p0 = 0.5, p = 0.01 at the paper's measurement shape (segments, window): the lane in a full
    word, the lane alone in an otherwise empty word and the scalar run all agree."""
    cells = 500
    lanes = [
        ModelParameters.create(cells, vehicles=n, vmax=5, p0=0.5, p=0.01, seed=900 + n, init=init)
        for n in range(0, cells, 16)
        for init in ("random", "homogeneous")
    ][:64]
    measurement = Measurement(100, 300, distributions=False)
    full = words.run_word(lanes, measurement, 12)
    for r in (3, 40, 63):
        alone = [ModelParameters.create(cells, vehicles=0, vmax=5, seed=0)] * 64
        alone[r] = lanes[r]
        single = words.run_word(alone, measurement, 12)
        _, _, scalar = _scalar_lane(lanes[r], measurement, 12, r)
        assert _same_summary(full[r], single[r])
        assert _same_summary(full[r], scalar)
        assert full[r].flow > 0


def test_the_word_stream_is_its_twin_and_depends_on_the_cell_lane_and_step():
    key = derive_streams(77)[1]
    for t, c, lane in ((1, 0, 0), (5, 123, 31), (9, 4000, 32), (2, 7, 63)):
        k1, k2 = vdr.step_keys(key, t)
        m = int(vdr.word_bits(np.int32(c), lane, np.uint32(k1), np.uint32(k2)))
        assert m / 2**16 == vdr_naive.word_uniform(int(key), t, c, lane)
    draws = {vdr_naive.word_uniform(int(key), t, c, lane) for t in (1, 2) for c in (0, 1) for lane in (0, 40)}
    assert len(draws) == 8


def test_a_lane_on_the_twin_step_is_the_kernel_step():
    params = ModelParameters.create(90, vehicles=40, vmax=5, p0=0.5, p=0.3, seed=3)
    sim = Simulation(params, lane=WordLane(8, 17))
    x, v = [int(c) for c in sim.positions], [int(s) for s in sim.speeds]
    key = int(derive_streams(8)[1])
    for t in range(1, 30):
        x, v, _ = vdr_naive.step(x, v, 90, 5, params.p_by_speed, key, t, "word", 17)
        sim.advance(1, series=False)
        assert list(sim.positions) == x and list(sim.speeds) == v


def test_a_detailed_step_and_step_back_stay_on_the_lane():
    params = ModelParameters.create(200, vehicles=60, vmax=5, p0=0.5, p=0.2, seed=1)
    lane = WordLane(5, 9)
    sim = Simulation(params, lane=lane, rewind_steps=50, checkpoint_interval=8)
    sim.advance(20, series=False)
    record, _ = sim.step_detailed()
    assert np.array_equal(record.r3_fired, record.xi < record.p_prime)
    after = sim.positions
    sim.step_back(5)
    sim.advance(5, series=False)
    assert np.array_equal(sim.positions, after)
    plain = Simulation(params, lane=lane)
    plain.advance(21, series=False)
    assert np.array_equal(plain.positions, after) and plain.lane == lane
    assert str(lane) == "word seed 5, lane 9"


@pytest.mark.parametrize("seed, lane", [(-1, 0), (0, 64), (0, -1), (True, 0), (0, 1.5), (2**64, 0)])
def test_a_bad_word_lane_is_refused(seed, lane):
    with pytest.raises(ParameterError):
        WordLane(seed, lane)


def test_a_lane_is_the_vdr_tca_without_a_road():
    params = ModelParameters.create(100, vehicles=10)
    road = parse_road("", "10:20:2")
    with pytest.raises(ParameterError, match="lane"):
        Simulation(params, road=road, lane=WordLane(1, 0))
