"""Values derived from measured curves: capacity, critical density, backward wave speed, regimes.

The GUI draws these on its plots and the tests check them against the paper; both call this
module, so a derived value is computed one way only. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import units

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


def capacity(k, q) -> tuple[float, float]:
    """(critical density, capacity flow): the point of maximum flow of a (k, q) curve."""
    k, q = _finite(k, q)
    if k.size == 0:
        return float("nan"), float("nan")
    i = int(np.argmax(q))
    return float(k[i]), float(q[i])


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

    @property
    def kmh(self) -> float:
        return float(units.speed_kmh(self.slope))


def congested_wave_speed(k, q, k_min: float | None = None, k_max: float = 0.95) -> WaveSpeed:
    """Regress the congested branch q(k) on k in [k_min, k_max].

    By default ``k_min`` is the density of maximum flow plus 0.05 (clear of the capacity drop).
    """
    k, q = _finite(k, q)
    if k_min is None:
        k_min = capacity(k, q)[0] + 0.05
    mask = (k >= k_min) & (k <= k_max)
    kk, qq = k[mask], q[mask]
    if kk.size < 3:
        raise ValueError("need at least 3 points on the congested branch")
    a = np.vstack([kk, np.ones_like(kk)]).T
    coef, res, *_ = np.linalg.lstsq(a, qq, rcond=None)
    dof = kk.size - 2
    sigma2 = float(res[0]) / dof if res.size and dof > 0 else 0.0
    stderr = float(np.sqrt(sigma2 / np.sum((kk - kk.mean()) ** 2)))
    return WaveSpeed(float(coef[0]), float(coef[1]), stderr, (float(kk.min()), float(kk.max())), kk.size)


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
        depth = np.array([m2[np.argmin(np.abs(k - x))] / (x * (1 - x) / segment_length) for x in found])
    return np.sort(found[np.argsort(depth, kind="stable")[:3]])


def regimes(transitions) -> list[tuple[str, float, float]]:
    """(name, k_from, k_to) of the regimes FFT, DCT, DAT, HCT between three transition densities."""
    t = list(transitions)
    if len(t) != 3:
        raise ValueError(f"need the three transition densities, got {len(t)}")
    edges = [0.0, *t, 1.0]
    return [(REGIMES[i][0], edges[i], edges[i + 1]) for i in range(4)]
