"""The ring road drawn as a circle, an open road as a straight band, and the codes and drawing of
a frame (numpy, no file).

Owns the road's geometry (:class:`RingRaster`, and :class:`StraightRaster` for an open road:
which pixel shows which cell, where a cell boundary or a cell's centre lies on screen, which
cell a point is on) and what a frame is drawn
with: coded images (the uint8 time-space codes 0 empty and 1 + v, plus the codes
:data:`BACKGROUND`, :data:`SEPARATOR` and :data:`MARK`), coloured by :func:`frame_palette` (the
engine's one palette, engine.render.palette, and these three), lines (:func:`draw_line`) and text
(:func:`draw_text`, :func:`text_lines`). The app's ring view (vdrgui.docks.ring) and the videos
(engine.files.video) draw with the same raster and palette.

The ring: cell 0 at the top, cells in clockwise order, so vehicles (which move to higher cells)
drive clockwise. A frame is one gather, ``palette[codes[cellmap]]``: the ring's pixels hold the
index of their cell (-1 for the background), so a ring of 10^4 cells redraws at display rate. A
vehicle of several cells has every cell of its body coded 1 + v (engine.simulation), so it shows
as one arc of its length; a thin separator at the leading edge of each vehicle's front cell
(:data:`SEPARATOR`) tells the vehicles of a jam apart where a cell is at least
:data:`SEPARATOR_MIN_PX` pixels long. A ring with more cells than its circumference has pixels is
drawn coarse (``factor`` cells a slot, engine.measure.diagram.coarse_rows: the mean speed of the
vehicles in it).

The open road (:class:`StraightRaster`): cell 0 at the left, the cells to the right in a band
across the image, so vehicles enter at the left and leave at the right. It answers the ring's
questions in the ring's terms: a "radius" is a height above the band's lower edge line
(``inner`` the lower edge, ``outer`` the upper one, ``margin`` the room above it), so what the
ring view and the videos draw beside the ring (a pointer outside it, the slow zone's arc, a
boundary's line across it) falls beside the band.

Numpy (Pillow to write text): must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable

import numpy as np

from engine.measure.diagram import coarse_rows
from engine.render.palette import lookup_table
from engine.simulation import step_count

#: Codes of a frame beyond the time-space codes (0, 1 + v for v <= 30): the ring's surroundings
#: and rows not yet reached, the line between two vehicles, a detector's mark.
BACKGROUND, SEPARATOR, MARK = 253, 254, 255
BACKGROUND_RGB, SEPARATOR_RGB, MARK_RGB = (236, 236, 236), (150, 150, 150), (20, 20, 20)
#: Separators are drawn where a cell is at least this many pixels long (along the ring's middle).
SEPARATOR_MIN_PX = 3.0
#: The ring's width, as a fraction of its outer radius; its outer radius, of half the image.
RING_WIDTH, RING_OUTER = 0.14, 0.86


def frame_palette(vmax: int) -> np.ndarray:
    """uint8[256, 3]: the colour of every code of a frame (engine.render.palette's, and the three above)."""
    pal = lookup_table(vmax)[:, :3].copy()
    pal[BACKGROUND], pal[SEPARATOR], pal[MARK] = BACKGROUND_RGB, SEPARATOR_RGB, MARK_RGB
    return pal


def ring_factor(cells: int, width: int, height: int) -> int:
    """Cells per slot of a ring of ``cells`` drawn in ``width`` x ``height`` pixels: 1 while its
    middle circle has a pixel per cell, else as many as make it so."""
    circumference = 2 * math.pi * _radii(width, height)[2]
    return max(1, math.ceil(cells / max(circumference, 1.0)))


def _radii(width: int, height: int) -> tuple[float, float, float]:
    outer = RING_OUTER * min(width, height) / 2
    inner = outer * (1 - RING_WIDTH)
    return inner, outer, (inner + outer) / 2


class Raster:
    """What a road's raster does whatever its shape: a configuration as its slots, a frame of
    codes (one gather through ``cellmap``), the cell under a point. A subclass gives the
    geometry: ``cells``, ``factor``, ``slots``, ``cellmap``, ``_codes``, the separators' pixels
    (``_edge_pixels``, ``_edge_cells``), ``position_at`` and ``boundary_segment``."""

    def cell_at(self, x: float, y: float, slack: float = 0.0) -> int | None:
        """The cell under the point (x, y), or None off the road (see :meth:`position_at`)."""
        position = self.position_at(x, y, slack)
        return None if position is None else min(int(position), self.cells - 1)

    def slot_row(self, row: np.ndarray) -> np.ndarray:
        """A configuration (uint8[K] codes) as this raster's slots (coarse when factor > 1); a
        row of as many entries as slots is taken as it is."""
        row = np.asarray(row, np.uint8)
        if row.shape == (self.slots,):
            return row
        if row.shape != (self.cells,):
            raise ValueError(f"expected {self.cells} cells or {self.slots} slots, got {row.shape}")
        return coarse_rows(row[None, :], self.factor)[0]

    def render(
        self,
        row: np.ndarray,
        fronts: np.ndarray | None = None,
        marks: Iterable[int] = (),
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """uint8[H, W] codes: ``row`` (the configuration, see :meth:`slot_row`) on the road,
        :data:`BACKGROUND` around it, :data:`SEPARATOR` at the leading edge of the cells
        ``fronts`` (the vehicles' front cells; where cells are long enough, see the module's
        docstring) and :data:`MARK` across the road at the cell boundaries ``marks``."""
        self._codes[:-1] = self.slot_row(row)
        out = np.take(self._codes, self.cellmap, out=out)
        if fronts is not None and self._edge_pixels.size:
            front = np.zeros(self.cells, bool)
            front[np.asarray(fronts, np.int64) % self.cells] = True
            out.reshape(-1)[self._edge_pixels[front[self._edge_cells]]] = SEPARATOR
        for b in marks:
            draw_line(out, *self.boundary_segment(b), MARK, width=2.0)
        return out


class RingRaster(Raster):
    """The ring road of ``cells`` cells drawn as an annulus in a ``width`` x ``height`` image.

    Cell 0 is at the top and the cells follow clockwise (vehicles drive clockwise). ``factor``
    cells share a slot (a pixel shows its slot; by default :func:`ring_factor`, which gives every
    slot pixels of its own); ``cellmap`` (int32[H, W])
    holds every pixel's slot, -1 for the background. Coordinates are pixels: x to the right, y
    down, pixel (row i, column j) covering [j, j + 1] x [i, i + 1].
    """

    def __init__(self, cells: int, width: int, height: int | None = None, *, factor: int | None = None):
        self.cells = step_count("cells", cells, 1)
        self.width = step_count("width", width, 8)
        self.height = step_count("height", width if height is None else height, 8)
        if factor is None:
            factor = ring_factor(self.cells, self.width, self.height)
        self.factor = step_count("factor", factor, 1)
        self.slots = -(-self.cells // self.factor)
        self.cx, self.cy = self.width / 2, self.height / 2
        self.inner, self.outer, self.middle = _radii(self.width, self.height)
        y, x = np.mgrid[0 : self.height, 0 : self.width] + 0.5
        dx, dy = x - self.cx, y - self.cy
        r = np.hypot(dx, dy)
        u = self._fraction(dx, dy)  # of the ring, clockwise from the top
        on = (r >= self.inner) & (r < self.outer)
        cell = np.minimum((u * self.cells).astype(np.int64), self.cells - 1)
        self.cellmap = np.where(on, cell // self.factor, -1).astype(np.int32)
        # Pixels on the leading edge of a cell (the boundary with the next cell), by that cell:
        # a vehicle's front cell's edge is its separator from the cell ahead.
        self.cell_px = 2 * math.pi * self.middle / self.cells
        self._edge_pixels = np.zeros(0, np.int64)
        self._edge_cells = np.zeros(0, np.int64)
        if self.factor == 1 and self.cell_px >= SEPARATOR_MIN_PX:
            nearest = np.rint(u * self.cells).astype(np.int64)  # the boundary nearest each pixel
            distance = np.abs(u * self.cells - nearest) * 2 * math.pi * r / self.cells  # pixels
            edge = on & (distance < 0.5)
            self._edge_pixels = np.flatnonzero(edge)
            self._edge_cells = (nearest[edge] - 1) % self.cells
        self._codes = np.empty(self.slots + 1, np.uint8)
        self._codes[-1] = BACKGROUND  # cellmap's -1 gathers the last entry

    @property
    def margin(self) -> float:
        """Pixels between the ring's outer edge and the image's nearest edge."""
        return min(self.width, self.height) / 2 - self.outer

    @staticmethod
    def _fraction(dx, dy):
        """Where (dx, dy) from the centre lies on the ring, in [0, 1): 0 at the top, clockwise."""
        return (np.arctan2(dx, -dy) / (2 * np.pi)) % 1.0

    # -- geometry ----------------------------------------------------------------------------
    def point(self, position: float, radius: float | None = None) -> tuple[float, float]:
        """(x, y) at ``position`` cells round the ring (a cell's centre is ``cell + 0.5``, the
        boundary before cell b is ``b``), ``radius`` pixels from the centre (default: the
        ring's middle)."""
        angle = 2 * math.pi * (position % self.cells) / self.cells
        radius = self.middle if radius is None else radius
        return self.cx + radius * math.sin(angle), self.cy - radius * math.cos(angle)

    def boundary_segment(self, boundary: int, overhang: float = 0.35) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1): a radial line across the ring at the boundary before cell
        ``boundary`` (between cells boundary - 1 and boundary), reaching ``overhang`` ring widths
        beyond either edge."""
        extra = overhang * (self.outer - self.inner)
        x0, y0 = self.point(boundary, self.inner - extra)
        x1, y1 = self.point(boundary, self.outer + extra)
        return x0, y0, x1, y1

    def position_at(self, x: float, y: float, slack: float = 0.0) -> float | None:
        """Where the point (x, y) lies round the ring, in cells (cell c covers [c, c + 1)), or
        None off the ring (``slack`` pixels of margin on either side of it)."""
        dx, dy = x - self.cx, y - self.cy
        r = math.hypot(dx, dy)
        if not self.inner - slack <= r < self.outer + slack:
            return None
        return float(self._fraction(dx, dy)) * self.cells

    def boundary_at(self, x: float, y: float, slack: float = 0.0) -> int | None:
        """The cell boundary nearest the point (x, y) (b: between cells b - 1 and b), or None."""
        position = self.position_at(x, y, slack)
        return None if position is None else round(position) % self.cells


#: The straight road's band: its height as a fraction of the image's (at least and at most
#: these pixels), and the room left and right of it, as a fraction of the width.
BAND_HEIGHT, BAND_MIN_PX, BAND_MAX_PX, BAND_SIDE = 0.16, 8, 48, 0.04


def straight_factor(cells: int, width: int) -> int:
    """Cells per slot of an open road of ``cells`` drawn ``width`` pixels wide: 1 while its
    band has a pixel per cell, else as many as make it so."""
    return max(1, math.ceil(cells / max(_band_span(width)[1] - _band_span(width)[0], 1.0)))


def _band_span(width: int) -> tuple[float, float]:
    side = max(6.0, BAND_SIDE * width)
    return side, width - side


class StraightRaster(Raster):
    """An open road of ``cells`` cells drawn as a horizontal band across a ``width`` x ``height``
    image: cell 0 at the left, vehicles drive to the right, entering at the left end and
    leaving at the right one. ``factor`` and ``cellmap`` as :class:`RingRaster`'s; its
    "radius" is a height over the band's lower edge line (the module's docstring)."""

    def __init__(self, cells: int, width: int, height: int | None = None, *, factor: int | None = None):
        self.cells = step_count("cells", cells, 1)
        self.width = step_count("width", width, 8)
        self.height = step_count("height", width if height is None else height, 8)
        self.left, self.right = _band_span(self.width)
        if factor is None:
            factor = straight_factor(self.cells, self.width)
        self.factor = step_count("factor", factor, 1)
        self.slots = -(-self.cells // self.factor)
        thick = float(max(BAND_MIN_PX, min(BAND_MAX_PX, round(BAND_HEIGHT * self.height))))
        self.cx, self.cy = self.width / 2, self.height / 2
        self.top, self.bottom = self.cy - thick / 2, self.cy + thick / 2
        # heights over the line self.height below the band's lower edge (a "radius": inner < outer)
        self.inner, self.outer = float(self.height), float(self.height) + thick
        self.middle = (self.inner + self.outer) / 2
        self.cell_px = (self.right - self.left) / self.cells
        y, x = np.mgrid[0 : self.height, 0 : self.width] + 0.5
        u = (x - self.left) / self.cell_px  # cells from the road's start
        on = (y >= self.top) & (y < self.bottom) & (u >= 0) & (u < self.cells)
        cell = np.clip(u.astype(np.int64), 0, self.cells - 1)
        self.cellmap = np.where(on, cell // self.factor, -1).astype(np.int32)
        self._edge_pixels = np.zeros(0, np.int64)
        self._edge_cells = np.zeros(0, np.int64)
        if self.factor == 1 and self.cell_px >= SEPARATOR_MIN_PX:
            nearest = np.rint(u).astype(np.int64)  # the boundary nearest each pixel
            edge = on & (np.abs(u - nearest) * self.cell_px < 0.5) & (nearest >= 1)
            self._edge_pixels = np.flatnonzero(edge)
            self._edge_cells = nearest[edge] - 1
        self._codes = np.empty(self.slots + 1, np.uint8)
        self._codes[-1] = BACKGROUND

    @property
    def margin(self) -> float:
        """Pixels above the band (where a pointer or the slow zone's mark goes)."""
        return self.top

    # -- geometry ----------------------------------------------------------------------------
    def point(self, position: float, radius: float | None = None) -> tuple[float, float]:
        """(x, y) at ``position`` cells along the road (a cell's centre is ``cell + 0.5``, the
        boundary before cell b is ``b``), ``radius`` as a height (default: the band's middle)."""
        radius = self.middle if radius is None else radius
        return self.left + position * self.cell_px, self.bottom + self.inner - radius

    def boundary_segment(self, boundary: int, overhang: float = 0.35) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1): a line across the band at the boundary before cell ``boundary``
        (``cells``: the road's end), ``overhang`` band heights beyond either edge; the lower end first."""
        extra = overhang * (self.outer - self.inner)
        x0, y0 = self.point(boundary, self.inner - extra)
        x1, y1 = self.point(boundary, self.outer + extra)
        return x0, y0, x1, y1

    def position_at(self, x: float, y: float, slack: float = 0.0) -> float | None:
        """Where the point (x, y) lies along the road, in cells, or None off it (``slack``
        pixels of margin around the band)."""
        if not (self.top - slack <= y < self.bottom + slack and self.left - slack <= x < self.right + slack):
            return None
        return float(min(max((x - self.left) / self.cell_px, 0.0), np.nextafter(self.cells, 0)))

    def boundary_at(self, x: float, y: float, slack: float = 0.0) -> int | None:
        """The cell boundary nearest the point (x, y) (b: between cells b - 1 and b; at most
        the last cell's), or None."""
        position = self.position_at(x, y, slack)
        return None if position is None else min(round(position), self.cells - 1)


def road_raster(cells: int, width: int, height: int | None = None, *, open_road: bool = False, factor=None) -> Raster:
    """The raster of a road: a ring (:class:`RingRaster`) or an open road (:class:`StraightRaster`)."""
    kind = StraightRaster if open_road else RingRaster
    return kind(cells, width, height, factor=factor)


def draw_line(image: np.ndarray, x0, y0, x1, y1, code: int, width: float = 1.0) -> None:
    """Set the pixels of ``image`` within ``width`` / 2 of the segment (x0, y0)-(x1, y1) to ``code``."""
    lo_x, hi_x = int(max(0, math.floor(min(x0, x1) - width))), int(min(image.shape[1], math.ceil(max(x0, x1) + width)))
    lo_y, hi_y = int(max(0, math.floor(min(y0, y1) - width))), int(min(image.shape[0], math.ceil(max(y0, y1) + width)))
    if lo_x >= hi_x or lo_y >= hi_y:
        return
    y, x = np.mgrid[lo_y:hi_y, lo_x:hi_x] + 0.5
    dx, dy = x1 - x0, y1 - y0
    t = np.clip(((x - x0) * dx + (y - y0) * dy) / max(dx * dx + dy * dy, 1e-12), 0, 1)
    near = np.hypot(x - (x0 + t * dx), y - (y0 + t * dy)) <= width / 2
    image[lo_y:hi_y, lo_x:hi_x][near] = code


def draw_text(image: np.ndarray, text: str, x: float, y: float, code: int, size: int = 16, anchor: str = "mm") -> None:
    """Write ``text`` into ``image`` in ``code`` (not smoothed: a frame holds codes, not shades),
    placed at (x, y) by Pillow's ``anchor`` ("mm": its middle)."""
    from PIL import Image, ImageDraw

    mask = Image.new("1", (image.shape[1], image.shape[0]), 0)
    ImageDraw.Draw(mask).text((x, y), text, fill=1, font=_font(size), anchor=anchor)
    image[np.asarray(mask)] = code


@functools.cache
def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)

def text_lines(text: str, width: float, size: int) -> list[str]:
    """``text`` in lines no wider than ``width`` pixels at ``size``, broken where it has two
    spaces (between the parameters of a caption, engine.files.video.caption), a part too long on
    its own kept whole."""
    font, lines = _font(size), []
    for part in text.split("  "):
        if lines and font.getlength(lines[-1] + "  " + part, mode="1") <= width:  # as draw_text draws
            lines[-1] += "  " + part
        else:
            lines.append(part)
    return lines
