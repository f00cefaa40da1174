"""The open road's driver: every model's rule (engine.kernels.zoo) on a road of L cells with an
entry, an exit and an optional on-ramp, as docs/conventions.md ("Open roads") specifies; the
pure-Python twin is engine/kernels/open_naive.py.

State: the vehicles live in buffers ``x``, ``v``, ``aux`` (int32[C]) at indices ``span[0]`` ..
``span[0] + span[1] - 1`` in road order (the most upstream first; ``span[2]`` counts the vehicles an
on-ramp merged), with one free slot after them
for the *ghost* (the virtual leader of the front vehicle: a standing vehicle at cell L when the
exit is blocked, one far ahead at vmax when it is open). A vehicle enters below the first index
(the buffers are re-centred when there is no room: :func:`_room`), leaves from the last, so a step
costs no shifting; an on-ramp's merge shifts the vehicles upstream of it by one.

The parallel rules run through engine.kernels.zoo's ``_step`` on the n + 1 vehicles (the ghost
last) with a ring so long that nothing wraps; the sequential schemes (the TASEP's random and
backward-ordered updates, Emmerich-Rank) have their own steps here, as their exact solutions define
the boundaries.

Must not import Qt, pyqtgraph or vdrgui. After changing a helper of engine.kernels.vdr or zoo,
clear Numba's caches (``find . -name '*.nbi' -delete``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from engine.kernels.layout import (
    BOUNDARY_COLUMNS,
    BOUNDARY_ENTERED,
    BOUNDARY_EXITED,
    BOUNDARY_VEHICLES,
    DRAW_ENTRY,
    DRAW_EXIT,
    DRAW_RAMP,
    OPEN_COLUMNS,
    OPEN_ENTRY_GAP,
    OPEN_GHOST,
    OPEN_RAMP_END,
    OPEN_RAMP_START,
    RATE_ALPHA,
    RATE_BETA,
    RATE_COLUMNS,
    RATE_RAMP,
    ROAD_COLUMNS,
    ROAD_GREEN,
    ROAD_LIGHT,
    ROAD_OFFSET,
    ROAD_RED,
    ROAD_ZONE_END,
    ROAD_ZONE_START,
    ROAD_ZONE_VMAX,
)
from engine.kernels.vdr import (
    DETAIL_COLUMNS,
    PT_BOUNDARY,
    PT_UP,
    SERIES_COLUMNS,
    SERIES_M2_NUMERATOR,
    SERIES_STOPPED,
    SERIES_SUM_SPEED,
    SERIES_ZERO_GAP,
    STREAM_FAST,
    _rules_fast_body,
    empty_local,
    local_after,
    noise_bits,
    noise_scale,
    step_keys,
)
from engine.kernels.zoo import (
    CASE_FIRED,
    DETAIL_CASE,
    DETAIL_GAP,
    DETAIL_V_DET,
    RULE_ER,
    RULE_STCA,
    RULE_TASEP,
    RULE_VDR,
    UPDATE_PARALLEL,
    UPDATE_RANDOM_SEQUENTIAL,
    _bits,
    _er_cap,
    _gaps,
    _scale,
    _step,
    _threshold,
    render_row,
)

#: The per-vehicle record's columns past engine.kernels.zoo's DETAIL_*: each vehicle's cell and
#: speed after the step (a cell past the road's end: it left), by its index in state t - 1.
DETAIL_X_AFTER, DETAIL_V_AFTER = 3, 4
OPEN_DETAIL_COLUMNS = 5

#: The ring the parallel rules are given on an open road: so long that nothing wraps.
_LONG = np.int64(1 << 30)
_LONG32 = np.int32(1 << 30)


def capacity(cells: int, length: int) -> int:
    """Buffer slots an open road of ``cells`` cells needs for vehicles of ``length`` cells: twice
    the most it can hold, the ghost, and room for L + 1 entries in a random-sequential step."""
    return 2 * (cells // length + 2) + cells + 2


@njit(nogil=True, cache=True, inline="always")
def _fires(stream, key, k1, k2, t, c, p):
    """Draw number ``c`` of step ``t`` is below p (probability p: never for 0, always for 1)."""
    return noise_bits(stream, key, k1, k2, t, c) < np.uint64(np.ceil(p * noise_scale(stream)))


@njit(nogil=True, cache=True)
def _room(x, v, aux, span, need):
    """At least ``need`` free slots below the vehicles: otherwise move them to the middle."""
    s, n = span[0], span[1]
    if s >= need:
        return
    cap = x.shape[0]
    new = (cap - n - 1) // 2
    if new <= s:
        return
    for j in range(n - 1, -1, -1):
        x[new + j] = x[s + j]
        v[new + j] = v[s + j]
        aux[new + j] = aux[s + j]
    span[0] = new


@njit(nogil=True, cache=True, inline="always")
def _entry_speed(x, s, n, length, vmax, by_gap):
    """The speed of a vehicle entering at cell 0: vmax, or the gap's (vmax with none ahead)."""
    if by_gap == 0 or n == 0:
        return vmax
    return min(vmax, x[s] - length)


