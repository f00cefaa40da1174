"""The experiments table: the eleven figures of docs/conventions.md, defined once and computable."""

import numpy as np
import pytest

from engine import experiments

NAMES = [
    "tx-normal",
    "fd-normal",
    "hist-normal",
    "tx-p-ramp",
    "fd-initial",
    "fd-p-family",
    "hist-extreme",
    "tx-regions",
    "fd-vmax-family",
    "m1",
    "m2",
]
#: The model zoo's classic figures, after the paper's.
MODEL_FIGURES = ["nasch-fd", "exact-fd", "models-fd", "hs-fd", "bl-fd", "kkw-fd", "kkw-tx"]
#: The bottlenecks' figures (engine.models.road), last.
BOTTLENECK_FIGURES = ["light-tx", "zone-tx", "open-tx", "onramp-tx", "onramp-plateau"]
#: The open roads' presets of the app's (issue 24, its experiments), after them.
OPEN_ROAD_FIGURES = ["open-tasep-tx", "open-nasch-tx"]


def test_the_eleven_figures():
    assert list(experiments.EXPERIMENTS) == NAMES + MODEL_FIGURES + BOTTLENECK_FIGURES + OPEN_ROAD_FIGURES
    with pytest.raises(KeyError, match="known"):
        experiments.get("fd-nope")


def test_parameters_follow_the_design_table():
    e = experiments.EXPERIMENTS
    fd = e["fd-normal"].sweep
    assert fd.base.cells == 1000
    assert [fd.curve_params(i).init for i in range(2)] == ["homogeneous", "jam"]
    assert all((fd.curve_params(i).p0, fd.curve_params(i).p) == (0.5, 0.01) for i in range(2))
    assert (fd.measurement.transient, fd.measurement.steps) == (1000, 10_000)
    h = e["hist-normal"].sweep
    assert h.base.cells == 300 and len(h.vehicles) == 150
    assert (h.measurement.transient, h.measurement.steps) == (500, 50_000)
    assert [e["fd-p-family"].sweep.curve_params(i).p for i in range(6)] == [0, 0.25, 0.5, 0.75, 0.9, 1]
    assert [e["m2"].sweep.curve_params(i).p for i in range(6)] == [0.1, 0.25, 0.5, 0.75, 0.9, 1]
    assert (e["m2"].sweep.measurement.transient, e["m2"].sweep.measurement.steps) == (1000, 100_000)
    m1 = e["m1"].sweep
    assert [(m1.curve_params(i).p0, m1.curve_params(i).p) for i in range(2)] == [(0.5, 0.01), (0.0, 1.0)]
    assert [e["fd-vmax-family"].sweep.curve_params(i).vmax for i in range(3)] == [1, 2, 5]
    assert all(e["fd-vmax-family"].sweep.curve_params(i).p == 0.9 for i in range(3))
    ini = e["fd-initial"].sweep
    assert [(ini.curve_params(i).vmax, ini.curve_params(i).init) for i in range(4)] == [
        (5, "homogeneous"),
        (4, "homogeneous"),
        (3, "homogeneous"),
        (5, "random"),
    ]
    assert max(ini.vehicles) / ini.base.cells == pytest.approx(1 / 3, abs=1e-3)
    regions = [r.params.vehicles for r in e["tx-regions"].timespace]
    assert regions == [60, 100, 101, 120, 121, 200, 201, 255]
    ramp = e["tx-p-ramp"].timespace[0]
    assert ramp.rows == 580 and ramp.params.ramp.p_start == 0 and ramp.params.ramp.p_end == 1
    assert e["tx-normal"].timespace[0].params.density == pytest.approx(1 / 6)


def test_every_experiment_computes_at_small_scale():
    for name in NAMES:
        exp = experiments.get(name).scaled(0.002)
        res = experiments.compute(exp)
        assert res.complete
        for ts in res.timespace:
            assert ts.diagram.shape == (ts.run.rows, ts.run.params.cells)
            assert np.all(np.count_nonzero(ts.diagram, axis=1) == ts.run.params.vehicles)


