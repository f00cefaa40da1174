"""Values derived from measured curves: capacity, critical density, backward wave speed, regimes,
the hysteresis loop, and the bounds every curve of a model stays within.

The GUI draws these on its plots and the tests check them against the paper; both call this
module, so a derived value is computed one way only. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine import units

#: The paper's four traffic regimes of the p0 = 0, p = 1 case, in order of density.
REGIMES = (
    ("FFT", "free-flowing traffic"),
    ("DCT", "dilutely congested traffic"),
    ("DAT", "densely advancing traffic"),
    ("HCT", "heavily congested traffic"),
)


def _finite(k, y):
    k, y = np.asarray(k, np.float64), np.asarray(y, np.float64)
    mask = np.isfinite(k) & np.isfinite(y)
    return k[mask], y[mask]


def is_extreme_case(params) -> bool:
    """Whether ``params`` are the VDR-TCA's in the paper's extreme case p0 = 0, p = 1: the one
    with the four regimes of :data:`REGIMES` (no other model has them)."""
    return params.model == "vdr-tca" and params.p0 == 0.0 and params.p == 1.0


def flow_bound(vmax: int, length: int = 1, sequential: bool = False) -> float:
    """The largest flow (vehicles/step per cell) at any density with maximum speed ``vmax`` and
    vehicles of ``length`` cells: under a parallel update no vehicle is faster than vmax
    (q <= k vmax) nor than its gap (the speeds sum to at most the K - N length empty cells:
    q <= 1 - k length), so q <= vmax / (vmax + length), reached at k = 1 / (vmax + length). A
    sequential update (engine.models: Model.sequential) lets a platoon move as a block into the
    room its leader left, and only q <= k vmax <= vmax / length holds."""
    return vmax / length if sequential else vmax / (vmax + length)


def speed_bound(vmax: int) -> float:
    """The largest space-mean speed (cells/step) at any density: vmax."""
    return float(vmax)


def capacity_index(k, q) -> int:
    """The index into ``k`` and ``q`` of the point of maximum flow (the first of equal maxima;
    points where k or q is not finite are ignored), or -1 when there is no finite point."""
    k, q = np.asarray(k, np.float64), np.asarray(q, np.float64)
    ok = np.isfinite(k) & np.isfinite(q)
    if not ok.any():
        return -1
    return int(np.argmax(np.where(ok, q, -np.inf)))


def capacity(k, q) -> tuple[float, float]:
    """(critical density, capacity flow): the point of maximum flow of a (k, q) curve."""
    i = capacity_index(k, q)
    if i < 0:
        return float("nan"), float("nan")
    return float(np.asarray(k)[i]), float(np.asarray(q)[i])


def nearest_point(densities, k: float) -> int:
    """The index of the density nearest to ``k`` (the first of two as near)."""
    return int(np.argmin(np.abs(np.asarray(densities, np.float64) - k)))


def hysteresis_arrows(k_free, q_free, k_jam, q_jam) -> list[tuple[str, float, float]]:
    """Where the paper's Fig. 3 marks the way round the hysteresis loop of a homogeneous (free)
    branch and a superjam branch, as ``(direction, k, q)``:

    - ``"rise"``: the point halfway (in points) up the homogeneous branch to its capacity;
    - ``"drop"``: at the capacity density, halfway down from the capacity to the superjam branch's
      first point beyond it (the capacity drop), when that branch goes beyond it;
    - ``"recovery"``: the middle one of the superjam branch's points between half the capacity
      density and the capacity density (back along the congested branch), when it has any.

    Empty when the homogeneous branch has no finite point. The points of a branch are taken in
    the order given (a sweep's order of densities).
    """
    i_cap = capacity_index(k_free, q_free)
    if i_cap < 0:
        return []
    k_free, q_free = np.asarray(k_free, np.float64), np.asarray(q_free, np.float64)
    k_jam, q_jam = np.asarray(k_jam, np.float64), np.asarray(q_jam, np.float64)
    kc = k_free[i_cap]
    out = [("rise", float(k_free[i_cap // 2]), float(q_free[i_cap // 2]))]
    after = np.flatnonzero(k_jam > kc)
    if after.size:
        out.append(("drop", float(kc), float((q_free[i_cap] + q_jam[after[0]]) / 2)))
    back = np.flatnonzero((k_jam < kc) & (k_jam > kc / 2))
    if back.size:
        i = back[back.size // 2]
        out.append(("recovery", float(k_jam[i]), float(q_jam[i])))
    return out


@dataclass(frozen=True)
class WaveSpeed:
    """A linear regression q = slope k + intercept over a congested branch.

    ``slope`` is the speed of the backward propagating waves in cells/step (negative backwards);
    ``stderr`` its standard error; ``k_range`` the densities used.
    """

    slope: float
    intercept: float
    stderr: float
    k_range: tuple[float, float]
    points: int
    cell_m: float = units.CELL_LENGTH_M

    @property
    def kmh(self) -> float:
        """The slope in km/h, in cells of ``cell_m`` metres (the model's)."""
        return float(units.speed_kmh(self.slope, self.cell_m))


def congested_wave_speed(
    k,
    q,
    k_min: float | None = None,
    k_max: float | None = None,
    cell_m: float = units.CELL_LENGTH_M,
    packing: float = 1.0,
) -> WaveSpeed:
    """Regress the congested branch q(k) on k in [k_min, k_max] (``cell_m``: the model's cell
    length, for :attr:`WaveSpeed.kmh`; ``packing``: its densest k, 1 / vehicle length).

    By default ``k_min`` is the density of maximum flow plus 5 % of the packing density (clear of
    the capacity drop) and ``k_max`` 95 % of it.
    A plateau of standstill (q = 0 at several densities beyond the last moving one: a model whose
    vehicles stop before the packing density, as Helbing-Schreckenberg's at g <= 1) is left out
    but for its first point: it is not a wave.
    """
    k, q = _finite(k, q)
    if k_min is None:
        k_min = capacity(k, q)[0] + 0.05 * packing
    if k_max is None:
        k_max = 0.95 * packing
    mask = (k >= k_min) & (k <= k_max)
    moving = k[q > 0]
    if moving.size and (k > moving.max()).sum() > 1:  # a plateau of q = 0: keep where it starts
        mask &= k <= k[k > moving.max()].min()
    kk, qq = k[mask], q[mask]
    if kk.size < 3:
        raise ValueError("need at least 3 points on the congested branch")
    a = np.vstack([kk, np.ones_like(kk)]).T
    coef, res, *_ = np.linalg.lstsq(a, qq, rcond=None)
    dof = kk.size - 2
    sigma2 = float(res[0]) / dof if res.size and dof > 0 else 0.0
    stderr = float(np.sqrt(sigma2 / np.sum((kk - kk.mean()) ** 2)))
    return WaveSpeed(
        float(coef[0]), float(coef[1]), stderr, (float(kk.min()), float(kk.max())), kk.size, cell_m
    )


def m2_transitions(k, m2, segment_length: int | None = None, threshold: float = 0.02) -> np.ndarray:
    """Densities where the order parameter M2 drops to (near) zero: the regime transitions.

    A transition is an interior local minimum of M2 (k = 0 and k = 1 are trivially homogeneous and
    excluded) that is small on the curve's own scale:

    - with ``segment_length`` (K / L cells), M2 is compared with k (1 - k) / segment_length, the
      variance of a segment's density for vehicles placed at random; a minimum counts when it is
      below ``threshold`` times that (``threshold`` 0.25 works on grids that miss the exact
      transition densities, e.g. k = 0.33 for 1/3 on K = 1000);
    - without it, a minimum counts when it is at most ``threshold`` times the curve's largest M2.
    """
    k, m2 = _finite(k, m2)
    order = np.argsort(k)
    k, m2 = k[order], m2[order]
    interior = (k > 0) & (k < 1)
    if segment_length is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(interior, m2 / np.where(interior, k * (1 - k) / segment_length, 1.0), np.inf)
        small = scale <= threshold
    else:
        top = float(m2[interior].max()) if interior.any() else 0.0
        small = m2 <= threshold * top
    out = []
    for i in range(1, k.size - 1):
        if interior[i] and small[i] and m2[i] <= m2[i - 1] and m2[i] <= m2[i + 1]:
            out.append(k[i])
    return np.array(out)


def regime_transitions(k, m2, segment_length: int) -> np.ndarray | None:
    """The three transition densities of the p0 = 0, p = 1 case from its M2 curve, or None.

    Takes the interior local minima of M2 that are small on the random-placement scale (see
    :func:`m2_transitions`, threshold 0.25) and keeps the three deepest of them, in order of k.
    On grids that contain the exact transition densities these are 1/3, 0.4 and 2/3 with M2 = 0;
    on others they are the grid points nearest to them.
    """
    k, m2 = _finite(k, m2)
    if k.size == 0 or k.min() > 0.25 or k.max() < 0.75:
        return None  # the curve does not reach into all four regimes
    found = m2_transitions(k, m2, segment_length, threshold=0.25)
    found = found[found >= 0.1]  # set aside region I's small drop at very low density, as the paper does
    if found.size < 3:
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.array([m2[nearest_point(k, x)] / (x * (1 - x) / segment_length) for x in found])
    return np.sort(found[np.argsort(depth, kind="stable")[:3]])


def regimes(transitions) -> list[tuple[str, float, float]]:
    """(name, k_from, k_to) of the regimes FFT, DCT, DAT, HCT between three transition densities."""
    t = list(transitions)
    if len(t) != 3:
        raise ValueError(f"need the three transition densities, got {len(t)}")
    edges = [0.0, *t, 1.0]
    return [(REGIMES[i][0], edges[i], edges[i + 1]) for i in range(4)]


#: Points a curve needs measured before its regime transitions are looked for.
TRANSITION_MIN_POINTS = 10


def curve_regime_transitions(result, curve: int) -> np.ndarray | None:
    """The regime transitions of one curve of a ``SweepResult`` (:func:`regime_transitions` on
    its measured points, segments of K / L cells), or None: the curve is not the extreme case
    (:func:`is_extreme_case`), has fewer than :data:`TRANSITION_MIN_POINTS` points measured, or
    does not show the transitions."""
    spec = result.spec
    done = result.completed[curve].any(axis=1)
    if not is_extreme_case(spec.curve_params(curve)) or done.sum() < TRANSITION_MIN_POINTS:
        return None
    segment_length = spec.base.cells // spec.measurement.segments
    return regime_transitions(result.densities[done], result.mean("m2")[curve][done], segment_length)