@njit(nogil=True, cache=True)
def _inject(x, v, aux, span, length, vmax, by_gap):
    """A vehicle at cell 0 below the first (the caller made room)."""
    speed = _entry_speed(x, span[0], span[1], length, vmax, by_gap)
    span[0] -= 1
    span[1] += 1
    s = span[0]
    x[s] = 0
    v[s] = speed
    aux[s] = 0


@njit(nogil=True, cache=True)
def _merge(x, v, aux, span, cells, length, vmax, start, end):
    """An on-ramp's vehicle into the longest run of empty cells of [start, end) (the most
    downstream of equal ones) if it holds one: its rear at the run's first cell + (run - length)
    // 2, at the speed its gap allows. Returns 1 if it merged."""
    s, n = span[0], span[1]
    best_len, best_at, best_k = 0, 0, 0  # the run, its first cell, the index of the vehicle after it
    prev_end = 0  # the first cell after the vehicle before the run (0: the road's start)
    k = 0
    while k <= n:
        nxt = x[s + k] if k < n else cells  # the next vehicle's rear (the end of the road)
        lo = max(prev_end, start)
        hi = min(nxt, end)
        if hi - lo >= best_len and hi - lo > 0:
            best_len, best_at, best_k = hi - lo, lo, k
        if k < n:
            prev_end = x[s + k] + length
            if prev_end >= end:
                break
        k += 1
    if best_len < length:
        return 0
    at = best_at + (best_len - length) // 2
    ahead = x[s + best_k] - at - length if best_k < n else vmax
    # the vehicles upstream of the run move down by one slot
    for j in range(best_k):
        x[s - 1 + j] = x[s + j]
        v[s - 1 + j] = v[s + j]
        aux[s - 1 + j] = aux[s + j]
    span[0] = s - 1
    span[1] = n + 1
    i = s - 1 + best_k
    x[i] = at
    v[i] = min(vmax, ahead)
    aux[i] = 0
    return 1


@njit(nogil=True, cache=True)
def _road_caps(x, g, s, n, length, road, t):
    """The bottlenecks on the rule's gaps (no wrapping): a red light's stop line b is a standing
    vehicle for the nearest vehicle whose front is below b; a slow zone caps its vehicles' gaps."""
    light = road[ROAD_LIGHT]
    if light >= 0 and n > 0 and (t - 1 + road[ROAD_OFFSET]) % (road[ROAD_RED] + road[ROAD_GREEN]) < road[ROAD_RED]:
        for i in range(n - 1, -1, -1):
            front = x[s + i] + length - 1
            if front < light:
                g[i] = min(g[i], light - 1 - front)
                break
    start = road[ROAD_ZONE_START]
    if start >= 0:
        end, cap = road[ROAD_ZONE_END], road[ROAD_ZONE_VMAX]
        for i in range(n):
            front = x[s + i] + length - 1
            if start <= front < end and g[i] > cap:
                g[i] = cap


