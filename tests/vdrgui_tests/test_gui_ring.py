"""The ring road view and the video export (pytest-qt, offscreen): the ring follows the live run
while shown, a click selects the vehicle there, detectors are marked; File → Export video… runs
in the background with progress and Cancel and leaves no partial file."""

import os

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from engine.files.video import frame_steps
from engine.models import ModelParameters
from engine.render.ring import BACKGROUND_RGB, RingRaster
from engine.simulation import Simulation
from vdrgui.widgets.fields import shown

PARAMS = ModelParameters.create(120, vehicles=30, p0=0.5, p=0.3, seed=5)


@pytest.fixture
def window(open_window):
    return open_window(PARAMS)


def _wait_time(qtbot, win, t):
    qtbot.waitUntil(lambda: win.controller.buffer.time == t, timeout=20_000)


def _show_ring(qtbot, win):
    win.ring_dock.raise_()
    qtbot.waitUntil(lambda: shown(win.ring_dock.view) and win.ring_dock.view.raster is not None)
    ring = win.ring_dock.view
    qtbot.waitUntil(lambda: abs(ring._side() - ring.raster.width) <= 2, timeout=5000)  # sized
    return ring


def _redraw(qtbot, win):
    ring = win.ring_dock.view
    drawn = ring.drawn
    win.frames.redraw_soon()
    qtbot.waitUntil(lambda: ring.drawn > drawn, timeout=5000)


def test_the_ring_is_tabbed_with_the_inspector_and_drawn_only_while_shown(qtbot, window):
    ring = window.ring_dock.view
    assert window.tabifiedDockWidgets(window.inspector_dock) == [window.ring_dock]
    qtbot.waitUntil(lambda: shown(window.inspector_dock))
    assert not shown(ring)  # behind the inspector at first
    c = window.controller
    c.run()
    qtbot.waitUntil(lambda: c.buffer.time > 10, timeout=20_000)
    assert ring.drawn == 0
    _show_ring(qtbot, window)
    drawn, t = ring.drawn, c.buffer.time
    qtbot.waitUntil(lambda: ring.drawn > drawn + 5 and c.buffer.time > t + 5, timeout=20_000)
    with qtbot.waitSignal(c.stepped, timeout=20_000):
        c.pause()
    _redraw(qtbot, window)
    # What it shows is the engine's configuration now, through the engine's raster.
    t, x, v, _ = c.buffer.state()
    sim = Simulation(PARAMS)
    sim.advance(t)
    r = ring.raster
    expected = RingRaster(PARAMS.cells, r.width, r.height).render(sim.configuration(), sim.positions)
    assert np.array_equal(ring.image.image, expected)
    window.inspector_dock.raise_()  # hidden again: not drawn any more
    qtbot.waitUntil(lambda: not shown(ring))
    drawn = ring.drawn
    c.step(5)
    _wait_time(qtbot, window, t + 5)
    qtbot.wait(100)
    assert ring.drawn == drawn


def test_the_inspector_behind_the_ring_is_brought_up_to_date_when_shown(qtbot, window):
    c = window.controller
    _show_ring(qtbot, window)
    c.step(7)
    _wait_time(qtbot, window, 7)
    qtbot.wait(200)
    heading = window.inspector_dock.heading
    assert "7" not in heading.text()  # not drawn behind the ring's tab
    window.inspector_dock.raise_()  # paused: nothing else would redraw it
    qtbot.waitUntil(lambda: "7" in heading.text(), timeout=5000)


def test_a_click_on_the_ring_selects_the_vehicle_there(qtbot, window):
    c = window.controller
    c.step(30)
    _wait_time(qtbot, window, 30)
    ring = _show_ring(qtbot, window)
    _redraw(qtbot, window)
    t, x, v, _ = c.buffer.state()
    cells, boundaries = [], []
    ring.cell_clicked.connect(cells.append)
    ring.boundary_clicked.connect(boundaries.append)
    for index in (7, 2):
        where = ring.widget_point(int(x[index]) + 0.5).toPoint()
        qtbot.mouseClick(ring.viewport(), QtCore.Qt.MouseButton.LeftButton, pos=where)
        assert cells[-1] == int(x[index]) and not boundaries
        assert window.frames.selected == index
        _redraw(qtbot, window)
        assert ring.pointer.isVisible()
        (x0, x1), (y0, y1) = ring.pointer.getData()
        cell = ring.raster.cell_at(x0, y0, slack=10)  # the pointer stands beside that vehicle
        assert cell == int(x[index])
    # A click off the ring (its centre) does nothing.
    count = len(cells)
    centre = ring.to_widget(ring.raster.cx, ring.raster.cy)
    qtbot.mouseClick(ring.viewport(), QtCore.Qt.MouseButton.LeftButton, pos=centre.toPoint())
    assert len(cells) == count and window.frames.selected == 2
    # A Ctrl+click places a detector at the boundary there, marked on the ring and the diagram.
    where = ring.widget_point(int(x[5]) + 0.1).toPoint()
    qtbot.mouseClick(ring.viewport(), QtCore.Qt.MouseButton.LeftButton, QtCore.Qt.KeyboardModifier.ControlModifier, where)
    assert boundaries == [int(x[5])] and len(cells) == count and window.frames.selected == 2
    qtbot.waitUntil(lambda: window.detectors.spec is not None, timeout=10_000)
    assert window.detectors.spec.positions == (int(x[5]),)
    assert ring.detectors == [int(x[5])] and window.canvas.detectors == [int(x[5])]


