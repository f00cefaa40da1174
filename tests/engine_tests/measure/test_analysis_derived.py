"""The values the views show that the engine derives (no Qt): the capacity and the hysteresis loop
of a curve, the model's flow and speed bounds, the extreme case and its regime transitions, the
live M2 segments, where classes and time gaps lie on a class axis, and the family text the Sweep
dock shows (the inverse of parsing it)."""

import math

import numpy as np
import pytest

from engine import experiments
from engine.measure import analysis
from engine.measure.measurement import Measurement
from engine.measure.observables import (
    SPACE_GAP_CLASSES,
    TIME_GAP_CLASSES,
    class_position,
    m2_segments,
    time_gap_position,
)
from engine.models import ModelParameters
from engine.runs import run
from engine.sweep.result import SweepResult
from engine.sweep.runner import run_sweep
from engine.sweep.spec import SweepSpec, families_text, parse_families, parse_families_text

# -- capacity, nearest point, hysteresis --------------------------------------------------------


def test_capacity_is_the_point_of_maximum_flow():
    k = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    q = np.array([0.3, 0.45, 0.6, 0.5, 0.4])
    assert analysis.capacity_index(k, q) == 2
    assert analysis.capacity(k, q) == (0.3, 0.6)


def test_capacity_ignores_points_not_measured_and_takes_the_first_of_equal_maxima():
    k = np.array([0.1, 0.2, np.nan, 0.4, 0.5, 0.6])
    q = np.array([0.3, np.nan, 0.9, 0.5, 0.5, 0.2])  # 0.9 at a NaN density does not count
    assert analysis.capacity_index(k, q) == 3
    assert analysis.capacity(k, q) == (0.4, 0.5)
    assert analysis.capacity_index([np.nan], [0.5]) == -1
    kc, qc = analysis.capacity([], [])
    assert math.isnan(kc) and math.isnan(qc)


def test_capacity_of_the_triangular_diagram_is_at_its_corner():
    # The deterministic model's fundamental diagram q = min(k vmax, 1 - k): the corner at
    # k = 1 / (vmax + 1) is the capacity, and the flow there is the model's bound.
    vmax = 5
    k = np.arange(1, 120) / 120
    q = np.minimum(k * vmax, 1 - k)
    assert analysis.capacity(k, q) == (pytest.approx(1 / 6), pytest.approx(analysis.flow_bound(vmax)))


def test_nearest_point():
    k = np.array([0.1, 0.2, 0.3])
    assert analysis.nearest_point(k, 0.26) == 2
    assert analysis.nearest_point(k, 0.0) == 0
    assert analysis.nearest_point(k, 2.0) == 2
    assert analysis.nearest_point([0.0, 0.5, 1.0], 0.25) == 0  # as near as 0.5: the first


def test_hysteresis_arrows_go_up_the_free_branch_down_at_the_capacity_and_back_along_the_jam():
    k_free = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    q_free = np.array([0.2, 0.4, 0.6, 0.8, 0.5])  # capacity 0.8 at k = 0.4 (index 3)
    k_jam = np.array([0.1, 0.25, 0.3, 0.35, 0.45, 0.6])
    q_jam = np.array([0.2, 0.3, 0.32, 0.33, 0.3, 0.2])
    arrows = analysis.hysteresis_arrows(k_free, q_free, k_jam, q_jam)
    assert arrows == [
        ("rise", 0.2, 0.4),  # index 3 // 2 = 1 of the free branch
        ("drop", 0.4, pytest.approx((0.8 + 0.3) / 2)),  # down to the jam's first point beyond 0.4
        ("recovery", 0.3, 0.32),  # the middle of the jam's points in (0.2, 0.4): 0.25, 0.3, 0.35
    ]


def test_hysteresis_arrows_leave_out_what_the_jam_branch_does_not_reach():
    arrows = analysis.hysteresis_arrows([0.1, 0.2, 0.3], [0.1, 0.3, 0.2], [0.05], [0.04])
    assert arrows == [("rise", 0.1, 0.1)]  # nothing beyond k = 0.2, nothing in (0.1, 0.2)
    assert analysis.hysteresis_arrows([np.nan], [np.nan], [0.5], [0.5]) == []


# -- the model's bounds, the extreme case ---------------------------------------------------------


@pytest.mark.parametrize("vmax", [1, 2, 5, 30])
def test_flow_bound_is_the_maximum_of_k_vmax_and_one_minus_k(vmax):
    k = np.linspace(0, 1, 100_001)
    assert analysis.flow_bound(vmax) == pytest.approx(np.minimum(k * vmax, 1 - k).max(), abs=1e-4)
    assert analysis.flow_bound(vmax) == vmax / (vmax + 1)
    assert analysis.speed_bound(vmax) == vmax


def test_the_deterministic_model_reaches_the_flow_bound():
    # K = 600, vmax = 5, no noise, N = K / (vmax + 1) evenly spaced: every gap is vmax, every
    # vehicle moves at vmax, q = vmax / (vmax + 1) and v = vmax exactly.
    params = ModelParameters.create(600, vehicles=100, vmax=5, p0=0.0, p=0.0, init="homogeneous")
    s = run(params, Measurement(10, 50, distributions=False)).summary
    assert s.flow == analysis.flow_bound(5)
    assert s.speed == analysis.speed_bound(5)