@njit(nogil=True, cache=True)
def _parallel(rule, x, v, aux, g, g_rule, dist, span, cells, length, vmax, prm, stream, key, t, detail, xi_out,
              road, ends, rates, k1, k2, fast, thr_stopped, thr_moving, want_gaps, want_distance):
    """One step of a parallel rule on ``g``, the gaps of state t - 1 (every vehicle's to the next,
    the front one's to the ghost; ``g_rule`` its copy with the bottlenecks' caps when the road has
    any); ``fast``: the VDR-TCA's own hot loop (engine.kernels.vdr, two-level noise on the fast
    stream, no bottleneck, no record: bit for bit engine.kernels.zoo's rule), which reads the gaps
    from the cells (``g`` then only ``want_gaps``). Returns (entered, exited, the distance the
    vehicles travelled inside the road (``want_distance``, else 0))."""
    s, n = span[0], span[1]
    ghost = s + n
    if _fires(stream, key, k1, k2, t, DRAW_EXIT, rates[RATE_BETA]):
        x[ghost], v[ghost] = cells + OPEN_GHOST, vmax
    else:
        x[ghost], v[ghost] = cells, 0
    aux[ghost] = 0
    inject = (n == 0 or x[s] >= length) and _fires(stream, key, k1, k2, t, DRAW_ENTRY, rates[RATE_ALPHA])
    if want_gaps or not fast:
        _gaps(x[s : ghost + 1], _LONG, length, g[: n + 1])  # (the ghost's own: 0, below)
        g[n] = 0
    travelled = 0
    if fast:  # the vehicles 0 .. n - 1, each leader read before it moves, the ghost the last's
        travelled = _rules_fast_body(x[s : ghost + 1], v[s : ghost + 1], dist, _LONG32, np.int32(vmax),
                                     thr_stopped, thr_moving, k1, k2, None)[0]  # fmt: skip
    else:
        gaps = g
        if g_rule.shape[0] > 0:
            g_rule[: n + 1] = g[: n + 1]
            _road_caps(x, g_rule, s, n, length, road, t)
            gaps = g_rule
        _step(rule, x[s : ghost + 1], v[s : ghost + 1], aux[s : ghost + 1], gaps[: n + 1], dist[: n + 1], _LONG,
              length, vmax, prm, stream, key, t, detail, xi_out)  # fmt: skip
        if want_distance:
            for i in range(n):
                travelled += dist[i]
    kept = n
    past = 0
    while kept > 0 and x[s + kept - 1] + length - 1 >= cells:
        past += x[s + kept - 1] + length - 1 - cells
        kept -= 1
    span[1] = kept
    entered = 0
    if inject:
        _inject(x, v, aux, span, length, vmax, ends[OPEN_ENTRY_GAP])
        entered = 1
    # inside the road: less the cells past its end, plus an entering vehicle's front at cell length - 1
    return entered, n - kept, (travelled - past + entered * (length - 1)) if want_distance else 0


