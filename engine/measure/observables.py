"""Measurements of a run: exact accumulators and the statistics derived from them.

Owns the definitions of docs/conventions.md ("Measurements"): flow, space-mean speed (mean and pooled standard
deviation), stopped fraction, the order parameters M1 and M2, and the speed, space-gap and time-gap
distributions with the exact pooled time-gap median. Everything is derived from integer counts
(per-step sums and joint (speed, gap) counts), so results are exact and independent of how the run
was chunked or threaded.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from engine import units
from engine.kernels import vdr
from engine.measure.measurement import m2_segments  # noqa: F401  (the live readout's L; decided there)

#: Space-gap classes: 0..9 cells and ">= 10".
SPACE_GAP_CLASSES = tuple(str(g) for g in range(10)) + (">=10",)
#: Time-gap classes: [c, c+1) s for c = 0..9, then ">= 10" s, then +inf (stopped vehicles).
TIME_GAP_CLASSES = tuple(str(g) for g in range(10)) + (">=10", "inf")


def speed_classes(vmax: int) -> tuple[str, ...]:
    return tuple(str(v) for v in range(vmax + 1))


def class_position(values, classes: int) -> np.ndarray:
    """Where speeds or space gaps (``values``, whole or mean) lie on an axis of ``classes``
    classes with class c spanning [c, c + 1): a whole value in the middle of its class, a value
    in the last class (space gaps >= 10) in the middle of that class."""
    return np.minimum(np.asarray(values, np.float64) + 0.5, classes - 0.5)


def time_gap_position(values) -> np.ndarray:
    """Where time gaps (s) lie on an axis of the :data:`TIME_GAP_CLASSES` with class c spanning
    [c, c + 1): a gap below 10 s at its value, a longer one in the middle of the ``>=10`` class,
    +inf in the middle of the ``inf`` class (NaN stays NaN)."""
    t = np.asarray(values, np.float64)
    longer = TIME_GAP_CLASSES.index(">=10") + 0.5
    return np.where(np.isinf(t), TIME_GAP_CLASSES.index("inf") + 0.5, np.minimum(t, longer))


class Tally:
    """Exact accumulators of a measurement window.

    Parameters
    ----------
    vmax, cells, vehicles, segments : int
        The run's vmax, K, N and L.
    post_pairing : bool
        Also accumulate (v(t), g_s(t)) pairs (needed for post-move time gaps).
    distributions : bool
        Accumulate the joint (v(t), g_s(t-1)) counts at all; without them the speed spread and
        every gap statistic are NaN and the distributions empty.
    """

    def __init__(
        self,
        vmax: int,
        cells: int,
        vehicles: int,
        segments: int,
        post_pairing: bool,
        distributions: bool = True,
        open_road: bool = False,
    ):
        self.vmax, self.cells, self.vehicles, self.segments = vmax, cells, vehicles, segments
        self.steps = 0
        self.sums = [0, 0, 0, 0]  # Python ints: sum over steps of each SERIES_* column
        shape = (vmax + 1, cells)
        self.joint_pre = np.zeros(shape, np.int64) if distributions else None
        self.joint_post = np.zeros(shape, np.int64) if post_pairing and distributions else None
        # An open road's: the sums of the boundary counts (entered, exited, vehicle-steps) and the
        # occupancy of each cell; the kernel fills ``profile`` in place (Simulation.advance).
        self.open_road = open_road
        self.crossings = [0, 0, 0]
        self.merged = 0  # an on-ramp's merges among the entered (the caller's to set)
        self.profile = np.zeros(cells, np.int64) if open_road else None

    def add_boundary(self, boundary: np.ndarray) -> None:
        """Add an open road's per-step boundary counts (int64[n, 3], engine.kernels.layout
        ``BOUNDARY_*``) of the steps of :meth:`add_series`."""
        for c in range(3):
            self.crossings[c] += int(boundary[:, c].sum(dtype=np.int64))

    def add_series(self, series: np.ndarray) -> None:
        """Add the per-step counts of a chunk (int64[n, 4]) measured with this tally's joints."""
        self.steps += series.shape[0]
        for c in range(vdr.SERIES_COLUMNS):
            self.sums[c] += int(series[:, c].sum(dtype=np.int64))

    def summary(self, time_gap: str = "pre") -> Summary:
        """The statistics of everything added so far."""
        n, k_cells, t = self.vehicles, self.cells, self.steps
        sum_v, stopped, zero_gap, m2_num = self.sums
        # Without the joint counts: empty ones, so that every statistic from them is NaN.
        joint = self.joint_pre if self.joint_pre is not None else np.zeros((self.vmax + 1, 0), np.int64)
        if time_gap == "post" and self.joint_pre is not None:
            if self.joint_post is None:
                raise ValueError("this tally did not accumulate post-move pairs")
            joint_tg = self.joint_post
        else:
            joint_tg = joint
        speed_counts = joint.sum(axis=1)
        gap_counts = joint.sum(axis=0)
        _, speed_std = _mean_std(speed_counts)
        gap_mean, gap_std = _mean_std(gap_counts)
        vehicle_steps = n * t
        road = None
        if self.open_road:
            entered, exited, vehicle_steps = self.crossings
            road = OpenSummary(
                density=vehicle_steps / (k_cells * t) if t else float("nan"),
                entry_rate=entered / t if t else float("nan"),
                exit_rate=exited / t if t else float("nan"),
                entered=entered,
                exited=exited,
                merged=self.merged,
                upstream_rate=(entered - self.merged) / t if t else float("nan"),
                profile=self.profile / t if t else np.full(k_cells, np.nan),
            )
        return Summary(
            cells=k_cells,
            vehicles=n,
            steps=t,
            flow=sum_v / (k_cells * t) if t else float("nan"),
            speed=sum_v / vehicle_steps if vehicle_steps else float("nan"),
            speed_std=speed_std,
            stopped_fraction=stopped / vehicle_steps if vehicle_steps else float("nan"),
            space_gap_mean=gap_mean,
            space_gap_std=gap_std,
            time_gap_median=time_gap_median(joint_tg),
            m1=zero_gap / (k_cells * t) if t else float("nan"),
            m2=m2_num / (self.segments * k_cells**2 * t) if t else float("nan"),
            speed_counts=speed_counts,
            space_gap_counts=space_gap_histogram(gap_counts),
            time_gap_counts=time_gap_histogram(joint_tg),
            road=road,
        )


