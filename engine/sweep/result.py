"""What a density sweep measured: one run's :class:`PointResult`, and the :class:`SweepResult`
arrays of a whole sweep (every statistic per run, the class counts pooled over replicas, which runs
finished) with their replica means, standard errors and class probabilities.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from engine.measure.observables import SCALARS, SPACE_GAP_CLASSES, TIME_GAP_CLASSES, Summary, speed_classes
from engine.models import ModelParameters
from engine.simulation import WordLane
from engine.sweep.spec import SweepSpec

#: ``SweepResult.lanes`` of a run not in a word (the scalar kernel's).
NO_LANE = -1

#: What a run on an open road measures beyond a ring's statistics, kept per run of a sweep on an
#: open road (``SweepResult.scalars``), with their meanings: the mean density (vehicles on the
#: road over L), the bulk density (:func:`bulk_density`), entries and exits per step, the entries at
#: the road's start (the current upstream of an on-ramp).
OPEN_STATISTICS = {
    "density": "mean density: vehicles on the road over its cells, over the measured steps [veh/cell]",
    "bulk_density": "bulk density: the mean of the density profile over the middle half of the road [veh/cell]",
    "entry_rate": "vehicles entering per step (at the entry and an on-ramp) [veh/step]",
    "exit_rate": "vehicles leaving past the road's end per step [veh/step]",
    "upstream_rate": "vehicles entering at the road's start per step, an on-ramp's merges left out: the current "
    "upstream of the ramp [veh/step]",
}


def bulk_density(profile: np.ndarray) -> float:
    """The bulk density of an open road: the mean of its density profile over the middle half,
    cells L // 4 ... L - L // 4 - 1 (all of them when L < 4). The quarter at each end holds the
    boundary layers (an exponential one at one end in the low- and high-density phases, the
    maximal-current phase's power-law tails at both), so the middle is the bulk's value."""
    profile = np.asarray(profile, np.float64)
    cut = profile.size // 4
    middle = profile[cut : profile.size - cut]
    return float(middle.mean()) if middle.size else float("nan")


def statistics(spec) -> tuple[str, ...]:
    """The per-run statistics a sweep of ``spec`` keeps: observables.SCALARS, and on an open road
    :data:`OPEN_STATISTICS` after them."""
    return (*SCALARS, *(OPEN_STATISTICS if spec.open else ()))


@dataclass(frozen=True)
class PointResult:
    curve: int
    point: int
    replica: int
    params: ModelParameters
    summary: Summary
    local: tuple | None = None  # (density, flow) float64[time tile, cell tile]: SweepSpec.local_tiles
    lane: WordLane | None = None  # the ensemble word and lane it ran in; None: the scalar kernel


@dataclass
class SweepResult:
    """Everything a sweep measured, as plain arrays (C curves, P points, R replicas).

    Attributes
    ----------
    spec : SweepSpec
    scalars : dict of str to float64[C, P, R]
        Every statistic of ``engine.measure.observables.SCALARS`` per run (NaN where not run),
        and on an open road those of :data:`OPEN_STATISTICS` (:func:`statistics`).
    seeds : uint64[C, P, R]
        The seed of every run.
    speed_counts : int64[C, P, vmax_max + 1]
        Speed-class counts pooled over replicas.
    space_gap_counts : int64[C, P, 11], time_gap_counts : int64[C, P, 12]
        Space-gap and time-gap class counts pooled over replicas.
    completed : bool[C, P, R]
        Which runs finished (all True unless the sweep was cancelled).
    elapsed : float
        Wall time in seconds.
    local : dict
        (c, p, r) -> (density, flow): each finished run's Edie tiles (float64[time tile, cell
        tile] each), when the spec asks for ``local_tiles``: the local (k, q) points beside the
        global ones.
    backend : dict or None
        Where it ran, when that was recorded (the app's sweeps): ``Backend.describe()`` with
        ``threads`` (what a sweep sidecar's ``backend``, ``workers`` and ``threads`` say).
    word_seeds : uint64[C, P, R], lanes : int64[C, P, R]
        The ensemble word's seed and the lane each run ran in (engine.sweep.words): with them,
        engine.simulation.WordLane re-runs it alone; lane ``NO_LANE`` (and word seed 0) for a run
        of the scalar kernel or not run.
    """

    spec: SweepSpec
    scalars: dict
    seeds: np.ndarray
    speed_counts: np.ndarray
    space_gap_counts: np.ndarray
    time_gap_counts: np.ndarray
    completed: np.ndarray
    elapsed: float = 0.0
    local: dict = field(default_factory=dict)
    backend: dict | None = None
    word_seeds: np.ndarray | None = None
    lanes: np.ndarray | None = None

    def __post_init__(self):
        shape = self.completed.shape
        if self.word_seeds is None:
            self.word_seeds = np.zeros(shape, np.uint64)
        if self.lanes is None:
            self.lanes = np.full(shape, NO_LANE, np.int64)

    def lane(self, c: int, j: int, r: int) -> WordLane | None:
        """The word and lane run (c, j, r) ran in, None for the scalar kernel (or not run)."""
        lane = int(self.lanes[c, j, r])
        return None if lane == NO_LANE else WordLane(int(self.word_seeds[c, j, r]), lane)

    @property
    def in_words(self) -> bool:
        """Whether any run ran in an ensemble word."""
        return bool((self.lanes != NO_LANE).any())

    @classmethod
    def empty(cls, spec: SweepSpec) -> SweepResult:
        c, p, r = len(spec.curves), len(spec.vehicles), spec.replicas
        vmax = max(spec.curve_params(i).vmax for i in range(c))
        return cls(
            spec=spec,
            scalars={name: np.full((c, p, r), np.nan) for name in statistics(spec)},
            seeds=spec.seeds.copy(),  # the seeds of spec.tasks()
            speed_counts=np.zeros((c, p, vmax + 1), np.int64),
            space_gap_counts=np.zeros((c, p, len(SPACE_GAP_CLASSES)), np.int64),
            time_gap_counts=np.zeros((c, p, len(TIME_GAP_CLASSES)), np.int64),
            completed=np.zeros((c, p, r), bool),
        )

    def add(self, res: PointResult) -> None:
        c, j, r = res.curve, res.point, res.replica
        s = res.summary
        for name in SCALARS:
            self.scalars[name][c, j, r] = getattr(s, name)
        if s.road is not None and "bulk_density" in self.scalars:
            o = s.road
            for name, value in (("density", o.density), ("bulk_density", bulk_density(o.profile)),
                                ("entry_rate", o.entry_rate), ("exit_rate", o.exit_rate),
                                ("upstream_rate", o.upstream_rate)):  # fmt: skip
                self.scalars[name][c, j, r] = value
        self.speed_counts[c, j, : s.speed_counts.size] += s.speed_counts
        self.space_gap_counts[c, j] += s.space_gap_counts
        self.time_gap_counts[c, j] += s.time_gap_counts
        self.completed[c, j, r] = True
        if res.local is not None:
            self.local[c, j, r] = res.local
        if res.lane is not None:
            self.word_seeds[c, j, r] = res.lane.word_seed
            self.lanes[c, j, r] = res.lane.lane

    @property
    def complete(self) -> bool:
        return bool(self.completed.all())

    @property
    def densities(self) -> np.ndarray:
        return self.spec.densities

    @property
    def statistics(self) -> tuple[str, ...]:
        """The names of :attr:`scalars`, in order (:func:`statistics`)."""
        return statistics(self.spec)

    def mean(self, name: str) -> np.ndarray:
        """float64[C, P]: the replica mean of a statistic (NaN for points with no finished run)."""
        a = self.scalars[name]
        done = self.completed
        with np.errstate(invalid="ignore"):
            total = np.where(done, a, 0.0).sum(axis=2)
            count = done.sum(axis=2)
            return np.where(count > 0, total / np.maximum(count, 1), np.nan)

    def sem(self, name: str) -> np.ndarray:
        """float64[C, P]: standard error of the replica mean (NaN with fewer than 2 replicas)."""
        a = np.where(self.completed, self.scalars[name], np.nan)
        count = self.completed.sum(axis=2)
        with np.errstate(invalid="ignore"), _quiet():
            sd = np.nanstd(a, axis=2, ddof=1)
        return np.where(count > 1, sd / np.sqrt(np.maximum(count, 1)), np.nan)

    def probabilities(self, quantity: str) -> np.ndarray:
        """float64[C, P, classes]: class probabilities of 'speed', 'space_gap' or 'time_gap'."""
        counts = {
            "speed": self.speed_counts,
            "space_gap": self.space_gap_counts,
            "time_gap": self.time_gap_counts,
        }[quantity]
        total = counts.sum(axis=2, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(total > 0, counts / np.maximum(total, 1), np.nan)

    def classes(self, quantity: str) -> tuple[str, ...]:
        if quantity == "speed":
            return speed_classes(self.speed_counts.shape[2] - 1)
        return SPACE_GAP_CLASSES if quantity == "space_gap" else TIME_GAP_CLASSES


class _quiet:
    """Silence numpy's 'degrees of freedom' RuntimeWarning for all-NaN slices."""

    def __enter__(self):
        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)