@njit(nogil=True, cache=True)
def _backward(rule, x, v, aux, dist, span, cells, length, vmax, prm, stream, key, t, detail, xi_out, rates,
              ends, k1, k2):
    """One backward-ordered step (the TASEP's, p = prm[0]; Emmerich-Rank's): the exit's draw, the
    vehicles from the front down on their live gaps, then the entry on the live state."""
    s, n = span[0], span[1]
    lead = cells + OPEN_GHOST if _fires(stream, key, k1, k2, t, DRAW_EXIT, rates[RATE_BETA]) else cells
    thr = np.uint64(np.ceil(prm[0] * noise_scale(stream)))
    want = detail.shape[0] > 0
    travelled = 0
    kept = n
    for i in range(n - 1, -1, -1):
        b = s + i
        gap = lead - x[b] - length
        vi = v[b]
        if rule == RULE_ER:
            vd = vi + 1 if (vi < vmax and vi < gap) else vi
            case = 1 if vd > vi else 2
            if gap <= 10 and _er_cap(gap) < vd:
                vd = _er_cap(gap)
                case = 0
        else:
            vd = min(vi + 1, gap, vmax)
            case = 0 if vd < vi else (1 if vd > vi else 2)
        bits = noise_bits(stream, key, k1, k2, t, i)
        fired = vd > 0 and bits < thr
        if want:
            detail[i, DETAIL_GAP] = gap
            detail[i, DETAIL_V_DET] = vd
            detail[i, DETAIL_CASE] = case + (CASE_FIRED if fired else 0)
            xi_out[i] = np.float64(bits) / noise_scale(stream)
        speed = vd - 1 if fired else vd
        front = x[b] + length - 1
        travelled += min(speed, cells - front)
        dist[i] = speed
        v[b] = speed
        x[b] += speed
        if x[b] + length - 1 >= cells:
            kept = i  # it left (the ones ahead of it left before)
        else:
            lead = x[b]
    span[1] = kept
    entered = 0
    if (kept == 0 or x[s] >= length) and _fires(stream, key, k1, k2, t, DRAW_ENTRY, rates[RATE_ALPHA]):
        _inject(x, v, aux, span, length, vmax, ends[OPEN_ENTRY_GAP])
        entered = 1
        travelled += length - 1
    return entered, n - kept, travelled


@njit(nogil=True, cache=True)
def _random_sequential(x, v, aux, occ, moved, span, cells, vmax, prm, stream, key, t, detail, xi_out, rates, ends,
                       k1, k2):
    """One random-sequential TASEP step: L + 1 picks among the entry and the L cells (vehicles of
    one cell). ``occ[c]`` is the buffer index of the vehicle at cell c, -1 for none; ``moved``
    (by buffer index, zero where a vehicle may be or enter) receives the cells each one hopped.
    ``stream`` None: the fast stream, known when compiled (engine.kernels.zoo's ``_bits``); a pick's
    second and third draws are made only where they are read (counter-based: the same numbers)."""
    s0, n0 = span[0], span[1]
    first, top = s0, s0 + n0 - 1  # the buffer indices of the most upstream and the front vehicle
    picks = cells + 1
    scale = _scale(stream)
    per = 1.0 / scale  # (2**-B: u = bits * per is exactly bits / 2**B)
    thr = _threshold(prm[0], stream)
    thr_alpha = _threshold(rates[RATE_ALPHA], stream)
    thr_beta = _threshold(rates[RATE_BETA], stream)
    by_gap = ends[OPEN_ENTRY_GAP]
    want = detail.shape[0] > 0
    if want:
        for i in range(n0):
            detail[i, DETAIL_GAP] = -1
            detail[i, DETAIL_V_DET] = v[s0 + i]
            detail[i, DETAIL_CASE] = 3  # not updated (yet)
            xi_out[i] = 0.0
    entered = exited = travelled = 0
    for j in range(picks):
        u = np.float64(_bits(stream, key, k1, k2, t, j)) * per
        k = min(np.int64(u * picks), cells)
        if k == 0:
            if occ[0] < 0 and _bits(stream, key, k1, k2, t, picks + j) < thr_alpha:
                speed = vmax if by_gap == 0 or top < first else min(vmax, x[first] - 1)
                first -= 1
                x[first], v[first], aux[first] = 0, speed, 0
                if top < first:
                    top = first
                occ[0] = first
                entered += 1
            continue
        b = occ[k - 1]
        if b < 0:
            continue
        xb = x[b]
        if b != top:
            gap = x[b + 1] - xb - 1
        elif _bits(stream, key, k1, k2, t, 2 * picks + j) < thr_beta:
            gap = OPEN_GHOST
        else:
            gap = cells - 1 - xb
        vi = v[b]
        vd = min(vi + 1, gap, vmax)
        bits = _bits(stream, key, k1, k2, t, picks + j)
        fired = vd > 0 and bits < thr
        i = b - s0
        if want and 0 <= i < n0:
            detail[i, DETAIL_GAP] = gap
            detail[i, DETAIL_V_DET] = vd
            detail[i, DETAIL_CASE] = (0 if vd < vi else (1 if vd > vi else 2)) + (CASE_FIRED if fired else 0)
            xi_out[i] = np.float64(bits) / scale
        speed = vd - 1 if fired else vd
        v[b] = speed
        if speed == 0:
            continue
        travelled += min(speed, cells - xb)
        occ[xb] = -1
        moved[b] += speed
        x[b] = xb + speed
        if xb + speed >= cells:
            top -= 1
            exited += 1
        else:
            occ[xb + speed] = b
    span[0], span[1] = first, top - first + 1
    return entered, exited, travelled


