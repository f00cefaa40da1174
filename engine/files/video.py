"""Videos of a run: the ring road as a circle, the time-space diagram as it grows, MP4 and GIF.

Owns the frames of a run (coded images drawn with the ring road's raster, codes, palette and
text, engine.render.ring: :func:`ring_frames`, :func:`timespace_frames`, their :func:`caption`)
and the writing of a video file (:func:`write_video`).

The command line's entry (``vdr-tca run ... --video out.mp4`` calls it)::

    record_run(source, steps, path, *, kind="timespace", fps=25, every=1, size=None,
               transient=0, detectors=(), first_step=None, progress=None,
               should_stop=None) -> Recording

``source`` is the parameters of a run (``ModelParameters`` / ``RuleParameters``: a new
Simulation from t = 0, ``transient`` steps run first and not shown) or a ``Simulation`` (recorded
from its current state on; it is advanced). ``steps`` steps are recorded, a frame every ``every``
steps and one of the state before the first step: ``kind="ring"`` the ring road, ``"timespace"``
the time-space diagram of the recorded steps growing row by row (rows after the frame's step in
:data:`BACKGROUND`); each frame says its step ("t = ...", counted from ``first_step``, by
default the simulation's time). ``path`` ends in ``.mp4`` (H.264, yuv420p, even dimensions, ffmpeg from
imageio-ffmpeg) or ``.gif`` (Pillow's GIF encoder, which imageio's pillow plugin wraps and reads
back; streamed, two frames in memory, identical consecutive frames merged into one longer frame,
each frame the rectangle that changed); another suffix, a folder that cannot be written, or a GIF
whose frames would be over 1 GiB uncompressed (:data:`GIF_MAX_BYTES`, :func:`check_video_budget`,
which ``vdr-tca run --video`` asks before its run) is a ``ValueError`` with a one-line message, raised
before anything runs. ``progress(done, total)`` is called after every frame, ``should_stop()``
before every frame: True stops the recording with :class:`engine.runs.Cancelled` and leaves no
file (the video is written to a temporary part beside the target and renamed at the end,
engine.files.atomic). Returns a :class:`Recording` (path, frames, width, height, fps).

Numpy (Pillow to write text and GIFs, imageio-ffmpeg for MP4): must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import errno
import math
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.files.atomic import AtomicOutputs, OutputPathError, check_output_path
from engine.measure.diagram import coarse_rows
from engine.render.ring import (
    BACKGROUND,
    MARK,
    SEPARATOR,
    draw_line,
    draw_text,
    frame_palette,
    road_raster,
    text_lines,
)
from engine.runs import Cancelled
from engine.simulation import Simulation, chunk_steps, step_count

#: A GIF's frames, uncompressed (a byte a pixel), at most this: GIF compresses a run's frames
#: poorly and slowly, so a longer video is refused (before any step) for .mp4.
GIF_MAX_BYTES = 1 << 30
#: Video file types by suffix.
SUFFIXES = (".mp4", ".gif")
KINDS = ("timespace", "ring")
#: A GIF's frame delays are whole hundredths of a second, at least 2 (browsers play a shorter
#: delay at 10): it plays at 100 / n frames/s, 50 at most.
GIF_MIN_DELAY_CS = 2
#: The rates a GIF keeps exactly, fastest first (100 / n frames/s).
GIF_RATES = tuple(100 / n for n in (2, 3, 4, 5, 10, 20, 25, 50, 100))


def gif_delay_cs(fps: float) -> int:
    """The frame delay, in hundredths of a second, of a GIF asked to play at ``fps``: the nearest
    it has (ties to the faster)."""
    return max(GIF_MIN_DELAY_CS, math.floor(100 / fps + 0.5 - 1e-9))


def played_fps(path, fps: float) -> float:
    """The rate the video at ``path`` plays at when ``fps`` is asked: ``fps`` for MP4, the
    nearest 100 / n for a GIF (30 plays at 33.3)."""
    return 100 / gif_delay_cs(fps) if video_suffix(path) == ".gif" else float(fps)


def fps_note(fps: float) -> str:
    """Says how a GIF plays ``fps`` when it cannot keep it ("" when it can)."""
    played = 100 / gif_delay_cs(fps)
    if abs(played - fps) < 1e-9:
        return ""
    return (
        f"a GIF plays at 100/n frames/s (its delays are in 1/100 s): {fps:g} frames/s plays at "
        f"{played:.3g}; MP4 keeps any rate"
    )


def _short(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return "(" + ",".join(_short(v) for v in value) + ")"
    return str(value)


def caption(params, road=None) -> str:
    """What a video's frames say of the run: the model and its parameters, e.g. ``VDR-TCA  K=300
    k=0.167  vmax=5  p0=0.5  p=0.01  seed=42`` (and the bottlenecks of ``road``, engine.models.road).
    The one text of the videos of ``vdr-tca run --video``, :func:`record_run` and the app's
    File > Export video."""
    from engine import models

    model = models.of(params)
    opened = road is not None and road.open  # (its vehicles vary: the road's length, not a density)
    parts = [model.name, *((f"L={params.cells}",) if opened else (f"K={params.cells}", f"k={params.vehicles / params.cells:.3g}"))]
    parts.append(f"vmax={params.vmax}")
    values = dict(getattr(params, "values", ()))
    for name in model.own:
        value = values[name] if name in values else getattr(params, name, None)
        if value is None or (name == "p_by_speed" and getattr(params, "p", None) is not None):
            continue  # the speed-dependent p only when it is not p0 and one p
        parts.append(f"{name}={_short(value)}")
    parts.append(f"seed={params.seed}")
    if road is not None and road.label():
        parts.append(road.label())
    return "  ".join(parts)


def caption_size(width: int) -> int:
    """The caption's font size on a frame ``width`` pixels wide."""
    return max(9, min(16, width // 48))


# -- frames of a run ---------------------------------------------------------------------------
def frame_steps(steps: int, every: int = 1) -> list[int]:
    """The steps (after the start) a recording of ``steps`` steps shows: 0, every, 2 every, ...,
    and ``steps`` itself."""
    steps, every = step_count("steps", steps, 1), step_count("every", every, 1)
    shown = list(range(0, steps + 1, every))
    return shown if shown[-1] == steps else [*shown, steps]


def _chunk(sim: Simulation) -> int:
    """Steps a kernel call (an open road's vehicles vary: sized for a full road, as engine.runs)."""
    p = sim.params
    return chunk_steps(p.cells // p.length if sim.open_road else p.vehicles)


def _advance(sim: Simulation, n: int) -> None:
    while n > 0:
        m = min(n, _chunk(sim))
        sim.advance(m, series=False)
        n -= m


def _fronts(sim: Simulation) -> np.ndarray:
    return (sim.positions.astype(np.int64) + sim.params.length - 1) % sim.params.cells


def ring_frames(
    sim: Simulation,
    steps: int,
    *,
    every: int = 1,
    size: int = 480,
    detectors: Iterable[int] = (),
    first_step: int | None = None,
    caption: str = "",
) -> Iterator[np.ndarray]:
    """Coded frames (uint8[size, size], :func:`frame_palette`) of the ring road (an open road's:
    the straight road, engine.render.ring.StraightRaster), at the steps of :func:`frame_steps`
    from the simulation's current state on (``sim`` is advanced); the cell boundaries
    ``detectors`` marked, cell 0 marked (a tick, "0"; an open road's end too, "L"), the step
    written in the middle (above an open road) (``first_step`` + the steps recorded; by default
    the simulation's time), ``caption`` (the model and its parameters, :func:`caption`) under
    the road. Each frame is a new array."""
    size = size + size % 2
    p = sim.params
    opened = sim.open_road
    raster = road_raster(p.cells, size, size, open_road=opened)
    marks = tuple(detectors)
    start = sim.time if first_step is None else first_step
    under = np.full((size, size), BACKGROUND, np.uint8)  # the caption, drawn once
    text = caption_size(size)
    for i, line in enumerate(reversed(text_lines(caption, size - 8, text))):
        draw_text(under, line, size / 2, size - 3 - i * (text + 2), MARK, size=text, anchor="md")
    written = under != BACKGROUND
    done = 0
    for t in frame_steps(steps, every):
        _advance(sim, t - done)
        done = t
        frame = raster.render(sim.configuration(), _fronts(sim), marks)
        # Where the ring starts, as the app shows it: a tick across the ring at cell 0, "0" inside.
        x0, y0, x1, y1 = raster.boundary_segment(0, overhang=0.15)
        draw_line(frame, x0, y0, x1, y1, SEPARATOR)
        draw_text(frame, "0", x0, y0 + 2, SEPARATOR, size=max(10, size // 28), anchor="mt")
        at = raster.cy
        if opened:  # the exit's tick and its boundary, L; the step above the road
            x0, y0, x1, y1 = raster.boundary_segment(p.cells, overhang=0.15)
            draw_line(frame, x0, y0, x1, y1, SEPARATOR)
            draw_text(frame, f"{p.cells}", x0, y0 + 2, SEPARATOR, size=max(10, size // 28), anchor="mt")
            at = raster.top - size / 8
        draw_text(frame, f"t = {start + t}", raster.cx, at, MARK, size=max(10, size // 24))
        frame[written] = MARK
        yield frame


def timespace_shape(cells: int, steps: int, *, max_width: int = 1024, max_height: int = 1080) -> dict:
    """How :func:`timespace_frames` lays out ``steps`` + 1 rows of ``cells`` cells: ``factor``
    cells a column (engine.measure.diagram.coarse_rows), ``every_row`` steps a row, ``scale_x`` /
    ``scale_y`` pixels a column / row, and the (even) ``width`` and ``height``."""
    factor = max(1, -(-cells // max_width))
    columns = -(-cells // factor)
    every_row = max(1, -(-(steps + 1) // max_height))
    rows = steps // every_row + 1
    scale_x = max(1, min(4, 640 // columns))
    scale_y = max(1, min(scale_x, max_height // rows))
    width, height = columns * scale_x, rows * scale_y
    width += width % 2
    top = header_height(width)
    return {
        "factor": factor,
        "every_row": every_row,
        "scale_x": scale_x,
        "scale_y": scale_y,
        "top": top,
        "width": width,
        "height": top + height + height % 2,
    }


#: The caption's lines at most above a time-space diagram (a longer one is drawn smaller).
CAPTION_LINES = 2


def header_height(width: int) -> int:
    """The band above a time-space diagram ``width`` pixels wide (even): the caption's
    :data:`CAPTION_LINES`, the axes' line, the cells' tick labels and their ticks."""
    line = caption_size(width) + 3
    height = 3 + (CAPTION_LINES + 2) * line + 5
    return height + height % 2


def _draw_header(image: np.ndarray, caption: str, cells: int, factor: int, sx: int, every_row: int, label: int):
    """The band above the diagram: the caption, what the axes are, the cells' ticks."""
    width = image.shape[1]
    size = caption_size(width)
    lines = text_lines(caption, width - 8, size)
    while len(lines) > CAPTION_LINES and size > 7:
        size -= 1
        lines = text_lines(caption, width - 8, size)
    line = caption_size(width) + 3
    for i, text in enumerate(lines[:CAPTION_LINES]):
        draw_text(image, text, 4, 3 + i * line, MARK, size=size, anchor="lt")
    rows = "a row a step" if every_row == 1 else f"a row every {every_row} steps"
    axes = f"space: cells 0-{cells - 1}, left to right    time: from t = {label}, top to bottom, {rows}"
    draw_text(image, axes, 4, 3 + CAPTION_LINES * line, SEPARATOR, size=caption_size(width), anchor="lt")
    bottom = image.shape[0] - 1
    ticks = sorted({0, cells // 4, cells // 2, 3 * cells // 4, cells - 1})
    for i, cell in enumerate(ticks):
        x = min(width - 1, (cell // factor) * sx + sx // 2)
        image[bottom - 4 : bottom + 1, x] = MARK
        anchor = "lb" if i == 0 else "rb" if i == len(ticks) - 1 else "mb"
        draw_text(image, str(cell), x, bottom - 5, MARK, size=caption_size(width), anchor=anchor)


def timespace_frames(
    sim: Simulation,
    steps: int,
    *,
    every: int = 1,
    max_width: int = 1024,
    max_height: int = 1080,
    first_step: int | None = None,
    caption: str = "",
) -> Iterator[np.ndarray]:
    """Coded frames of the time-space diagram growing: row j is step ``j * every_row`` after the
    simulation's current state (time runs down), the rows after the frame's step in
    :data:`BACKGROUND`, the step written below the last row while there is room (as in
    :func:`ring_frames`); wide lattices coarse (see :func:`timespace_shape`). Above the diagram
    (``top`` pixels) ``caption`` (the model and its parameters, :func:`caption`), what the axes
    are and the cells' ticks. Frames at the steps of :func:`frame_steps` (``sim`` is advanced,
    and keeps no history after); each is a new array."""
    p = sim.params
    shape = timespace_shape(p.cells, steps, max_width=max_width, max_height=max_height)
    factor, every_row, sx, sy = shape["factor"], shape["every_row"], shape["scale_x"], shape["scale_y"]
    top = shape["top"]
    frame_image = np.full((shape["height"], shape["width"]), BACKGROUND, np.uint8)
    image = frame_image[top:]  # the diagram, under the band
    columns = -(-p.cells // factor)
    label = sim.time if first_step is None else first_step
    _draw_header(frame_image[:top], caption, p.cells, factor, sx, every_row, label)

    def paint(rows: np.ndarray, first: int) -> None:
        """Rows of steps first, first + 1, ... (relative to the start) into the image."""
        steps_of = np.arange(first, first + rows.shape[0])
        keep = steps_of % every_row == 0
        if not keep.any():
            return
        shown = coarse_rows(np.ascontiguousarray(rows[keep]), factor)
        block = np.repeat(np.repeat(shown, sy, axis=0), sx, axis=1)
        top = int(steps_of[keep][0] // every_row) * sy
        image[top : top + block.shape[0], : columns * sx] = block

    paint(sim.configuration()[None, :], 0)
    start = sim.time
    text_size = max(10, shape["width"] // 40)
    chunk = min(steps, _chunk(sim))
    sim.record_history(chunk)
    done = 0
    for t in frame_steps(steps, every):
        left = t - done
        while left > 0:
            m = min(left, chunk)
            sim.advance(m, series=False)
            rows, first = sim.history(last=m)
            paint(rows, first - start)
            left -= m
        done = t
        frame = frame_image.copy()
        below = top + (t // every_row + 1) * sy + 4  # the first row not yet drawn, and a margin
        if below + 2 * text_size < frame.shape[0]:
            draw_text(frame, f"t = {label + t}", 4, below, MARK, size=text_size, anchor="lt")
        yield frame
    sim.record_history(0)


# -- writing -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Recording:
    """What :func:`write_video` / :func:`record_run` wrote; ``fps``: the rate the file plays at
    (a GIF's nearest 100 / n, :func:`played_fps`)."""

    path: Path
    frames: int
    width: int
    height: int
    fps: float


def video_suffix(path) -> str:
    """``.mp4`` or ``.gif`` from ``path``'s name; a ValueError names the others."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"{Path(path).name}: unknown video type {suffix or '(no suffix)'!r}; use .mp4 or .gif"
        )
    return suffix


def check_video_path(path) -> Path:
    """Check before any work that ``path`` can take a video (its suffix, its folder): a
    ValueError with a one-line message if not. Returns where it lands."""
    video_suffix(path)
    try:
        return check_output_path(path)
    except OutputPathError as exc:
        raise ValueError(str(exc).splitlines()[0]) from None


def _rgb(frame: np.ndarray, palette: np.ndarray | None) -> np.ndarray:
    if frame.ndim == 3:
        return np.ascontiguousarray(frame[..., :3], np.uint8)
    if palette is None:
        raise ValueError("coded frames (uint8[H, W]) need their palette")
    return palette[frame]


def write_video(
    path,
    frames: Iterable[np.ndarray],
    fps: float = 25,
    *,
    palette: np.ndarray | None = None,
    total: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> Recording:
    """Write ``frames`` as a video: MP4 (H.264, yuv420p) or GIF, by ``path``'s suffix.

    ``frames`` are RGB (uint8[H, W, 3]) or coded (uint8[H, W], coloured by ``palette``,
    uint8[256, 3], e.g. :func:`frame_palette`), all of one size; an odd width or height is padded
    by one pixel of the last column / row for MP4. ``progress(done, total)`` after each frame
    (``total``: the frame count if known, else 0); ``should_stop()`` before each: True raises
    :class:`engine.runs.Cancelled` and no file is left. A bad suffix or folder is a ValueError.
    """
    suffix = video_suffix(path)
    if not (0 < fps <= 1000):
        raise ValueError(f"fps must be in (0, 1000], got {fps!r}")
    check_video_path(path)
    total = int(total or 0)
    count, size = 0, None
    with AtomicOutputs() as outputs:
        part = outputs.part_path(path)
        writer = (_GifWriter if suffix == ".gif" else _Mp4Writer)(part, fps, palette)
        try:
            for frame in frames:
                if should_stop is not None and should_stop():
                    raise Cancelled
                frame = np.asarray(frame)
                if size is None:
                    size = frame.shape[:2]
                elif frame.shape[:2] != size:
                    raise ValueError(f"frame {count} is {frame.shape[:2]}, the first was {size}")
                writer.add(frame)
                count += 1
                if progress is not None:
                    progress(count, max(total, count))
            if count == 0:
                raise ValueError("no frames to write")
            writer.finish()
            _fsync(part)
        except OSError as exc:  # ffmpeg's pipe broken, a write refused: say a full disk as one
            raise _write_failure(exc, part, path) from None
        finally:
            writer.close()
    height, width = size
    if suffix == ".mp4":
        height, width = height + height % 2, width + width % 2
    return Recording(Path(path), count, int(width), int(height), played_fps(path, fps))


#: Free bytes under which a failed write is put down to a full disk (ffmpeg says only that its
#: pipe broke).
FULL_DISK_BYTES = 1 << 20


def _write_failure(exc: OSError, part, path) -> OSError:
    """The failure of writing the video ``path`` (its part ``part``), one line: ENOSPC, or a
    broken pipe to ffmpeg on a disk that has (almost) no space left, is ``the disk is full``."""
    full = exc.errno in (errno.ENOSPC, errno.EDQUOT)
    if not full:
        try:
            st = os.statvfs(Path(part).parent)
            full = st.f_bavail * st.f_frsize < FULL_DISK_BYTES
        except OSError:
            pass
    if full:
        return OSError(errno.ENOSPC, f"the disk is full (no space left on the device of {Path(path).parent})", str(path))
    text = (exc.strerror or str(exc)).strip().splitlines()
    # (no errno: an EPIPE would make it a BrokenPipeError, which reads as a reader gone)
    return OSError(None, text[0] if text else type(exc).__name__, str(path))


def _fsync(path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class _Mp4Writer:
    """Frames piped to imageio-ffmpeg's ffmpeg: H.264, yuv420p, even dimensions."""

    def __init__(self, path, fps, palette):
        self.path, self.fps, self.palette, self._gen = str(path), fps, palette, None

    def add(self, frame):
        rgb = _rgb(frame, self.palette)
        h, w = rgb.shape[:2]
        if h % 2 or w % 2:  # H.264 in yuv420p needs even dimensions
            rgb = np.pad(rgb, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        if self._gen is None:
            import imageio_ffmpeg

            self._gen = imageio_ffmpeg.write_frames(
                self.path,
                (rgb.shape[1], rgb.shape[0]),
                fps=self.fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                macro_block_size=2,
                quality=None,
                ffmpeg_log_level="quiet",  # its failure is said by write_video, in one line
                # The part's name says no type; veryfast at CRF 18: sharp flat colours, about
                # 300 frames of 480 x 480 a second on one core (the default preset takes 10 times as long).
                output_params=["-preset", "veryfast", "-crf", "18", "-f", "mp4", "-movflags", "+faststart"],
            )
            self._gen.send(None)
        self._gen.send(np.ascontiguousarray(rgb))

    def finish(self):
        self.close()

    def close(self):
        if self._gen is not None:
            self._gen.close()  # ffmpeg finishes the file and exits
            self._gen = None


class _GifWriter:
    """Frames as palette images through Pillow's GIF encoder, streamed: each frame is written
    when the next one differs (identical consecutive frames merge into one longer frame, as
    Pillow's own writer does), as the rectangle that changed, so that a GIF holds two frames in
    memory however long it is. A coded frame's codes become indices of the palette's distinct
    colours (a dozen for vmax 5: 4 bits a pixel), one global palette, nothing quantized or
    remapped; RGB frames are quantized each with a palette of its own."""

    def __init__(self, path, fps, palette):
        self.path, self.fps = path, fps
        self.delay = 10 * gif_delay_cs(fps)  # ms, exactly what the file holds (GIF delays are in 1/100 s)
        self.index = self.colours = None
        if palette is not None:
            colours, index = np.unique(np.asarray(palette, np.uint8)[:256, :3], axis=0, return_inverse=True)
            self.index = index.reshape(-1).astype(np.uint8)  # code -> its colour's index
            size = 1 << max(1, math.ceil(math.log2(len(colours))))
            self.colours = np.zeros((size, 3), np.uint8)
            self.colours[: len(colours)] = colours
        self._file = None
        self._previous = None  # the last frame's pixels (indices or RGB)
        self._pending = None  # [image, offset, duration in ms]: written when the next frame differs

    def _image(self, pixels, box):
        from PIL import Image

        x0, y0, x1, y1 = box
        part = np.ascontiguousarray(pixels[y0:y1, x0:x1])
        if part.ndim == 2:
            image = Image.frombytes("P", (x1 - x0, y1 - y0), part.tobytes())
            image.putpalette(self.colours.tobytes())
            return image
        return Image.frombytes("RGB", (x1 - x0, y1 - y0), part.tobytes()).quantize(256)

    def add(self, frame):
        from PIL import GifImagePlugin

        if frame.ndim == 2 and self.index is not None:
            pixels = np.take(self.index, frame)
        else:
            pixels = _rgb(frame, None)
        previous = self._previous
        if previous is not None and np.array_equal(pixels, previous):
            self._pending[2] += self.delay
            return
        self._write_pending()
        height, width = pixels.shape[:2]
        if previous is None:
            image = self._image(pixels, (0, 0, width, height))
            self._file = open(self.path, "wb")  # the part's name says no type
            header, _ = GifImagePlugin.getheader(image, None, {"loop": 0, "duration": self.delay})
            self._file.write(b"".join(header))
            self._pending = [image, (0, 0), self.delay]
        else:
            changed = pixels != previous
            if changed.ndim == 3:
                changed = changed.any(axis=2)
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
            self._pending = [self._image(pixels, box), box[:2], self.delay]
        self._previous = pixels

    def _write_pending(self):
        from PIL import GifImagePlugin

        if self._pending is None:
            return
        image, offset, duration = self._pending
        self._pending = None
        params = {"duration": duration}
        if image.mode != "P" or self.index is None:
            params["include_color_table"] = True
        for chunk in GifImagePlugin.getdata(image, offset, **params):
            self._file.write(chunk)

    def finish(self):
        self._write_pending()
        self._file.write(b";")
        self.close()

    def close(self):
        self._pending = self._previous = None
        if self._file is not None:
            self._file.close()
            self._file = None


def video_frame_size(cells: int, steps: int, *, kind: str = "timespace", size: int | None = None) -> tuple[int, int]:
    """(width, height) of the frames :func:`record_run` makes for these options."""
    if kind == "ring":
        side = (size or 480) + (size or 480) % 2
        return side, side
    shape = timespace_shape(cells, steps, max_width=size or 1024)
    return shape["width"], shape["height"]


def check_video_budget(path, cells: int, steps: int, *, kind: str = "timespace", every: int = 1, size: int | None = None) -> None:
    """Refuse, from the options alone and before any step, a GIF whose frames would be over
    :data:`GIF_MAX_BYTES` uncompressed (frames x width x height, a byte a pixel): a ValueError,
    one line, the estimate and the budget. An MP4 has no such budget (ffmpeg holds a few frames)."""
    if video_suffix(path) != ".gif":
        return
    width, height = video_frame_size(cells, steps, kind=kind, size=size)
    frames = len(frame_steps(steps, every))
    held = frames * width * height
    if held > GIF_MAX_BYTES:
        raise ValueError(
            f"a GIF of {frames:,} frames of {width} x {height} would hold "
            f"{held / 2**30:.1f} GiB of frames (at most {GIF_MAX_BYTES / 2**30:g}): "
            "a frame every more steps, fewer steps, or .mp4"
        )


def _simulation(source, transient: int) -> Simulation:
    if isinstance(source, Simulation):
        sim = source
    else:
        sim = Simulation(source)
    if transient:
        _advance(sim, step_count("transient", transient, 0))
    return sim


def record_run(
    source,
    steps: int,
    path,
    *,
    kind: str = "timespace",
    fps: float = 25,
    every: int = 1,
    size: int | None = None,
    transient: int = 0,
    detectors: Iterable[int] = (),
    first_step: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> Recording:
    """Record ``steps`` steps of a run as a video at ``path`` (see the module's docstring).

    ``kind`` ``"ring"`` (``size`` x ``size`` pixels, default 480) or ``"timespace"`` (``size``:
    the widest image, default 1024; see :func:`timespace_shape`); ``detectors``: cell
    boundaries marked on the ring; ``first_step``: the step the frames count from (default: the
    simulation's time; the app passes the live run's). Raises ValueError (bad kind, suffix or folder,
    a GIF whose frames would hold more than :data:`GIF_MAX_BYTES`, before any step),
    :class:`engine.runs.Cancelled` (``should_stop``; no file left).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, not {kind!r}")
    steps, every = step_count("steps", steps, 1), step_count("every", every, 1)
    cells = source.cells if not isinstance(source, Simulation) else source.params.cells
    check_video_budget(path, cells, steps, kind=kind, every=every, size=size)
    check_video_path(path)
    sim = _simulation(source, transient)
    text = caption(sim.params, sim.road)
    if kind == "ring":
        frames = ring_frames(
            sim, steps, every=every, size=size or 480, detectors=detectors, first_step=first_step, caption=text
        )
    else:
        frames = timespace_frames(
            sim, steps, every=every, max_width=size or 1024, first_step=first_step, caption=text
        )
    return write_video(
        path,
        frames,
        fps,
        palette=frame_palette(sim.params.vmax),
        total=len(frame_steps(steps, every)),
        progress=progress,
        should_stop=should_stop,
    )
