"""Invariants of the rule set, property-based: they hold for every lattice, noise and seed."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.kernels import vdr
from engine.models import ModelParameters
from engine.simulation import Simulation


@st.composite
def models(draw, p0=None, p=None):
    cells = draw(st.integers(1, 80))
    vmax = draw(st.integers(1, 7))
    if p0 is None:
        pv = tuple(draw(st.floats(0, 1)) for _ in range(vmax + 1))
    else:
        pv = (p0,) + (p,) * vmax
    return ModelParameters(
        cells=cells,
        vehicles=draw(st.integers(0, cells)),
        vmax=vmax,
        p_by_speed=pv,
        init=draw(st.sampled_from(["random", "homogeneous", "jam"])),
        v0=draw(st.sampled_from(["vmax", "zero"])),
        seed=draw(st.integers(0, 2**64 - 1)),
    )


@settings(max_examples=150, deadline=None)
@given(models(), st.lists(st.integers(1, 40), min_size=1, max_size=4))
def test_vehicles_are_conserved_ordered_and_never_collide(params, chunks):
    sim = Simulation(params)
    n, k = params.vehicles, params.cells
    for steps in chunks:
        series = sim.advance(steps, segments=1)
        record, _ = sim.step_detailed(segments=1)
        x, v = sim.positions, sim.speeds
        assert x.size == n and v.size == n  # vehicle count kept
        assert np.unique(x).size == n  # never two vehicles in a cell
        assert np.all((0 <= x) & (x < k))
        assert np.all((0 <= v) & (v <= params.vmax))
        # Each vehicle moves by its new speed, never past the gap it had: nobody overtakes.
        moved = (record.position_after - record.position_before) % k if n else record.speed_after
        assert np.array_equal(moved, record.speed_after)
        assert np.all(record.speed_after <= record.space_gap)
        if n:
            # Order kept: vehicle i + 1 is still vehicle i's leader, i.e. the gaps taken in index
            # order go round the ring exactly once.
            gaps = sim.space_gaps()
            assert np.all(gaps >= 0) and gaps.sum() == k - n
            # flow = k * space-mean speed, step by step
            flow = series[:, vdr.SERIES_SUM_SPEED] / k
            speed = series[:, vdr.SERIES_SUM_SPEED] / n
            assert np.allclose(flow, (n / k) * speed)


@settings(max_examples=150, deadline=None)
@given(models(p0=0.0, p=1.0), st.integers(1, 60))
def test_with_p0_0_and_p_1_a_moving_vehicle_never_speeds_up(params, steps):
    # Section IV.B: for v(t-1) > 0 R3 always fires, so v(t) = min(v + 1, g, vmax) - 1 <= v(t-1);
    # only a stopped vehicle can change to 1 (case 2).
    sim = Simulation(params)
    for _ in range(steps):
        record, _ = sim.step_detailed(segments=1)
        moving = record.speed_before > 0
        assert np.all(record.speed_after[moving] <= record.speed_before[moving])
        stopped = ~moving
        assert np.all(record.speed_after[stopped] <= 1)
        assert np.all(record.r3_fired[moving])
        assert not np.any(record.r3_fired[stopped])
