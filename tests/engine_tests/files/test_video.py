"""engine.files.video: the frames of a run and the MP4 / GIF files (no Qt)."""

from __future__ import annotations

import gc
import os
import warnings

import numpy as np
import pytest

from engine.files import video
from engine.models import ModelParameters
from engine.render.ring import BACKGROUND, MARK, SEPARATOR, RingRaster, frame_palette
from engine.runs import Cancelled
from engine.simulation import Simulation
from tests.engine_tests.render.test_ring import pixel

PARAMS = ModelParameters.create(120, vehicles=24, p0=0.5, p=0.2, seed=3)


def read_back(path) -> np.ndarray:
    """uint8[frames, H, W, 3] of a video, read with imageio (its ffmpeg reader leaves pipes for
    the garbage collector: collected here, their warnings ignored)."""
    import imageio.v3 as iio

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        plugin = "FFMPEG" if str(path).endswith(".mp4") else "pillow"
        frames = iio.imread(path, plugin=plugin, index=None)
        gc.collect()
    return frames


def test_ring_frames_are_the_configurations_at_the_frame_steps():
    steps, every = 10, 3
    assert video.frame_steps(steps, every) == [0, 3, 6, 9, 10]
    frames = list(video.ring_frames(Simulation(PARAMS), steps, every=every, size=201))
    assert len(frames) == 5 and frames[0].shape == (202, 202)  # made even
    twin = Simulation(PARAMS)
    r = RingRaster(PARAMS.cells, 202)
    done = 0
    for frame, t in zip(frames, video.frame_steps(steps, every), strict=True):
        twin.advance(t - done, series=False) if t > done else None
        done = t
        fronts = twin.positions + PARAMS.length - 1
        ring = r.cellmap >= 0
        rendered = r.render(twin.configuration(), fronts)
        origin = frame == SEPARATOR  # the tick at cell 0 (and any vehicle's separator)
        assert (frame[ring & ~origin] == rendered[ring & ~origin]).all(), t
        assert origin[pixel(r, 0.0, r.inner + 1)] and origin[pixel(r, 0.0, r.outer - 1)]
        # The step in the middle: text in MARK, nothing else inside the ring.
        inside = np.hypot(*(np.mgrid[0:202, 0:202] + 0.5 - 101)) < r.inner - 1
        assert (frame[inside] == MARK).sum() > 20, t
        assert set(np.unique(frame[inside])) == {MARK, SEPARATOR, BACKGROUND}  # and "0"
    assert not (frames[0] == frames[1])[inside].all()  # "t = 0" and "t = 3" differ


def test_timespace_frames_grow_row_by_row_into_the_diagram():
    steps = 40
    sim = Simulation(PARAMS, history_rows=steps + 1)
    sim.advance(steps, series=False)
    diagram, first = sim.history()
    assert first == 0 and diagram.shape == (steps + 1, PARAMS.cells)
    shape = video.timespace_shape(PARAMS.cells, steps)
    sx, sy, top = shape["scale_x"], shape["scale_y"], shape["top"]
    frames = list(video.timespace_frames(Simulation(PARAMS), steps, every=10, caption="the caption"))
    assert len(frames) == 5
    assert frames[0].shape == (shape["height"], shape["width"])
    for frame, t in zip(frames, (0, 10, 20, 30, 40), strict=True):
        shown = frame[top : top + (steps + 1) * sy : sy, : PARAMS.cells * sx : sx]
        assert (shown[: t + 1] == diagram[: t + 1]).all(), t
        below = frame[top + (t + 1) * sy :]  # not yet drawn: the background, and the step written
        assert set(np.unique(below)) <= {BACKGROUND, MARK}, t
        assert (frame[:top] == frames[0][:top]).all()  # the band above: the same in every frame
    assert (frames[0][top:] == MARK).any()  # "t = 0" under the first row
    assert not (frames[-1][top:] == MARK).any()  # the whole diagram: no room left for it


def test_a_wide_diagram_is_coarse_and_a_long_one_keeps_every_nth_step():
    shape = video.timespace_shape(10_000, 5000, max_width=1000, max_height=1000)
    assert shape["factor"] == 10 and shape["every_row"] == 6
    assert shape["width"] % 2 == 0 and shape["height"] % 2 == 0
    params = ModelParameters.create(3000, vehicles=600, seed=1)
    frames = list(video.timespace_frames(Simulation(params), 30, every=30, max_width=1000))
    top = video.timespace_shape(3000, 30, max_width=1000)["top"]
    assert frames[-1].shape[1] == 1000 and (frames[-1][top : top + 31] != BACKGROUND).all()