def test_p_ramp_diagram_shows_backward_then_forward_waves():
    # Fig. 7: as p rises, free flow at vmax gives way to jams; near p = 1 the mean speed drops to
    # the p0 = 0, p = 1 level of about 1 cell/s or less.
    ts = experiments.time_space(experiments.get("tx-p-ramp").timespace[0])
    d = ts.diagram.astype(int)
    speed = np.array([(row[row > 0] - 1).mean() for row in d])
    assert speed[:30].mean() > 4.8
    assert speed[-30:].mean() < 1.5


def test_the_bottleneck_figures_show_a_queue_at_the_light_and_the_zone():
    light = experiments.compute(experiments.get("light-tx"))
    for ts in light.timespace:
        road = ts.run.road
        b = road.light.position
        rows = ts.diagram
        # on red, once the queue had time to form, the cell before the line holds a stopped vehicle
        # (that none jumps the light is tests/engine_tests/models/test_road.py's)
        red = [j for j in range(rows.shape[0]) if road.light.is_red(ts.first_step + j)]
        late_red = [j for j in red if road.light.is_red(ts.first_step + j - 20)]
        assert late_red and all(rows[j, b - 1] == 1 for j in late_red)  # 1: a vehicle at speed 0
    zone = experiments.compute(experiments.get("zone-tx")).timespace[0]
    z = zone.run.road.zone
    t, c = np.nonzero(zone.diagram[:, z.start : z.end])
    v = zone.diagram[t, z.start + c].astype(int) - 1
    came_from_inside = c - v >= 0  # the vehicle's front was in the zone before the step
    assert came_from_inside.sum() > 1000 and (v[came_from_inside] <= z.vmax).all()
    assert v.max() > z.vmax  # one entering from outside moves at its own speed for that step
    upstream = np.count_nonzero(zone.diagram[:, z.start - 50 : z.start]) / zone.diagram[:, : z.start - 50].shape[0] / 50
    downstream = np.count_nonzero(zone.diagram[:, z.end + 20 : z.end + 70]) / zone.diagram.shape[0] / 50
    assert upstream > 2 * downstream  # denser before the zone than after it


def test_the_open_road_figures_show_their_phases_and_the_on_ramps_queue():
    """The open-road presets (issue 24: the app's two, and onramp-tx) show what their texts say: the TASEP's bulk near
    1/2 (maximal current, from an empty road), the NaSch road's density low and its vehicles
    entering at vmax, the on-ramp's congestion upstream of the merge and free flow downstream."""
    tasep = experiments.compute(experiments.get("open-tasep-tx")).timespace[0]
    d = tasep.diagram
    assert tasep.run.road.open and tasep.run.params.vehicles == 0
    bulk = np.count_nonzero(d[:, 50:150]) / d[:, 50:150].size
    # maximal current: rho = 1/2 in the bulk; 580 rows of one run are shorter than the bulk's
    # relaxation (about L^(3/2) = 2800 steps at L = 200), so its mean wanders by some 0.05
    assert 0.4 < bulk < 0.6
    assert np.count_nonzero(d[:, :20]) / d[:, :20].size > np.count_nonzero(d[:, -20:]) / d[:, -20:].size
    nasch = experiments.compute(experiments.get("open-nasch-tx")).timespace[0]
    first = nasch.diagram[:, 0]
    assert (first[first > 0] == 6).all()  # a vehicle in cell 0 has just entered, at vmax = 5 (code 1 + v)
    ramp = experiments.compute(experiments.get("onramp-tx")).timespace[0]
    r = ramp.run.road.on_ramp
    d = ramp.diagram.astype(int)

    def density(a, b):
        return np.count_nonzero(d[:, a:b]) / d[:, a:b].size

    assert density(r.start - 40, r.start) > 3 * density(r.end + 40, r.end + 80)  # the queue before the merge
    stopped = np.count_nonzero(d[:, r.start - 40 : r.start] == 1) / max(np.count_nonzero(d[:, r.start - 40 : r.start]), 1)
    assert stopped > 0.2  # ... where vehicles stand
