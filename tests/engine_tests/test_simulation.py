"""Simulation: chunking, history, step back, the detailed step record, live noise changes."""

import numpy as np
import pytest

from engine.models import ModelParameters, NoiseRamp
from engine.schema import ParameterError
from engine.simulation import Simulation, case_label, noise_table


def _params(**kw):
    base = dict(cells=100, density=0.3, p0=0.5, p=0.3, seed=3)
    base.update(kw)
    return ModelParameters.create(**base)


def test_chunking_does_not_change_the_trajectory():
    a, b = Simulation(_params()), Simulation(_params())
    a.advance(500)
    for n in (1, 2, 3, 94, 400):
        b.advance(n)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.speeds, b.speeds)


def test_history_ring_holds_the_last_rows_oldest_first():
    sim = Simulation(_params(), history_rows=50)
    configs = {0: sim.configuration()}
    for _ in range(120):
        sim.advance(1)
        configs[sim.time] = sim.configuration()
    rows, first = sim.history()
    assert rows.shape == (50, 100) and first == 71
    for j in range(50):
        assert np.array_equal(rows[j], configs[first + j])
    last, first = sim.history(last=5)
    assert first == 116 and np.array_equal(last, rows[-5:])
    # The same rows as views into the ring: one block, or two where the ring wraps (row of step
    # t at t % 50: steps 71 .. 99 then 100 .. 120).
    for n, sizes in ((50, [29, 21]), (21, [21]), (30, [9, 21]), (3, [3])):
        blocks, first = sim.history_blocks(last=n)
        assert first == 121 - n and [b.shape[0] for b in blocks] == sizes
        assert all(b.base is not None for b in blocks)  # views, not copies
        assert np.array_equal(np.concatenate(blocks), rows[-n:])
    # Colour code: 0 empty, 1 + v a vehicle at speed v.
    row = sim.configuration()
    assert np.count_nonzero(row) == 30
    assert np.array_equal(row[sim.positions], 1 + sim.speeds)


def test_step_back_then_forward_reproduces_every_state_exactly():
    sim = Simulation(_params(), rewind_steps=1000, history_rows=2000, checkpoint_interval=64)
    states = {}
    for _ in range(1500):
        sim.advance(1)
        states[sim.time] = (sim.positions, sim.speeds)
    rows_before, _ = sim.history(last=1000)
    for back in (1, 7, 300, 1000):
        assert sim.step_back(back) == back
        t = sim.time
        assert np.array_equal(sim.positions, states[t][0]) and np.array_equal(sim.speeds, states[t][1])
        sim.advance(back)
        assert np.array_equal(sim.positions, states[1500][0])
        assert np.array_equal(sim.speeds, states[1500][1])
    assert np.array_equal(sim.history(last=1000)[0], rows_before)
    # Beyond the horizon it stops at the earliest state it can reproduce.
    assert sim.step_back(5000) == 1000 and sim.time == 500
    assert np.array_equal(sim.positions, states[500][0])


def test_step_back_across_a_live_noise_change():
    sim = Simulation(_params(), rewind_steps=500, checkpoint_interval=100)
    sim.advance(150)
    sim.set_noise(p0=0.0, p=1.0)
    sim.advance(150)
    ref = (sim.positions, sim.speeds)
    sim.step_back(200)  # back before the change: the old noise applies again
    assert sim.time == 100 and sim.params.p == 0.3
    sim.advance(50)
    assert sim.params.p == 0.3
    sim.set_noise(p0=0.0, p=1.0)  # redo the change at the same time
    sim.advance(150)
    assert np.array_equal(sim.positions, ref[0]) and np.array_equal(sim.speeds, ref[1])


def test_live_noise_change_keeps_the_configuration():
    sim = Simulation(_params())
    sim.advance(10)
    x, v = sim.positions, sim.speeds
    sim.set_noise(p0=0.1, p=0.9)
    assert np.array_equal(sim.positions, x) and np.array_equal(sim.speeds, v)
    assert sim.params.p_by_speed == (0.1,) + (0.9,) * 5
    with pytest.raises(ParameterError):
        sim.set_noise(p=1.5)
    assert sim.params.p == 0.9


