"""The VDR-TCA rule set R1-R4 and the per-step measurements, as Numba kernels.

This module is the only place where the rules live (:func:`_rule_r2`, :func:`_rule_r3`, the R4
wrap in :func:`_move`) and the noise streams (:func:`uniform_bits`, :func:`fast_bits`,
:func:`word_bits`). Kernels are private to the engine: they assume clean, validated input (see
:mod:`engine.models`) and write into preallocated arrays.

State layout: ``x`` (int32[N]) are the cells of the vehicles in ring order, i.e. the leader of
vehicle ``i`` is vehicle ``(i + 1) % N``; ``v`` (int32[N]) their speeds. Vehicles never overtake, so
the order is kept forever and index ``i`` labels a vehicle for the whole run. Read from any
vehicle, the positions are sorted (one wrap-around), which M2 uses on large rings to follow the
segment boundaries instead of passing over all vehicles.

Randomness is counter based: the uniform number xi drawn by R3 for vehicle ``i`` in step ``t``
(1-based) depends on (key, t, i) only, so a run is reproducible from its seed, independent of
thread count and chunking, any earlier state can be recomputed exactly, and every vehicle's draw
is independent of the others' -- the vehicle loop has no carried state and LLVM vectorises it.
Two streams (``stream``; ``ModelParameters.rng``), and a third for replaying one lane of the
ensemble kernel:

- fast (default): the step keys (k1, k2) are the two 32-bit halves of SplitMix64 output number
  t from ``key``; m = hash32(i ^ k1, k2) >> 1 in [0, 2**31) (two multiply-xorshift rounds,
  :func:`fast_bits`), xi = m / 2**31. 32-bit arithmetic, so the hot loop runs in 32-bit lanes.
- reference: SplitMix64 output number ``t * 2**32 + i`` from ``key``, its upper 53 bits m,
  xi = m / 2**53 (the stream of the first releases).

- word (codes ``STREAM_WORD + r``, r < 64; a run started with engine.simulation.WordLane): lane
  r of the ensemble kernel's random words (engine.ensemble.kernel, "Noise"). The vehicle at cell
  c in step t draws U, whose bit b is bit r of word (c, b) of step t, that word being the two
  hash32 values of 2 (16 c + b) and 2 (16 c + b) + 1 under step_keys(key, t) (only lane r's half
  is hashed: 16 hashes a vehicle); m = 2**16 - 1 - U, xi = m / 2**16, so that m < T is the
  ensemble's U + T >= 2**16 (:func:`word_bits`). The draw follows the cell, not the vehicle.

R3 fires when xi < p', tested exactly on integers as m < ceil(p' * 2**B) (B = 31, 53 or 16), so
p' = 0 never fires and p' = 1 always does. engine/kernels/vdr_naive.py re-implements the streams.

Each step is one fused pass for the gaps and R1-R4 (which also counts the zero gaps the step
starts from: M1 of the step before), then only the measurements asked for: the joint (speed,
gap) counts (a scatter), M2's segment counts, the history row.

Must not import Qt, pyqtgraph or vdrgui; keep every helper the kernels call in this module
(Numba's cache does not see changes across modules). engine.kernels.zoo (the model zoo) imports the noise
and M2 helpers from here: after changing them, clear Numba's cache (``find . -name '*.nbi'
-delete``) so that its kernels are compiled again.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import intrinsic, overload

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
_TWO31 = 2147483648.0
_TWO16 = 65536.0

# Noise streams (the ``stream`` argument of the kernels; engine.models.NOISE_STREAMS).
STREAM_FAST = 0
STREAM_REFERENCE = 1
#: The word stream of lane r is code STREAM_WORD + r (r < WORD_LANES); the VDR-TCA's kernel only.
STREAM_WORD = 2
WORD_LANES = 64
#: Bits of a word-stream draw (engine.ensemble.kernel.NOISE_BITS).
WORD_BITS = 16


# -- 32-bit integer arithmetic ------------------------------------------------------------------
# Numba widens every integer operation to 64 bits, which halves the lanes LLVM can use when it
# vectorises a vehicle loop. These intrinsics keep an operation in its own width (wrapping, as
# machine integers do); the hot loop uses them so that it runs in 32-bit lanes.


def _same_width(name):
    @intrinsic
    def op(typingctx, a, b):
        if not (isinstance(a, types.Integer) and a == b):
            return None
        sig = a(a, b)

        def codegen(context, builder, signature, args):
            return getattr(builder, name)(args[0], args[1])

        return sig, codegen

    return op


_add = _same_width("add")
_sub = _same_width("sub")
_mul = _same_width("mul")
_xor = _same_width("xor")
_shr = _same_width("lshr")
_and = _same_width("and_")


@intrinsic
def _as_int32(typingctx, flag):
    """A boolean as int32 0 or 1."""
    if not isinstance(flag, types.Boolean):
        return None

    def codegen(context, builder, signature, args):
        return builder.zext(args[0], context.get_value_type(types.int32))

    return types.int32(flag), codegen


def _truncate(to):
    @intrinsic
    def op(typingctx, value):
        """The low 32 bits of an integer of at least 32 bits."""
        if not isinstance(value, types.Integer) or value.bitwidth < 32:
            return None

        def codegen(context, builder, signature, args):
            ty = context.get_value_type(to)
            return builder.trunc(args[0], ty) if value.bitwidth > 32 else args[0]

        return to(value), codegen

    return op


_as_uint32 = _truncate(types.uint32)
_low_int32 = _truncate(types.int32)


_I0 = np.int32(0)
_I1 = np.int32(1)


# -- noise -------------------------------------------------------------------------------------


@njit(nogil=True, cache=True, inline="always")
def _splitmix64(key, counter):
    """Output number ``counter`` of the SplitMix64 generator started at ``key`` (uint64)."""
    z = key + (counter + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(nogil=True, cache=True, inline="always")
def uniform_bits(key, t, i):
    """Reference stream: m in [0, 2**53), the noise of vehicle ``i`` in step ``t``; xi = m / 2**53."""
    return _splitmix64(key, (np.uint64(t) << np.uint64(32)) | np.uint64(i)) >> np.uint64(11)


@njit(nogil=True, cache=True, inline="always")
def step_keys(key, t):
    """Fast stream: the two 32-bit keys of step ``t`` (halves of SplitMix64 output number t)."""
    z = _splitmix64(key, np.uint64(t))
    return np.uint32(z & np.uint64(0xFFFFFFFF)), np.uint32(z >> np.uint64(32))


@njit(nogil=True, cache=True, inline="always")
def hash32(x, k1, k2):
    """A keyed 32-bit integer hash of ``x`` (uint32) under (k1, k2): two multiply-xorshift rounds,
    the constants of C. Wellons' "lowbias32", cheap enough to run in 8 or 16 lanes at once. The
    fast stream's (:func:`fast_bits`) and the ensemble kernel's random words (engine.ensemble)."""
    z = _xor(x, k1)
    z = _mul(_xor(z, _shr(z, np.uint32(16))), np.uint32(0x21F0AAAD))
    z = _xor(_xor(z, _shr(z, np.uint32(15))), k2)
    z = _mul(z, np.uint32(0x735A2D97))
    return _xor(z, _shr(z, np.uint32(15)))


@njit(nogil=True, cache=True, inline="always")
def fast_bits(i, k1, k2):
    """Fast stream: m in [0, 2**31) for vehicle ``i`` (uint32) and step keys (k1, k2); xi = m / 2**31:
    the top 31 bits of :func:`hash32`."""
    return _shr(hash32(i, k1, k2), np.uint32(1))


@njit(nogil=True, cache=True, inline="always")
def word_bits(cell, lane, k1, k2):
    """Word stream: m in [0, 2**16) of the vehicle at ``cell`` in lane ``lane`` (< 64) under the
    step keys (k1, k2); xi = m / 2**16. m = 2**16 - 1 - U, U's bit b being bit ``lane`` of the
    ensemble kernel's random word (cell, b): bit lane % 32 of hash32(32 cell + 2 b + lane // 32)."""
    first = _as_uint32(np.uint64(2 * WORD_BITS) * np.uint64(cell) + np.uint64(lane >> 5))
    shift = np.uint32(lane & 31)
    u = np.uint64(0)
    for b in range(WORD_BITS):
        h = hash32(_add(first, np.uint32(2 * b)), k1, k2)
        u |= np.uint64(_and(_shr(h, shift), np.uint32(1))) << np.uint64(b)
    return np.uint64(0xFFFF) ^ u