def test_a_click_just_beside_a_vehicle_of_a_crowded_ring_finds_it(qtbot, open_window):
    params = ModelParameters.create(3000, vehicles=40, seed=2)  # cells narrower than a pixel
    win = open_window(params)
    ring = _show_ring(qtbot, win)
    _redraw(qtbot, win)
    x = win.controller.buffer.state()[1]
    assert ring.click_tolerance >= 1
    win.frames.select_near(int(x[5]) + ring.click_tolerance, ring.click_tolerance)
    assert win.frames.selected == 5
    win.frames.select_near(int(x[5]) + 1, 0)  # no tolerance: an empty cell selects nobody new
    assert win.frames.selected == 5


def test_set_detectors_draws_marks_across_the_ring(qtbot, window):
    ring = _show_ring(qtbot, window)
    _redraw(qtbot, window)
    r = ring.raster
    ring.set_detectors([30, 0, 90, 30])
    assert ring.detectors == [0, 30, 90]
    for drawn, b in zip(ring.detector_points(), (0, 30, 90), strict=True):
        assert np.allclose(drawn, r.boundary_segment(b))
    # On screen: dark where the mark passes beside the ring, the background elsewhere.
    outside = r.outer + 0.25 * (r.outer - r.inner)

    def colour(position):
        image = ring.viewport().grab().toImage()
        p = ring.widget_point(position, outside)
        ratio = image.devicePixelRatio()
        c = image.pixelColor(int(p.x() * ratio), int(p.y() * ratio))
        return c.red(), c.green(), c.blue()

    assert max(colour(30)) < 90
    assert colour(60) == BACKGROUND_RGB
    ring.set_detectors([])
    assert ring.detector_points() == [] and colour(30) == BACKGROUND_RGB


# -- the video export ------------------------------------------------------------------------------
@pytest.fixture
def out(tmp_path):
    """A folder of its own for the videos (tmp_path also holds the settings)."""
    folder = tmp_path / "out"
    folder.mkdir()
    return folder


def _wait_job(qtbot, win, job):
    assert win.files.video_job is job
    qtbot.waitUntil(lambda: win.files.video_job is None, timeout=120_000)  # its finished() came


def test_export_video_writes_the_run_from_its_state_now(qtbot, window, out):
    import imageio.v3 as iio

    c = window.controller
    c.step(20)
    _wait_time(qtbot, window, 20)
    path = out / "ring.gif"
    job = window.files.export_video(str(path), kind="ring", steps=24, every=2, fps=10)
    assert job is not None and window.files.video_progress.maximum() == len(frame_steps(24, 2)) == 13
    seen = []
    job.progress.connect(lambda _j, done, total: seen.append((done, total)))
    _wait_job(qtbot, window, job)
    assert seen and seen[-1] == (13, 13)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 13 and frames.shape[1] == frames.shape[2] == 480
    assert os.listdir(out) == ["ring.gif"]
    assert c.buffer.time == 20  # the live run is where it was
    assert "saved" in window.statusBar().full_message()


def test_a_gif_video_says_the_rate_it_plays_at(qtbot, window, out):
    from vdrgui.window.dialogs import VideoOptions

    dialog = VideoOptions(window, 0)
    dialog.fps.setValue(30)  # where the rate is chosen: a GIF's 100/n frames/s
    assert "GIF plays at 100/n frames/s" in dialog.fps_note.text() and "plays at 33.3" in dialog.fps_note.text()
    dialog.fps.setValue(25)
    assert dialog.fps_note.text() == "MP4 and GIF play at 25 frames/s."
    job = window.files.export_video(str(out / "r.gif"), kind="ring", steps=4, fps=30)
    _wait_job(qtbot, window, job)
    assert "33.3 frames/s" in window.statusBar().full_message()  # what the file holds


