"""Local measurements as traffic engineers take them: point (loop) detectors at cell boundaries,
Edie's generalised definitions over space-time tiles, per-vehicle crossing records.

The kernels measure while the vehicles move (engine.kernels.vdr ``local_after``, called after every
step by every model's driver when a :class:`Detectors` is attached to a Simulation): from each
detector's nearest upstream vehicle back, the vehicles whose path (their front's position and
displacement) crossed it, the occupancy, and each vehicle's path through Edie's tiles. So the same code measures
every model, single- and multi-cell alike, at a cost per detector and step, not per vehicle. Conventions (docs/conventions.md, "Local measurements"):

- A vehicle's reference point is its **front** cell f = x + length - 1 (x is its rear cell); its
  **displacement** in the step t-1 -> t is d = (x(t) - x(t-1)) mod K (the distance travelled:
  the new speed for every parallel rule; several hops for the random-sequential TASEP).
- Time is continuous between steps: during step t (from state t-1 to state t) the front moves
  linearly from f(t-1) to f(t-1) + d, unwrapped.
- **Point detector** at boundary b, between cells b-1 and b (b in 0 .. K-1; boundary 0 lies between
  cells K-1 and 0). A vehicle crosses it in step t iff f(t-1) < b <= f(t-1) + d (unwrapped, as the
  distance ahead of the front: 1 <= (b - 1 - f) mod K + 1 <= d), at time t - 1 + that distance / d.
  Per window: count n, flow q = n / T, time-mean speed (arithmetic mean of the crossers' d),
  space-mean speed n / sum(1 / d) (harmonic), their speed variance, density estimate q / v_s, and
  occupancy: the fraction of the window's states t in which some vehicle's body covers cell b.
- **Windows** are fixed: window j holds the steps origin + jT + 1 .. origin + (j + 1)T, exactly T
  of them (a run's last window may be shorter; ``window_steps`` says how long).
- **Edie** over a tile A = [c, c + L) x (steps of one window), |A| = L T: k = TTS / |A|, q = TTD / |A|,
  v = TTD / TTS. *Exact* (the default) integrates the continuous trajectories: a moving vehicle
  spends in A the fraction of its step's path that lies in A and travels that path's part in A; a
  stopped one spends the whole step where it stands. *Sampled* (TCA+'s, and most CA codes') counts
  each state t of the window once: the vehicles whose front is in A, and their displacements d(t).
  Both give the global k = N / K and q = (sum of displacements) / (K T) over the whole ring.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from engine import models, units
from engine.kernels import vdr
from engine.kernels.vdr import (  # the layout of the arrays the kernels fill in
    ACC_COLUMNS,
    ACC_COUNT,
    ACC_INVERSE_SPEED,
    ACC_OCCUPIED,
    ACC_SPEED,
    ACC_SPEED_SQUARED,
    REC_COLUMNS,
    REC_DETECTOR,
    REC_GAP,
    REC_HEADWAY,
    REC_SPEED,
    REC_STEP,
    REC_TIME,
    REC_TIME_GAP,
    REC_VEHICLE,
)
from engine.schema import DETECTORS, MAX_STEPS, ParameterError, check_int, shown

#: The point detectors' columns (CSV order) and what each holds.
POINT_COLUMNS = {
    "detector": "the detector's number (0 ..)",
    "position": "its cell boundary b (between cells b-1 and b)",
    "window_start": "the window holds steps window_start + 1 .. window_start + window_steps",
    "window_steps": "steps in the window (T; the run's last window may be shorter)",
    "count": "vehicles that crossed the boundary",
    "flow": "count / window_steps [veh/step]",
    "time_mean_speed": "arithmetic mean of the crossers' displacements [cells/step]",
    "space_mean_speed": "harmonic mean of the crossers' displacements [cells/step]",
    "speed_variance": "variance of the crossers' displacements (population) [cells^2/step^2]",
    "density": "flow / space_mean_speed [veh/cell]",
    "occupancy": "fraction of the window's states with the cell after the boundary covered",
    "flow_vph": "flow in veh/h (the model's time step)",
    "time_mean_speed_kmh": "time_mean_speed in km/h (the model's cell length)",
    "space_mean_speed_kmh": "space_mean_speed in km/h",
}

#: The per-vehicle record's columns.
RECORD_COLUMNS = {
    "detector": "the detector crossed",
    "position": "its cell boundary",
    "time": "crossing time (continuous: step - 1 + fraction of the step's path)",
    "step": "the step t in which the front crossed",
    "vehicle": "the vehicle's index (ring order at t = 0)",
    "speed": "its displacement in that step [cells/step]",
    "length": "its length [cells]",
    "gap": "empty cells ahead of its front after the step",
    "headway": "time since the previous crossing at this detector [steps] (empty for the first)",
    "time_gap": "headway minus the time the previous vehicle's body took to clear the boundary",
}

#: The tile maps' columns.
TILE_COLUMNS = {
    "window_start": "the tile holds steps window_start + 1 .. window_start + window_steps",
    "window_steps": "steps in the tile",
    "cell_start": "its first cell",
    "tile_cells": "its cells (the last column may be narrower)",
    "density": "total time spent / area [veh/cell]",
    "flow": "total distance travelled / area [veh/step]",
    "speed": "distance travelled / time spent [cells/step] (empty where no vehicle was)",
}

EDIE_MODES = ("exact", "sampled")


@dataclass(frozen=True)
class DetectorSpec:
    """What to measure locally.

    Attributes
    ----------
    positions : tuple of int
        Cell boundaries of the point detectors (each in [0, K)), in the order given.
    window : int
        Steps per aggregation window T.
    tiles : (int, int) or None
        Edie tiles of L cells by T steps for the k, q, v maps; None: no maps.
    records : bool
        Keep the per-vehicle crossing records.
    edie : {'exact', 'sampled'}
        How the tiles integrate (module docstring).
    """

    positions: tuple[int, ...] = ()
    window: int = 60
    tiles: tuple[int, int] | None = None
    records: bool = False
    edie: str = "exact"

    def check(self, cells: int) -> None:
        """Raise ParameterError naming the field that does not fit a ring of ``cells`` cells."""
        if not isinstance(self.window, int) or not 1 <= self.window <= MAX_STEPS:
            check_int("detector_window", self.window, 1, MAX_STEPS)
            raise ParameterError("detector_window", f"must be an integer in [1, {MAX_STEPS}], got {shown(self.window)}")
        for b in self.positions:
            if not isinstance(b, int | np.integer) or not 0 <= b < cells:
                raise ParameterError("detectors", f"a position must be a cell boundary in [0, {cells}), got {shown(b)}")
        if len(set(self.positions)) != len(self.positions):
            raise ParameterError("detectors", "two detectors at the same position")
        if self.tiles is not None:
            width, period = self.tiles
            if not 1 <= width <= cells:
                raise ParameterError("tiles", f"a tile's cells must be in [1, {cells}], got {width}")
            if not 1 <= period <= MAX_STEPS:
                raise ParameterError("tiles", f"a tile's steps must be in [1, {MAX_STEPS}], got {shown(period)}")
        if self.edie not in EDIE_MODES:
            raise ParameterError("edie", f"must be exact or sampled, got {shown(self.edie)}")

    @property
    def empty(self) -> bool:
        return not self.positions and self.tiles is None


def parse_positions(text: str, cells: int) -> tuple[int, ...]:
    """Detector positions from ``X[,X...]`` (cell boundaries) or ``evenly:N`` (N detectors at
    floor(d K / N) + floor(K / 2N), d = 0 .. N-1: the middles of N equal stretches, as TCA+ places its
    14). Raises ParameterError('detectors')."""
    text = str(text).strip()
    m = re.fullmatch(r"evenly:\s*(\d+)", text)
    if m:
        n = int(m.group(1))
        if not 1 <= n <= cells:
            raise ParameterError("detectors", f"evenly:N needs 1 <= N <= {cells}, got {n}")
        return tuple(d * cells // n + cells // (2 * n) for d in range(n))
    try:
        out = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise ParameterError(
            "detectors", f"expected cell boundaries X,X,... or evenly:N, got {shown(text)}"
        ) from None
    if not out:
        raise ParameterError("detectors", "expected at least one cell boundary (X,X,... or evenly:N)")
    DetectorSpec(out).check(cells)
    return out


def parse_tiles(text: str, name: str = "tiles") -> tuple[int, int]:
    """``L×T`` (or ``LxT``): tiles of L cells by T steps. Raises ParameterError(``name``)."""
    m = re.fullmatch(r"\s*(\d+)\s*[x×X*]\s*(\d+)\s*", str(text))
    if not m:
        raise ParameterError(name, f"expected CELLSxSTEPS (e.g. 50x60), got {shown(text)}")
    width, period = int(m.group(1)), int(m.group(2))
    if width < 1 or period < 1:
        raise ParameterError(name, f"a tile needs at least 1 cell and 1 step (CELLSxSTEPS), got {shown(text)}")
    return width, period


# -- memory ------------------------------------------------------------------------------------
#: Bytes one window of one point detector, one Edie tile and one crossing record cost while a run
#: keeps them and writes them out (measured on a run of 2000 steps: 190, 86 and 250 bytes above
#: the run without them; docs/performance.md).
POINT_ROW_BYTES, TILE_BYTES, RECORD_BYTES = 192, 96, 256
#: What the local measurements of a run may take (``vdr-tca run``: what its 1 GiB budget leaves
#: after the series and the diagram; the app: what its live view keeps).
LOCAL_MEMORY_BUDGET = 1 << 30


def expected_records(detectors: int, steps: int, density: float, vmax: int, length: int = 1) -> int:
    """An upper estimate of the crossings ``detectors`` detectors see in ``steps`` steps: each
    detector sees the flow, q = k v at most k vmax, and at most 1 - k L (every vehicle needs a
    gap of its speed ahead)."""
    flow = max(0.0, min(density * vmax, 1.0 - density * length, 1.0))
    return int(math.ceil(detectors * steps * flow))


def local_memory(spec: DetectorSpec, cells: int, *, windows: int, tile_rows: int, records: int) -> dict[str, int]:
    """Bytes the local measurements of ``spec`` on a ring of ``cells`` cells take when
    ``windows`` windows, ``tile_rows`` rows of tiles and ``records`` crossing records are kept,
    by the field that asks for them (``detectors``, ``tiles``, ``vehicle_records``)."""
    out = {"detectors": len(spec.positions) * windows * POINT_ROW_BYTES}
    if spec.tiles is not None:
        out["tiles"] = -(-cells // spec.tiles[0]) * tile_rows * TILE_BYTES
    if spec.records and spec.positions:
        out["vehicle_records"] = records * RECORD_BYTES
    return out


def check_local_memory(spec: DetectorSpec, cells: int, budget: int, *, windows: int, tile_rows: int, records: int) -> int:
    """The bytes of :func:`local_memory`, or ParameterError naming the field that takes the most,
    with the estimate and the budget, when they are over ``budget`` bytes."""
    parts = local_memory(spec, cells, windows=windows, tile_rows=tile_rows, records=records)
    total = sum(parts.values())
    if total <= budget:
        return total
    name = max(parts, key=parts.get)
    what = {
        "detectors": f"{len(spec.positions):,} detectors x {windows:,} windows",
        "tiles": f"{-(-cells // spec.tiles[0]) if spec.tiles else 0:,} x {tile_rows:,} tiles",
        "vehicle_records": f"about {records:,} crossing records",
    }[name]
    fix = {
        "detectors": "fewer detectors or a longer window",
        "tiles": "larger tiles (more cells or steps)",
        "vehicle_records": "fewer detectors or steps, or no records",
    }[name]
    raise ParameterError(
        name,
        f"the local measurements would take about {_mib(total)} ({what}), over their "
        f"{_mib(budget)} memory budget: {fix}",
    )


def _mib(n: int) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{max(n, 0) / 2**20:.0f} MiB"


# -- the accumulator ---------------------------------------------------------------------------


def _grown(a: np.ndarray, rows: int) -> np.ndarray:
    """``a`` with at least ``rows`` rows (zeros added; doubling)."""
    if a.shape[0] >= rows:
        return a
    out = np.zeros((max(rows, 2 * a.shape[0]),) + a.shape[1:], a.dtype)
    out[: a.shape[0]] = a
    return out


#: Free rows of per-vehicle records kept ahead of a kernel call.
RECORD_ROOM = 1 << 16


class Detectors:
    """Point detectors, tiles and records of a :class:`DetectorSpec` on one ring: their state,
    which the kernels fill in while the vehicles move (engine.kernels.vdr ``local_after``), and their
    readings. A Simulation attaches one
    (:meth:`engine.simulation.Simulation.attach_detectors`); windows count from ``time``, the
    step at which they start."""

    def __init__(
        self, spec: DetectorSpec, cells: int, length: int, time: int, positions, reach: int, most_vehicles=None
    ):
        """``most_vehicles``: the most vehicles there may be (an open road's vary; None: those of
        ``positions``), which bounds the records a step makes."""
        spec.check(cells)
        self._most = most_vehicles
        if length < 1 or length > cells:
            raise ValueError(f"a vehicle length must be in [1, {cells}], got {length}")
        self.spec = spec
        self.cells = int(cells)
        self.length = int(length)
        self.reach = int(reach)
        self._bounds = np.asarray(spec.positions, np.int64)
        with np.errstate(divide="ignore"):
            self._inverse = 1.0 / np.arange(self.reach + 1, dtype=np.float64)
        self.restart(time, positions)

    def restart(self, time: int, positions) -> None:
        """Forget everything measured; windows start again at ``time`` from ``positions``."""
        x = np.asarray(positions, np.int64)
        n = x.size
        self.origin = self.time = int(time)
        # Where the first window (and tile row) kept starts: the origin, later once the complete
        # ones have been forgotten (forget_complete).
        self._points_origin = self._tiles_origin = self.origin
        self.vehicles = n
        ndet = len(self._bounds)
        self._points = np.zeros((ndet, 2), np.int64)
        self._points[:, vdr.PT_BOUNDARY] = self._bounds
        if n:
            fronts = x + self.length - 1
            for d, b in enumerate(self._bounds):
                self._points[d, vdr.PT_UP] = int(np.argmin((b - 1 - fronts) % self.cells))
        self._times = np.zeros((ndet, 2))
        self._times[:, 0] = np.nan
        self._meta = np.zeros(vdr.LOCAL_META, np.int64)
        self._meta[vdr.LM_WINDOW] = self._meta[vdr.LM_W_LEFT] = self.spec.window
        self._acc = np.zeros((0, ndet, ACC_COLUMNS))
        self._rec = np.zeros((0, REC_COLUMNS))
        columns = 1
        self._column = np.zeros(1, np.int32)
        if self.spec.tiles is not None:
            width, period = self.spec.tiles
            columns = -(-self.cells // width)
            self._column = (np.arange(self.cells) // width).astype(np.int32)
            self._meta[vdr.LM_TILE_CELLS] = width
            self._meta[vdr.LM_TILE_STEPS] = self._meta[vdr.LM_ROW_LEFT] = period
            self._meta[vdr.LM_TILE_EXACT] = self.spec.edie == "exact"
        self._tts = np.zeros((0, columns))
        self._ttd = np.zeros((0, columns))

    @property
    def _nrec(self) -> int:
        return int(self._meta[vdr.LM_RECORDS])

    def max_steps(self) -> int:
        """How many steps one kernel call may make (the records' room for the worst case)."""
        if not self.spec.records or not len(self._bounds):
            return 1 << 62
        vehicles = self.vehicles if self._most is None else self._most
        return max(1, RECORD_ROOM // (len(self._bounds) * max(1, min(vehicles, self.reach))))

    def kernel_state(self, nsteps: int) -> tuple:
        """The ``local`` argument of the kernels for the next ``nsteps`` steps (room made)."""
        last = self.time + nsteps
        if len(self._bounds):
            self._acc = _grown(self._acc, (last - self._points_origin - 1) // self.spec.window + 1)
            if self.spec.records:
                self._rec = _grown(self._rec, self._nrec + RECORD_ROOM)
        if self.spec.tiles is not None:
            rows = (last - self._tiles_origin - 1) // self.spec.tiles[1] + 1
            self._tts, self._ttd = _grown(self._tts, rows), _grown(self._ttd, rows)
        points = self._points if len(self._bounds) else self._points[:0]
        tts = self._tts if self.spec.tiles is not None else self._tts[:0]
        ttd = self._ttd if self.spec.tiles is not None else self._ttd[:0]
        rec = self._rec if self.spec.records else self._rec[:0]
        return (self._meta, points, self._times, self._acc, rec, tts, ttd, self._inverse, self._column)

    def advanced(self, nsteps: int) -> None:
        """The kernel made ``nsteps`` steps with :meth:`kernel_state`'s arrays."""
        if self._meta[vdr.LM_OVERFLOW]:
            raise RuntimeError("the per-vehicle records overflowed their room (a bug: max_steps)")
        self.time += nsteps

    def forget_complete(self) -> None:
        """Forget the complete windows, the complete tile rows and the records measured so far
        (for a reader that keeps them itself, a live view say, after reading them): the window
        and tile row still filling go on, their starts unchanged, so memory stays that of one
        window however long the run. Readings read before and after add up to those of a
        Detectors that forgets nothing."""
        done = (self.time - self._points_origin) // self.spec.window
        if done and len(self._bounds):
            self._acc = self._acc[done:].copy()
        self._points_origin += done * self.spec.window
        self._meta[vdr.LM_W] -= done  # the kernels' index of the window filling
        if self.spec.tiles is not None:
            period = self.spec.tiles[1]
            done = (self.time - self._tiles_origin) // period
            if done:
                self._tts, self._ttd = self._tts[done:].copy(), self._ttd[done:].copy()
            self._tiles_origin += done * period
            self._meta[vdr.LM_ROW] -= done
        self._meta[vdr.LM_RECORDS] = 0

    # -- readings ------------------------------------------------------------------------------
    def _window_steps(self, windows: int, period: int, origin: int):
        starts = origin + period * np.arange(windows)
        return starts, np.minimum(period, self.time - starts)

    def points(self, complete_only: bool = False) -> dict[str, np.ndarray]:
        """The point detectors' readings (:data:`POINT_COLUMNS` but the real-unit ones, and
        ``sums``, the window sums), one row per window and detector, window by window.
        ``complete_only`` drops a last window that is still filling."""
        ndet = len(self._bounds)
        windows = -(-(self.time - self._points_origin) // self.spec.window) if ndet else 0
        starts, steps = self._window_steps(windows, self.spec.window, self._points_origin)
        if complete_only and windows and steps[-1] < self.spec.window:
            windows -= 1
        return point_readings(
            np.tile(np.arange(ndet), windows),
            np.tile(self._bounds, windows),
            np.repeat(starts[:windows], ndet),
            np.repeat(steps[:windows], ndet),
            self._acc[:windows].reshape(-1, ACC_COLUMNS),
        )

    def tiles(self) -> dict[str, np.ndarray] | None:
        """The Edie tiles (:data:`TILE_COLUMNS`, and ``time_spent`` and ``distance``, their sums)
        as 2-D arrays [time tile, cell tile], or None without tiles."""
        if self.spec.tiles is None:
            return None
        width, period = self.spec.tiles
        rows = -(-(self.time - self._tiles_origin) // period)
        starts, steps = self._window_steps(rows, period, self._tiles_origin)
        columns = self._tts.shape[1]
        cell_start = width * np.arange(columns)
        tile_cells = np.minimum(width, self.cells - cell_start)
        area = steps[:, None] * tile_cells[None, :]
        tts, ttd = self._tts[:rows].copy(), self._ttd[:rows].copy()
        with np.errstate(invalid="ignore", divide="ignore"):
            speed = np.where(tts > 0, ttd / tts, np.nan)
        return {
            "window_start": np.broadcast_to(starts[:, None], area.shape),
            "window_steps": np.broadcast_to(steps[:, None], area.shape),
            "cell_start": np.broadcast_to(cell_start[None, :], area.shape),
            "tile_cells": np.broadcast_to(tile_cells[None, :], area.shape),
            "density": tts / area,
            "flow": ttd / area,
            "speed": speed,
            "time_spent": tts,
            "distance": ttd,
        }

    def records(self) -> dict[str, np.ndarray]:
        """The per-vehicle crossing records (:data:`RECORD_COLUMNS`) in crossing order."""
        r = self._rec[: self._nrec]
        det = r[:, REC_DETECTOR].astype(np.int64)
        return {
            "detector": det,
            "position": self._bounds[det] if len(self._bounds) else det,
            "time": r[:, REC_TIME].copy(),
            "step": r[:, REC_STEP].astype(np.int64),
            "vehicle": r[:, REC_VEHICLE].astype(np.int64),
            "speed": r[:, REC_SPEED].astype(np.int64),
            "length": np.full(len(r), self.length, np.int64),
            "gap": r[:, REC_GAP].astype(np.int64),
            "headway": r[:, REC_HEADWAY].copy(),
            "time_gap": r[:, REC_TIME_GAP].copy(),
        }


def point_readings(detector, position, window_start, window_steps, acc) -> dict[str, np.ndarray]:
    """The point-detector columns from the window sums ``acc`` (float64[rows, ACC_COLUMNS])."""
    count = acc[:, ACC_COUNT]
    steps = np.asarray(window_steps, np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        flow = np.where(steps > 0, count / steps, np.nan)
        tms = np.where(count > 0, acc[:, ACC_SPEED] / count, np.nan)
        sms = np.where(count > 0, count / acc[:, ACC_INVERSE_SPEED], np.nan)
        var = np.where(count > 0, acc[:, ACC_SPEED_SQUARED] / count - tms**2, np.nan)
        occupancy = np.where(steps > 0, acc[:, ACC_OCCUPIED] / steps, np.nan)
    return {
        "detector": np.asarray(detector, np.int64),
        "position": np.asarray(position, np.int64),
        "window_start": np.asarray(window_start, np.int64),
        "window_steps": np.asarray(window_steps, np.int64),
        "count": count.astype(np.int64),
        "flow": flow,
        "time_mean_speed": tms,
        "space_mean_speed": sms,
        "speed_variance": np.maximum(var, 0.0),
        "density": flow / sms,
        "occupancy": occupancy,
        "sums": acc.copy(),
    }


def merge_windows(readings: dict[str, np.ndarray], every: int) -> dict[str, np.ndarray]:
    """Readings of ``every`` consecutive windows of each detector merged into one (the last
    group may hold fewer): counts and occupied states add up, the time-mean speed is the
    flow-weighted mean of the windows' (sum of speeds / count), the space-mean speed the
    flow-weighted harmonic mean (count / sum of 1/v): exactly what one longer window measures."""
    if not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    det = readings["detector"]
    ndet = int(det.max()) + 1 if det.size else 0
    windows = det.size // max(ndet, 1)
    acc = readings["sums"].reshape(windows, ndet, ACC_COLUMNS)
    groups = np.arange(windows) // every
    merged = np.zeros((groups[-1] + 1 if windows else 0, ndet, ACC_COLUMNS))
    np.add.at(merged, groups, acc)
    steps = np.asarray(readings["window_steps"]).reshape(windows, ndet)[:, 0]
    msteps = np.bincount(groups, weights=steps).astype(np.int64) if windows else steps
    starts = np.asarray(readings["window_start"]).reshape(windows, ndet)[::every, 0]
    nm = merged.shape[0]
    return point_readings(
        np.tile(np.arange(ndet), nm),
        np.tile(readings["position"][:ndet], nm),
        np.repeat(starts, ndet),
        np.repeat(msteps, ndet),
        merged.reshape(-1, ACC_COLUMNS),
    )


def density_from_occupancy(occupancy, length: int = 1):
    """The density a point detector's occupancy estimates [veh/cell]: the cell after the boundary
    is covered by some cell of a vehicle of ``length`` cells a fraction k * length of the time,
    so k = occupancy / length (exact over the whole ring; locally an estimate, like q / v_s)."""
    return np.asarray(occupancy, np.float64) / length


# -- the local measurements as tables (NAME.detectors.csv, NAME.tiles.csv, NAME.vehicles.csv) ----
def detector_table(readings: dict, params) -> dict:
    """The point detectors' readings (:meth:`Detectors.points`) with the real-unit columns
    (:data:`POINT_COLUMNS`), in the units of ``params``' model."""
    cell_m = models.of(params).cell_length_m
    out = {name: readings[name] for name in POINT_COLUMNS if name in readings}
    out["flow_vph"] = units.flow_vph(readings["flow"])
    out["time_mean_speed_kmh"] = units.speed_kmh(readings["time_mean_speed"], cell_m)
    out["space_mean_speed_kmh"] = units.speed_kmh(readings["space_mean_speed"], cell_m)
    return out


def tile_table(tiles: dict, params=None) -> dict:
    """The Edie tiles (:meth:`Detectors.tiles`) as a long table, one row per tile, time tile by
    time tile (:data:`TILE_COLUMNS`)."""
    return {name: np.asarray(tiles[name]).ravel() for name in TILE_COLUMNS}


def record_table(records: dict, params=None) -> dict:
    """The crossing records (:meth:`Detectors.records`) as they are (:data:`RECORD_COLUMNS`)."""
    return records


@dataclass(frozen=True)
class LocalTable:
    """One kind of local measurement as a table, in one vocabulary: beside a run's NAME.csv its
    file NAME.<name>.csv (``vdr-tca run``, the app's export of the live view).

    Attributes
    ----------
    name : str
        The file's suffix, and the table's key in a sidecar's ``local_files``.
    spec_field : str
        The :class:`DetectorSpec` field that asks for it (measured when it is true).
    field : str
        The schema field (engine.schema.DETECTORS) of the option that asks for it (:attr:`option`).
    reading : str
        The :class:`Detectors` method that gives its readings.
    columns : dict
        Its CSV's columns, in order, and what each holds.
    table : callable
        ``table(readings, params)``: its columns (name -> array) from its readings.
    """

    name: str
    spec_field: str
    field: str
    reading: str
    columns: dict
    table: Callable[[dict, object], dict]

    @property
    def option(self) -> str:
        """The command-line option that asks for it (``--detector`` ...)."""
        return DETECTORS[self.field].option

    def measured(self, spec: DetectorSpec | None) -> bool:
        """Whether ``spec`` (None: no local measurements) measures this kind."""
        return spec is not None and bool(getattr(spec, self.spec_field))

    def rows(self, readings: dict | None, params) -> dict:
        """Its table from its readings (None: nothing measured, no rows)."""
        if readings is None:
            return {c: np.zeros(0) for c in self.columns}
        return self.table(readings, params)


#: The kinds of local measurement, by name, in the order their files are written and described.
#: A new kind: its counters in the kernels (engine.kernels.vdr ``local_after``), its readings on
#: :class:`Detectors`, its spec field and option, and one row here.
LOCAL_TABLES: dict[str, LocalTable] = {
    t.name: t
    for t in (
        LocalTable("detectors", "positions", "detectors", "points", POINT_COLUMNS, detector_table),
        LocalTable("tiles", "tiles", "tiles", "tiles", TILE_COLUMNS, tile_table),
        LocalTable("vehicles", "records", "vehicle_records", "records", RECORD_COLUMNS, record_table),
    )
}
