"""Bottlenecks in the app (pytest-qt, offscreen): the light-tx preset opens live on its road, the
Parameters dock shows and takes the traffic light and the slow zone (refusals under their fields),
the diagram marks them, a live preset keeps them, and a model without bottlenecks hides them."""

import numpy as np
import pytest

from engine import experiments, models
from engine.models.road import Road, SlowZone, TrafficLight


@pytest.fixture
def window(open_window):
    return open_window(models.get("stca").create(300, density=0.15, p=0.2, seed=2))


def _reset_with(qtbot, win, **texts):
    dock = win.params_dock
    for name, text in texts.items():
        dock.set_value(name, text)
    with qtbot.waitSignal(win.controller.reset_done, timeout=60_000):
        dock.request_reset()


def test_the_light_preset_opens_live_on_its_road(qtbot, window):
    ts = experiments.get("light-tx").timespace[0]
    with qtbot.waitSignal(window.controller.reset_done, timeout=60_000):
        window.load_timespace_preset(ts)
    assert window.controller.buffer.road == ts.road
    assert window.params_dock.value("light") == "150:60:90:0"
    assert window.params_dock.value("slow_zone") == ""
    assert "light at 150 (red 60, green 90)" in window.status_model.toolTip()
    window.controller.step(200)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= ts.transient + 200, timeout=30_000)
    window.frames.refresh()
    canvas = window.canvas
    assert canvas._stop_line.isVisible() and canvas._stop_line.value() == 150
    x, y = canvas._red.getData()
    assert x.size >= 2 and (x == 150).all()
    light = ts.road.light
    runs = list(zip(y[0::2].astype(int), y[1::2].astype(int), strict=True))
    for start, end in runs:  # the red runs drawn are red steps (the last may go on past the view)
        assert light.is_red(start) and light.is_red(end - 1) and not light.is_red(start - 1)
    for _, end in runs[:-1]:
        assert not light.is_red(end)
    # the live model stops at the line: on red the cell before it holds a standing vehicle
    rows, first = window.controller.buffer.rows()
    late_red = [j for j in range(len(rows)) if light.is_red(first + j) and light.is_red(first + j - 20)]
    assert late_red and all(rows[j, 149] == 1 for j in late_red)


def test_the_dock_takes_a_slow_zone_and_refuses_bad_bottlenecks(qtbot, window):
    _reset_with(qtbot, window, slow_zone="100:160:2")
    assert window.controller.buffer.road == Road(zone=SlowZone(100, 160, 2))
    window.frames.refresh()
    assert window.canvas._zone_bands[0].isVisible() and window.canvas._zone_bands[0].getRegion() == (100, 160)
    dock = window.params_dock
    time_before = window.controller.buffer.reset_time
    for name, text, words in (
        ("light", "300", "[0, 300)"),
        ("light", "x", "CELL[:RED:GREEN[:OFFSET]]"),
        ("slow_zone", "5:5:2", "empty"),
        ("slow_zone", "5:9:5", "[1, 4]"),
    ):
        dock.set_value("light", "")
        dock.set_value("slow_zone", "")
        dock.set_value(name, text)
        dock.request_reset()
        assert not dock.errors[name].isHidden() and words in dock.errors[name].text(), (name, text)
    qtbot.wait(200)
    assert window.controller.buffer.road == Road(zone=SlowZone(100, 160, 2))  # no reset happened
    assert window.controller.buffer.reset_time == time_before


def test_a_model_without_bottlenecks_shows_no_road_fields(qtbot, window):
    dock = window.params_dock
    assert "light" in dock.inputs.fields and dock.inputs.fields["light"].isVisibleTo(dock)
    dock.set_value("model", "kkw")
    dock._edited("model")
    assert "light" not in dock.inputs.fields or not dock.inputs.fields["light"].isVisibleTo(dock)


def test_a_live_preset_keeps_the_road(qtbot, window, tmp_path):
    _reset_with(qtbot, window, light="120:20:30:5")
    path = tmp_path / "light.json"
    assert window.opening.save_preset(path, "live")
    _reset_with(qtbot, window, light="")
    assert window.controller.buffer.road.empty
    with qtbot.waitSignal(window.controller.reset_done, timeout=60_000):
        assert window.opening.load_preset(path)
    assert window.controller.buffer.road == Road(light=TrafficLight(120, 20, 30, 5))
    assert window.params_dock.value("light") == "120:20:30:5"
    assert np.array_equal(window.controller.buffer.positions.shape, (45,))


def test_the_ring_marks_the_light_and_the_zone(qtbot, window):
    _reset_with(qtbot, window, light="150:60:90:0", slow_zone="200:250:2")
    ring = window.ring_dock.view
    window.ring_dock.raise_()
    window.controller.step(10)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= 10, timeout=30_000)
    qtbot.waitUntil(lambda: ring.light_mark.isVisible() and ring.zone_arc.isVisible(), timeout=10_000)
    pen = ring.light_mark.opts["pen"]
    light = window.controller.buffer.road.light
    now_red = light.is_red(window.controller.buffer.time + 1)
    assert pen.color().red() == (220 if now_red else 0) and pen.color().green() == (0 if now_red else 160)
    xs, ys = ring.zone_arc.getData()
    r = ring.raster
    cells = {r.cell_at(x, y, slack=10) for x, y in zip(xs, ys, strict=True)}
    assert min(cells) >= 199 and max(cells) <= 250  # the arc runs along the zone's cells