# -- files ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_video_is_written_and_reads_back(tmp_path, suffix):
    path = tmp_path / f"ring{suffix}"
    seen = []
    rec = video.record_run(
        PARAMS, 12, path, kind="ring", size=96, progress=lambda d, t: seen.append((d, t))
    )
    assert rec.frames == 13 and (rec.width, rec.height) == (96, 96)
    assert seen[-1] == (13, 13) and len(seen) == 13
    frames = read_back(path)
    assert frames.shape == (13, 96, 96, 3)
    first = next(video.ring_frames(Simulation(PARAMS), 1, size=96, caption=video.caption(PARAMS)))
    expected = frame_palette(PARAMS.vmax)[first]
    error = np.abs(frames[0].astype(int) - expected).mean()
    assert error < (12 if suffix == ".mp4" else 1e-9)  # H.264 is lossy, GIF exact here
    assert os.listdir(tmp_path) == [path.name]  # no temporary part left


def test_odd_rgb_frames_are_padded_to_even_for_mp4(tmp_path):
    frames = [np.full((33, 51, 3), 40 * i, np.uint8) for i in range(4)]
    rec = video.write_video(tmp_path / "odd.mp4", frames, fps=10)
    assert (rec.width, rec.height, rec.frames) == (52, 34, 4)
    assert read_back(tmp_path / "odd.mp4").shape == (4, 34, 52, 3)


def test_timespace_video_of_the_whole_run(tmp_path):
    rec = video.record_run(PARAMS, 30, tmp_path / "tx.mp4", every=3)
    shape = video.timespace_shape(PARAMS.cells, 30)
    assert rec.frames == 11 and (rec.width, rec.height) == (shape["width"], shape["height"])
    assert read_back(tmp_path / "tx.mp4").shape == (11, shape["height"], shape["width"], 3)


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_cancel_leaves_no_file_and_an_old_one_untouched(tmp_path, suffix):
    path = tmp_path / f"out{suffix}"
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(Cancelled):
        video.record_run(PARAMS, 50, path, kind="ring", size=64, should_stop=stop)
    assert os.listdir(tmp_path) == []
    path.write_bytes(b"old video")
    calls.clear()
    with pytest.raises(Cancelled):
        video.record_run(PARAMS, 50, path, kind="ring", size=64, should_stop=stop)
    assert path.read_bytes() == b"old video" and os.listdir(tmp_path) == [path.name]


def test_bad_suffix_folder_or_kind_is_a_one_line_value_error(tmp_path):
    for name in ("out.avi", "out", "out.mp4.txt"):
        with pytest.raises(ValueError, match="use .mp4 or .gif") as info:
            video.record_run(PARAMS, 5, tmp_path / name)
        assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="folder does not exist") as info:
        video.record_run(PARAMS, 5, tmp_path / "missing" / "out.mp4")
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="kind"):
        video.record_run(PARAMS, 5, tmp_path / "out.mp4", kind="movie")
    with pytest.raises(ValueError, match="steps"):
        video.record_run(PARAMS, 0, tmp_path / "out.mp4")
    with pytest.raises(ValueError, match=r"a GIF of 100,001 frames of 480 x 480 would hold 21.5 GiB.*\.mp4") as info:
        video.record_run(PARAMS, 100_000, tmp_path / "out.gif", kind="ring")
    assert "\n" not in str(info.value)
    assert os.listdir(tmp_path) == []


def test_record_run_continues_a_simulation_from_its_state(tmp_path):
    sim = Simulation(PARAMS)
    sim.advance(100, series=False)
    rec = video.record_run(sim, 10, tmp_path / "on.gif", kind="ring", size=80, every=5)
    assert rec.frames == 3 and sim.time == 110


# -- what a frame says: the model, its parameters, the axes; the rate a GIF keeps ---------------
def test_the_caption_names_the_model_and_every_parameter():
    from engine import models

    p = ModelParameters.create(300, density=0.167, p0=0.5, p=0.01, seed=42)
    assert video.caption(p) == "VDR-TCA  K=300  k=0.167  vmax=5  p0=0.5  p=0.01  seed=42"
    for model in models.MODELS.values():
        params = model.create(100 * model.length, vehicles=10)
        text = video.caption(params)
        assert text.startswith(model.name + "  ") and f"seed={params.seed}" in text, text
        for name, value in getattr(params, "values", ()):
            assert f"{name}={video._short(value)}" in text, (model.id, text)


