"""The live run's detectors in the window (pytest-qt, offscreen): the dock's spec measured while
running exactly as a Simulation with the same seed measures it, refusals under their fields,
Ctrl+click on the diagram, Reset keeps the detectors that fit, the tile maps and the local points,
the export (the files of ``vdr-tca run --detector``)."""

import json

import numpy as np
import pytest
from PySide6 import QtCore

from engine.files import atomic
from engine.measure.detectors import DetectorSpec
from engine.models import ModelParameters
from engine.simulation import Simulation
from vdrgui.workers.detectors import DetectorReadings
from vdrgui.workers.live import LiveConfig, fit_detectors

PARAMS = ModelParameters.create(300, density=0.2, p0=0.5, p=0.3, seed=5)


@pytest.fixture
def window(open_window):
    return open_window(PARAMS)


def _apply(qtbot, win, **texts):
    """Type ``texts`` into the dock's fields and press Apply; wait for the worker's answer."""
    dock = win.detector_dock
    for name, text in texts.items():
        dock.inputs.set(name, text)
    with qtbot.waitSignal(win.detectors.spec_changed, timeout=20_000):
        assert dock.request_apply()


def _reference(origin: int, time: int, spec: DetectorSpec):
    """What a Simulation of the same seed measures with ``spec`` attached at ``origin``."""
    sim = Simulation(PARAMS)
    if origin:
        sim.advance(origin, series=False)
    det = sim.attach_detectors(spec)
    sim.advance(time - origin, series=False)
    return det


def test_readings_while_running_are_the_engines(qtbot, window):
    c, local = window.controller, window.controller.local
    c.step(37)  # the detectors start from where the model is
    qtbot.waitUntil(lambda: c.buffer.time == 37, timeout=20_000)
    _apply(qtbot, window, detectors="3,50,120", detector_window="25", tiles="50x30", vehicle_records="record")
    spec = window.detectors.spec
    assert spec == DetectorSpec((3, 50, 120), 25, (50, 30), True, "exact")
    assert local.state()[2] == 37  # origin
    c.run()
    qtbot.waitUntil(lambda: local.windows_kept()[0] >= 12, timeout=30_000)
    with qtbot.waitSignal(c.stepped, timeout=20_000):
        c.pause()
    _, _, origin, time = local.state()
    ref = _reference(origin, time, spec)
    got, want = local.points(partial=True), ref.points()
    for name in ("count", "window_start", "window_steps", "flow", "space_mean_speed", "occupancy", "density"):
        assert np.array_equal(got[name], want[name], equal_nan=True), name
    tiles, want_tiles = local.tiles(), ref.tiles()
    assert np.array_equal(tiles["distance"], want_tiles["distance"])
    assert np.array_equal(local.records()["time"], ref.records()["time"])
    # The table shows the latest complete window of each detector.
    latest = local.latest()
    dock = window.detector_dock
    shown = lambda col: [dock.table.item(r, col).text() for r in range(3)]  # noqa: E731
    qtbot.waitUntil(lambda: shown(1) == [str(n) for n in latest["count"]], timeout=5000)
    assert shown(0) == ["3", "50", "120"]
    assert shown(2) == [f"{q:.3f}" for q in latest["flow"]]
    assert latest["window_steps"].tolist() == [25, 25, 25]
    assert window.canvas.detectors == [3, 50, 120]  # marked on the diagram


@pytest.mark.parametrize(
    "name, text, error",
    [
        ("detectors", "5,5", "detectors"),
        ("detectors", "x", "detectors"),
        ("detectors", "300", "detectors"),
        ("tiles", "0x5", "tiles"),
        ("tiles", "fifty", "tiles"),
        ("detector_window", "0", "detector_window"),
    ],
)
def test_bad_input_is_refused_under_its_field_and_nothing_changes(qtbot, window, name, text, error):
    _apply(qtbot, window, detectors="10,20")
    dock = window.detector_dock
    dock.inputs.set(name, text)
    sent = []
    window.controller.detectors_changed.connect(lambda spec, _note: sent.append(spec))
    assert not dock.request_apply()
    assert not dock.errors[error].isHidden() and dock.errors[error].text()
    others = [n for n, e in dock.errors.items() if n != error and not e.isHidden()]
    assert others == []
    qtbot.wait(100)
    assert sent == [] and window.detectors.spec.positions == (10, 20)
    dock.inputs.set(name, {"detectors": "10,20", "tiles": "", "detector_window": "60"}[name])
    assert dock.validate() is not None and dock.errors[error].isHidden()  # a good value clears it


def _ctrl_click(qtbot, win, x: float, y_step: float):
    canvas = win.canvas
    vb = canvas.plot.getViewBox()
    scene = vb.mapViewToScene(QtCore.QPointF(x, y_step))
    pos = canvas.mapFromScene(scene)
    qtbot.mouseClick(canvas.viewport(), QtCore.Qt.MouseButton.LeftButton, QtCore.Qt.KeyboardModifier.ControlModifier, pos)