def test_every_point_of_a_sweep_stays_within_the_bounds():
    base = ModelParameters.create(120, vehicles=0, vmax=3, p0=0.5, p=0.1)
    spec = SweepSpec(base, tuple(range(0, 121, 12)), Measurement(50, 200, distributions=False))
    res = run_sweep(spec, threads=1)
    assert np.nanmax(res.mean("flow")) <= analysis.flow_bound(3)
    assert np.nanmax(res.mean("speed")) <= analysis.speed_bound(3)


def test_is_extreme_case():
    assert analysis.is_extreme_case(ModelParameters.create(300, vehicles=50, p0=0.0, p=1.0))
    assert not analysis.is_extreme_case(ModelParameters.create(300, vehicles=50, p0=0.5, p=0.01))
    assert not analysis.is_extreme_case(ModelParameters.create(300, vehicles=50, p0=0.0, p=0.99))
    uneven = ModelParameters.create(300, vehicles=50, p_by_speed=(0, 1, 1, 0.5, 1, 1))
    assert not analysis.is_extreme_case(uneven)  # no common p


def _synthetic_m2_sweep(curves: str, done_points: int | None = None) -> SweepResult:
    """A K = 300 sweep over k = 0, 2/300, ..., 1 whose M2 drops to 0 at 1/3, 0.4 and 2/3 and is
    the random-placement value k (1 - k) / 30 away from them."""
    base = ModelParameters.create(300, vehicles=0)
    spec = SweepSpec(
        base, tuple(range(0, 301, 2)), Measurement(0, 1, distributions=False), parse_families_text(curves)
    )
    res = SweepResult.empty(spec)
    k = spec.densities
    dip = np.minimum(1.0, 20 * np.min([np.abs(k - t) for t in (1 / 3, 0.4, 2 / 3)], axis=0))
    res.scalars["m2"][:] = (k * (1 - k) / 30 * dip)[None, :, None]
    res.completed[:] = True
    if done_points is not None:
        res.completed[:, done_points:] = False
    return res


def test_curve_regime_transitions_of_the_extreme_case():
    res = _synthetic_m2_sweep("p=1,0.5")  # curve 0 the extreme case, curve 1 not
    found = analysis.curve_regime_transitions(res, 0)
    assert found == pytest.approx([1 / 3, 0.4, 2 / 3])
    direct = analysis.regime_transitions(res.densities, res.mean("m2")[0], 300 // 10)
    assert np.array_equal(found, direct)
    assert analysis.curve_regime_transitions(res, 1) is None  # p0 = 0, p = 0.5


def test_curve_regime_transitions_need_enough_points():
    few = analysis.TRANSITION_MIN_POINTS - 1
    assert analysis.curve_regime_transitions(_synthetic_m2_sweep("", few), 0) is None
    # Points up to k = 0.4 only: the curve does not reach into all four regimes.
    assert analysis.curve_regime_transitions(_synthetic_m2_sweep("", 61), 0) is None


# -- M2 segments, class axes ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("cells", "segments"), [(300, 10), (1000, 10), (7, 7), (9, 9), (11, 1), (12, 6), (27, 9), (1, 1)]
)
def test_m2_segments(cells, segments):
    assert m2_segments(cells) == segments
    Measurement(segments=m2_segments(cells)).check(ModelParameters.create(cells, vehicles=0))


def test_class_position_puts_a_whole_value_in_the_middle_of_its_class():
    speeds = class_position([0, 1, 4.5, 5], 6)  # vmax = 5: classes 0 ... 5
    assert speeds.tolist() == [0.5, 1.5, 5.0, 5.5]
    gaps = class_position([3, 10, 37.2], len(SPACE_GAP_CLASSES))
    assert gaps.tolist() == [3.5, 10.5, 10.5]  # >= 10 in the middle of the last class


def test_time_gap_position_lies_in_the_row_of_its_class():
    t = [0.0, 1.2, 9.99, 10.0, 25.0, np.inf]
    pos = time_gap_position(t)
    assert pos.tolist() == [0.0, 1.2, 9.99, 10.0, 10.5, 11.5]
    rows = [TIME_GAP_CLASSES[int(y)] for y in pos]
    assert rows == ["0", "1", "9", ">=10", ">=10", "inf"]
    assert math.isnan(time_gap_position([np.nan])[0])  # a median not measured


# -- the family text ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("items", "text"),
    [
        ([], ""),
        (["p=0.1,0.5"], "p=0.1,0.5"),
        (["p=0.1,0.5", "vmax=3,5"], "p=0.1,0.5; vmax=3,5"),
        (["init=random,jam", "p0=0,0.5", "vmax=2"], "init=random,jam; p0=0.0,0.5; vmax=2"),
    ],
)
def test_families_text_reads_back_as_the_same_curves(items, text):
    curves = parse_families(items)
    assert families_text(curves) == text  # the values as the curves hold them
    assert parse_families_text(text) == curves


def test_families_text_of_the_papers_families():
    shown = {e.name: families_text(e.sweep.curves) for e in experiments.EXPERIMENTS.values() if e.sweep}
    assert shown["fd-normal"] == "init=homogeneous,jam"
    assert shown["fd-vmax-family"] == "vmax=1,2,5"
    # Not a product of families: one group per curve (shown, not read back).
    assert shown["m1"] == "p0=0.5,p=0.01; p0=0.0,p=1.0"
    assert shown["hist-normal"] == ""


def test_parse_families_text_splits_on_semicolons():
    assert parse_families_text(" p=0.1,0.5 ;; vmax=3 ; ") == parse_families(["p=0.1,0.5", "vmax=3"])
    assert parse_families_text("") == parse_families([])
