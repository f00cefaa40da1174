"""Statistics derived from the exact counts agree with the direct computation on samples."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.measure.measurement import Measurement
from engine.measure.observables import Tally, time_gap_histogram, time_gap_median
from engine.models import ModelParameters
from engine.runs import run
from engine.simulation import Simulation


def _samples(joint):
    """Every vehicle-step's time gap g / v (+inf for v = 0), expanded from joint counts."""
    out = []
    for v in range(joint.shape[0]):
        for g in range(joint.shape[1]):
            out += [np.inf if v == 0 else g / v] * int(joint[v, g])
    return np.array(out)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 6), st.integers(1, 25), st.data())
def test_time_gap_median_equals_numpy_median(vmax, cells, data):
    counts = data.draw(st.lists(st.integers(0, 4), min_size=(vmax + 1) * cells, max_size=(vmax + 1) * cells))
    joint = np.array(counts, np.int64).reshape(vmax + 1, cells)
    samples = _samples(joint)
    expected = float(np.median(samples)) if samples.size else float("nan")
    got = time_gap_median(joint)
    assert (np.isnan(got) and np.isnan(expected)) or got == expected


def test_time_gap_classes():
    joint = np.zeros((3, 30), np.int64)
    joint[0, 4] = 5  # stopped: +inf
    joint[1, 0] = 1  # 0 s
    joint[1, 3] = 2  # 3 s
    joint[2, 7] = 3  # 3.5 s -> class 3
    joint[1, 10] = 4  # 10 s -> ">= 10"
    joint[2, 29] = 6  # 14.5 s -> ">= 10"
    hist = time_gap_histogram(joint)
    assert hist[0] == 1 and hist[3] == 5 and hist[10] == 10 and hist[11] == 5
    assert hist.sum() == joint.sum()


def test_run_summary_matches_direct_computation():
    # Run the same trajectory twice: once through run(), once step by step, measuring every
    # configuration directly from positions and speeds.
    params = ModelParameters.create(200, density=0.3, p0=0.5, p=0.2, seed=9)
    m = Measurement(transient=50, steps=400, segments=10)
    summary = run(params, m).summary
    sim = Simulation(params)
    sim.advance(m.transient, series=False)
    speeds, gaps_pre, m1, m2 = [], [], [], []
    k = params.density
    for _ in range(m.steps):
        rec, _ = sim.step_detailed()
        x, v = rec.position_after, rec.speed_after
        eta = np.zeros(params.cells, int)
        eta[x] = 1
        speeds.append(v)
        gaps_pre.append(rec.space_gap)
        m1.append(np.mean(eta * np.roll(eta, -1)))
        local = eta.reshape(10, -1).mean(axis=1)
        m2.append(np.mean((local - k) ** 2))
    speeds, gaps_pre = np.concatenate(speeds), np.concatenate(gaps_pre)
    assert summary.flow == pytest.approx(k * speeds.mean(), rel=1e-12)
    assert summary.speed == pytest.approx(speeds.mean(), rel=1e-12)
    assert summary.speed_std == pytest.approx(speeds.std(), rel=1e-12)
    assert summary.stopped_fraction == pytest.approx(np.mean(speeds == 0), rel=1e-12)
    assert summary.space_gap_mean == pytest.approx(gaps_pre.mean(), rel=1e-12)
    assert summary.space_gap_std == pytest.approx(gaps_pre.std(), rel=1e-12)
    tg = np.where(speeds > 0, gaps_pre / np.maximum(speeds, 1), np.inf)
    assert summary.time_gap_median == np.median(tg)
    assert summary.m1 == pytest.approx(np.mean(m1), rel=1e-12)
    assert summary.m2 == pytest.approx(np.mean(m2), rel=1e-12)
    assert summary.speed_counts.tolist() == np.bincount(speeds, minlength=6).tolist()
    assert summary.space_gap_counts[:10].tolist() == np.bincount(gaps_pre, minlength=300)[:10].tolist()
    assert summary.space_gap_counts[10] == np.sum(gaps_pre >= 10)


