"""The rules of the model zoo (every model but the VDR-TCA, whose tuned kernel is
:mod:`engine.kernels.vdr`), as Numba kernels, and their per-step measurements.

One driver, :func:`advance`, steps any of them: per step it computes every vehicle's gap, calls
the model's rule (chosen by its code, ``RULE_*``; engine.models gives each model its code and its
parameter vector ``prm``), which sets the new speeds and moves the vehicles, then measures what was
asked for, exactly as :func:`engine.kernels.vdr.advance` does (the same series columns, joint counts,
history rows and per-vehicle record), so that Simulation, runs and sweeps treat every model alike.

State layout as in engine.kernels.vdr: ``x`` (int32[N]) the cells of the vehicles in ring order (the
leader of ``i`` is ``(i + 1) % N``), ``v`` (int32[N]) their speeds, plus ``aux`` (int32[N]), one
integer of state per vehicle for the models that need one (the brake light of the brake-light
model, BJH's "has waited once"). A vehicle is ``length`` cells long: it occupies x .. x + length - 1
and its gap is the empty cells ahead of its front, g = x_leader - x - length (mod K); a lone vehicle
has g = K - length.

Randomness: the streams of engine.kernels.vdr (counter based, keyed by the run's seed). The d-th
uniform a rule draws for vehicle ``i`` in step ``t`` is number ``c = d N + i`` of step t (for the
random-sequential update, the j-th pick is c = j and its hop draw c = N + j). A model with one draw
per vehicle therefore draws exactly what the VDR kernel draws: the STCA here is bit for bit the
VDR-TCA with p0 = p. A probability p fires when the draw's bits m satisfy m < ceil(p 2**B), i.e.
xi < p, so p = 0 never fires and p = 1 always does. engine/kernels/zoo_naive.py is the pure-Python twin.

Distance and speed: the series' first column is the distance travelled in the step (the sum of the
vehicles' displacements), which is the sum of the new speeds for every parallel rule; for the
random-sequential update (a vehicle may hop several times in one step) and for Cochinos' rule (a
vehicle moves with one speed and keeps another) the two differ, and the flow is the distance.

Must not import Qt, pyqtgraph or vdrgui. It uses the noise and M2 helpers of engine.kernels.vdr:
Numba's cache does not notice a change there, so after changing them clear the caches
(``find . -name '*.nbi' -delete``) before testing this module.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload

from engine.kernels.layout import (
    ROAD_COLUMNS,
    ROAD_GREEN,
    ROAD_LIGHT,
    ROAD_OFFSET,
    ROAD_RED,
    ROAD_ZONE_END,
    ROAD_ZONE_START,
    ROAD_ZONE_VMAX,
    RULES,
    UPDATES,
)
from engine.kernels.vdr import (
    _TWO31,
    DETAIL_COLUMNS,
    SERIES_COLUMNS,
    SERIES_ZERO_GAP,
    STREAM_FAST,
    empty_local,
    fast_bits,
    local_after,
    noise_bits,
    noise_scale,
    record_step,
    step_keys,
)

# Rule codes (engine.kernels.layout.RULES: the zoo's entries name their rule there).
RULE_STCA = RULES["stca"].code  # Nagel-Schreckenberg; with p = 0 the deterministic NaSch and rule 184
RULE_CRUISE = RULES["cruise"].code  # STCA with cruise control, and VDR with cruise control (reconstructed)
RULE_FI = RULES["fi"].code  # Fukui-Ishibashi
RULE_TT = RULES["tt"].code  # Takayasu-Takayasu, original (deterministic, vmax = 1)
RULE_TT_MOD = RULES["tt-mod"].code  # Takayasu-Takayasu, modified (stochastic)
RULE_TOCA = RULES["toca"].code  # time-oriented CA
RULE_BJH = RULES["bjh"].code  # Benjamin-Johnson-Hui slow-to-start
RULE_TASEP = RULES["tasep"].code  # TASEP / NaSch in one of three update schemes
RULE_ER = RULES["er"].code  # Emmerich-Rank (TCA+'s backward-sequential scheme)
RULE_COCHINOS = RULES["cochinos"].code  # Cochinos' TCA (as TCA+ defines it)
RULE_VE = RULES["ve"].code  # velocity-effect model (Li, Wu, Jiang 2001)
RULE_HS = RULES["hs"].code  # Helbing-Schreckenberg (multi-cell)
RULE_BL = RULES["bl"].code  # brake-light model (Knospe et al. 2000, multi-cell)
RULE_KKW = RULES["kkw"].code  # Kerner-Klenov-Wolf (multi-cell)
RULE_VDR = RULES["vdr"].code  # the VDR-TCA (engine.kernels.vdr is its fast kernel; this one runs it on a road)

# TASEP update schemes (prm[1]: engine.kernels.layout.UPDATES).
UPDATE_PARALLEL = UPDATES.index("parallel")
UPDATE_RANDOM_SEQUENTIAL = UPDATES.index("random-sequential")
UPDATE_BACKWARD_SEQUENTIAL = UPDATES.index("backward-sequential")

# The per-vehicle record (the ``detail`` columns; DETAIL_COLUMNS = 3 as engine.kernels.vdr).
DETAIL_GAP = 0  # the gap the rule read (the live gap for the sequential updates)
DETAIL_V_DET = 1  # the speed before the random part of the rule
DETAIL_CASE = 2  # the rule's case (engine.models: Model.cases), + 16 when its noise fired
CASE_FIRED = 16

#: Emmerich-Rank's gap-velocity matrix: ER_MATRIX[g, v] for g <= 10, v <= 5.
ER_MATRIX = np.array(
    [[0, 0, 0, 0, 0, 0], [0, 1, 1, 1, 1, 1], [0, 1, 2, 2, 2, 2], [0, 1, 2, 3, 3, 3]]
    + [[0, 1, 2, 3, 4, 4]] * 6
    + [[0, 1, 2, 3, 4, 5]],
    np.int32,
)
#: Helbing-Schreckenberg's optimal velocity V(g), g = 0 .. 37 (V(g) = 15 beyond).
HS_OPTIMAL = np.array(
    [0, 0, 1, 1, 2, 2] + list(range(3, 11)) + [11, 11, 12, 12, 12] + [13] * 5 + [14] * 13 + [15],
    np.int32,
)


# ``stream`` is the stream's code (engine.kernels.vdr.STREAM_*), or None for the fast stream known
# when the rules are compiled: the hot path (no record, fast stream) is compiled without the test
# of the stream in the vehicle loop, which made it about 1.7 times slower.


def _threshold(p, stream):
    """ceil(p 2**B): a draw with bits m fires p when m is below it."""


@overload(_threshold)
def _threshold_impl(p, stream):
    if isinstance(stream, types.NoneType):
        return lambda p, stream: np.uint64(np.ceil(p * _TWO31))
    return lambda p, stream: np.uint64(np.ceil(p * noise_scale(stream)))  # (the same for the fast code)


def _scale(stream):
    """2**B of the stream: xi = m / 2**B."""


@overload(_scale)
def _scale_impl(stream):
    if isinstance(stream, types.NoneType):
        return lambda stream: _TWO31
    return lambda stream: noise_scale(stream)


def _bits(stream, key, k1, k2, t, c):
    """The bits m of draw number ``c`` of step ``t`` (uint64)."""


@overload(_bits)
def _bits_impl(stream, key, k1, k2, t, c):
    if isinstance(stream, types.NoneType):
        return lambda stream, key, k1, k2, t, c: np.uint64(fast_bits(np.uint32(c), k1, k2))
    return lambda stream, key, k1, k2, t, c: noise_bits(stream, key, k1, k2, t, c)


@njit(nogil=True, cache=True, inline="always")
def _wrap(x, ncells):
    return x - ncells if x >= ncells else x


def _record(detail, xi_out, i, g, v_det, case, fired, bits, stream):
    """Vehicle i's row of the per-vehicle record; nothing at all when ``detail`` is None (the
    rules are compiled twice: with the record, for the inspector's step, and without, where
    the unused cases and draws cost nothing -- a run-time test of the record in the vehicle loop
    made the loops up to ten times slower)."""


@overload(_record)
def _record_impl(detail, xi_out, i, g, v_det, case, fired, bits, stream):
    if isinstance(detail, types.NoneType):
        return lambda detail, xi_out, i, g, v_det, case, fired, bits, stream: None

    def record(detail, xi_out, i, g, v_det, case, fired, bits, stream):
        detail[i, DETAIL_GAP] = g
        detail[i, DETAIL_V_DET] = v_det
        detail[i, DETAIL_CASE] = case + (CASE_FIRED if fired else 0)
        xi_out[i] = np.float64(bits) / noise_scale(stream)

    return record


@njit(nogil=True, cache=True)
def _gaps(x, ncells, length, out):
    """out[i] = empty cells ahead of vehicle i (K - length for a lone vehicle). The last vehicle,
    whose leader is vehicle 0, apart: with it in the loop LLVM does not vectorise (3x slower)."""
    n = x.shape[0]
    for i in range(n - 1):
        g = x[i + 1] - x[i] - length
        out[i] = g + ncells if g < 0 else g
    if n > 0:
        g = x[0] - x[n - 1] - length
        out[n - 1] = g + ncells if g < 0 else g


@njit(nogil=True, cache=True)
def _move_all(x, v, ncells):
    for i in range(x.shape[0]):
        x[i] = _wrap(x[i] + v[i], ncells)


# -- single-cell rules, parallel update ---------------------------------------------------------
# Each reads the gaps ``g`` of state t, sets v to the speeds of t + 1 and moves every vehicle.


@njit(nogil=True, cache=True)
def _stca(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """R1 v = min(v + 1, g, vmax); R2 with prob p: v = max(v - 1, 0); move. Cases: 0 brakes to
    the gap, 1 accelerates, 2 keeps its speed (vmax, or the gap)."""
    thr = _threshold(prm[0], stream)
    for i in range(x.shape[0]):
        bits = _bits(stream, key, k1, k2, t, i)
        fired = bits < thr
        vd = min(v[i] + 1, g[i], vmax)
        case = 0 if vd < v[i] else (1 if vd > v[i] else 2)
        _record(detail, xi_out, i, g[i], vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired and vd > 0 else vd
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _vdr(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """The VDR-TCA's R1-R4: p' = prm[v] by the previous speed (p0 when stopped, p otherwise), R2
    v = min(v + 1, g, vmax), R3 with prob p': v = max(v - 1, 0), R4 move; the same draws as
    engine.kernels.vdr, so bit for bit its result. Cases as the STCA's."""
    for i in range(x.shape[0]):
        bits = _bits(stream, key, k1, k2, t, i)
        fired = bits < _threshold(prm[v[i]], stream)
        vd = min(v[i] + 1, g[i], vmax)
        case = 0 if vd < v[i] else (1 if vd > v[i] else 2)
        _record(detail, xi_out, i, g[i], vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired and vd > 0 else vd
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _cruise(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """STCA-CC and VDR-CC: a vehicle at vmax with g >= vmax keeps vmax, without noise (case 3);
    every other one follows the STCA with p' = prm[0] when stopped (VDR-CC's p0; STCA-CC passes
    p) and prm[1] otherwise."""
    thr_stopped = _threshold(prm[0], stream)
    thr_moving = _threshold(prm[1], stream)
    for i in range(x.shape[0]):
        bits = _bits(stream, key, k1, k2, t, i)
        if v[i] == vmax and g[i] >= vmax:
            _record(detail, xi_out, i, g[i], vmax, 3, False, bits, stream)
            continue
        fired = bits < (thr_stopped if v[i] == 0 else thr_moving)
        vd = min(v[i] + 1, g[i], vmax)
        case = 0 if vd < v[i] else (1 if vd > v[i] else 2)
        _record(detail, xi_out, i, g[i], vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired and vd > 0 else vd
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _fukui_ishibashi(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """v = min(vmax, g) at once; a vehicle at vmax is delayed by one with prob p. Cases: 0
    limited by the gap, 1 at vmax."""
    thr = _threshold(prm[0], stream)
    for i in range(x.shape[0]):
        bits = _bits(stream, key, k1, k2, t, i)
        vd = min(vmax, g[i])
        fired = vd == vmax and bits < thr
        _record(detail, xi_out, i, g[i], vd, 1 if vd == vmax else 0, fired, bits, stream)
        v[i] = vd - 1 if fired else vd
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _takayasu(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """Original T^2: v = min(v, g); a stopped vehicle starts (v = 1) only with g >= 2. Cases: 0
    stops or stays stopped, 1 starts, 2 keeps moving."""
    for i in range(x.shape[0]):
        vd = min(v[i], g[i])
        start = vd == 0 and g[i] >= 2
        if start:
            vd = 1
        case = 1 if start else (2 if vd > 0 else 0)
        _record(detail, xi_out, i, g[i], vd, case, False, np.uint64(0), stream)
        v[i] = vd
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _takayasu_modified(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """Stochastic T^2: a stopped vehicle with g = 1 starts with prob 1 - p_t (draw 0; case 0
    waits, 1 starts); else v = min(v + 1, g, vmax) (case 2); then NaSch noise p (draw 1)."""
    n = x.shape[0]
    thr_small = _threshold(prm[1], stream)
    thr = _threshold(prm[0], stream)
    for i in range(n):
        bits = _bits(stream, key, k1, k2, t, n + i)
        if v[i] == 0 and g[i] == 1:
            start_bits = _bits(stream, key, k1, k2, t, i)
            vd = 0 if start_bits < thr_small else 1
            case = vd
        else:
            vd = min(v[i] + 1, g[i], vmax)
            case = 2
        fired = vd > 0 and bits < thr
        _record(detail, xi_out, i, g[i], vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired else vd
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _toca(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """TOCA: R1 with prob p_ac accelerate if v < vmax and g > v H (draw 0); R2 v = min(v, g);
    R3 with prob p_dc slow by one if v > 0 and g < v H (draw 1, v the new speed); R4 v <= vmax.
    Cases: 0 accelerates, 1 brakes to the gap, 2 keeps its speed (before R3)."""
    n = x.shape[0]
    h, thr_ac, thr_dc = prm[0], _threshold(prm[1], stream), _threshold(prm[2], stream)
    for i in range(n):
        vi, gi = v[i], g[i]
        vd = vi
        if vi < vmax and gi > vi * h and _bits(stream, key, k1, k2, t, i) < thr_ac:
            vd = vi + 1
        vd = min(vd, gi)
        case = 0 if vd > vi else (1 if vd < vi else 2)
        bits = _bits(stream, key, k1, k2, t, n + i)
        fired = vd > 0 and gi < vd * h and bits < thr_dc
        _record(detail, xi_out, i, gi, vd, case, fired, bits, stream)
        v[i] = min(vd - 1 if fired else vd, vmax)
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _bjh(x, v, aux, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """BJH: a stopped vehicle at its first opportunity to start (g >= 1, not waited yet: aux = 0)
    waits one step with prob p_s (draw 1; case 0, aux = 1); at its second it goes. Otherwise R1
    v = min(v + 1, vmax, g) (case 1), R2 NaSch noise p (draw 0). aux is reset when it moves."""
    n = x.shape[0]
    thr = _threshold(prm[0], stream)
    thr_slow = _threshold(prm[1], stream)
    for i in range(n):
        bits = _bits(stream, key, k1, k2, t, i)
        if v[i] == 0 and g[i] >= 1 and aux[i] == 0 and _bits(stream, key, k1, k2, t, n + i) < thr_slow:
            aux[i] = 1
            _record(detail, xi_out, i, g[i], 0, 0, False, bits, stream)
            v[i] = 0
            continue
        vd = min(v[i] + 1, vmax, g[i])
        fired = vd > 0 and bits < thr
        _record(detail, xi_out, i, g[i], vd, 1, fired, bits, stream)
        v[i] = vd - 1 if fired else vd
        if v[i] > 0:
            aux[i] = 0
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _cochinos(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out, dist):
    """Cochinos' TCA (TCA+): the vehicle moves with its speed cut to the gap (braking at once) and
    keeps, for the next step, that speed or one more when g > v + 1 (acceleration a step late).
    Cases: 0 brakes (or keeps the gap), 1 moves and will accelerate, 2 moves at its speed."""
    for i in range(x.shape[0]):
        vi, gi = v[i], g[i]
        keep = vi + 1 if (vi < vmax and gi > vi + 1) else vi
        move = vi
        case = 1 if keep > vi else 2
        if vi > gi - 1:
            move = gi
            keep = gi
            case = 0
        if move > vmax:
            move = vmax
            keep = vmax
        _record(detail, xi_out, i, gi, keep, case, False, np.uint64(0), stream)
        dist[i] = move
        v[i] = keep
    _move_all(x, dist, ncells)


@njit(nogil=True, cache=True)
def _velocity_effect(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """VE: v_anti = min(vmax - 1, v_l, max(0, g_l - 1)) from the leader's speed v_l and gap g_l
    at t; R1 v = min(v + 1, vmax); R2 v = min(v, g + v_anti); R3 NaSch noise p. Cases: 0 brakes,
    1 accelerates, 2 keeps its speed; 3 when it used the leader's anticipated move."""
    n = x.shape[0]
    thr = _threshold(prm[0], stream)
    v_first, g_first = v[0], g[0]
    for i in range(n):
        vl = v[i + 1] if i < n - 1 else v_first
        gl = g[i + 1] if i < n - 1 else g_first
        anti = min(vmax - 1, vl, max(0, gl - 1)) if n > 1 else 0
        bits = _bits(stream, key, k1, k2, t, i)
        vd = min(v[i] + 1, vmax, g[i] + anti)
        case = 3 if vd > g[i] else (0 if vd < v[i] else (1 if vd > v[i] else 2))
        fired = vd > 0 and bits < thr
        _record(detail, xi_out, i, g[i], vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired else vd
    _move_all(x, v, ncells)


# -- sequential updates -------------------------------------------------------------------------


@njit(nogil=True, cache=True, inline="always")
def _live_gap(x, i, ncells, length):
    n = x.shape[0]
    gap = x[i + 1 if i < n - 1 else 0] - x[i] - length
    return gap + ncells if gap < 0 else gap


@njit(nogil=True, cache=True)
def _first_at_lowest_cell(x):
    """Index of the vehicle at the lowest cell (the ring order starts there)."""
    best = 0
    for i in range(1, x.shape[0]):
        if x[i] < x[best]:
            best = i
    return best


@njit(nogil=True, cache=True)
def _tasep(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out, dist):
    """TASEP-like NaSch: v = min(v + 1, vmax, g) then with prob p one less (hop prob 1 - p for
    vmax = 1), in one of three schemes (prm[1]): parallel; random-sequential (N picks with
    replacement of a uniform vehicle, pick j draws c = j and its noise c = N + j, each move at
    once on the live gap); backward-ordered sequential (from the vehicle at the highest cell down
    to the one at the lowest, each on the live gap). Cases as the STCA, and 3 for a vehicle not
    picked in the step (the random-sequential update; a vehicle picked more than once shows its
    last update)."""
    n = x.shape[0]
    thr = _threshold(prm[0], stream)
    scheme = np.int64(prm[1])
    if scheme == UPDATE_PARALLEL:
        _stca(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
        for i in range(n):
            dist[i] = v[i]
        return
    for i in range(n):
        dist[i] = 0
        _record(detail, xi_out, i, g[i], v[i], 3, False, np.uint64(0), stream)  # not updated (yet)
    if n == 0:
        return
    start = _first_at_lowest_cell(x)
    lead_moved = 0  # backward-ordered: what this vehicle's leader, processed just before, moved
    for j in range(n):
        if scheme == UPDATE_RANDOM_SEQUENTIAL:
            pick = np.float64(_bits(stream, key, k1, k2, t, j)) / _scale(stream)
            i = min(np.int64(pick * n), n - 1)
            bits = _bits(stream, key, k1, k2, t, n + j)
            gi = _live_gap(x, i, ncells, 1)
        else:  # backward-ordered: the vehicle at the highest cell first
            i = start - 1 - j
            if i < 0:
                i += n
            bits = _bits(stream, key, k1, k2, t, i)
            gi = g[i] + lead_moved
        vd = min(v[i] + 1, gi, vmax)
        case = 0 if vd < v[i] else (1 if vd > v[i] else 2)
        fired = vd > 0 and bits < thr
        _record(detail, xi_out, i, gi, vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired else vd
        x[i] = _wrap(x[i] + v[i], ncells)
        dist[i] += v[i]
        lead_moved = v[i]


@njit(nogil=True, cache=True, inline="always")
def _er_cap(g):
    """The largest speed ER_MATRIX allows at gap g <= 10: M[g][v] = min(v, this)."""
    return g if g <= 3 else (4 if g <= 9 else 5)


@njit(nogil=True, cache=True, inline="always")
def _hs_optimal(g):
    """HS_OPTIMAL[min(g, 37)], as branches (a table lookup here was slower)."""
    if g <= 5:
        return g >> 1
    if g <= 13:
        return g - 3
    if g <= 15:
        return 11
    if g <= 18:
        return 12
    if g <= 23:
        return 13
    return 14 if g <= 36 else 15


@njit(nogil=True, cache=True)
def _emmerich_rank(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """Emmerich-Rank as TCA+ runs it: vehicles in turn upstream from the first (lowest cell) of
    those with the largest gap, each on its live gap (its leader already moved: TCA+'s gap plus
    the leader's new speed); R1 v + 1 if v < vmax and v < g; R2 v = M[g][v] for g <= 10; R3 noise
    p; moved at once. Cases: 0 the matrix slowed it, 1 it accelerated, 2 neither."""
    n = x.shape[0]
    if n == 0:
        return
    thr = _threshold(prm[0], stream)
    first = 0
    for i in range(1, n):
        if g[i] > g[first] or (g[i] == g[first] and x[i] < x[first]):
            first = i
    lead_moved = 0  # what the vehicle processed just before, the leader of this one, moved
    for j in range(n):
        i = first - j
        if i < 0:
            i += n
        gi = g[i] + lead_moved  # the live gap (TCA+: the gap plus the leader's new speed)
        vd = v[i] + 1 if (v[i] < vmax and v[i] < gi) else v[i]
        case = 1 if vd > v[i] else 2
        if gi <= 10 and _er_cap(gi) < vd:
            vd = _er_cap(gi)
            case = 0
        bits = _bits(stream, key, k1, k2, t, i)
        fired = vd > 0 and bits < thr
        _record(detail, xi_out, i, gi, vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired else vd
        x[i] = _wrap(x[i] + v[i], ncells)
        lead_moved = v[i]


# -- multi-cell rules, parallel update ----------------------------------------------------------


@njit(nogil=True, cache=True)
def _helbing_schreckenberg(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """HS: v += floor(lambda (V(g) - v)), at least 0, at most g (the clip TCA+ lacks); noise p.
    Cases: 0 slows towards V(g), 1 speeds up towards it, 2 at it."""
    thr = _threshold(prm[0], stream)
    lam = prm[1]
    for i in range(x.shape[0]):
        gi = g[i]
        target = _hs_optimal(gi)
        vd = v[i] + np.int32(np.floor(lam * (target - v[i])))
        vd = min(max(vd, 0), gi, vmax)
        case = 0 if vd < v[i] else (1 if vd > v[i] else 2)
        bits = _bits(stream, key, k1, k2, t, i)
        fired = vd > 0 and bits < thr
        _record(detail, xi_out, i, gi, vd, case, fired, bits, stream)
        v[i] = vd - 1 if fired else vd
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _brake_light(x, v, aux, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """Knospe et al. 2000 (aux = brake light b): p' = p_b if the leader's light is on and
    t_h = g / v < t_s = min(v, h), p_0 if v = 0, else p_d; R1 accelerate unless a light ahead and
    t_h < t_s (or its own light); R2 v = min(v, g + max(min(g_l, v_l) - gap_security, 0)), light
    on if it slowed; R3 with prob p' one less, light on if p' = p_b (prm[5] = 1: only if it slowed,
    as TCA+). prm = p_b, p_0, p_d, h, gap_security, tcaplus. Cases: 0 brakes, 1 accelerates, 2
    keeps its speed; + 3 when the light ahead made it cautious (p' = p_b)."""
    n = x.shape[0]
    p_b, p_0, p_d = prm[0], prm[1], prm[2]
    h, security, tcaplus = prm[3], np.int64(prm[4]), prm[5] != 0.0
    thr_b, thr_0, thr_d = _threshold(p_b, stream), _threshold(p_0, stream), _threshold(p_d, stream)
    v_first, g_first, b_first = v[0], g[0], aux[0]
    for i in range(n):
        vi, gi, bi = v[i], g[i], aux[i]
        vl = v[i + 1] if i < n - 1 else v_first
        gl = g[i + 1] if i < n - 1 else g_first
        bl = aux[i + 1] if i < n - 1 else b_first
        if n == 1:
            vl, gl, bl = 0, gi, 0
        t_s = min(np.float64(vi), h)
        # t_h < t_s: g / v < t_s, with t_h infinite when v = 0
        short = vi > 0 and gi < t_s * vi
        braking = bl == 1 and short
        thr = thr_b if braking else (thr_0 if vi == 0 else thr_d)
        vd = min(vi + 1, vmax) if ((bl == 0 and bi == 0) or not short) else vi
        anti = min(gl, vl) if n > 1 else 0
        vd = min(vd, gi + max(anti - security, 0))
        light = 1 if vd < vi else 0
        case = (0 if vd < vi else (1 if vd > vi else 2)) + (3 if braking else 0)
        bits = _bits(stream, key, k1, k2, t, i)
        fired = bits < thr
        _record(detail, xi_out, i, gi, vd, case, fired, bits, stream)
        new = max(vd - 1, 0) if fired else vd
        if fired and braking and (not tcaplus or new < vd):
            light = 1
        v[i] = new
        aux[i] = light
    _move_all(x, v, ncells)


@njit(nogil=True, cache=True)
def _kkw(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """Kerner-Klenov-Wolf (2002, as MovSim's KKW): free acceleration v_c = v + a when g > D - d
    (D = d + k v, so g > k v), otherwise v_c = v + a sign(v_l - v) (synchronisation);
    v~ = max(0, min(vfree, g, v_c)); one draw r: eta = -b if r < p_b (p_b = p0 at v = 0, else
    p), +a if r < p_b + p_a (p_a = p_a1 below v_p, else p_a2), else 0;
    v' = max(0, min(vfree, g, v~ + eta, v + a)). prm = a, b, k, p, p0, p_a1, p_a2, v_p, d_extra,
    tcaplus: TCA+'s form adds d_extra cells to D - d (its D0 = 60 cells against d = 15) and caps
    at v~ + a instead of v + a. Cases: 0 free, 1 synchronising."""
    n = x.shape[0]
    a, b, k = np.int64(prm[0]), np.int64(prm[1]), prm[2]
    thr_p, thr_p0 = _threshold(prm[3], stream), _threshold(prm[4], stream)
    p_a1, p_a2, v_p, extra, tcaplus = prm[5], prm[6], np.int64(prm[7]), prm[8], prm[9] != 0.0
    p, p0 = prm[3], prm[4]
    # p_b + p_a for (p_b, p_a) = (p0|p, p_a1|p_a2); scalars: a small array here made the loop
    # eight times slower
    sum_0_1 = _threshold(min(p0 + p_a1, 1.0), stream)
    sum_0_2 = _threshold(min(p0 + p_a2, 1.0), stream)
    sum_1 = _threshold(min(p + p_a1, 1.0), stream)
    sum_2 = _threshold(min(p + p_a2, 1.0), stream)
    v_first = v[0]
    for i in range(n):
        vi, gi = np.int64(v[i]), np.int64(g[i])
        vl = np.int64(v[i + 1] if i < n - 1 else v_first)
        free = n == 1 or gi > k * vi + extra
        if free:
            vc = vi + a
        elif vl > vi:
            vc = vi + a
        elif vl < vi:
            vc = vi - b
        else:
            vc = vi
        vt = min(vmax, gi, vc)
        if not tcaplus:
            vt = max(vt, 0)
        bits = _bits(stream, key, k1, k2, t, i)
        stopped = vi == 0
        slow = vi < v_p
        if bits < (thr_p0 if stopped else thr_p):
            eta = -b
        elif bits < ((sum_0_1 if slow else sum_0_2) if stopped else (sum_1 if slow else sum_2)):
            eta = a
        else:
            eta = 0
        cap = vt + a if tcaplus else vi + a
        new = max(0, min(vmax, gi, vt + eta, cap))
        _record(detail, xi_out, i, gi, vt, 0 if free else 1, eta != 0, bits, stream)
        v[i] = new
    _move_all(x, v, ncells)


# -- the driver ---------------------------------------------------------------------------------


@njit(nogil=True, cache=True)
def _step(rule, x, v, aux, g, dist, ncells, length, vmax, prm, stream, key, t, detail, xi_out):
    """One step of ``rule``; dist[i] = the distance vehicle i travelled; the per-vehicle record
    only when ``detail`` has rows."""
    if detail.shape[0] > 0:
        _rule_step(rule, x, v, aux, g, dist, ncells, length, vmax, prm, stream, key, t, detail, xi_out)
    elif stream == STREAM_FAST:  # the hot path
        _rule_step(rule, x, v, aux, g, dist, ncells, length, vmax, prm, None, key, t, None, None)
    else:
        _rule_step(rule, x, v, aux, g, dist, ncells, length, vmax, prm, stream, key, t, None, None)


@njit(nogil=True, cache=True)
def _rule_step(rule, x, v, aux, g, dist, ncells, length, vmax, prm, stream, key, t, detail, xi_out):
    k1, k2 = step_keys(key, t)
    if rule == RULE_TASEP:
        _tasep(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out, dist)
        return
    if rule == RULE_COCHINOS:
        _cochinos(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out, dist)
        return
    if rule == RULE_STCA:
        _stca(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_VDR:
        _vdr(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_CRUISE:
        _cruise(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_FI:
        _fukui_ishibashi(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_TT:
        _takayasu(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_TT_MOD:
        _takayasu_modified(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_TOCA:
        _toca(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_BJH:
        _bjh(x, v, aux, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_ER:
        _emmerich_rank(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_VE:
        _velocity_effect(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_HS:
        _helbing_schreckenberg(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_BL:
        _brake_light(x, v, aux, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    elif rule == RULE_KKW:
        _kkw(x, v, g, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)
    for i in range(x.shape[0]):
        dist[i] = v[i]


@njit(nogil=True, cache=True)
def _road_gaps(x, g, road, t, ncells, length):
    """The gaps the rule sees on a road (engine.models.road): on red the stop line is a standing vehicle
    for the vehicle nearest upstream of it; in the slow zone a gap is at most the zone's vmax."""
    n = x.shape[0]
    light = road[ROAD_LIGHT]
    if light >= 0 and n > 0 and (t - 1 + road[ROAD_OFFSET]) % (road[ROAD_RED] + road[ROAD_GREEN]) < road[ROAD_RED]:
        best, ahead = 0, ncells
        for i in range(n):
            a = (light - 1 - (x[i] + length - 1)) % ncells  # empty cells up to the stop line
            if a < ahead:
                best, ahead = i, a
        g[best] = min(g[best], ahead)
    start = road[ROAD_ZONE_START]
    if start >= 0:
        span = (road[ROAD_ZONE_END] - start) % ncells
        cap = road[ROAD_ZONE_VMAX]
        for i in range(n):
            if (x[i] + length - 1 - start) % ncells < span and g[i] > cap:
                g[i] = cap


@njit(nogil=True, cache=True)
def render_row(x, v, length, out):
    """Write the configuration into ``out`` (uint8[K]): 0 empty, 1 + v every cell of a vehicle."""
    out[:] = 0
    ncells = out.shape[0]
    for i in range(x.shape[0]):
        for c in range(length):
            out[_wrap(x[i] + c, ncells)] = 1 + v[i]


@njit(nogil=True, cache=True)
def advance(
    rule,
    x,
    v,
    aux,
    ncells,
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
    local,
    road,
):
    """Advance the ring by ``nsteps`` steps of ``rule`` (``RULE_*``), measuring each step.

    The arguments are those of :func:`engine.kernels.vdr.advance` with, instead of the noise table,
    ``rule``, ``aux`` (int32[N], the rule's per-vehicle state), ``length`` (cells per vehicle)
    and ``prm`` (float64[:], the rule's parameters in the order its function documents). The
    series columns are those of engine.kernels.vdr, the first being the distance travelled; the
    detail columns are ``DETAIL_*`` of this module. ``road`` (int64[ROAD_COLUMNS], engine.models.road)
    holds the bottlenecks: the rule sees the gaps they leave, the measurements the vehicles' own.
    """
    n = x.shape[0]
    g = np.empty(n, np.int32)
    on_road = road[ROAD_LIGHT] >= 0 or road[ROAD_ZONE_START] >= 0
    g_rule = np.empty(n if on_road else 0, np.int32)
    dist = np.empty(n, np.int32)
    m2_first = np.full(nsegments, -1, np.int64)
    want_series = series.shape[0] > 0
    want_pre = joint_pre.shape[0] > 0
    want_post = joint_post.shape[0] > 0
    want_history = history.shape[0] > 0
    lmeta, lpoints, ltimes, lwindows, lrecords, lspent, ltravelled, linverse, lcolumn = local
    want_local = lpoints.shape[0] > 0 or lspent.shape[0] > 0
    # How far a vehicle can move in a step (M2 carries its segment boundaries that far): one may
    # hop up to N times in the random-sequential update.
    reach = n if rule == RULE_TASEP and prm[1] == UPDATE_RANDOM_SEQUENTIAL else max(vmax, 1)
    for s in range(nsteps):
        t = t0 + s + 1
        _gaps(x, ncells, length, g)
        if on_road:
            g_rule[:] = g
            _road_gaps(x, g_rule, road, t, ncells, length)
            _step(rule, x, v, aux, g_rule, dist, ncells, length, vmax, prm, stream, key, t, detail, xi_out)
        else:
            _step(rule, x, v, aux, g, dist, ncells, length, vmax, prm, stream, key, t, detail, xi_out)
        if want_pre:
            for i in range(n):
                joint_pre[v[i], g[i]] += 1
        if want_series:
            travelled = stopped = zeros = 0
            for i in range(n):
                travelled += dist[i]
                stopped += v[i] == 0
                zeros += g[i] == 0
            record_step(series, s, x, ncells, nsegments, reach, m2_first, travelled, stopped, zeros)
        if want_post or (want_series and s == nsteps - 1):
            _gaps(x, ncells, length, g)
            if want_post:
                for i in range(n):
                    joint_post[v[i], g[i]] += 1
            if want_series and s == nsteps - 1:
                zeros = 0
                for i in range(n):
                    zeros += g[i] == 0
                series[s, SERIES_ZERO_GAP] = zeros
        if want_history:
            render_row(x, v, length, history[t % history.shape[0]])
        if want_local:
            local_after(
                x, dist, t, length, ncells, lmeta, lpoints, ltimes, lwindows, lrecords, lspent, ltravelled, linverse,
                lcolumn, ncells,
            )


def warm_up() -> None:
    """Compile (or load from cache) the driver on a tiny lattice. Safe to call from any thread."""
    x = np.array([0, 3], np.int32)
    v = np.array([1, 0], np.int32)
    aux = np.zeros(2, np.int32)
    for stream in (STREAM_FAST, 1):
        advance(
            RULE_STCA,
            x,
            v,
            aux,
            6,
            1,
            2,
            np.zeros(10, np.float64),
            stream,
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
            empty_local(),
            np.full(ROAD_COLUMNS, -1, np.int64),
        )