def test_export_video_from_the_file_menu(qtbot, window, out, monkeypatch):
    menu = window.findChild(QtWidgets.QMenu, "menuFile")
    assert window.acts["actionExportVideo"] in menu.actions()
    path = out / "tx"  # no suffix: the chosen filter's is added
    window.files.ask_video_options = lambda: {"kind": "timespace", "steps": 15, "every": 5, "fps": 12}
    monkeypatch.setattr(
        QtWidgets.QFileDialog, "getSaveFileName", lambda *a, **k: (str(path), "MP4 video (*.mp4)")
    )
    window.acts["actionExportVideo"].trigger()
    job = window.files.video_job
    assert job is not None
    _wait_job(qtbot, window, job)
    assert os.listdir(out) == ["tx.mp4"]


def test_cancel_stops_the_export_and_leaves_no_file(qtbot, window, out):
    path = out / "long.mp4"
    job = window.files.export_video(str(path), kind="ring", steps=200_000, fps=30)
    dialog = window.files.video_progress
    qtbot.waitUntil(lambda: dialog.value() >= 3, timeout=60_000)
    cancel = next(b for b in dialog.findChildren(QtWidgets.QPushButton) if b.text() == "Cancel")
    qtbot.mouseClick(cancel, QtCore.Qt.MouseButton.LeftButton)
    _wait_job(qtbot, window, job)
    assert os.listdir(out) == []
    assert "cancelled" in window.statusBar().full_message()


def test_a_failed_export_says_why_in_one_line(qtbot, window, out, monkeypatch):
    said = []
    monkeypatch.setattr(QtWidgets.QMessageBox, "warning", lambda _w, title, text: said.append((title, text)))
    job = window.files.export_video(str(out / "missing" / "out.mp4"), steps=5)
    _wait_job(qtbot, window, job)
    assert said and said[0][0] == "Video export failed"
    assert "folder does not exist" in said[0][1] and "\n" not in said[0][1]


def test_closing_the_window_cancels_a_video_being_written(qtbot, window, out, qthreads):
    path = out / "long.mp4"
    assert window.files.export_video(str(path), kind="ring", steps=200_000) is not None
    qtbot.waitUntil(lambda: window.files.video_progress.value() >= 2, timeout=60_000)
    window.close()
    assert qthreads.running() == []  # the video's thread too
    assert os.listdir(out) == []


def test_the_video_runs_on_the_live_road(qtbot, window, out):
    import imageio.v3 as iio

    from engine.files.video import timespace_shape
    from engine.models.road import Road, SlowZone
    from engine.render.palette import speed_colors
    from vdrgui.workers.live import LiveConfig

    with qtbot.waitSignal(window.controller.reset_done, timeout=20_000):
        window.start_live(LiveConfig(PARAMS, 0, road=Road(zone=SlowZone(40, 80, 1))), run=False)
    job = window.files.export_video(str(out / "zone.gif"), kind="timespace", steps=60, every=60)
    _wait_job(qtbot, window, job)
    frame = iio.imread(out / "zone.gif", index=None)[-1]
    shape = timespace_shape(PARAMS.cells, 60)
    top, sy, sx = shape["top"], shape["scale_y"], shape["scale_x"]  # under the caption's band
    shown = frame[top : top + 61 * sy : sy, : PARAMS.cells * sx : sx]
    fast = {tuple(int(c) for c in rgb) for rgb in speed_colors(PARAMS.vmax)[2:]}
    seen = {tuple(int(c) for c in rgb) for rgb in shown[2:, 46:80].reshape(-1, 3)}
    assert not seen & fast  # beyond its first cells the zone holds no vehicle faster than 1
    assert {tuple(int(c) for c in rgb) for rgb in shown[2:, 90:].reshape(-1, 3)} & fast  # outside it, some


def test_the_ring_video_marks_the_live_detectors(qtbot, window, out):
    import imageio.v3 as iio

    from engine.render.ring import MARK_RGB

    assert window.detectors.place(30)
    qtbot.waitUntil(lambda: window.detectors.spec is not None, timeout=10_000)
    job = window.files.export_video(str(out / "marks.gif"), kind="ring", steps=4)
    _wait_job(qtbot, window, job)
    frame = iio.imread(out / "marks.gif", index=None)[0]
    r = RingRaster(PARAMS.cells, 480)
    beside = r.outer + 0.2 * (r.outer - r.inner)
    x, y = r.point(30, beside)
    assert tuple(int(c) for c in frame[int(y), int(x)]) == MARK_RGB
    x, y = r.point(60, beside)
    assert tuple(int(c) for c in frame[int(y), int(x)]) == BACKGROUND_RGB