def test_post_pairing_uses_the_gap_after_the_move():
    params = ModelParameters.create(100, density=0.2, p0=0.3, p=0.3, seed=1)
    pre = run(params, Measurement(10, 300, time_gap="pre")).summary
    post = run(params, Measurement(10, 300, time_gap="post")).summary
    assert pre.flow == post.flow  # the same trajectory
    assert pre.time_gap_counts.sum() == post.time_gap_counts.sum()
    # With the pre-move pairing v(t) <= g(t-1), so no moving vehicle has a gap below 1 s;
    # after the move gaps of 0 cells at positive speed occur.
    assert pre.time_gap_counts[0] == 0 and post.time_gap_counts[0] > 0


def test_empty_lattice_and_full_lattice():
    empty = run(ModelParameters.create(100, vehicles=0), Measurement(0, 10)).summary
    assert empty.flow == 0 and empty.m1 == 0 and empty.m2 == 0
    assert np.isnan(empty.speed) and np.isnan(empty.time_gap_median)
    full = run(ModelParameters.create(100, vehicles=100), Measurement(0, 10)).summary
    assert full.flow == 0 and full.speed == 0 and full.m1 == 1 and full.m2 == 0
    assert full.time_gap_median == np.inf and full.stopped_fraction == 1


def test_tally_refuses_post_summary_without_post_counts():
    t = Tally(5, 100, 10, 10, post_pairing=False)
    with pytest.raises(ValueError):
        t.summary("post")


@pytest.mark.parametrize("rng", ["fast", "reference"])
def test_without_distributions_the_order_parameters_are_unchanged(rng):
    # Skipping the joint counts must not change anything else: same seed, same trajectory,
    # identical flow, speed, stopped fraction, M1 and M2; the gap statistics are NaN.
    params = ModelParameters.create(300, density=0.3, p0=0.5, p=0.2, seed=5, rng=rng)
    full = run(params, Measurement(200, 3000)).summary
    lean = run(params, Measurement(200, 3000, distributions=False)).summary
    for name in ("flow", "speed", "stopped_fraction", "m1", "m2"):
        assert getattr(lean, name) == getattr(full, name), name
    for name in ("speed_std", "space_gap_mean", "space_gap_std", "time_gap_median"):
        assert np.isnan(getattr(lean, name)), name
    assert lean.speed_counts.sum() == lean.space_gap_counts.sum() == lean.time_gap_counts.sum() == 0
    with pytest.raises(ValueError, match="distributions"):
        Measurement(distributions="no")


def test_every_statistic_is_a_summary_field_a_csv_column_and_documented():
    """One row of observables.STATISTICS is a statistic: a field of Summary (Tally.summary computes
    it), a column of the sweep CSV with its real-unit column after it, and a name in the sweep
    CSV's column list of docs/conventions.md."""
    import dataclasses
    import re
    from pathlib import Path

    from engine.files.tables import SWEEP_COLUMNS
    from engine.measure import observables

    fields = {f.name for f in dataclasses.fields(observables.Summary)}
    text = Path(__file__).parents[3].joinpath("docs", "conventions.md").read_text()
    listed = re.search(r"### `sweep`: one row per curve and density\n\n```\n(.*?)```", text, re.S).group(1)
    documented = re.findall(r"[a-z_0-9]+", listed)
    for s in observables.STATISTICS:
        assert s.name in fields and s.words and re.fullmatch(r"\d+\.\d+\.\d+", s.since), s
        assert s.name in SWEEP_COLUMNS and s.name in documented and f"{s.name}_sem" in documented, s
        if s.real:
            assert SWEEP_COLUMNS[SWEEP_COLUMNS.index(s.name) + 1] == s.real and s.real in documented, s
    assert [c for c in documented if c in observables.SCALARS] == list(observables.SCALARS)  # in the CSV's order