@dataclass(frozen=True)
class OpenSummary:
    """What an open road measures beyond a ring's statistics (docs/conventions.md, "Open roads"):
    the mean density (vehicles on the road over L), the entries and exits per step and in all
    (an on-ramp's ``merged`` among the entries), and the density profile rho(x) (float64[L]: the
    fraction of steps each cell was occupied)."""

    density: float
    entry_rate: float
    exit_rate: float
    entered: int
    exited: int
    merged: int
    #: The vehicles entering at the road's start per step (the entries less an on-ramp's): the
    #: current upstream of the ramp in a stationary state.
    upstream_rate: float
    profile: np.ndarray = field(repr=False)


def _mean_std(counts: np.ndarray) -> tuple[float, float]:
    """Mean and population standard deviation of a distribution given as counts of 0, 1, 2, ..."""
    total = int(counts.sum())
    if total == 0:
        return float("nan"), float("nan")
    values = np.arange(counts.size, dtype=object)
    c = counts.astype(object)
    s1 = int((c * values).sum())
    s2 = int((c * values * values).sum())
    var = (s2 * total - s1 * s1) / (total * total)  # exact integers, one rounding
    return s1 / total, float(np.sqrt(var))


def space_gap_histogram(gap_counts: np.ndarray) -> np.ndarray:
    """int64[11]: counts of space gaps 0..9 and >= 10 from counts per gap value."""
    out = np.zeros(len(SPACE_GAP_CLASSES), np.int64)
    m = min(gap_counts.size, 10)
    out[:m] = gap_counts[:m]
    out[10] = gap_counts[10:].sum()
    return out