@njit(nogil=True, cache=True, inline="always")
def noise_bits(stream, key, k1, k2, t, i):
    """m of vehicle ``i`` in step ``t`` for either stream (uint64; see ``noise_scale``)."""
    if stream == STREAM_FAST:
        return np.uint64(fast_bits(np.uint32(i), k1, k2))
    return uniform_bits(key, t, i)


@njit(nogil=True, cache=True, inline="always")
def noise_scale(stream):
    """2**B: xi = m / 2**B, with B = 31 bits for the fast stream, 53 for the reference one and 16
    for the word stream."""
    if stream == STREAM_FAST:
        return _TWO31
    return _TWO53 if stream == STREAM_REFERENCE else _TWO16


@njit(nogil=True, cache=True, inline="always")
def uniform(key, t, i):
    """xi in [0, 1) of the reference stream for vehicle ``i`` in step ``t``."""
    return np.float64(uniform_bits(key, t, i)) * (1.0 / _TWO53)


@njit(nogil=True, cache=True)
def fast_uniform(key, t, i):
    """xi in [0, 1) of the fast stream for vehicle ``i`` in step ``t``."""
    k1, k2 = step_keys(key, t)
    return np.float64(fast_bits(np.uint32(i), k1, k2)) * (1.0 / _TWO31)


