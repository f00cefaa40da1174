"""engine.render.ring: the ring raster (which pixel shows which cell) and the frames drawn with it (no Qt)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.render import ring
from engine.render.palette import EMPTY, speed_colors


def pixel(raster: ring.RingRaster, position: float, radius: float | None = None) -> tuple[int, int]:
    """(row, column) of the pixel at ``position`` cells round the ring."""
    x, y = raster.point(position, radius)
    return int(y), int(x)


# -- the ring raster -----------------------------------------------------------------------------
@pytest.mark.parametrize("cells,size", [(7, 64), (120, 240), (1000, 480), (4000, 900)])
def test_every_cell_has_pixels_and_the_background_is_minus_one(cells, size):
    r = ring.RingRaster(cells, size, size)
    assert r.factor == (1 if cells < 2000 else 2)  # 4000 cells: more than the ring's pixels round
    assert r.cellmap.shape == (size, size) and r.cellmap.dtype == np.int32
    assert set(np.unique(r.cellmap)) == {-1, *range(r.slots)}
    y, x = np.mgrid[0:size, 0:size] + 0.5
    radius = np.hypot(x - size / 2, y - size / 2)
    assert (r.cellmap[(radius < r.inner - 1) | (radius > r.outer + 1)] == -1).all()
    assert (r.cellmap[(radius > r.inner + 1) & (radius < r.outer - 1)] >= 0).all()
    for corner in ((0, 0), (0, -1), (-1, 0), (-1, -1), (size // 2, size // 2)):
        assert r.cellmap[corner] == -1


def test_cell_zero_is_at_the_top_and_the_cells_go_clockwise():
    cells, size = 120, 300
    r = ring.RingRaster(cells, size, size)
    assert r.cellmap[pixel(r, 0.5)] == 0
    top, right, bottom, left = (pixel(r, q * cells / 4 + 0.5) for q in range(4))
    assert top[0] < size / 2 - r.inner and abs(top[1] - size / 2) < 5  # 12 o'clock
    assert right[1] > size / 2 + r.inner and abs(right[0] - size / 2) < 5  # 3 o'clock
    assert bottom[0] > size / 2 + r.inner  # 6 o'clock
    assert left[1] < size / 2 - r.inner  # 9 o'clock
    # Walking clockwise round the middle of the ring meets every cell once, in order.
    angles = np.linspace(0, 2 * np.pi, 20 * cells, endpoint=False)
    seen = [r.cellmap[int(size / 2 - r.middle * math.cos(a)), int(size / 2 + r.middle * math.sin(a))] for a in angles]
    runs = [c for i, c in enumerate(seen) if i == 0 or c != seen[i - 1]]
    assert runs == list(range(cells))


def test_cell_at_is_the_cell_under_a_point():
    r = ring.RingRaster(50, 200)
    for cell in (0, 1, 13, 25, 49):
        assert r.cell_at(*r.point(cell + 0.5)) == cell
        assert r.cellmap[pixel(r, cell + 0.5)] == cell
    assert r.cell_at(100, 100) is None  # the centre
    assert r.cell_at(1, 1) is None  # a corner
    assert r.cell_at(*r.point(10.5, r.outer + 3)) is None
    assert r.cell_at(*r.point(10.5, r.outer + 3), slack=5) == 10
    assert r.boundary_at(*r.point(10.3)) == 10 and r.boundary_at(*r.point(10.7)) == 11
    assert r.boundary_at(*r.point(49.8)) == 0 and r.boundary_at(100, 100) is None


def test_a_wide_ring_is_drawn_in_slots_of_several_cells():
    cells, size = 100_000, 400
    factor = ring.ring_factor(cells, size, size)
    assert factor > 1 and 2 * math.pi * ring.RingRaster(cells, size).middle * factor >= cells
    r = ring.RingRaster(cells, size, size)
    assert r.factor == factor and r.slots == -(-cells // factor)
    assert set(np.unique(r.cellmap)) == {-1, *range(r.slots)}
    assert r.cell_at(*r.point(77_777.5)) == 77_777  # clicks still find their cell
    row = np.zeros(cells, np.uint8)
    row[50_000 : 50_000 + 2 * factor] = 1  # a jam of 2 slots
    image = r.render(row)
    assert image[pixel(r, 50_000 + factor)] == 1 and image[pixel(r, 10.5)] == 0
    assert (r.render(r.slot_row(row)) == image).all()  # slots taken as they are
    with pytest.raises(ValueError, match="cells or"):
        r.slot_row(np.zeros(5, np.uint8))


# -- rendering -----------------------------------------------------------------------------------
def test_a_known_state_gives_known_colours_at_known_pixels():
    cells, size, vmax = 60, 360, 5
    r = ring.RingRaster(cells, size, size)
    row = np.zeros(cells, np.uint8)
    row[0] = 1 + 2  # a vehicle at speed 2 in cell 0
    row[30] = 1  # a stopped one opposite
    row[10:13] = 1 + 5  # one of three cells at vmax
    image = r.render(row, fronts=[0, 30, 12], marks=[45])
    rgb = ring.frame_palette(vmax)[image]
    colours = speed_colors(vmax)
    assert tuple(rgb[pixel(r, 0.5)]) == tuple(colours[2])
    assert tuple(rgb[pixel(r, 30.5)]) == tuple(colours[0])
    assert tuple(rgb[pixel(r, 20.5)]) == EMPTY
    assert tuple(rgb[0, 0]) == ring.BACKGROUND_RGB
    assert tuple(rgb[size // 2, size // 2]) == ring.BACKGROUND_RGB
    # The three-cell vehicle is one arc: no separator inside, one at its front's leading edge.
    for inside in (10.5, 11.0, 11.5, 12.0, 12.5):
        assert tuple(rgb[pixel(r, inside)]) == tuple(colours[5]), inside
    assert image[pixel(r, 13.0)] == ring.SEPARATOR
    assert image[pixel(r, 1.0)] == ring.SEPARATOR
    assert image[pixel(r, 45.0)] == ring.MARK  # the detector at the boundary before cell 45
    assert image[pixel(r, 45.0, r.outer + 2)] == ring.MARK  # ... reaching beyond the ring
    assert (r.render(row) != ring.SEPARATOR).all()  # no fronts, no separators


def test_separators_only_where_cells_are_long_enough():
    r = ring.RingRaster(2000, 300)
    assert r.cell_px < ring.SEPARATOR_MIN_PX
    row = np.ones(2000, np.uint8)
    assert (r.render(row, fronts=np.arange(2000)) != ring.SEPARATOR).all()


# -- the open road's straight raster -------------------------------------------------------------
@pytest.mark.parametrize("cells,width,height", [(7, 64, 64), (200, 480, 160), (5000, 900, 300)])
def test_an_open_road_is_a_band_from_left_to_right(cells, width, height):
    r = ring.StraightRaster(cells, width, height)
    assert r.factor == max(1, math.ceil(cells / (r.right - r.left)))
    assert r.cellmap.shape == (height, width)
    # every slot has pixels (but a last one of fewer cells than the others may have under one)
    partial = cells % r.factor and (cells % r.factor) * r.cell_px < 1
    assert set(np.unique(r.cellmap)) == {-1, *range(r.slots - (1 if partial else 0))}
    rows = np.flatnonzero((r.cellmap >= 0).any(axis=1))
    assert rows[0] >= r.top - 1 and rows[-1] <= r.bottom  # a band across the middle
    middle = r.cellmap[int(r.cy)]
    on = middle[middle >= 0]
    assert on[0] == 0 and on[-1] >= r.slots - 2 and (np.diff(on) >= 0).all()  # cell 0 at the left, ascending
    for cell in (0, cells // 2, cells - 1):
        x, y = r.point(cell + 0.5)
        assert r.cell_at(x, y) == cell
        # the pixel there shows that cell's slot (a coarse pixel: the slot of the cell at its centre)
        assert abs(r.cellmap[int(y), int(x)] - cell // r.factor) <= (0 if r.factor == 1 else 1)
    assert r.cell_at(r.cx, r.top - 3 * (r.outer - r.inner)) is None  # above the band: off the road
    # the ring's terms: a greater "radius" is higher up, the margin the room above the band
    assert r.point(0, r.outer)[1] == pytest.approx(r.top) and r.point(0, r.inner)[1] == pytest.approx(r.bottom)
    assert r.margin == pytest.approx(r.top)
    x0, y0, x1, y1 = r.boundary_segment(cells)
    assert x0 == x1 == pytest.approx(r.right) and y0 > r.bottom and y1 < r.top


def test_an_open_road_frame_has_the_state_and_its_vehicles_separated():
    cells = 50
    r = ring.StraightRaster(cells, 400, 120)
    assert r.cell_px >= ring.SEPARATOR_MIN_PX
    row = np.zeros(cells, np.uint8)
    row[[10, 11, 30]] = (1, 3, 6)  # a standing vehicle, one at 2, one at 5
    codes = r.render(row, fronts=np.array([10, 11, 30]), marks=[40])
    for cell, code in ((10, 1), (11, 3), (30, 6), (20, 0)):
        x, y = r.point(cell + 0.3)
        assert codes[int(y), int(x)] == code
    x, y = r.point(11)  # between the two vehicles of a jam: the separator
    assert codes[int(y), int(x)] == ring.SEPARATOR or codes[int(y), int(x) - 1] == ring.SEPARATOR
    x, _ = r.point(40)
    assert (codes[:, int(x)] == ring.MARK).any()  # the boundary marked across the band
    assert codes[0, 0] == ring.BACKGROUND