def test_ctrl_click_places_a_detector_at_the_boundary_and_the_tcaplus_button(qtbot, window):
    c = window.controller
    c.step(30)
    qtbot.waitUntil(lambda: c.buffer.time == 30 and window.canvas.has_rows, timeout=20_000)
    qtbot.waitUntil(lambda: window.frames.drawn > 0 and window.canvas.plot.getViewBox().viewRange()[0][1] > 200)
    with qtbot.waitSignal(window.detectors.detectors_changed, timeout=20_000) as placed:
        _ctrl_click(qtbot, window, 120.4, 10)  # nearest boundary: 120
    assert placed.args[0] == [120]
    with qtbot.waitSignal(window.detectors.detectors_changed, timeout=20_000) as placed:
        _ctrl_click(qtbot, window, 44.6, 20)
    assert placed.args[0] == [120, 45]
    assert window.canvas.detectors == [120, 45]
    assert window.frames.selected == 0  # a Ctrl+click selects no vehicle
    # Moving one in the table, removing one.
    dock = window.detector_dock
    with qtbot.waitSignal(window.detectors.detectors_changed, timeout=20_000) as moved:
        dock.table.item(1, 0).setText("46")
    assert moved.args[0] == [120, 46]
    dock.table.item(0, 0).setText("46")  # onto the other: refused under the table, nothing sent
    assert not dock.table_error.isHidden() and "already" in dock.table_error.text()
    assert dock.table.item(0, 0).text() == "120"
    dock.table.selectRow(0)
    with qtbot.waitSignal(window.detectors.detectors_changed, timeout=20_000) as removed:
        dock.remove_selected()
    assert removed.args[0] == [46]
    with qtbot.waitSignal(window.detectors.detectors_changed, timeout=20_000) as tcaplus:
        dock.tcaplus_button.click()
    assert tcaplus.args[0] == [d * 300 // 14 + 300 // 28 for d in range(14)]


def test_reset_keeps_the_detectors_that_fit(qtbot, window):
    _apply(qtbot, window, detectors="10,150,250", tiles="100x20")
    with qtbot.waitSignal(window.detectors.spec_changed, timeout=20_000) as kept:
        window.start_live(LiveConfig(PARAMS.with_changes(seed=9), 0))
    assert kept.args[0].positions == (10, 150, 250) and kept.args[0].tiles == (100, 20)
    smaller = ModelParameters.create(200, density=0.2, seed=1)
    with qtbot.waitSignal(window.detectors.spec_changed, timeout=20_000) as fitted:
        window.start_live(LiveConfig(smaller, 0))
    assert fitted.args[0].positions == (10, 150)
    qtbot.waitUntil(lambda: "250 removed" in window.statusBar().full_message(), timeout=5000)
    assert window.detector_dock.inputs.value("detectors") == "10,150"
    assert window.canvas.detectors == [10, 150]
    assert window.controller.local.state()[1].cells == 200


def test_fitting_a_spec_to_a_ring():
    spec = DetectorSpec((5, 99, 100), 30, (120, 10), True)
    fitted, note = fit_detectors(spec, 100)
    assert fitted == DetectorSpec((5, 99), 30, None, True) and "100 removed" in note and "tiles" in note
    assert fit_detectors(DetectorSpec((150,)), 100)[0] is None
    assert fit_detectors(spec, 300) == (spec, "")


def test_the_readings_buffer_keeps_the_last_windows():
    # Fed chunk by chunk with more windows than it keeps, it holds the latest ones exactly.
    spec = DetectorSpec((7, 70), window=10, tiles=(30, 10))
    sim, twin = Simulation(PARAMS), Simulation(PARAMS)
    det, whole = sim.attach_detectors(spec), twin.attach_detectors(spec)
    local = DetectorReadings()
    local.WINDOWS = local.TILE_ROWS = 5
    local.restart(spec, PARAMS, 0)
    for n in (13, 27, 4, 33, 1, 15):  # 93 steps: 9 complete windows, 3 steps of the 10th
        sim.advance(n, series=False)
        local.publish(det.points(), det.tiles(), None, det.time)
        det.forget_complete()
    twin.advance(93, series=False)
    assert local.windows_kept() == (9, 5)
    got, want = local.points(partial=True), whole.points()
    assert np.array_equal(got["count"], want["count"][-12:])
    assert np.array_equal(got["window_start"], want["window_start"][-12:])
    assert np.array_equal(local.tiles()["flow"], whole.tiles()["flow"][-6:])


def test_tile_maps_and_local_points_show_data(qtbot, window):
    c = window.controller
    _apply(qtbot, window, detectors="evenly:6", detector_window="20", tiles="30x20")
    window.tabs.setCurrentWidget(window.local_view)
    view = window.local_view
    assert not view.empty.isHidden()  # nothing measured yet: says what to do... or the maps
    c.step(400)
    qtbot.waitUntil(lambda: c.buffer.time == 400, timeout=20_000)
    qtbot.waitUntil(lambda: view.maps is not None and view.images[0].image is not None and view.images[0].image.shape[0] >= 20, timeout=5000)
    assert view.empty.isHidden()
    image = view.images[0].image
    tiles = c.local.tiles()
    assert np.array_equal(image, tiles["density"])  # k(t, x) is the engine's
    assert image.shape == (20, 10)
    kq = view._points_items[0]
    points = c.local.points()
    k, q = kq.getData()
    ok = np.isfinite(points["density"])
    assert np.array_equal(k, points["density"][ok]) and np.array_equal(q, points["flow"][ok]) and k.size
    assert kq._c.min() == 0 and kq._c.max() == 7  # coloured from the oldest window to the newest
    assert f"{k.size:,} points" in view.note.text()
    view.grab()  # painted without error
    view.source.setCurrentIndex(2)  # from the tiles (the complete rows)
    full = tiles["window_steps"][:, 0] == 20
    assert len(kq.getData()[0]) == np.isfinite(tiles["speed"][full]).sum()
    window.acts["actionRealUnits"].setChecked(True)
    assert "veh/km" in view.maps[0].titleLabel.text
    assert "veh/km" in window.detector_dock.table.horizontalHeaderItem(6).toolTip()
    assert "veh/h" in window.detector_dock.table.horizontalHeaderItem(2).toolTip()
    assert "veh/km" in window.detector_dock.units.text()


def test_export_writes_the_files_of_the_command_line(qtbot, window, tmp_path):
    assert not window.files.export_local(tmp_path / "none.csv")  # no detectors: nothing written
    assert list(tmp_path.iterdir()) == []
    _apply(qtbot, window, detectors="3,77", detector_window="20", tiles="60x20", vehicle_records="record")
    c = window.controller
    c.step(90)
    qtbot.waitUntil(lambda: c.buffer.time == 90 and c.local.state()[3] == 90, timeout=20_000)
    path = tmp_path / "run.csv"
    assert window.files.export_local(path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["run.csv", "run.detectors.csv", "run.json", "run.tiles.csv", "run.vehicles.csv"]
    assert atomic.check_pair(path).ok
    doc = json.loads((tmp_path / "run.json").read_text())
    assert doc["detectors"]["positions"] == [3, 77] and doc["kind"] == "live-local"
    assert set(doc["local_files"]) == {"detectors", "tiles", "vehicles"}
    ref = _reference(0, 90, DetectorSpec((3, 77), 20, (60, 20), True))
    table = np.genfromtxt(tmp_path / "run.detectors.csv", delimiter=",", names=True)
    assert table["count"].tolist() == ref.points()["count"].tolist()  # 5 windows, the last partial
    assert table["flow_vph"][0] == pytest.approx(ref.points()["flow"][0] * 3600)
    tiles = np.genfromtxt(tmp_path / "run.tiles.csv", delimiter=",", names=True)
    assert tiles["flow"].tolist() == pytest.approx(ref.tiles()["flow"].ravel().tolist())
    records = np.genfromtxt(tmp_path / "run.vehicles.csv", delimiter=",", names=True)
    assert records["vehicle"].tolist() == ref.records()["vehicle"].tolist()


def test_a_step_back_restarts_the_readings_there(qtbot, window):
    c = window.controller
    _apply(qtbot, window, detectors="3,77", detector_window="10")
    c.step(50)
    qtbot.waitUntil(lambda: c.local.windows_kept()[0] == 5, timeout=20_000)
    c.step_back(20)
    qtbot.waitUntil(lambda: c.buffer.time == 30, timeout=20_000)
    assert c.local.state()[2] == 30 and c.local.windows_kept() == (0, 0)  # nothing measured is undone twice
    c.step(25)
    qtbot.waitUntil(lambda: c.local.state()[3] == 55, timeout=20_000)
    ref = _reference(30, 55, DetectorSpec((3, 77), 10))
    assert c.local.points(partial=True)["count"].tolist() == ref.points()["count"].tolist()


def test_the_points_lie_over_the_sweeps_fundamental_diagram(qtbot, window):
    from engine.measure.measurement import Measurement
    from engine.sweep.spec import SweepSpec

    spec = SweepSpec(PARAMS.with_changes(vehicles=0), (30, 60, 90), Measurement(50, 200, distributions=False))
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        window.runs.start(spec, "fundamental", "small")
    _apply(qtbot, window, detectors="evenly:4", detector_window="10")
    window.controller.step(60)
    window.tabs.setCurrentWidget(window.local_view)
    view = window.local_view
    qtbot.waitUntil(
        lambda: view.maps is not None and view._sweep_items[0].getData()[0] is not None and len(view._sweep_items[0].getData()[0]) == 3,
        timeout=10_000,
    )
    k, q = view._sweep_items[0].getData()
    r = window.sweep_controller.result
    assert np.allclose(k, r.densities) and np.allclose(q, r.mean("flow")[0])
    assert "grey" in view.note.text()