@njit(nogil=True, cache=True)
def _thresholds(prow, stream, out):
    """ceil(p' * 2**B) for every previous speed: R3 fires when the noise bits are below it."""
    scale = noise_scale(stream)
    for v in range(prow.shape[0]):
        out[v] = np.uint64(np.ceil(prow[v] * scale))


# -- the rules -----------------------------------------------------------------------------------


@njit(nogil=True, cache=True, inline="always")
def _rule_r2(v_prev, gap, vmax):
    """R2: accelerate by one, but not beyond the gap nor vmax."""
    return min(_add(v_prev, _I1), gap, vmax)


@njit(nogil=True, cache=True, inline="always")
def _rule_r3(v_r2, fired):
    """R3: slow down by one when the noise fired, never below zero."""
    return _sub(v_r2, _as_int32(fired and v_r2 > _I0))


@njit(nogil=True, cache=True, inline="always")
def _gap(x_lead, x_self, ncells):
    """Empty cells between a vehicle and its leader on the ring."""
    g = _sub(_sub(x_lead, x_self), _I1)
    return _add(g, ncells) if g < _I0 else g


@njit(nogil=True, cache=True, inline="always")
def _pair_key(g, v_new, i, bins):
    """Where vehicle ``i``'s pair (speed v, gap g) is counted: (g bins + v) 8 + i % 8, with
    bins = vmax + 1 (see ``_COPIES``)."""
    return _add(_mul(_add(_mul(g, bins), v_new), _I_COPIES), _and(_low_int32(i), _I_COPY_MASK))


def _store_pair(pair, i, g, v_new, bins):
    """pair[i] = the pair key; nothing when ``bins`` is None (the pairs are not counted)."""


@overload(_store_pair, inline="always")
def _store_pair_impl(pair, i, g, v_new, bins):
    if isinstance(bins, types.NoneType):
        return lambda pair, i, g, v_new, bins: None

    def store(pair, i, g, v_new, bins):
        pair[i] = _pair_key(g, v_new, i, bins)

    return store


@njit(nogil=True, cache=True, inline="always")
def _move(x, v, pair, i, x_lead, fired, ncells, vmax, bins):
    """R2-R4 for vehicle ``i`` whose R3 draw is ``fired``; stores its speed, cell and pair key
    (when ``bins`` is not None).

    Returns (gap, speed after R2, new speed)."""
    g = _gap(x_lead, x[i], ncells)
    v_r2 = _rule_r2(v[i], g, vmax)
    v_new = _rule_r3(v_r2, fired)
    x_new = _add(x[i], v_new)
    _store_pair(pair, i, g, v_new, bins)
    v[i] = v_new
    x[i] = _sub(x_new, ncells) if x_new >= ncells else x_new  # R4
    return g, v_r2, v_new


@njit(nogil=True, cache=True, _nrt=False)
def _post_keys(x, v, pair, ncells):
    """pair[i] = v_i K + g_s: the (speed, gap after the move) pair of every vehicle, raveled."""
    n = x.shape[0]
    for i in range(n):
        g = _gap(x[i + 1] if i < n - 1 else x[0], x[i], ncells)
        pair[i] = _add(_mul(v[i], ncells), g)


@njit(nogil=True, cache=True, inline="always")
def _fast_vehicle(x, v, pair, i, x_lead, ncells, vmax, thr_stopped, thr_moving, k1, k2, bins):
    """R1-R4 for vehicle ``i`` on the fast stream with two-level noise (p0 for v = 0, p for v > 0).

    Returns (new speed, 1 if stopped, 1 if its gap before the move was zero) as int32."""
    bits = fast_bits(_as_uint32(i), k1, k2)
    fired = bits < (thr_stopped if v[i] == _I0 else thr_moving)  # R1, R3
    g, _, v_new = _move(x, v, pair, i, x_lead, fired, ncells, vmax, bins)
    return v_new, _as_int32(v_new == _I0), _as_int32(g == _I0)


@njit(nogil=True, cache=True)
def _rules_fast_body(x, v, pair, ncells, vmax, thr_stopped, thr_moving, k1, k2, bins):
    """:func:`_fast_vehicle` for vehicles 0 .. N-2 (each leader read before it moves): the hot
    loop, in 32-bit lanes. (Kept apart from the last vehicle: with it, LLVM stops vectorising.)"""
    sum_speed = stopped = zeros = _I0
    for i in range(x.shape[0] - 1):
        dv, ds, dz = _fast_vehicle(
            x, v, pair, i, x[i + 1], ncells, vmax, thr_stopped, thr_moving, k1, k2, bins
        )
        sum_speed = _add(sum_speed, dv)
        stopped = _add(stopped, ds)
        zeros = _add(zeros, dz)
    return np.int64(sum_speed), np.int64(stopped), np.int64(zeros)


