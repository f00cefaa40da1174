"""Open roads in the app (pytest-qt, offscreen; issue 24): the Parameters dock's Road choice with
alpha, beta, the entry speed and the on-ramp (its rows only for an open road, refusals under their
fields, Reset applies the road), a live run on an open road with vehicles entering and leaving
(the readouts, the time-space rows, the inspector's record), the straight road in the ring dock,
the Detectors dock's refusal, and a live preset of an open road (and a ring's) round trip."""

import json

import numpy as np
import pytest

from engine import models
from engine.files.presets import read_preset_file
from engine.models.road import OnRamp, OpenEnds, Road
from engine.render.ring import StraightRaster
from vdrgui.workers.buffer import SERIES_NAMES


@pytest.fixture
def window(open_window):
    return open_window(models.get("stca").create(200, vehicles=0, p=0.2, seed=3))


def _reset_with(qtbot, win, **texts):
    dock = win.params_dock
    for name, text in texts.items():
        dock.set_value(name, text)
    dock._road_shown()
    with qtbot.waitSignal(win.controller.reset_done, timeout=60_000):
        dock.request_reset()


def _open(qtbot, win, **texts):
    _reset_with(qtbot, win, road="open", **{"vehicles": "0", **texts})


def test_the_open_road_rows_show_for_an_open_road_only(qtbot, window):
    dock = window.params_dock
    opened = ("alpha", "beta", "entry_speed", "on_ramp")
    assert dock.value("road") == "ring"
    assert not any(dock.fields[n].isVisibleTo(dock) for n in opened)
    assert not dock.open_note.isVisibleTo(dock)
    dock.set_value("road", "open")
    dock._edited("road")
    assert all(dock.fields[n].isVisibleTo(dock) for n in opened)
    assert dock.open_note.isVisibleTo(dock) and "start" in dock.open_note.text()
    assert "0: an empty road" in dock.fields["vehicles"].toolTip()
    assert "Changes apply on Reset" in dock.pending.text()  # a road differs from the ring running
    dock.set_value("road", "ring")
    dock._edited("road")
    assert not dock.fields["alpha"].isVisibleTo(dock)
    assert "0: an empty road" not in dock.fields["vehicles"].toolTip()


def test_reset_applies_the_open_road_and_the_status_bar_says_so(qtbot, window):
    _open(qtbot, window, alpha="0.3", beta="0.8", entry_speed="gap", on_ramp="100:120:0.1")
    road = window.controller.buffer.road
    assert road == Road(ends=OpenEnds(0.3, 0.8, "gap"), on_ramp=OnRamp(100, 120, 0.1))
    assert road.label() in window.status_model.toolTip()
    assert window.params_dock.pending.text() == ""  # the dock shows what runs
    # the dock shows the road it runs (a reset shows its parameters again)
    window.params_dock.show_params(window.controller.params, 0, road)
    assert [window.params_dock.value(n) for n in ("road", "alpha", "beta", "entry_speed", "on_ramp")] == [
        "open", "0.3", "0.8", "gap", "100:120:0.1"
    ]  # fmt: skip
    _reset_with(qtbot, window, road="ring", on_ramp="", vehicles="40")
    assert window.controller.buffer.road.empty


def test_bad_rates_and_on_ramps_are_refused_under_their_fields(qtbot, window):
    _open(qtbot, window)
    dock = window.params_dock
    before = window.controller.buffer.reset_time, window.controller.buffer.road
    for texts, name, words in (
        ({"alpha": "1.5"}, "alpha", "[0, 1]"),
        ({"beta": "-0.1"}, "beta", "[0, 1]"),
        ({"on_ramp": "150:260:0.1"}, "on_ramp", "START < END <= 200"),
        ({"on_ramp": "1:2:x"}, "on_ramp", "START:END:RATE"),
        ({"on_ramp": "10:20:2"}, "on_ramp", "rate"),
        ({"road": "ring", "on_ramp": "10:20:0.1"}, "on_ramp", "needs an open road"),
    ):
        for field, good in (("road", "open"), ("alpha", "0.5"), ("beta", "0.5"), ("on_ramp", "")):
            dock.set_value(field, good)
        for field, text in texts.items():
            dock.set_value(field, text)
        dock.request_reset()
        assert not dock.errors[name].isHidden() and words in dock.errors[name].text(), (texts, dock.errors[name].text())
        assert dock.fields[name].isVisibleTo(dock), texts  # on a ring too: the refusal is seen
    qtbot.wait(200)
    assert (window.controller.buffer.reset_time, window.controller.buffer.road) == before  # no reset happened