def _caption_pixels(frame, band) -> int:
    return int((frame[band] == MARK).sum())


@pytest.mark.parametrize("kind", ["ring", "timespace"])
def test_every_frame_of_a_recording_carries_the_caption_of_its_parameters(tmp_path, monkeypatch, kind):
    # record_run (what vdr-tca run --video and the app's Export video call) draws the text that
    # video.caption builds from the run's parameters, in every frame.
    seen = []
    real = video.caption
    monkeypatch.setattr(video, "caption", lambda params, road=None: seen.append(params) or real(params, road))
    frames = []
    monkeypatch.setattr(video, "write_video", lambda path, fr, fps, **kw: frames.extend(fr))
    video.record_run(PARAMS, 20, tmp_path / "v.gif", kind=kind, every=10)
    assert seen == [PARAMS] and len(frames) == 3
    bare = (
        next(video.ring_frames(Simulation(PARAMS), 1, size=480))
        if kind == "ring"
        else next(video.timespace_frames(Simulation(PARAMS), 20, every=10))
    )
    band = (
        np.s_[-3 * video.caption_size(480) :, :]
        if kind == "ring"
        else np.s_[: video.timespace_shape(PARAMS.cells, 20)["top"] // 2, :]
    )
    assert _caption_pixels(bare, band) == 0  # no caption: nothing there
    for frame in frames:
        assert _caption_pixels(frame, band) > 100  # the caption's letters


def test_a_timespace_frame_says_its_axes_and_ticks_the_cells():
    shape = video.timespace_shape(PARAMS.cells, 20)
    frame = next(video.timespace_frames(Simulation(PARAMS), 20, caption=""))
    header = frame[: shape["top"]]
    assert (header == SEPARATOR).sum() > 100  # "space: cells 0-99 ... time: ..."
    ticks = header[-3]  # the ticks' row, just above the diagram
    x = np.nonzero(ticks == MARK)[0]
    sx = shape["scale_x"]
    for cell in (0, PARAMS.cells // 2, PARAMS.cells - 1):
        assert cell * sx + sx // 2 in x, cell


@pytest.mark.parametrize("fps", [1, 7, 10, 25, 30, 33, 60, 120])
def test_a_gif_reports_the_rate_it_plays_at(tmp_path, fps):
    from PIL import Image

    path = tmp_path / "v.gif"
    rec = video.record_run(PARAMS, 4, path, kind="ring", size=64, fps=fps, every=1)
    with Image.open(path) as im:
        delays = []
        for i in range(im.n_frames):
            im.seek(i)
            delays.append(im.info["duration"])
    played = 1000 / delays[0]
    assert set(delays) == {delays[0]} and delays[0] % 10 == 0  # whole hundredths
    assert rec.fps == pytest.approx(played)  # what is reported is what the file holds
    assert played in [pytest.approx(r) for r in video.GIF_RATES] or 100 % (delays[0] // 10) != 0
    assert abs(1 / played - 1 / fps) <= 0.005 + 1e-9 or fps > 50  # the nearest delay
    assert (video.fps_note(fps) == "") == (played == pytest.approx(fps))


def test_a_long_caption_is_wrapped_inside_the_ring_frame():
    from engine import models

    p = models.get("kkw").create(1500, vehicles=60)  # the model with the most parameters
    frame = next(video.ring_frames(Simulation(p), 1, size=480, caption=video.caption(p)))
    band = frame[-3 * video.caption_size(480) :]
    assert (band == MARK).sum() > 200  # written, in two lines
    assert not (band[:, :2] == MARK).any() and not (band[:, -2:] == MARK).any()  # none cut


def test_a_ring_video_of_an_open_road_draws_the_straight_road():
    from engine import models
    from engine.models.road import OpenEnds, Road
    from engine.render.ring import StraightRaster

    p = models.get("stca").create(120, vehicles=0, p=0.1, seed=4)
    sim = Simulation(p, road=Road(ends=OpenEnds(0.8, 0.6)))
    frames = list(video.ring_frames(sim, 40, size=240, caption=video.caption(p, sim.road)))
    raster = StraightRaster(120, 240, 240)
    last = frames[-1]
    row = sim.configuration()
    for cell in range(0, 120, 7):
        x, _ = raster.point(cell + 0.5)
        assert last[int(raster.cy), int(x)] in (row[cell], SEPARATOR), cell
    assert sim.vehicles > 0 and (frames[0][int(raster.cy)] == 0).any()
    assert "L=120" in video.caption(p, sim.road) and "k=" not in video.caption(p, sim.road)