@njit(nogil=True, cache=True)
def _rules_fast_last(x, v, pair, x_first, ncells, vmax, thr_stopped, thr_moving, k1, k2, bins):
    """:func:`_fast_vehicle` for vehicle N-1, whose leader is vehicle 0 at its old cell."""
    dv, ds, dz = _fast_vehicle(
        x, v, pair, x.shape[0] - 1, x_first, ncells, vmax, thr_stopped, thr_moving, k1, k2, bins
    )
    return np.int64(dv), np.int64(ds), np.int64(dz)


@njit(nogil=True, cache=True, _nrt=False)
def _rules_fast(x, v, pair, ncells, vmax, thr_stopped, thr_moving, k1, k2, bins):
    """R1-R4 for every vehicle on the fast stream when p' takes two values (p0 for v = 0, p for
    v > 0); pair[i] receives vehicle i's pair key (:func:`_pair_key`) unless ``bins`` is None.
    Returns (sum of new speeds, number stopped, number of zero gaps before the move)."""
    if x.shape[0] == 0:
        return 0, 0, 0
    x_first = x[0]
    a = _rules_fast_body(x, v, pair, ncells, vmax, thr_stopped, thr_moving, k1, k2, bins)
    b = _rules_fast_last(x, v, pair, x_first, ncells, vmax, thr_stopped, thr_moving, k1, k2, bins)
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@njit(nogil=True, cache=True, _nrt=False)
def _rules_reference(x, v, pair, ncells, vmax, thr_stopped, thr_moving, key, t, bins):
    """As :func:`_rules_fast` on the reference (SplitMix64) stream. (The general pass below
    would do, at a third of the speed: its threshold is looked up per vehicle.)"""
    n = x.shape[0]
    sum_speed = stopped = zeros = 0
    if n == 0:
        return 0, 0, 0
    x_first = x[0]
    for i in range(n):
        x_lead = x[i + 1] if i < n - 1 else x_first
        fired = uniform_bits(key, t, i) < (thr_stopped if v[i] == _I0 else thr_moving)  # R1, R3
        g, _, v_new = _move(x, v, pair, i, x_lead, fired, ncells, vmax, bins)
        sum_speed += v_new
        stopped += v_new == _I0
        zeros += g == _I0
    return sum_speed, stopped, zeros


@njit(nogil=True, cache=True, _nrt=False)
def _rules_by_speed(x, v, pair, ncells, vmax, thr, stream, key, t, bins, detail, xi_out):
    """R1-R4 with one p' per previous speed (the general VDR) on either stream, optionally
    recording each rule. Returns what :func:`_rules_fast` returns."""
    n = x.shape[0]
    want_detail = detail.shape[0] > 0
    k1, k2 = step_keys(key, t)
    scale = noise_scale(stream)
    sum_speed = stopped = zeros = 0
    if n == 0:
        return 0, 0, 0
    x_first = x[0]
    for i in range(n):
        x_lead = x[i + 1] if i < n - 1 else x_first
        bits = noise_bits(stream, key, k1, k2, t, i)
        fired = bits < thr[v[i]]  # R1 chooses the threshold
        g, v_r2, v_new = _move(x, v, pair, i, x_lead, fired, ncells, vmax, bins)
        if want_detail:
            detail[i, 0] = g
            detail[i, 1] = v_r2
            detail[i, 2] = 1 if fired else 0
            xi_out[i] = np.float64(bits) / scale
        sum_speed += v_new
        stopped += v_new == _I0
        zeros += g == _I0
    return sum_speed, stopped, zeros


@njit(nogil=True, cache=True, _nrt=False)
def _rules_word(x, v, pair, ncells, vmax, thr, lane, k1, k2, bins, detail, xi_out):
    """R1-R4 with one p' per previous speed on the word stream of lane ``lane`` (the draw of the
    vehicle at cell x[i] before the move, :func:`word_bits`), optionally recording each rule.
    Returns what :func:`_rules_fast` returns."""
    n = x.shape[0]
    want_detail = detail.shape[0] > 0
    sum_speed = stopped = zeros = 0
    if n == 0:
        return 0, 0, 0
    x_first = x[0]
    for i in range(n):
        x_lead = x[i + 1] if i < n - 1 else x_first
        bits = word_bits(x[i], lane, k1, k2)
        fired = bits < thr[v[i]]  # R1 chooses the threshold
        g, v_r2, v_new = _move(x, v, pair, i, x_lead, fired, ncells, vmax, bins)
        if want_detail:
            detail[i, 0] = g
            detail[i, 1] = v_r2
            detail[i, 2] = 1 if fired else 0
            xi_out[i] = np.float64(bits) / _TWO16
        sum_speed += v_new
        stopped += v_new == _I0
        zeros += g == _I0
    return sum_speed, stopped, zeros