def time_gap_histogram(joint: np.ndarray) -> np.ndarray:
    """int64[12]: counts of time gaps g_s / v in classes [0,1) .. [9,10), >= 10 and +inf.

    ``joint[v, g]`` counts the vehicle-steps with speed v and space gap g; v = 0 gives +inf.
    """
    out = np.zeros(len(TIME_GAP_CLASSES), np.int64)
    out[11] = joint[0].sum()
    if joint.shape[0] > 1:
        v = np.arange(1, joint.shape[0])[:, None]
        g = np.arange(joint.shape[1])[None, :]
        cls = np.minimum(g // v, 10)
        np.add.at(out, cls.ravel(), joint[1:].ravel())
    return out


def time_gap_median(joint: np.ndarray) -> float:
    """The exact median of the pooled time gaps g / v, with ``numpy.median`` semantics.

    Every vehicle-step contributes one sample: g / v for v >= 1 and +inf for v = 0. For an even
    number of samples the two middle values are averaged, so a pair including +inf gives +inf.
    Returns NaN when there are no samples.
    """
    n_inf = int(joint[0].sum()) if joint.shape[0] else 0
    if joint.shape[0] > 1:
        v = np.arange(1, joint.shape[0], dtype=np.float64)[:, None]
        g = np.arange(joint.shape[1], dtype=np.float64)[None, :]
        counts = joint[1:]
        mask = counts > 0
        values = (g / v)[mask]
        weights = counts[mask]
        order = np.argsort(values, kind="stable")
        values, cum = values[order], np.cumsum(weights[order])
    else:
        values, cum = np.zeros(0), np.zeros(0, np.int64)
    n_finite = int(cum[-1]) if cum.size else 0
    total = n_finite + n_inf
    if total == 0:
        return float("nan")

    def kth(k: int) -> float:  # the k-th smallest sample, 0-based
        if k >= n_finite:
            return float("inf")
        return float(values[np.searchsorted(cum, k, side="right")])

    if total % 2:
        return kth(total // 2)
    return (kth(total // 2 - 1) + kth(total // 2)) / 2


@dataclass(frozen=True)
class Summary:
    """The measured statistics of one run (one density point, one replica).

    Scalars are time averages over the measurement window (docs/conventions.md); ``*_counts`` are the
    pooled vehicle-step counts per class (see ``speed_classes``, ``SPACE_GAP_CLASSES``,
    ``TIME_GAP_CLASSES``).
    """

    cells: int
    vehicles: int
    steps: int
    flow: float
    speed: float
    speed_std: float
    stopped_fraction: float
    space_gap_mean: float
    space_gap_std: float
    time_gap_median: float
    m1: float
    m2: float
    speed_counts: np.ndarray = field(repr=False)
    space_gap_counts: np.ndarray = field(repr=False)
    time_gap_counts: np.ndarray = field(repr=False)
    #: An open road's measurements (:class:`OpenSummary`); None on a ring. There ``vehicles`` is
    #: the start's, the speed and the stopped fraction are per vehicle-step on the road.
    road: object = None

    @property
    def density(self) -> float:
        return self.vehicles / self.cells if self.road is None else self.road.density


@dataclass(frozen=True)
class Statistic:
    """One scalar statistic of a run: a field of :class:`Summary` (computed in
    :meth:`Tally.summary`), a column of the sweep CSV (its mean, and its ``_sem``) and an array of a
    saved sweep.

    Attributes
    ----------
    name, unit, words : str
        Its name (the field, the column), its lattice unit ("" for a pure number) and what it is.
    real : str
        Its column in real units, "" for none (:data:`REAL_UNITS` converts).
    since : str
        The version that added it: a saved sweep written by an older version has no array of it
        and loads it as NaN (engine.files.saved); one written since must have it.
    """

    name: str
    unit: str
    words: str
    real: str = ""
    since: str = "0.1.0"


#: The scalar statistics, one row each, in the order of the CSV columns (docs/conventions.md,
#: "Measurements"). A new statistic is a row here and a field computed in Tally.summary; the sweep
#: CSV, its sem columns, real units, saved sweeps and the loaders follow.
STATISTICS = (
    Statistic("flow", "veh/step", "q = k * space-mean speed, averaged over the window", real="flow_vph"),
    Statistic("speed", "cells/step", "space-mean speed, averaged over the window", real="speed_kmh"),
    Statistic("speed_std", "cells/step", "standard deviation of all vehicles' speeds pooled over the window"),
    Statistic("space_gap_mean", "cells", "mean space gap (empty cells ahead), pooled over all vehicle-steps"),
    Statistic("space_gap_std", "cells", "standard deviation of the space gaps, pooled"),
    Statistic("time_gap_median", "steps", "median time gap g_s / v, pooled (numpy.median semantics; +inf at v = 0)"),
    Statistic("m1", "", "order parameter M1: the fraction of cells whose vehicle has a vehicle right ahead"),
    Statistic("m2", "", "order parameter M2: the variance of the density over L segments, over k(1 - k)"),
    Statistic("stopped_fraction", "", "the fraction of vehicles with v = 0"),
)

#: The names of the scalar statistics, in the order of the CSV columns.
SCALARS = tuple(s.name for s in STATISTICS)

#: The statistics also given in real units: name -> (column, conversion(value, cell_m)).
_TO_REAL = {"flow_vph": lambda q, cell_m: units.flow_vph(q), "speed_kmh": units.speed_kmh}
REAL_UNITS = {s.name: (s.real, _TO_REAL[s.real]) for s in STATISTICS if s.real}


#: The per-step observables (:func:`series_table`), in the order their CSV columns have, with what
#: each column holds.
SERIES = {
    "flow": "q(t) = k * mean speed [vehicles/step]",
    "speed": "space-mean speed [cells/step]",
    "m1": "(1/K) sum_i eta_i eta_(i+1) after the move",
    "m2": "(1/L) sum_l (k_l - k)^2 after the move",
    "stopped_fraction": "fraction of vehicles with v = 0",
}
#: ... and an open road's, after them (the speed and stopped fraction then per vehicle on the road).
OPEN_SERIES = {
    "vehicles": "vehicles on the road after the step",
    "entered": "vehicles that entered in the step (at the entry or an on-ramp)",
    "exited": "vehicles that left past the road's end in the step",
}


def series_table(
    series: np.ndarray, vehicles: int, cells: int, segments: int, crossings: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Per-step observables from the kernel's per-step counts (int64[n, 4]).

    Returns float64[n] arrays ``flow``, ``speed``, ``m1``, ``m2`` and ``stopped_fraction``
    (speed and stopped fraction are NaN when there are no vehicles). With an open road's
    ``crossings`` (int64[n, 3], engine.kernels.layout ``BOUNDARY_*``) also ``vehicles``,
    ``entered`` and ``exited``, and the speed and stopped fraction per vehicle on the road.
    """
    s = series.astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = float(vehicles) if vehicles else np.nan
        if crossings is not None:  # (the vehicles on the road after each step)
            n = np.where(crossings[:, 2] > 0, crossings[:, 2], np.nan).astype(np.float64)
        table = {
            "flow": s[:, vdr.SERIES_SUM_SPEED] / cells,
            "speed": s[:, vdr.SERIES_SUM_SPEED] / n,
            "m1": s[:, vdr.SERIES_ZERO_GAP] / cells,
            "m2": s[:, vdr.SERIES_M2_NUMERATOR] / (segments * float(cells) ** 2),
            "stopped_fraction": s[:, vdr.SERIES_STOPPED] / n,
        }
        if crossings is not None:
            table.update(
                vehicles=crossings[:, 2].astype(np.float64),
                entered=crossings[:, 0].astype(np.float64),
                exited=crossings[:, 1].astype(np.float64),
            )
        return table
