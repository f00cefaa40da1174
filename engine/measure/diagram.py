"""Reading time-space diagrams: the uint8 encoding (0 empty, 1 + v a vehicle at speed v).

Owns what can be read back from a diagram alone: where a vehicle came from and goes to (its
trajectory), which vehicle index it is, and a coarse view of a wide lattice for display. A vehicle
at cell c with speed v in row t came from cell c - v in row t - 1 (R4); that origin is unique, so
trajectories can be followed in both directions without storing positions. A vehicle of several
cells (every cell of its body painted 1 + v) is followed by any of its cells, the front usually:
each moves by v too, and the cells it could be confused with (its own body, an empty cell, a
follower's body) never hold the speed that would reach them.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit


@njit(nogil=True, cache=True)
def previous_cell(rows: np.ndarray, row: int, cell: int) -> int:
    """The cell the vehicle at (``row``, ``cell``) occupied one row earlier."""
    cells = rows.shape[1]
    return (cell - (int(rows[row, cell]) - 1)) % cells


@njit(nogil=True, cache=True)
def next_cell(rows: np.ndarray, row: int, cell: int, vmax: int) -> int:
    """The cell the vehicle at (``row``, ``cell``) occupies one row later, or -1 if unknown."""
    cells = rows.shape[1]
    for v in range(min(vmax, cells - 1) + 1):
        c = (cell + v) % cells
        if rows[row + 1, c] == v + 1:
            return c
    return -1


def trajectory(rows: np.ndarray, row: int, cell: int, vmax: int) -> np.ndarray:
    """Cells of the vehicle seen at (``row``, ``cell``) in every row of ``rows``.

    Parameters
    ----------
    rows : uint8[T, K]
        Consecutive rows of a time-space diagram.
    row, cell : int
        A vehicle in it (``rows[row, cell] > 0``).

    Returns
    -------
    int64[T]
        Its cell in each row (-1 where it cannot be followed, e.g. before the first row).
    """
    if rows[row, cell] == 0:
        raise ValueError(f"no vehicle at row {row}, cell {cell}")
    out = np.full(rows.shape[0], -1, np.int64)
    _follow(np.ascontiguousarray(rows), row, cell, vmax, out)
    return out


@njit(nogil=True, cache=True)
def _follow(rows, row, cell, vmax, out):
    out[row] = cell
    c = cell
    for r in range(row, 0, -1):
        c = previous_cell(rows, r, c)
        if rows[r - 1, c] == 0:
            break
        out[r - 1] = c
    c = cell
    for r in range(row, rows.shape[0] - 1):
        c = next_cell(rows, r, c, vmax)
        if c < 0:
            break
        out[r + 1] = c


def vehicle_index(positions: np.ndarray, cell: int, length: int = 1, cells: int = 0) -> int | None:
    """The index (ring order) of the vehicle with a cell at ``cell`` in a configuration, or None;
    vehicles of ``length`` cells from their rear cell ``positions`` on a ring of ``cells``."""
    x = np.asarray(positions, np.int64)
    hits = np.flatnonzero(x == cell if length == 1 else (cell - x) % cells < length)
    return int(hits[0]) if hits.size else None


#: Up to this factor a coarse pixel's value is looked up (one table per factor) rather than
#: divided out: a division per pixel of a few cells costs more than the cells themselves.
_LOOKUP_MAX_FACTOR = 16


def coarse_rows(rows: np.ndarray, factor: int) -> np.ndarray:
    """Rows shrunk ``factor`` times in space for display of a wide lattice.

    A coarse pixel shows the mean speed of the vehicles among its ``factor`` cells, rounded
    (1 + v̄), and 0 if they are all empty: jams (low mean speed) and free flow stay apart however
    far the view is zoomed out.
    """
    if factor <= 1:
        return rows
    t, k = rows.shape
    out = np.zeros((t, -(-k // factor)), np.uint8)
    table = _pixel_table(factor) if factor <= _LOOKUP_MAX_FACTOR else np.zeros(0, np.uint8)
    _coarse(np.ascontiguousarray(rows), factor, table, out)
    return out


@functools.cache
def _pixel_table(factor: int) -> np.ndarray:
    """The pixel of ``count`` vehicles whose codes sum to ``total``, at [count * stride + total]
    (stride = 255 factor + 1): 0 for none, else 1 + round(mean speed), halves rounded up."""
    stride = 255 * factor + 1
    count = np.arange(factor + 1)[:, None]
    total = np.arange(stride)[None, :]
    speed_sum = total - count  # a vehicle at speed v has code 1 + v
    value = 1 + (2 * speed_sum + count) // np.maximum(2 * count, 1)  # floor(mean + 1/2)
    table = np.where((count > 0) & (speed_sum >= 0), value, 0)
    return np.clip(table, 0, 255).astype(np.uint8).ravel()


@njit(nogil=True, cache=True)
def _coarse(rows, factor, table, out):
    t, k = rows.shape
    stride = 255 * factor + 1
    for r in range(t):
        for b in range(out.shape[1]):
            count = 0
            total = 0  # of the codes, 1 + v per vehicle
            for c in range(b * factor, min((b + 1) * factor, k)):
                code = np.int32(rows[r, c])
                count += code != 0
                total += code
            if table.shape[0] > 0:
                out[r, b] = table[count * stride + total]
            elif count > 0:
                out[r, b] = 1 + (2 * (total - count) + count) // (2 * count)


def warm_up() -> None:
    """Compile (or load from cache) the jitted helpers on a tiny diagram. Safe from any thread."""
    rows = np.array([[1, 0, 0], [0, 2, 0]], np.uint8)
    trajectory(rows, 1, 1, 1)
    coarse_rows(rows, 2)