@njit(nogil=True, cache=True)
def _rotation(x):
    """Index of the vehicle at the smallest cell (x is ascending from there, cyclically)."""
    n = x.shape[0]
    if n == 0 or x[0] <= x[n - 1]:
        return 0
    lo, hi = 0, n - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if x[mid] > x[n - 1]:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(nogil=True, cache=True)
def _search(x, start, stop, c):
    """Index of the first entry >= c in the ascending slice x[start:stop] (stop if none)."""
    lo, hi = start, stop
    while lo < hi:
        mid = (lo + hi) >> 1
        if x[mid] < c:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(nogil=True, cache=True, inline="always")
def _ahead(x_i, c, ncells):
    """Cells from cell c forward to cell x_i on the ring (0 if x_i = c)."""
    return x_i - c + ncells if x_i < c else x_i - c


#: On rings of up to this many vehicles (and L <= 16 segments) M2 counts every segment outright,
#: as 8-bit fields of two 64-bit accumulators (no segment can hold more than 255); above, it
#: carries the segment boundaries from step to step (measured: the count wins up to about 200
#: vehicles in 10 segments, where the boundary crossings are coin tosses that cost branch
#: mispredictions).
_M2_PACKED_MAX_VEHICLES = 200
_M2_PACKED_MAX_SEGMENTS = 16


