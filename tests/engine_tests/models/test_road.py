"""Bottlenecks (engine.models.road): the traffic light is an obstacle on red (never passed, whatever the
model and the seed), a queue discharges at the model's known rate, the slow zone caps the speed,
and the VDR-TCA on a road runs engine.kernels.zoo's copy of its rule, bit for bit its own kernel."""

from __future__ import annotations

import numpy as np
import pytest

from engine import models
from engine.measure.detectors import DetectorSpec
from engine.models.road import Road, SlowZone, TrafficLight, parse_light, parse_zone
from engine.schema import ParameterError
from engine.simulation import Simulation

TAKERS = [m.id for m in models.MODELS.values() if m.bottlenecks]


def test_the_models_that_take_bottlenecks():
    assert TAKERS == ["vdr-tca", "ca184", "nasch-det", "stca", "stca-cc", "vdr-cc", "tasep"]


@pytest.mark.parametrize("rng", ["fast", "reference"])
def test_vdr_on_a_road_is_its_own_kernel_bit_for_bit(rng):
    # an always-green light puts the VDR-TCA on engine.kernels.zoo's copy of its rule
    p = models.get("vdr-tca").create(
        200, density=0.22, p_by_speed=(0.6, 0.1, 0.2, 0.05, 0.3, 0.15), rng=rng, seed=11
    )
    own = Simulation(p)
    copy = Simulation(p, road=Road(light=TrafficLight(7, red=0, green=5)))
    assert copy._rule() is not None and own._rule() is None
    a, b = own.advance(300), copy.advance(300)
    assert np.array_equal(a, b)
    assert np.array_equal(own.positions, copy.positions) and np.array_equal(own.speeds, copy.speeds)
    ra, _ = own.step_detailed()
    rb, _ = copy.step_detailed()
    assert np.array_equal(ra.r3_fired, rb.r3_fired) and np.array_equal(ra.xi, rb.xi)
    assert np.array_equal(ra.speed_after_r2, rb.speed_after_r2)


def _own(mid):
    return {
        "vdr-tca": {"p0": 0.5, "p": 0.1},
        "stca": {"p": 0.3},
        "stca-cc": {"p": 0.3},
        "vdr-cc": {"p0": 0.6, "p": 0.1},
        "tasep": {"p": 0.2, "update": "parallel"},
    }.get(mid, {})