def test_an_open_road_runs_live_with_vehicles_entering_and_leaving(qtbot, window):
    _open(qtbot, window, alpha="0.6", beta="0.7")
    buf = window.controller.buffer
    assert buf.positions.size == 0  # the start: an empty road
    window.controller.step(400)
    qtbot.waitUntil(lambda: buf.time >= 400, timeout=30_000)
    entered, exited = buf.crossed
    assert entered > 50 and exited > 20 and entered - exited == buf.positions.size
    s = buf.series()
    col = {n: SERIES_NAMES.index(n) for n in ("vehicles", "entered", "exited")}
    assert s[-1, col["vehicles"]] == buf.positions.size
    assert s[:, col["entered"]].sum() == entered and s[:, col["exited"]].sum() == exited  # every step kept
    # the time-space rows: the first cells fill from the entry, the vehicles on the road are those shown
    rows, first = buf.rows()
    assert rows[0].sum() == 0 and (rows[-1] > 0).sum() == buf.positions.size
    window.frames.refresh()
    r = window.readout_dock.labels
    readouts = window.readout_dock
    assert readouts.names["vehicles"].isVisibleTo(readouts)
    assert not readouts.names["m1"].isVisibleTo(readouts)  # (in their place: the dock keeps its height)
    assert r["vehicles_now"].text() == str(buf.positions.size)
    assert r["entered_real"].text() == f"Σ {entered}" and r["exited_real"].text() == f"Σ {exited}"
    assert float(r["k_now"].text()) == pytest.approx(buf.positions.size / 200, abs=1e-4)
    # a step back restores the counts
    window.controller.step_back(10)
    qtbot.waitUntil(lambda: buf.time == 390, timeout=30_000)
    assert buf.crossed[0] - buf.crossed[1] == buf.positions.size and buf.crossed[0] <= entered


def test_the_inspector_reads_a_step_with_a_vehicle_leaving_and_one_entering(qtbot, window):
    _open(qtbot, window, alpha="1", beta="1")
    buf, insp = window.controller.buffer, window.inspector_dock
    window.inspector_dock.raise_()
    window.controller.step(300)
    qtbot.waitUntil(lambda: buf.time >= 300, timeout=30_000)
    for _ in range(200):  # a step in which one vehicle entered and one left
        t = buf.time
        window.controller.step(1)
        qtbot.waitUntil(lambda t=t: buf.time == t + 1 and buf.record is not None and buf.record.step == t + 1, timeout=30_000)
        rec = buf.record
        left = np.flatnonzero(rec.position_after + 1 >= 200)
        if rec.entered and left.size:
            break
    else:
        pytest.fail("no step with a vehicle entering and one leaving")
    window.frames.refresh()
    assert "entered" in insp.heading.text() and "left" in insp.heading.text()
    # the front vehicle's row: it left (no place now, shown alone)
    insp._row_clicked(insp.model.row_of_vehicle(int(left[0])))
    assert "(left)" in insp.values["position"].text()
    # the vehicle that entered: no record of the step, said so
    window.frames.select_vehicle(0)
    window.frames.refresh()
    assert insp.values["position"].text().startswith("entered")
    # a vehicle that stayed: its record, the same vehicle as now (matched by its cell)
    window.frames.select_vehicle(1)
    window.frames.refresh()
    i = insp._record_index(1)
    assert i is not None and insp.values["position"].text() == f"{rec.position_before[i]} → {rec.position_after[i]}"
    assert rec.position_after[i] == buf.positions[1]


def test_the_followed_vehicle_keeps_its_identity_as_vehicles_enter(qtbot, window):
    _open(qtbot, window, alpha="0.5", beta="1")
    buf, frames = window.controller.buffer, window.frames
    window.controller.step(50)
    qtbot.waitUntil(lambda: buf.time >= 50, timeout=30_000)
    frames.refresh()
    frames.select_vehicle(buf.positions.size - 1)  # the front vehicle
    x_front = int(buf.positions[-1])
    window.controller.step(1)
    qtbot.waitUntil(lambda: buf.time >= 51, timeout=30_000)
    frames.refresh()
    if frames.selected is not None:  # it is still on the road: the same vehicle, a little further
        assert 0 <= int(buf.positions[frames.selected]) - x_front <= 5
    window.controller.step(200)  # long gone
    qtbot.waitUntil(lambda: buf.time >= 251, timeout=30_000)
    frames.refresh()
    assert frames.selected is None