@njit(nogil=True, cache=True, _nrt=False)
def _m2_counted(x, ncells, nsegments):
    """sum over the L segments of (L n_l - N)^2, each n_l counted outright (N <= 255, L <= 16)."""
    n = x.shape[0]
    inv_seglen = 1.0 / (ncells // nsegments)
    low = high = np.uint64(0)
    for i in range(n):
        # x + 1/2 is never a multiple of the segment length: the rounding cannot cross one.
        seg = np.int64((np.float64(x[i]) + 0.5) * inv_seglen)
        bit = np.uint64(1) << np.uint64((seg & 7) << 3)
        if seg < 8:
            low += bit
        else:
            high += bit
    total = 0
    for seg in range(nsegments):
        acc = low if seg < 8 else high
        count = np.int64((acc >> np.uint64((seg & 7) << 3)) & np.uint64(255))
        d = nsegments * count - n
        total += d * d
    return total


@njit(nogil=True, cache=True, _nrt=False)
def _m2_numerator(x, ncells, nsegments, vmax, first):
    """sum over the L segments of (L n_l - N)^2.

    ``first`` (int64[L]) holds, for every segment start c_l = l K / L, the index of the first
    vehicle at or after c_l; n_l is the index difference of consecutive entries. It is found by
    binary search when ``first[0] < 0`` and otherwise carried from the previous step: in one step
    only the (at most vmax) vehicles right behind the old first one can cross c_l, and they are
    exactly those of them now closer ahead of c_l than it (usually none or one)."""
    n = x.shape[0]
    if n == 0:
        return 0
    seglen = ncells // nsegments
    if first[0] < 0 or n <= 2 * vmax + 1:
        r = _rotation(x)
        for seg in range(nsegments):
            c = seg * seglen
            a = _search(x, r, n, c)
            if a == n:
                a = _search(x, 0, r, c)  # r when no vehicle is at or after c: wrap around
            first[seg] = a
    else:
        for seg in range(nsegments):
            c = seg * seglen
            f = first[seg]
            d_first = _ahead(x[f], c, ncells)
            for _ in range(vmax):
                j = f - 1 if f > 0 else n - 1
                if _ahead(x[j], c, ncells) >= d_first:
                    break
                f = j
            first[seg] = f
    total = 0
    for seg in range(nsegments):
        f = first[seg]
        count = (first[seg + 1] if seg + 1 < nsegments else first[0]) - f
        if count < 0:
            count += n
        elif count == 0 and _ahead(x[f], seg * seglen, ncells) < seglen:
            count = n  # every vehicle is in this segment
        d = nsegments * count - n
        total += d * d
    return total


@njit(nogil=True, cache=True, inline="always")
def record_step(series, s, x, ncells, nsegments, reach, m2_first, travelled, stopped, zeros):
    """The per-step counts of step ``s`` of a call into row ``s`` of ``series`` (both drivers: this
    one and engine.kernels.zoo's): the distance travelled, the stopped vehicles, the M2 numerator of
    the configuration after the step (counted outright on small rings, else by carrying the segment
    boundaries of ``m2_first`` at most ``reach`` cells), and the zero gaps of the configuration the
    step started from, which are M1 of the step before (row ``s - 1``; the last row's is the
    driver's to fill after its loop)."""
    series[s, SERIES_SUM_SPEED] = travelled
    series[s, SERIES_STOPPED] = stopped
    if s > 0:
        series[s - 1, SERIES_ZERO_GAP] = zeros
    series[s, SERIES_M2_NUMERATOR] = (
        _m2_counted(x, ncells, nsegments)
        if x.shape[0] <= _M2_PACKED_MAX_VEHICLES and nsegments <= _M2_PACKED_MAX_SEGMENTS
        else _m2_numerator(x, ncells, nsegments, reach, m2_first)
    )


@njit(nogil=True, cache=True, _nrt=False)
def _zero_gaps(x, ncells):
    """Vehicles with an occupied cell right ahead (the pairs counted by M1)."""
    n = x.shape[0]
    count = _I0
    for i in range(n - 1):
        count = _add(count, _as_int32(_gap(x[i + 1], x[i], ncells) == _I0))
    if n > 0:
        count = _add(count, _as_int32(_gap(x[0], x[n - 1], ncells) == _I0))
    return np.int64(count)


#: Copies of the joint (v, g) counts the scatter rotates through (vehicle i counts in copy
#: i % 8), so that runs of vehicles in the same bin (a jam, a platoon) do not wait on each other's
#: increments. The copies of a bin share one cache line: entry (g (vmax + 1) + v) 8 + i % 8, the
#: pair key (:func:`_pair_key`; below 2**32 for every K and vmax allowed: read as uint32). The
#: copies cover the gaps below ``_COPIES_BYTES / (64 (vmax + 1))`` (2,730 cells for vmax = 5);
#: longer gaps, rare and never in a jam, are counted straight into the joint counts.
_COPIES = 8
_COPIES_BYTES = 1 << 20
_I_COPIES = np.int32(_COPIES)
_I_COPY_MASK = np.int32(_COPIES - 1)


@njit(nogil=True, cache=True, _nrt=False)
def _count_keys(counts, pair):
    """counts[pair[i]] += 1 for every vehicle (a scatter, kept out of the vectorised loops; the
    keys are computed there)."""
    for i in range(pair.shape[0]):
        counts[np.uint32(pair[i])] += 1  # unsigned: no wrap-around test


@njit(nogil=True, cache=True, _nrt=False)
def _count_keys_near(copies, joint, pair):
    """As :func:`_count_keys` into the copies when they do not cover every gap: a pair beyond
    them goes to the joint counts instead."""
    near = np.uint32(copies.shape[0])
    bins = np.uint32(joint.shape[0])
    for i in range(pair.shape[0]):
        k = np.uint32(pair[i])
        if k < near:
            copies[k] += 1
        else:
            b = k >> np.uint32(3)  # g (vmax + 1) + v
            joint[b % bins, b // bins] += 1


@njit(nogil=True, cache=True)
def _add_copies(joint, copies):
    """joint += the sum of the copies."""
    bins = joint.shape[0]
    for g in range(copies.shape[0] // (bins * _COPIES)):
        for s in range(bins):
            base = (g * bins + s) * _COPIES
            total = 0
            for c in range(_COPIES):
                total += copies[base + c]
            joint[s, g] += total



# -- local measurements: the per-step hooks of engine.measure.detectors (which defines what they measure
# and owns their state; these fill it in while the vehicles move) ------------------------------
# ``local`` = (meta int64[LOCAL_META], points int64[D, 2] (each detector's boundary and nearest
# upstream vehicle), times float64[D, 2] (its last crossing's time and clearing time),
# windows float64[W, D, engine.measure.detectors.ACC_COLUMNS], records float64[R, REC_COLUMNS],
# time_spent float64[WT, X], distance float64[WT, X], inverse float64[reach + 1]: 1 / d for a
# displacement d, column int32[K]: the tile column of each cell, divisions saved); no rows: not
# measured.
LM_WINDOW, LM_RECORDS, LM_OVERFLOW, LM_TILE_CELLS, LM_TILE_STEPS, LM_TILE_EXACT = range(6)
# the window and tile row the next step falls in, and the steps left in each (counted down: no
# division per step)
LM_W, LM_W_LEFT, LM_ROW, LM_ROW_LEFT = range(6, 10)
LOCAL_META = 10
PT_BOUNDARY, PT_UP = range(2)
# The columns of a detector's window sums and of a per-vehicle record (engine.measure.detectors reads them).
ACC_COUNT, ACC_SPEED, ACC_INVERSE_SPEED, ACC_SPEED_SQUARED, ACC_OCCUPIED = range(5)
ACC_COLUMNS = 5
REC_DETECTOR, REC_TIME, REC_STEP, REC_VEHICLE, REC_SPEED, REC_GAP, REC_HEADWAY, REC_TIME_GAP = range(8)
REC_COLUMNS = 8


@njit(nogil=True, cache=True, inline="always")
def _keep_record(records, meta, d, time, t, i, step, x, length, ncells, times):
    """The per-vehicle record of vehicle i crossing detector d at ``time`` in step t (the
    previous crossing's time and clearing time in ``times[d]``)."""
    r = meta[LM_RECORDS]
    if r >= records.shape[0]:
        meta[LM_OVERFLOW] = 1
        return
    n = x.shape[0]
    lead = i + 1 if i + 1 < n else 0
    gap = x[lead] - x[i] - length
    if gap < 0 or n == 1:
        gap += ncells
    records[r, REC_DETECTOR] = d
    records[r, REC_TIME] = time
    records[r, REC_STEP] = t
    records[r, REC_VEHICLE] = i
    records[r, REC_SPEED] = step
    records[r, REC_GAP] = gap
    records[r, REC_HEADWAY] = time - times[d, 0]
    records[r, REC_TIME_GAP] = time - times[d, 0] - times[d, 1]
    meta[LM_RECORDS] = r + 1


@njit(nogil=True, cache=True, inline="always")
def local_after(
    x, moved, t, length, ncells, meta, points, times, windows, records, spent, travelled, inverse, column, end
):
    """After step t (the vehicles at ``x``, each having travelled ``moved``): the crossings,
    occupancy and records of the point detectors, and Edie's sums of the tiles (the arrays of
    ``local``, unpacked once by the driver). ``end``: the cells the tiles cover (a ring's
    ``ncells``; an open road's L, on a ring too long to wrap: what a vehicle travels past it, as
    it leaves, is not the road's)."""
    n = x.shape[0]
    w = meta[LM_W]
    meta[LM_W_LEFT] -= 1
    if meta[LM_W_LEFT] == 0:
        meta[LM_W] += 1
        meta[LM_W_LEFT] = meta[LM_WINDOW]
    if points.shape[0] > 0 and n > 0:
        keep = records.shape[0] > 0
        for d in range(points.shape[0]):
            b = points[d, PT_BOUNDARY]
            i = points[d, PT_UP]
            for _ in range(n):  # the vehicles that crossed are consecutive, from the nearest back
                step = moved[i]
                a = b - 1 - (x[i] + length - 1 - step)  # cells from the old front to the line - 1
                a += ncells if a < 0 else 0
                a -= ncells if a >= ncells else 0
                a += ncells if a < 0 else 0
                if step <= a:
                    break
                inv = inverse[step]
                windows[w, d, ACC_COUNT] += 1
                windows[w, d, ACC_SPEED] += step
                windows[w, d, ACC_INVERSE_SPEED] += inv
                windows[w, d, ACC_SPEED_SQUARED] += step * step
                if keep:
                    time = t - 1 + (a + 1) * inv
                    _keep_record(records, meta, d, time, t, i, step, x, length, ncells, times)
                    times[d, 0] = time
                    times[d, 1] = length * inv
                i = i - 1 if i > 0 else n - 1
            points[d, PT_UP] = i
            j = i + 1 if i + 1 < n else 0
            cover = b - x[j]
            cover += ncells if cover < 0 else 0
            windows[w, d, ACC_OCCUPIED] += cover < length
    if spent.shape[0] > 0:
        width = meta[LM_TILE_CELLS]
        row_t = meta[LM_ROW]
        meta[LM_ROW_LEFT] -= 1
        if meta[LM_ROW_LEFT] == 0:
            meta[LM_ROW] += 1
            meta[LM_ROW_LEFT] = meta[LM_TILE_STEPS]
        exact = meta[LM_TILE_EXACT] != 0
        # Vehicles in ring order stay in one column for long runs: sums kept in registers until
        # the column changes (an add to memory per vehicle would wait for the one before).
        run_col, run_spent, run_travelled = 0, 0.0, 0.0
        for i in range(n):
            m = moved[i]
            f = x[i] + length - 1 - m  # the front before the step
            f += ncells if f < 0 else 0
            f -= ncells if f >= ncells else 0
            if not exact:
                f += m
                f -= ncells if f >= ncells else 0
                if f >= end:  # (it left the road in the step)
                    continue
            col = column[f]
            if not exact or f + m <= min((col + 1) * width, ncells, end):  # one tile: most moves
                if col != run_col:
                    spent[row_t, run_col] += run_spent
                    travelled[row_t, run_col] += run_travelled
                    run_col, run_spent, run_travelled = col, 0.0, 0.0
                run_spent += 1.0
                run_travelled += m
                continue
            left = m
            while left > 0 and f < end:
                col = column[f]
                seg = min(left, min((col + 1) * width, ncells, end) - f)
                travelled[row_t, col] += seg
                spent[row_t, col] += seg * inverse[m]
                left -= seg
                f += seg
                if f == ncells:
                    f = 0
        spent[row_t, run_col] += run_spent
        travelled[row_t, run_col] += run_travelled


def empty_local() -> tuple:
    """The ``local`` argument of the drivers when nothing is measured locally."""
    return (
        np.zeros(LOCAL_META, np.int64),
        np.zeros((0, 2), np.int64),
        np.zeros((0, 2), np.float64),
        np.zeros((0, 0, ACC_COLUMNS), np.float64),
        np.zeros((0, REC_COLUMNS), np.float64),
        np.zeros((0, 1), np.float64),
        np.zeros((0, 1), np.float64),
        np.zeros(1, np.float64),
        np.zeros(1, np.int32),
    )


@njit(nogil=True, cache=True)
def advance(
    x,
    v,
    ncells,
    vmax,
    ptable,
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
    stream : int
        ``STREAM_FAST``, ``STREAM_REFERENCE`` or ``STREAM_WORD + r`` (lane r's word stream; see
        the module docstring).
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
    local : tuple
        The local measurements' state (engine.measure.detectors; see :func:`local_after`), filled in
        every step; :func:`empty_local` for none.
    """
    n = x.shape[0]
    k32 = np.int32(ncells)
    vmax32 = np.int32(vmax)
    pair = np.empty(n, np.int32)
    thr = np.empty(vmax + 1, np.uint64)
    m2_first = np.full(nsegments, -1, np.int64)
    per_step_rows = ptable.shape[0] > 1
    want_series = series.shape[0] > 0
    want_pre = joint_pre.shape[0] > 0
    want_post = joint_post.shape[0] > 0
    want_history = history.shape[0] > 0
    want_detail = detail.shape[0] > 0
    lmeta, lpoints, ltimes, lwindows, lrecords, lspent, ltravelled, linverse, lcolumn = local
    want_local = lpoints.shape[0] > 0 or lspent.shape[0] > 0
    # Where the rules pass has each vehicle's (v, g) pair counted (see _pair_key, _COPIES).
    near_gaps = min(ncells, _COPIES_BYTES // (8 * (vmax + 1) * _COPIES))
    copies = np.zeros(near_gaps * (vmax + 1) * _COPIES if want_pre else 0, np.int64)
    bins = np.int32(vmax + 1)
    two_level = True
    for s in range(nsteps):
        t = t0 + s + 1
        if s == 0 or per_step_rows:
            _thresholds(ptable[s if per_step_rows else 0], stream, thr)
            two_level = True
            for vv in range(2, vmax + 1):
                two_level = two_level and thr[vv] == thr[1]
        # Each rules pass also counts the zero gaps of the configuration it starts from: that is
        # M1 of the previous step, filled in one step late (the last one after the loop).
        if stream >= STREAM_WORD:
            k1, k2 = step_keys(key, t)
            sum_speed, stopped, zeros = _rules_word(
                x, v, pair, k32, vmax32, thr, stream - STREAM_WORD, k1, k2, bins, detail, xi_out
            )
        elif want_detail or not two_level:
            sum_speed, stopped, zeros = _rules_by_speed(
                x, v, pair, k32, vmax32, thr, stream, key, t, bins, detail, xi_out
            )
        elif stream == STREAM_FAST:
            k1, k2 = step_keys(key, t)
            thr_stopped, thr_moving = np.uint32(thr[0]), np.uint32(thr[1])
            if want_pre:
                sum_speed, stopped, zeros = _rules_fast(
                    x, v, pair, k32, vmax32, thr_stopped, thr_moving, k1, k2, bins
                )
            else:  # the hot loop without the pair keys
                sum_speed, stopped, zeros = _rules_fast(
                    x, v, pair, k32, vmax32, thr_stopped, thr_moving, k1, k2, None
                )
        else:
            sum_speed, stopped, zeros = _rules_reference(
                x, v, pair, k32, vmax32, thr[0], thr[1], key, t, bins
            )
        if want_pre and near_gaps == ncells:
            _count_keys(copies, pair)
        elif want_pre:
            _count_keys_near(copies, joint_pre, pair)
        if want_post:
            _post_keys(x, v, pair, k32)
            _count_keys(joint_post.reshape(-1), pair)
        if want_series:
            record_step(series, s, x, ncells, nsegments, vmax, m2_first, sum_speed, stopped, zeros)
        if want_history:
            row = t % history.shape[0]
            history[row, :] = 0
            for i in range(n):
                history[row, x[i]] = 1 + v[i]
        if want_local:
            local_after(
                x, v, t, 1, ncells, lmeta, lpoints, ltimes, lwindows, lrecords, lspent, ltravelled, linverse, lcolumn,
                ncells,
            )
    if want_series and nsteps > 0:
        series[nsteps - 1, SERIES_ZERO_GAP] = _zero_gaps(x, k32)
    if want_pre:
        _add_copies(joint_pre, copies)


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
    for ptable, stream in (
        (np.zeros((1, 3), np.float64), STREAM_FAST),
        (np.zeros((1, 3), np.float64), STREAM_REFERENCE),
        (np.array([[0.0, 0.5, 0.2]]), STREAM_FAST),
        (np.array([[0.0, 0.5, 0.2]]), STREAM_WORD),
    ):
        advance(
            x,
            v,
            6,
            2,
            ptable,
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
        )
    render_row(x, v, np.zeros(6, np.uint8))