@njit(nogil=True, cache=True)
def _local_after(x, dist, lo, s0, n0, by_buffer, ups, t, length, cells, local):
    """The point detectors and the tiles after a step, by engine.kernels.vdr's ``local_after`` on
    the vehicles of state t - 1 where the step left them (those that left past the end too, their
    slots kept; the tiles count them up to the road's end) and, from buffer index ``lo`` below
    them, those that entered at cell 0 in a random-sequential step (they may hop in it; in the
    other steps an entering vehicle, placed after the moves, is not in the step's sums), on a ring
    too long to wrap. ``dist``: the cells each moved, by its index in state t - 1 (or by buffer
    index, ``by_buffer``: the random-sequential step); each detector's nearest vehicle upstream
    was ``ups`` (an index in state t - 1, -1: none)."""
    lmeta, lpoints, ltimes, lwindows, lrecords, lspent, ltravelled, linverse, lcolumn = local
    shift = s0 - lo
    n = shift + n0
    moved = np.empty(n, np.int32)
    for k in range(n):
        if by_buffer:
            moved[k] = dist[lo + k]
        else:
            moved[k] = dist[k - shift] if k >= shift else 0
    for d in range(lpoints.shape[0]):
        up = ups[d] + shift
        lpoints[d, PT_UP] = up if up >= 0 else n - 1  # (none upstream: the front one, which crosses nothing)
    local_after(x[lo : s0 + n0], moved, t, length, _LONG, lmeta, lpoints, ltimes, lwindows, lrecords, lspent,
                ltravelled, linverse, lcolumn, cells)  # fmt: skip


@njit(nogil=True, cache=True)
def _m2_open(x, s, n, cells, nsegments):
    """sum over the segments of (L n_l - N)^2 for the n vehicles on the road (in order: each
    segment's count from a binary search for its first cell)."""
    seglen = cells // nsegments
    road = x[s : s + n]
    total = 0
    below = 0
    for seg in range(nsegments):
        upto = np.searchsorted(road, (seg + 1) * seglen) if seg < nsegments - 1 else n
        d = nsegments * (upto - below) - n
        total += d * d
        below = upto
    return total