def test_the_ring_dock_draws_a_straight_road(qtbot, window):
    window.ring_dock.raise_()
    _open(qtbot, window, alpha="0.8", beta="0.5", on_ramp="120:140:0.1")
    window.controller.step(100)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= 100, timeout=30_000)
    view = window.ring_dock.view
    qtbot.waitUntil(lambda: isinstance(view.raster, StraightRaster) and view.drawn > 0, timeout=10_000)
    window.frames.redraw_soon()
    window.frames.refresh()
    assert window.ring_dock.windowTitle() == "Open road" and "enter at cell 0" in window.ring_dock.note.text()
    r = view.raster
    codes = view.image.image
    # each cell's colour code is the configuration's: read along the band's middle
    row = window.controller.buffer.snapshot(lambda t, f: (t, t)).current
    for cell in (0, 50, 120, 199):
        x, y = r.point(cell + 0.5)
        code = codes[int(y), int(x)]
        assert code == row[cell] or code == 254, cell  # (254: a separator at a vehicle's front edge)
    assert view.end.isVisible() and view.end_label.toPlainText() == "200"
    xs, ys = view.ramp_mark.getData()  # the on-ramp marked along its cells, beside the band
    assert view.ramp_mark.isVisible() and [round(r.position_at(x, r.cy)) for x in xs] == [120, 140] and ys[0] > r.bottom
    assert window.canvas._ramp_bands[0].isVisible() and window.canvas._ramp_bands[0].getRegion() == (120, 140)
    # back on a ring: the circle again
    _reset_with(qtbot, window, road="ring", on_ramp="", vehicles="40")
    window.controller.step(2)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= 2, timeout=30_000)
    window.frames.refresh()
    assert not isinstance(view.raster, StraightRaster) and window.ring_dock.windowTitle() == "Ring road"
    assert not view.ramp_mark.isVisible() and readouts_back_on_a_ring(window)


def readouts_back_on_a_ring(window) -> bool:
    readouts = window.readout_dock
    return readouts.names["m1"].isVisibleTo(readouts) and not readouts.names["vehicles"].isVisibleTo(readouts)


def test_what_an_open_road_does_not_measure_is_refused_in_the_detectors_dock(qtbot, window, tmp_path):
    """Point detectors and tiles measure on an open road; a detector at its entry (boundary 0)
    is refused by the engine (engine.simulation: ParameterError), and the dock says why under
    the field (the live run goes on, measuring nothing), not a crash."""
    _open(qtbot, window, alpha="0.7", beta="0.7")
    dock = window.detector_dock
    for field, text, words in (("detectors", "0,100", "entry"),):
        for name in ("detectors", "tiles"):
            dock.inputs.set(name, "")
        dock.inputs.set(field, text)
        with qtbot.waitSignal(window.detectors.refused, timeout=10_000):
            assert dock.request_apply()
        assert words in dock.errors[field].text() and not dock.errors[field].isHidden(), dock.errors[field].text()
        assert "Not measured" in dock.status.text()
        assert window.controller.local.spec is None
        t = window.controller.buffer.time
        window.controller.step(20)  # the run goes on, measuring nothing
        qtbot.waitUntil(lambda t=t: window.controller.buffer.time >= t + 20, timeout=30_000)
        assert "Not measured" in dock.status.text()
    # point detectors inside the road measure, and tiles
    dock.inputs.set("tiles", "20x10")
    dock.inputs.set("detectors", "50,150")
    with qtbot.waitSignal(window.detectors.spec_changed, timeout=10_000):
        assert dock.request_apply()
    spec = window.controller.local.spec
    assert spec is not None and spec.positions == (50, 150) and spec.tiles == (20, 10)
    assert dock.errors["detectors"].isHidden() and "Not measured" not in dock.status.text()
    # ... and their export has the open road's series beside them
    t = window.controller.buffer.time
    window.controller.step(150)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= t + 150, timeout=30_000)
    assert window.files.export_local(tmp_path / "local.csv")
    header = (tmp_path / "local.csv").read_text().splitlines()[0]
    assert header.endswith(",vehicles,entered,exited") and (tmp_path / "local.detectors.csv").exists()
    assert json.loads((tmp_path / "local.json").read_text())["road"]["boundary"] == "open"


