"""The VDR-TCA rule set R1-R4 and the per-step measurements, as Numba kernels.

This module is the only place where the rules live (:func:`_rule_r2`, :func:`_rule_r3` and the
noise draw of :func:`uniform_bits`). Kernels are private to the engine: they assume clean,
validated input (see :mod:`engine.parameters`) and write into preallocated arrays.

State layout: ``x`` (int32[N]) are the cells of the vehicles in ring order, i.e. the leader of
vehicle ``i`` is vehicle ``(i + 1) % N``; ``v`` (int32[N]) their speeds. Vehicles never overtake, so
the order is kept forever and index ``i`` labels a vehicle for the whole run. Read from any
vehicle, the positions are sorted (one wrap-around), which M2 uses to count segments by binary
search instead of a pass over all vehicles.

Randomness is counter based: the uniform number xi drawn by R3 for vehicle ``i`` in step ``t``
(1-based) is output number ``t * 2**32 + i`` of the SplitMix64 generator started at ``key``, with
its upper 53 bits m giving xi = m / 2**53 in [0, 1). It depends on nothing else, so a run is
reproducible from its seed, independent of thread count and chunking, any earlier state can be
recomputed exactly, and every vehicle's draw is independent of the others' — the vehicle loop has
no carried state and LLVM vectorises it. R3 fires when xi < p', which is tested exactly as
m < ceil(p' * 2**53) on integers.

Each step runs as a few branch-free passes over the vehicle arrays: the gaps, the rules (the
vectorised hot loop), then only the measurements asked for.

Must not import Qt, pyqtgraph or vdrgui; keep every helper the kernels call in this module
(Numba's cache does not see changes across modules).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Columns of the per-step series a kernel writes (int64 counts, exact).
SERIES_SUM_SPEED = 0  # sum of v_i(t)
SERIES_STOPPED = 1  # number of vehicles with v_i(t) = 0
SERIES_ZERO_GAP = 2  # number of vehicles with an occupied cell right ahead after the move
SERIES_M2_NUMERATOR = 3  # sum over segments of (L n_l - N)^2
SERIES_COLUMNS = 4

# Columns of the per-vehicle record of a single detailed step.
DETAIL_GAP = 0  # space gap g_s(t-1) used by R2
DETAIL_V_R2 = 1  # speed after R2
DETAIL_R3_FIRED = 2  # 1 if xi < p' (R3 applied), else 0
DETAIL_COLUMNS = 3

_TWO53 = 9007199254740992.0


@njit(nogil=True, cache=True, inline="always")
def uniform_bits(key, t, i):
    """m in [0, 2**53): the noise of vehicle ``i`` in step ``t``; xi = m / 2**53."""
    counter = (np.uint64(t) << np.uint64(32)) | np.uint64(i)
    z = key + (counter + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return z >> np.uint64(11)


@njit(nogil=True, cache=True, inline="always")
def uniform(key, t, i):
    """xi in [0, 1) for vehicle ``i`` in step ``t`` (see module docstring)."""
    return np.float64(uniform_bits(key, t, i)) * (1.0 / _TWO53)


@njit(nogil=True, cache=True, inline="always")
def _rule_r2(v_prev, gap, vmax):
    """R2: accelerate by one, but not beyond the gap nor vmax."""
    return min(v_prev + 1, gap, vmax)


@njit(nogil=True, cache=True, inline="always")
def _rule_r3(v_r2, fired):
    """R3: slow down by one when the noise fired, never below zero."""
    return v_r2 - (fired & (v_r2 > 0))


@njit(nogil=True, cache=True)
def _thresholds(prow, out):
    """ceil(p' * 2**53) for every previous speed: R3 fires when the noise bits are below it."""
    for v in range(prow.shape[0]):
        out[v] = np.uint64(np.ceil(prow[v] * _TWO53))


@njit(nogil=True, cache=True)
def _gaps(x, gap, ncells):
    n = x.shape[0]
    for i in range(n - 1):
        g = x[i + 1] - x[i] - np.int32(1)
        gap[i] = g + ncells * (g < 0)
    if n > 0:
        g = x[0] - x[n - 1] - np.int32(1)
        gap[n - 1] = g + ncells * (g < 0)


@njit(nogil=True, cache=True)
def _rules_two_level(x, v, gap, ncells, vmax, thr_stopped, thr_moving, key, t):
    """R1-R4 for every vehicle when p' takes two values (p0 for v = 0, p for v > 0): the hot loop.

    Returns (sum of new speeds, number stopped)."""
    sum_speed = 0
    stopped = 0
    for i in range(x.shape[0]):
        v_prev = v[i]
        thr = thr_stopped if v_prev == 0 else thr_moving  # R1
        v_new = _rule_r3(_rule_r2(v_prev, gap[i], vmax), uniform_bits(key, t, i) < thr)
        v[i] = v_new
        x_new = x[i] + v_new  # R4
        x[i] = x_new - ncells * (x_new >= ncells)
        sum_speed += v_new
        stopped += v_new == 0
    return sum_speed, stopped


@njit(nogil=True, cache=True)
def _rules_by_speed(x, v, gap, ncells, vmax, thr, key, t, detail, xi_out):
    """R1-R4 with one p' per previous speed (the general VDR), optionally recording each rule."""
    want_detail = detail.shape[0] > 0
    sum_speed = 0
    stopped = 0
    for i in range(x.shape[0]):
        v_prev = v[i]
        bits = uniform_bits(key, t, i)
        fired = bits < thr[v_prev]  # R1 chooses the threshold
        v_r2 = _rule_r2(v_prev, gap[i], vmax)
        v_new = _rule_r3(v_r2, fired)
        if want_detail:
            detail[i, 0] = gap[i]
            detail[i, 1] = v_r2
            detail[i, 2] = 1 if fired else 0
            xi_out[i] = np.float64(bits) * (1.0 / _TWO53)
        v[i] = v_new
        x_new = x[i] + v_new
        x[i] = x_new - ncells * (x_new >= ncells)
        sum_speed += v_new
        stopped += v_new == 0
    return sum_speed, stopped


@njit(nogil=True, cache=True)
def _rotation(x, hint):
    """Index of the vehicle at the smallest cell (x is ascending from there, cyclically).

    ``hint`` is last step's answer; it stays right until a vehicle wraps around the ring."""
    n = x.shape[0]
    if n == 0 or x[0] <= x[n - 1]:
        return 0
    if 0 < hint < n and x[hint - 1] > x[hint]:
        return hint
    lo, hi = 0, n - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if x[mid] > x[n - 1]:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(nogil=True, cache=True)
def _index_below(x, start, stop, c, hint):
    """Index of the first entry >= c in the ascending slice x[start:stop], searched outwards
    from ``hint`` (last step's answer: vehicles move a few cells per step, so it is usually
    right or next door), by binary search when the hint is far off."""
    if start <= hint <= stop:
        i = hint
        for _ in range(8):
            if i > start and x[i - 1] >= c:
                i -= 1
            elif i < stop and x[i] < c:
                i += 1
            else:
                return i
    lo, hi = start, stop
    while lo < hi:
        mid = (lo + hi) >> 1
        if x[mid] < c:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(nogil=True, cache=True)
def _m2_numerator(x, ncells, nsegments, hints):
    """sum over the L segments of (L n_l - N)^2, the n_l counted at the segment boundaries of
    the sorted positions. ``hints`` (int64[2 L + 1]) keeps the boundary indices and the
    rotation between calls."""
    n = x.shape[0]
    r = _rotation(x, hints[2 * nsegments])
    if hints[2 * nsegments] != r:  # another vehicle has the smallest cell: old hints are off
        hints[:] = -1
        hints[2 * nsegments] = r
    seglen = ncells // nsegments
    total = 0
    below_prev = 0
    for seg in range(1, nsegments + 1):
        c = seg * seglen
        a = _index_below(x, r, n, c, hints[2 * seg - 2])
        b = _index_below(x, 0, r, c, hints[2 * seg - 1])
        hints[2 * seg - 2], hints[2 * seg - 1] = a, b
        below = (a - r) + b
        d = nsegments * (below - below_prev) - n
        total += d * d
        below_prev = below
    return total


@njit(nogil=True, cache=True)
def _zero_gaps(x, ncells):
    """Vehicles with an occupied cell right ahead (the pairs counted by M1), after the move."""
    n = x.shape[0]
    count = 0
    for i in range(n - 1):
        g = x[i + 1] - x[i] - np.int32(1)
        count += (g + ncells * (g < 0)) == 0
    if n > 0:
        g = x[0] - x[n - 1] - np.int32(1)
        count += (g + ncells * (g < 0)) == 0
    return count


@njit(nogil=True, cache=True)
def _count_pairs(joint, v, gap):
    """joint[v_i, gap_i] += 1 for every vehicle (a scatter: kept out of the vectorised loops)."""
    for i in range(v.shape[0]):
        joint[v[i], gap[i]] += 1


@njit(nogil=True, cache=True)
def advance(
    x,
    v,
    ncells,
    vmax,
    ptable,
    key,
    t0,
    nsteps,
    series,
    joint_pre,
    joint_post,
    nsegments,
    history,
    detail,
    xi_out,
):
    """Advance the ring by ``nsteps`` synchronous R1-R4 updates, measuring each step.

    Parameters
    ----------
    x, v : int32[N]
        Positions (ring order) and speeds; updated in place.
    ncells, vmax : int
        K and the maximum speed.
    ptable : float64[R, vmax + 1]
        p' by previous speed; row ``s`` is used in the ``s``-th step of this call when R > 1,
        row 0 for every step when R == 1.
    key : uint64
        Noise stream key.
    t0 : int
        Steps already done; this call performs steps ``t0 + 1 .. t0 + nsteps``.
    series : int64[nsteps, SERIES_COLUMNS] or int64[0, SERIES_COLUMNS]
        Per-step counts after R4 (see ``SERIES_*``); skipped when empty.
    joint_pre : int64[vmax + 1, K] or int64[0, 0]
        Accumulates counts of (v(t), g_s(t-1)) pairs; skipped when empty.
    joint_post : int64[vmax + 1, K] or int64[0, 0]
        Accumulates counts of (v(t), g_s(t)) pairs; skipped when empty.
    nsegments : int
        L, for the M2 numerator (must divide K).
    history : uint8[H, K] or uint8[0, 1]
        Ring buffer of configurations: after step t, row ``t % H`` holds 0 for an empty cell and
        1 + v for a vehicle at speed v. Skipped when empty.
    detail : int64[N, DETAIL_COLUMNS] or int64[0, DETAIL_COLUMNS]
        Per-vehicle record of the last step performed (see ``DETAIL_*``); skipped when empty.
    xi_out : float64[N] or float64[0]
        The xi drawn for each vehicle in the last step performed; filled together with ``detail``.
    """
    n = x.shape[0]
    k32 = np.int32(ncells)
    vmax32 = np.int32(vmax)
    gap = np.empty(n, np.int32)
    thr = np.empty(vmax + 1, np.uint64)
    m2_hints = np.full(2 * nsegments + 1, -1, np.int64)
    per_step_rows = ptable.shape[0] > 1
    want_series = series.shape[0] > 0
    want_pre = joint_pre.shape[0] > 0
    want_post = joint_post.shape[0] > 0
    want_history = history.shape[0] > 0
    want_detail = detail.shape[0] > 0
    for s in range(nsteps):
        t = t0 + s + 1
        if s == 0 or per_step_rows:
            _thresholds(ptable[s if per_step_rows else 0], thr)
            two_level = True
            for vv in range(2, vmax + 1):
                two_level = two_level and thr[vv] == thr[1]
        _gaps(x, gap, k32)
        if two_level and not want_detail:
            sum_speed, stopped = _rules_two_level(x, v, gap, k32, vmax32, thr[0], thr[1], key, t)
        else:
            sum_speed, stopped = _rules_by_speed(x, v, gap, k32, vmax32, thr, key, t, detail, xi_out)
        if want_pre:
            _count_pairs(joint_pre, v, gap)
        if want_post:
            _gaps(x, gap, k32)
            _count_pairs(joint_post, v, gap)
        if want_series:
            series[s, 0] = sum_speed
            series[s, 1] = stopped
            series[s, 2] = _zero_gaps(x, k32)
            series[s, 3] = _m2_numerator(x, ncells, nsegments, m2_hints)
        if want_history:
            row = t % history.shape[0]
            history[row, :] = 0
            for i in range(n):
                history[row, x[i]] = 1 + v[i]


@njit(nogil=True, cache=True)
def render_row(x, v, out):
    """Write the configuration into ``out`` (uint8[K]): 0 empty, 1 + v a vehicle at speed v."""
    out[:] = 0
    for i in range(x.shape[0]):
        out[x[i]] = 1 + v[i]


def empty_series() -> np.ndarray:
    return np.zeros((0, SERIES_COLUMNS), np.int64)


def empty_joint() -> np.ndarray:
    return np.zeros((0, 0), np.int64)


def empty_history() -> np.ndarray:
    return np.zeros((0, 1), np.uint8)


def empty_detail() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, DETAIL_COLUMNS), np.int64), np.zeros(0, np.float64)


def warm_up() -> None:
    """Compile (or load from cache) every kernel on a tiny lattice. Safe to call from any thread."""
    x = np.array([0, 3], np.int32)
    v = np.array([1, 0], np.int32)
    for ptable in (np.zeros((1, 3), np.float64), np.array([[0.0, 0.5, 0.2]])):
        advance(
            x,
            v,
            6,
            2,
            ptable,
            np.uint64(1),
            0,
            1,
            np.zeros((1, SERIES_COLUMNS), np.int64),
            np.zeros((3, 6), np.int64),
            np.zeros((3, 6), np.int64),
            2,
            np.zeros((2, 6), np.uint8),
            np.zeros((2, DETAIL_COLUMNS), np.int64),
            np.zeros(2, np.float64),
        )
    render_row(x, v, np.zeros(6, np.uint8))