def test_ramp_schedule():
    ramp = NoiseRamp(0.0, 1.0, duration=580)
    p = _params(p0=0.0, p=0.0, ramp=ramp)
    table = noise_table(p, 1, 580)
    assert table.shape == (580, 6)
    assert np.all(table[:, 0] == 0.0)  # p0 is not ramped
    assert table[0, 1] == pytest.approx(1 / 580) and table[-1, 1] == 1.0
    assert np.all(np.diff(table[:, 1]) > 0)
    assert noise_table(p, 1000, 1)[0, 3] == 1.0  # stays at p_end
    delayed = NoiseRamp(0.2, 0.6, duration=100, start_step=1000)
    assert delayed.slowdown_probability(1000) == 0.2 and delayed.slowdown_probability(1100) == 0.6


@pytest.mark.parametrize(
    "speed, gap, case, v_r2, v_new",
    [
        (0, 0, "1", 0, 0),  # inside a jam
        (0, 3, "2", 1, 1),  # at a jam's front: p' = p0 = 0, always moves one cell
        (3, 0, "3", 0, 0),  # no space ahead: stops
        (2, 4, "4a", 3, 2),  # v < g: can neither accelerate nor decelerate
        (4, 2, "4b", 2, 1),  # v >= g: slows down too much
        (5, 9, "4a", 5, 4),  # at vmax: vmax - 1
    ],
)
def test_detailed_step_records_each_rule_on_hand_made_configurations(speed, gap, case, v_r2, v_new):
    # Two vehicles on 40 cells, p0 = 0, p = 1: vehicle 0 gets the gap under test, vehicle 1 far.
    p = ModelParameters.create(40, vehicles=2, p0=0.0, p=1.0)
    sim = Simulation(p)
    sim.set_state([10, 10 + gap + 1], [speed, 0])
    rec, _ = sim.step_detailed()
    assert rec.case_labels()[0] == case == case_label(speed, gap)
    assert rec.space_gap[0] == gap and rec.speed_before[0] == speed
    assert rec.p_prime[0] == (0.0 if speed == 0 else 1.0)
    assert rec.speed_after_r2[0] == v_r2 and rec.speed_after[0] == v_new
    assert rec.slowed_by_r3[0] == (v_new < v_r2)
    assert rec.position_after[0] == 10 + v_new


def test_set_state_validates():
    sim = Simulation(ModelParameters.create(20, vehicles=3, vmax=2))
    for x, v in [
        ([1, 1, 2], [0, 0, 0]),
        ([1, 2], [0, 0]),
        ([1, 5, 3], [0, 0, 0]),
        ([1, 2, 30], [0, 0, 0]),
        ([1, 2, 3], [0, 3, 0]),
    ]:
        with pytest.raises(ParameterError):
            sim.set_state(x, v)
    sim.set_state([15, 2, 9], [1, 2, 0])  # rotated ring order is fine
    assert sim.positions.tolist() == [15, 2, 9]


def test_step_back_beyond_the_history_ring_restarts_it():
    sim = Simulation(_params(), history_rows=16, rewind_steps=1000)
    sim.advance(600)
    sim.step_back(400)
    rows, first = sim.history()
    assert first == 200 and rows.shape == (1, 100)
    assert np.array_equal(rows[0], sim.configuration())
    sim.advance(1)
    assert sim.history()[0].shape == (2, 100)


def test_last_step_record_keeps_state_and_a_noise_change():
    sim = Simulation(_params(), rewind_steps=1000)
    sim.advance(500)
    sim.set_noise(p=0.9)
    x, v = sim.positions, sim.speeds
    rec = sim.last_step_record()
    assert rec.step == 500 and np.array_equal(rec.position_after, x)
    assert sim.time == 500 and sim.params.p == 0.9
    assert np.array_equal(sim.positions, x) and np.array_equal(sim.speeds, v)
    assert np.allclose(rec.p_prime[rec.speed_before > 0], 0.3)  # step 500 ran with the old p


def test_advance_refuses_joint_counts_of_the_wrong_kind():
    sim = Simulation(ModelParameters.create(50, vehicles=10, seed=1))
    good = np.zeros((6, 50), np.int64)
    sim.advance(3, joint_pre=good)
    assert good.sum() == 30
    for bad in (np.zeros((6, 49), np.int64), np.zeros((6, 50), np.int32), np.zeros((50, 6), np.int64).T):
        with pytest.raises(ValueError, match="joint counts"):
            sim.advance(1, joint_pre=bad)