def test_a_live_preset_of_an_open_road_round_trips(qtbot, window, tmp_path):
    _open(qtbot, window, alpha="0.25", beta="0.9", on_ramp="60:80:0.05")
    road = window.controller.buffer.road
    path = tmp_path / "open.json"
    assert window.opening.save_preset(path, "live")
    assert json.loads(path.read_text())["road"]["boundary"] == "open"
    assert read_preset_file(path)["road"] == road
    _reset_with(qtbot, window, road="ring", on_ramp="", vehicles="40")
    with qtbot.waitSignal(window.controller.reset_done, timeout=60_000):
        assert window.opening.load_preset(path)
    assert window.controller.buffer.road == road
    assert window.params_dock.value("road") == "open" and window.params_dock.value("on_ramp") == "60:80:0.05"
    assert window.params_dock.fields["alpha"].isVisibleTo(window.params_dock)


def test_a_0_9_live_preset_still_loads_as_a_ring(qtbot, window):
    from pathlib import Path

    old = Path(__file__).parents[1] / "fixtures" / "0.7.1" / "preset-live.json"
    with qtbot.waitSignal(window.controller.reset_done, timeout=60_000):
        assert window.opening.load_preset(old)
    assert window.controller.buffer.road.empty
    assert window.params_dock.value("road") == "ring"
    assert not window.params_dock.fields["alpha"].isVisibleTo(window.params_dock)


def test_the_series_export_of_an_open_road_has_its_columns(qtbot, window, tmp_path):
    _open(qtbot, window, alpha="0.6", beta="0.6")
    window.controller.step(50)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= 50, timeout=30_000)
    from vdrgui import export

    buf = window.controller.buffer
    path = tmp_path / "s.csv"
    export.write_series_csv(path, buf.series(), buf.params, 10, buf.road)
    lines = path.read_text().splitlines()
    assert lines[0].endswith(",vehicles,entered,exited") and len(lines) == 51
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["road"]["boundary"] == "open" and "vehicles" in side["columns"]
    assert int(lines[-1].split(",")[-3]) == buf.positions.size


def test_the_on_ramp_preset_opens_live_on_its_open_road(qtbot, window):
    from engine import experiments

    ts = experiments.get("onramp-tx").timespace[0]
    with qtbot.waitSignal(window.controller.reset_done, timeout=60_000):
        window.load_timespace_preset(ts)
    assert window.controller.buffer.road == ts.road
    dock = window.params_dock
    assert dock.value("road") == "open" and dock.value("on_ramp") == "200:220:0.3"
    assert dock.fields["on_ramp"].isVisibleTo(dock) and dock.pending.text() == ""
    assert "on-ramp 200-219 at rate 0.3" in window.status_model.toolTip()
    assert window.controller.buffer.positions.size > 0  # after its transient of 600 steps
    window.frames.refresh()  # the most upstream vehicle followed, the one at index 0 now
    assert window.frames.selected == 0
    n, exited = window.controller.buffer.counts()
    assert window.frames._from_front == exited + n - 1


def test_the_inspector_s_strip_stops_at_an_open_road_s_ends(qtbot):
    from vdrgui.docks.inspector import LatticeStrip

    strip = LatticeStrip()
    qtbot.addWidget(strip)
    strip.resize(18 * 20, 46)  # 20 cells shown
    strip.set_configuration(100, np.array([1, 98]), np.array([5, 5]), 5, selected_cell=98, open_road=True)
    assert strip._window() == (80, 20)  # cells 80 .. 99: none after the last
    strip.set_configuration(100, np.array([1, 98]), np.array([5, 5]), 5, selected_cell=1, open_road=True)
    assert strip._window() == (0, 20)
    strip.set_configuration(100, np.array([1, 98]), np.array([5, 5]), 5, selected_cell=98)  # a ring wraps
    assert strip._window() == (88, 20)