@njit(nogil=True, cache=True)
def advance(
    rule,
    x,
    v,
    aux,
    span,
    cells,
    length,
    vmax,
    prm,
    stream,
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
    road,
    ends,
    rates,
    boundary,
    profile,
    local,
):
    """Advance the open road by ``nsteps`` steps of ``rule`` (engine.kernels.zoo's ``RULE_*``).

    ``x``, ``v``, ``aux`` (int32[C], C >= :func:`capacity`) and ``span`` (int64[3]: the first index,
    the number of vehicles and the on-ramp's merges so far, updated) hold the state; ``cells`` is L. The measurements are
    those of engine.kernels.zoo.advance (series, joint counts without the front vehicle, history,
    the per-vehicle record of a single step, rows by the index in state t - 1) plus ``boundary``
    (int64[nsteps, BOUNDARY_COLUMNS] or empty: entered, exited, vehicles after each step) and
    ``profile`` (int64[L] or empty: + 1 for every cell a vehicle occupies after each step);
    ``local``: the point detectors, their records and the tiles as engine.kernels.vdr's
    ``local_after`` measures them (:func:`_local_after`).
    ``road`` (int64[ROAD_COLUMNS]) holds the light and the slow zone, ``ends``
    (int64[OPEN_COLUMNS]) the entry speed and the on-ramp, ``rates`` (float64[RATE_COLUMNS]) alpha,
    beta and the on-ramp's rate.
    """
    cap = x.shape[0]
    g = np.empty(cap, np.int32)
    bottlenecks = road[ROAD_LIGHT] >= 0 or road[ROAD_ZONE_START] >= 0
    g_rule = np.empty(cap if bottlenecks else 0, np.int32)
    # the VDR-TCA's own hot loop where it applies (_parallel): p' two-level, the fast stream
    lmeta, lpoints, ltimes, lwindows, lrecords, lspent, ltravelled, linverse, lcolumn = local
    want_local = lpoints.shape[0] > 0 or lspent.shape[0] > 0
    ups = np.zeros(lpoints.shape[0], np.int64)
    fast = rule == RULE_VDR and stream == STREAM_FAST and not bottlenecks and not want_local
    for speed in range(2, vmax + 1):
        fast = fast and prm[speed] == prm[1]
    scale = noise_scale(stream)
    thr_stopped = np.uint32(np.ceil(prm[0] * scale)) if fast else np.uint32(0)
    thr_moving = np.uint32(np.ceil(prm[min(1, vmax)] * scale)) if fast else np.uint32(0)
    dist = np.empty(cap, np.int32)
    scheme = np.int64(prm[1]) if rule == RULE_TASEP else UPDATE_PARALLEL
    sequential = rule == RULE_ER or scheme != UPDATE_PARALLEL
    random_seq = rule == RULE_TASEP and scheme == UPDATE_RANDOM_SEQUENTIAL
    occ = np.full(cells if random_seq else 0, -1, np.int64)
    want_series = series.shape[0] > 0
    want_pre = joint_pre.shape[0] > 0
    want_post = joint_post.shape[0] > 0
    want_history = history.shape[0] > 0
    want_boundary = boundary.shape[0] > 0
    want_profile = profile.shape[0] > 0
    ramp_start = ends[OPEN_RAMP_START]
    for step in range(nsteps):
        t = t0 + step + 1
        k1, k2 = step_keys(key, t)
        _room(x, v, aux, span, cells + 2 if random_seq else 2)
        if random_seq:
            occ[:] = -1
            for i in range(span[1]):
                occ[x[span[0] + i]] = span[0] + i
        s0, n0 = span[0], span[1]
        if want_local:  # each detector's nearest vehicle upstream in state t - 1 (-1: none)
            for d in range(lpoints.shape[0]):
                ups[d] = np.searchsorted(x[s0 : s0 + n0], lpoints[d, PT_BOUNDARY] - length + 1) - 1
        if want_pre and sequential:  # the gaps of state t - 1, by index (the parallel step's are its own)
            _gaps(x[s0 : s0 + n0], _LONG, length, g[:n0])
        if random_seq:
            if want_local:
                dist[s0 - cells - 1 : s0 + n0] = 0
            if stream == STREAM_FAST:  # (the fast stream's draws compiled in)
                entered, exited, travelled = _random_sequential(
                    x, v, aux, occ, dist, span, cells, vmax, prm, None, key, t, detail, xi_out, rates, ends, k1, k2
                )
            else:
                entered, exited, travelled = _random_sequential(
                    x, v, aux, occ, dist, span, cells, vmax, prm, stream, key, t, detail, xi_out, rates, ends, k1, k2
                )
        elif sequential:
            entered, exited, travelled = _backward(
                rule, x, v, aux, dist, span, cells, length, vmax, prm, stream, key, t, detail, xi_out, rates, ends,
                k1, k2,
            )
        else:
            entered, exited, travelled = _parallel(
                rule if rule != RULE_TASEP else RULE_STCA, x, v, aux, g, g_rule, dist, span, cells, length, vmax,
                prm, stream, key, t, detail, xi_out, road, ends, rates, k1, k2, fast and detail.shape[0] == 0,
                thr_stopped, thr_moving, want_pre, want_series,
            )
        if want_local:
            _local_after(x, dist, span[0] if random_seq else s0, s0, n0, random_seq, ups, t, length, cells, local)
        if detail.shape[0] > 0 and detail.shape[1] >= OPEN_DETAIL_COLUMNS:  # (the slots of those that left keep them)
            for i in range(n0):
                detail[i, DETAIL_X_AFTER] = x[s0 + i]
                detail[i, DETAIL_V_AFTER] = v[s0 + i]
        if want_pre:  # (v(t), g(t - 1)) of the vehicles that had a leader on the road: they stay on it,
            # at their buffer index (an entry goes below them)
            for i in range(min(n0 - 1, n0 - exited)):
                joint_pre[v[s0 + i], g[i]] += 1
        if ramp_start >= 0 and _fires(stream, key, k1, k2, t, DRAW_RAMP, rates[RATE_RAMP]):
            _room(x, v, aux, span, 1)
            merged = _merge(x, v, aux, span, cells, length, vmax, ramp_start, ends[OPEN_RAMP_END])
            entered += merged
            span[2] += merged
        s, n = span[0], span[1]
        if want_series:
            stopped = zeros = 0
            for i in range(n - 1):
                stopped += v[s + i] == 0
                zeros += x[s + i + 1] - x[s + i] == length
            if n > 0:
                stopped += v[s + n - 1] == 0
            series[step, SERIES_SUM_SPEED] = travelled
            series[step, SERIES_STOPPED] = stopped
            series[step, SERIES_ZERO_GAP] = zeros
            series[step, SERIES_M2_NUMERATOR] = _m2_open(x, s, n, cells, nsegments)
        if want_post:
            for i in range(n - 1):
                joint_post[v[s + i], x[s + i + 1] - x[s + i] - length] += 1
        if want_boundary:
            boundary[step, BOUNDARY_ENTERED] = entered
            boundary[step, BOUNDARY_EXITED] = exited
            boundary[step, BOUNDARY_VEHICLES] = n
        if want_profile:
            for i in range(n):
                for c in range(length):
                    profile[x[s + i] + c] += 1
        if want_history:
            render_row(x[s : s + n], v[s : s + n], length, history[t % history.shape[0]])


