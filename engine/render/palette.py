"""Colours of the uint8 time-space encoding (0 empty, 1 + v a vehicle at speed v): one table.

Empty cells are white and stopped vehicles black, so jams read as dark bands as in the paper's
diagrams; moving vehicles go from dark red (slow) through orange and green to blue (vmax). The
app's time-space canvas, its ring view, its PNG exports and the engine's videos (engine.render.ring,
engine.files.video) all colour with these functions (vdrgui.colors re-exports them).

Numpy only: must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import numpy as np

#: The colour of an empty cell (and of code 0).
EMPTY = (255, 255, 255)
#: The colour of codes that never occur (above 1 + vmax): impossible to miss.
UNUSED = (255, 0, 255)
# Anchor colours for speeds 0 .. 5; other vmax interpolate along the same path.
_ANCHORS = np.array(
    [(0, 0, 0), (150, 25, 25), (225, 90, 20), (205, 160, 0), (40, 150, 60), (30, 90, 205)], float
)


def speed_colors(vmax: int) -> np.ndarray:
    """uint8[vmax + 1, 3]: the colour of each speed 0 .. vmax."""
    pos = np.linspace(0, len(_ANCHORS) - 1, vmax + 1)
    out = np.empty((vmax + 1, 3))
    for c in range(3):
        out[:, c] = np.interp(pos, np.arange(len(_ANCHORS)), _ANCHORS[:, c])
    return out.round().astype(np.uint8)


def lookup_table(vmax: int) -> np.ndarray:
    """uint8[256, 4] RGBA for codes 0 (empty) and 1 + v; unused codes are magenta (never shown)."""
    lut = np.zeros((256, 4), np.uint8)
    lut[:, :3] = UNUSED
    lut[:, 3] = 255
    lut[0, :3] = EMPTY
    lut[1 : vmax + 2, :3] = speed_colors(vmax)
    return lut


def rgb_image(rows: np.ndarray, vmax: int) -> np.ndarray:
    """uint8[T, K, 3]: a time-space diagram coloured with :func:`lookup_table`."""
    return lookup_table(vmax)[rows][..., :3]