@pytest.mark.parametrize("mid", TAKERS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_no_vehicle_ever_passes_a_red_light(mid, seed):
    rng = np.random.default_rng(seed)
    cells = 200
    light = TrafficLight(int(rng.integers(cells)), red=int(rng.integers(5, 40)), green=int(rng.integers(5, 40)),
                         offset=int(rng.integers(50)))  # fmt: skip
    p = models.get(mid).create(cells, density=float(rng.uniform(0.05, 0.5)), seed=seed, **_own(mid))
    sim = Simulation(p, road=Road(light=light))
    det = sim.attach_detectors(DetectorSpec((light.position,), window=100, records=True))
    series = sim.advance(1500)
    steps = det.records()["step"]
    assert steps.size > 0  # it does pass on green
    red = np.array([light.is_red(int(t)) for t in steps])
    assert not red.any()
    # and a red phase does stop traffic there: some red step has a vehicle waiting at the line
    assert series[:, 0].sum() > 0 and sim.positions.size == p.vehicles
    gaps = sim.space_gaps()
    assert (gaps >= 0).all()


def test_a_queue_behind_the_light_discharges_at_the_deterministic_rate():
    # Deterministic NaSch (vmax = 5): vehicles leave a standing queue one per step, each following
    # the one before shifted by one cell and one step, so once they cross at vmax their headway
    # at the stop line is 1 + 1/5 steps exactly: the discharge flow vmax / (vmax + 1) = 5/6.
    p = models.get("nasch-det").create(600, density=0.25, seed=4)
    light = TrafficLight(300, red=150, green=150)
    sim = Simulation(p, road=Road(light=light))
    det = sim.attach_detectors(DetectorSpec((300,), window=300, records=True))
    sim.advance(300 * 4, series=False)
    r = det.records()
    green_starts = [t for t in range(1, 1201) if not light.is_red(t) and light.is_red(t - 1)]
    assert len(green_starts) >= 2
    for t0 in green_starts[1:]:
        phase = (r["step"] >= t0) & (r["step"] < t0 + 150)
        head = r["headway"][phase]
        assert head.size > 40  # a long queue had formed
        steady = head[17:40]  # the first ones cross while still accelerating
        assert np.allclose(steady, 1.2, atol=1e-9)
        assert (r["speed"][phase][17:40] == 5).all()


def test_the_queue_forms_on_red_and_dissolves_on_green():
    p = models.get("stca").create(800, density=0.12, p=0.2, seed=8)
    light = TrafficLight(400, red=120, green=200)
    sim = Simulation(p, road=Road(light=light))
    det = sim.attach_detectors(DetectorSpec(tiles=(20, 20)))
    sim.advance(320 * 5, series=False)
    t = det.tiles()
    upstream = t["density"][:, 19]  # cells 380..399, just before the line
    steps = t["window_start"][:, 0] + 20
    red = np.array([light.is_red(int(s)) for s in steps])
    assert upstream[red].mean() > 0.8  # a standing queue on red
    assert upstream[~red].mean() < upstream[red].mean() - 0.3  # it dissolves on green


def test_the_slow_zone_caps_the_speed_inside_and_nowhere_else():
    p = models.get("stca").create(400, density=0.08, p=0.1, seed=2)
    zone = SlowZone(100, 160, 2)
    sim = Simulation(p, road=Road(zone=zone))
    det = sim.attach_detectors(DetectorSpec(tuple(range(400)), window=400, records=True))
    sim.advance(400, series=False)
    r = det.records()
    # a crossing of boundary b at speed d started from a front in b-d .. b-1: both in the zone,
    # the vehicle was in it and moved at most 2 cells
    inside = zone.contains((r["position"] - r["speed"]) % 400, 400) & zone.contains((r["position"] - 1) % 400, 400)
    assert (r["speed"][inside] <= 2).all() and inside.sum() > 100
    assert (r["speed"][~zone.contains((r["position"] - 1) % 400, 400)] == 5).any()
    # the zone is a bottleneck: denser just before it than after it
    tiles = Simulation(p, road=Road(zone=zone))
    d = tiles.attach_detectors(DetectorSpec(tiles=(40, 2000)))
    tiles.advance(4000, series=False)
    k = d.tiles()["density"][-1]
    assert k[2] > k[4] * 1.5 > 0  # cells 80..119 (entering) vs 160..199 (after)


def test_parsing_and_refusals():
    assert parse_light("150") == TrafficLight(150, 30, 60, 0)
    assert parse_light("150:20:40:5") == TrafficLight(150, 20, 40, 5)
    assert parse_zone("10:20:2") == SlowZone(10, 20, 2)
    for bad in ("x", "1:2", "1:2:3:4:5", "-1"):
        with pytest.raises(ParameterError) as e:
            parse_light(bad)
        assert e.value.name == "light"
    with pytest.raises(ParameterError) as e:
        parse_zone("1:2")
    assert e.value.name == "slow_zone"
    stca = models.get("stca").create(100, density=0.1)
    for road, name, words in (
        (Road(light=TrafficLight(100)), "light", "[0, 100)"),
        (Road(light=TrafficLight(5, 0, 0)), "light", "cycle"),
        (Road(zone=SlowZone(5, 5, 2)), "slow_zone", "empty"),
        (Road(zone=SlowZone(5, 10, 5)), "slow_zone", "[1, 4]"),
        (Road(zone=SlowZone(5, 100, 2)), "slow_zone", "[0, 100)"),
    ):
        with pytest.raises(ParameterError) as e:
            Simulation(stca, road=road)
        assert e.value.name == name and words in str(e.value)
    with pytest.raises(ParameterError) as e:
        Simulation(models.get("kkw").create(None, density=0.01), road=Road(light=TrafficLight(3)))
    assert e.value.name == "light" and "kkw takes no bottleneck" in str(e.value)
    with pytest.raises(ParameterError) as e:
        Simulation(models.get("tasep").create(100, density=0.1), road=Road(light=TrafficLight(3)))
    assert "parallel update" in str(e.value)
    with pytest.raises(ParameterError) as e:
        Simulation(models.get("ca184").create(100, density=0.1), road=Road(zone=SlowZone(1, 5, 1)))
    assert "vmax >= 2" in str(e.value)
    vdr = models.get("vdr-tca").create(100, density=0.1)
    sim = Simulation(vdr, road=Road(light=TrafficLight(3)))
    with pytest.raises(ParameterError) as e:
        from engine.models import NoiseRamp

        sim.set_noise(ramp=NoiseRamp(0.0, 1.0, duration=10))
    assert e.value.name == "ramp"


def test_a_sweep_behind_a_light_with_local_points_beside_the_global_ones():
    from engine.files.codecs import sweep_spec_from_dict, sweep_spec_to_dict
    from engine.files.tables import local_points_table
    from engine.measure.measurement import Measurement
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import Curve, SweepSpec

    base = models.get("stca").create(200, vehicles=0, p=0.2, seed=3)
    spec = SweepSpec(
        base, (10, 40, 80), Measurement(transient=200, steps=400), replicas=2,
        road=Road(light=TrafficLight(100, 30, 50)), local_tiles=(40, 100),
    )  # fmt: skip
    assert sweep_spec_from_dict(sweep_spec_to_dict(spec)) == spec
    one, two = run_sweep(spec, threads=1), run_sweep(spec, threads=2)
    assert one.local.keys() == two.local.keys() and len(one.local) == 6
    for key, (k, q) in one.local.items():
        assert np.array_equal(k, two.local[key][0]) and np.array_equal(q, two.local[key][1])
        c, j, r = key
        assert k.shape == (4, 5)  # 400 steps / 100, 200 cells / 40
        # the tiles tile the ring and the window: their means are the run's global k and q
        assert k.mean() == pytest.approx(spec.vehicles[j] / 200, rel=1e-12)
        assert q.mean() == pytest.approx(one.scalars["flow"][c, j, r], rel=1e-9)
    table = local_points_table(one)
    assert len(table["local_flow"]) == 6 * 20
    # the light lowers the flow: compare with the same sweep on an open ring
    free = run_sweep(SweepSpec(base, (40,), Measurement(transient=200, steps=400)), threads=1)
    assert one.mean("flow")[0, 1] < free.mean("flow")[0, 0] - 0.05
    with pytest.raises(ParameterError) as e:
        SweepSpec(base, (10,), road=Road(light=TrafficLight(100)), curves=(Curve("stca"), Curve("bjh", (("model", "bjh"),))))
    assert e.value.name == "light" and "bjh" in str(e.value)


@pytest.mark.parametrize("mid", ["vdr-tca", "stca"])
def test_a_state_set_at_its_time_continues_the_run_exactly(mid):
    # what a video of the live run records: a new Simulation put in the live state at its time
    p = models.get(mid).create(200, density=0.2, seed=6, **_own(mid))
    road = Road(light=TrafficLight(80, red=25, green=40, offset=3))
    live = Simulation(p, road=road)
    live.advance(333, series=False)
    copy = Simulation(p, road=road)
    copy.set_state(live.positions, live.speeds, time=live.time)
    assert copy.time == 333
    a, b = live.advance(200), copy.advance(200)
    assert np.array_equal(a, b) and np.array_equal(live.positions, copy.positions)