def empty_boundary() -> np.ndarray:
    return np.zeros((0, BOUNDARY_COLUMNS), np.int64)


def empty_profile() -> np.ndarray:
    return np.zeros(0, np.int64)


def warm_up() -> None:
    """Compile (or load from cache) the driver on a tiny road. Safe to call from any thread."""
    cells = 6
    cap = capacity(cells, 1)
    x, v, aux = (np.zeros(cap, np.int32) for _ in range(3))
    span = np.array([cap // 2, 0, 0], np.int64)
    for stream in (0, 1):
        advance(
            RULE_STCA, x, v, aux, span, cells, 1, 2, np.zeros(10, np.float64), stream, np.uint64(1), 0, 1,
            np.zeros((1, SERIES_COLUMNS), np.int64), np.zeros((3, cells), np.int64), np.zeros((3, cells), np.int64),
            2, np.zeros((2, cells), np.uint8), np.zeros((2, DETAIL_COLUMNS), np.int64), np.zeros(2, np.float64),
            np.full(ROAD_COLUMNS, -1, np.int64), np.full(OPEN_COLUMNS, -1, np.int64),
            np.zeros(RATE_COLUMNS, np.float64), np.zeros((1, BOUNDARY_COLUMNS), np.int64), np.zeros(cells, np.int64),
            empty_local(),
        )
