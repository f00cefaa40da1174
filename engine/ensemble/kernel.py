"""The bit-sliced ensemble kernel: 64 rings of the VDR-TCA (or of a zoo model whose rule is made
of word operations, ``RULE_*``) in the bits of one machine word.

Bit lane r of every word is ring r; the words run along the cells. A ring's state is held in
thermometer bit planes, ``planes[j, c]`` (uint64) = the lanes whose cell c holds a vehicle with
speed >= j (plane 0: the occupied cells). With them the rules R1-R4 are word operations:

- the gap planes G_j[c] = lanes whose cells c + 1 .. c + j are empty (AND-NOTs of plane 0);
- R2: [v >= j] after R2 = [v(t-1) >= j - 1] AND G_j, for j = 1 .. vmax;
- R1 and R3: the fire mask F (a Bernoulli bit of each lane with that lane's p' of the vehicle's
  previous speed), then [v >= j] after R3 = R2's [v >= j + 1] OR ([v >= j] AND NOT F);
- R4: each exact speed X_v = [v >= v] AND NOT [v >= v + 1] ORed into plane j <= v of cell c + v.

The zoo's rules change one of these steps (``RULE_*`` below): cruise control spares the fire
mask of [v(t-1) >= vmax] AND G_vmax; Fukui-Ishibashi's R2 is [v >= j] = plane 0 AND G_j and its
fire mask acts on plane vmax only; the slow-to-start rules (the Takayasus', BJH) hold a stopped
vehicle, a mask taken out of R2's [v >= 1] (BJH's "has waited" is a plane of marked cells: a
marked vehicle is stopped, so the marks never move); the velocity-effect model and TOCA read
planes further ahead than vmax (a look-ahead buffer per block).

Two vehicles never reach one cell by construction (a vehicle moves at most its gap; in VE at
most its gap plus the least its leader moves), lanes never interact, and a lane's bits follow
exactly the rules of engine.kernels.vdr (or of its model's in engine.kernels.zoo) for that ring.

Noise. A lane's R3 draw is a 16-bit number U (bit b: bit r of the random word of cell c, bit b,
in step t) and fires iff U + T >= 2**16, where T = ceil(p' 2**16) in [0, 2**16] is the lane's
threshold for the vehicle's previous speed: P = T / 2**16, p' = 0 never fires, p' = 1 always.
The carry of U + T is computed for all 64 lanes at once, least significant bit first:
m <- MAJ(m, u_b, t_b), which is m AND u_b where every lane's t_b is 0 and m OR u_b where every
one is 1 (the bits below the lowest set bit of any threshold are skipped: they carry nothing).
The random words are counter based: word (c, b) of step t is two 32-bit keyed hashes (the
"lowbias32" hash of the fast stream, engine.kernels.vdr.hash32) of 2 (16 c + b) and 2 (16 c + b) + 1 under
the step keys of the word's noise key (engine.kernels.vdr.step_keys). So a lane's run depends on
its word's key, its lane index and its own start only: never on the other lanes, the threads or
the chunking.

Measurements (the window's, per lane; the flow needs no count per cell at all):

- crossings: the lanes whose vehicle crossed boundary b_l (between cells b_l - 1 and b_l) in the
  step are OR_e [v >= e + 1] at cell b_l + e after the move, e < vmax (at most one vehicle per lane
  crosses a boundary in a step). Boundary 0's crossings give the distance travelled:
  sum_i v_i(t) = S(t) - S(t-1) + K C_0(t), S the sum of the positions (the driver takes S at the
  window's start and end). The M2 segments' counts n_l are carried by the crossings of their
  boundaries, so M2's numerator sum_l (L n_l - N)^2 is exact in every step.
- the stopped vehicles (X_0) and the zero gaps before the move (plane 0 AND G_1's complement: M1
  of the step before) are added into bit-sliced counts (``counts[q, j]``: bit j of every lane's
  count; carry-save adders over eight words, then a ripple carry);
- with distributions, each lane's joint (v(t), g_s(t-1)) counts: bit-sliced below a depth G, the
  longer gaps one by one (the section "the joint (speed, gap) counts" below).

The kernel assumes validated input (engine.ensemble.words builds it). It reads the step keys
from engine.kernels.vdr: after changing them, clear Numba's cache (``find . -name '*.nbi'
-delete``). Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import sys

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from engine.kernels.layout import RULES
from engine.kernels.vdr import _add, _and, _as_uint32, _mul, _shr, hash32, step_keys

if sys.byteorder != "little":  # the noise pass reads a word's two halves in memory order
    raise ImportError("the ensemble kernel needs a little-endian machine")

LANES = 64
#: Bits of a lane's R3 draw: p' is taken on a grid of 2**-16 (ceil(p' 2**16) / 2**16).
NOISE_BITS = 16
#: Kinds of a threshold bit plane (``kinds``): every lane's bit 0, every lane's 1, or mixed; and
#: a bit below the level's lowest set bit, where the carry is still 0 in every lane (skipped).
BIT_ZERO, BIT_ONE, BIT_MIXED, BIT_SKIP = 0, 1, 2, 3
#: Rows of ``counts``: the stopped vehicles, the zero gaps before the move.
COUNT_STOPPED, COUNT_ZERO_GAP = 0, 1
COUNT_ROWS = 2
#: Bits of a lane's count in ``counts``: a call may add at most 2**32 - 1 words per row.
COUNT_BITS = 32

_U1 = np.uint64(1)

#: The rules the kernel runs (``rule``), by their codes in engine.kernels.layout.RULES; which zoo
#: entries run as which is engine.ensemble.words' (``lane_rule``). Noise: draw 0 is the fire mask of
#: the lane's level of the vehicle's previous speed (``thr``, ``level``), draw 1 the second
#: draw's (``thr2``, one level), from the random words of cell c + K.
#: - VDR: R1-R4 of the VDR-TCA (p' by previous speed): the STCA, the deterministic NaSch, CA-184
#:   and the parallel TASEP are its cases;
#: - CRUISE: a vehicle at vmax with g >= vmax keeps vmax unrandomised, else the VDR's rules;
#: - FI: Fukui-Ishibashi, [v >= j] = G_j at once, draw 0 fires only at vmax;
#: - TT (vmax = 1), TT_MOD: a stopped vehicle with g = 1 holds (TT_MOD: if draw 1 fires), else
#:   the VDR's rules (TT: no noise, TT_MOD: noise p);
#: - BJH: a stopped vehicle with g >= 1 that has not waited holds if draw 1 fires and is marked
#:   (``aux``, a plane of the marked cells: a marked vehicle is stopped, so it never moves), the
#:   mark cleared when it moves; else the VDR's rules.
RULE_VDR = RULES["vdr"].code
RULE_CRUISE = RULES["cruise"].code
RULE_FI = RULES["fi"].code
RULE_TT = RULES["tt"].code
RULE_TT_MOD = RULES["tt-mod"].code
RULE_BJH = RULES["bjh"].code
#: - VE: the velocity-effect model, R2 v = min(v + 1, vmax, g + v_anti) with the leader's
#:   v_anti = min(vmax - 1, v_l, g_l - 1) (at least 0), read from the planes up to
#:   ``_look_width(vmax)`` cells ahead (a step-start copy of the ring's first cells for the last
#:   block); a vehicle may pass its leader's old cell, so a lane's boundary can be crossed by
#:   several vehicles in a step.
RULE_VE = RULES["ve"].code
#: - TOCA: R1 one faster with draw 0 (p_ac) if v < vmax and g > v H, R2 v = min(v, g), R3 one
#:   slower with draw 1 (p_dc) if v > 0 and g < v H; for integer g the comparisons are g >= m
#:   with m = floor(v H) + 1 and ceil(v H), which differ by lane with H: ``gates[0, v, m]``
#:   (``gates[1, v, m]``) are the lanes whose R1 (R3) threshold at speed v is m, and the gap
#:   planes G_m are read up to the largest m cells ahead.
RULE_TOCA = RULES["toca"].code


def _trailing_zeros(zero_undefined: bool, doc: str):
    """The intrinsic of LLVM's cttz on a uint64 (``zero_undefined``: the caller never passes 0)."""

    def typer(typingctx, x):
        if not isinstance(x, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            return builder.cttz(args[0], context.get_constant(types.boolean, zero_undefined))

        return x(x), codegen

    typer.__doc__ = doc
    return intrinsic(typer)


_cttz = _trailing_zeros(True, "Trailing zeros of a uint64 (x != 0).")
_cttz64 = _trailing_zeros(False, "Trailing zeros of a uint64, 64 for 0.")


@njit(nogil=True, cache=True, inline="always")
def _count(counts, q, j, word):
    """Add 2**j to the bit-sliced count of row ``q`` of every lane set in ``word``."""
    carry = word
    while carry:
        low = counts[q, j] & carry
        counts[q, j] ^= carry
        carry = low
        j += 1


@njit(nogil=True, cache=True)
def lane_sums(occ, seg_len, positions, segments, pairs):
    """Per lane r, from the occupied cells ``occ`` (plane 0, with the mirror of cell 0 at its end):
    ``positions[r]`` the sum of its vehicles' cells, ``segments[s, r]`` its vehicles in the cells
    s seg_len .. (s + 1) seg_len - 1, ``pairs[r]`` its pairs of adjacent vehicles (the zero gaps).
    One pass over the set bits, no array per lane (a ring of 10**6 cells takes no more memory)."""
    positions[:] = 0
    segments[:, :] = 0
    pairs[:] = 0
    ncells = occ.shape[0] - 1
    for c in range(ncells):
        w = occ[c]
        s = c // seg_len
        while w:
            r = _cttz(w)
            positions[r] += c
            segments[s, r] += 1
            w &= w - _U1
        w = occ[c] & occ[c + 1]
        while w:
            pairs[_cttz(w)] += 1
            w &= w - _U1


#: Cells of a block: the noise, R1-R3 and the move run block by block, each pass over a block
#: a loop LLVM vectorises, and the state is updated in place a block behind.
BLOCK = 256


@njit(nogil=True, cache=True)
def _noise(masks, rand, a, n, k1, k2, thr, kinds, lowbit):
    """masks[lev, i] = the fire mask of noise level lev at cell a + i, i < n: the carry of U + T,
    one AND (OR) per bit where every lane's threshold bit is 0 (1), the majority where they differ."""
    nlevels = thr.shape[0]
    masks[:, :n] = 0
    halves = rand.view(np.uint32)  # word i = halves 2i (low) and 2i + 1 (high), little-endian
    base = _as_uint32(np.uint64(2 * NOISE_BITS) * np.uint64(a))
    for b in range(lowbit, NOISE_BITS):
        first = _add(base, np.uint32(2 * b))
        for h in range(2 * n):  # word (a + i, b) for every i, as 2n 32-bit hashes in a row
            x = _add(
                first,
                _add(
                    _mul(_shr(np.uint32(h), np.uint32(1)), np.uint32(2 * NOISE_BITS)),
                    _and(np.uint32(h), np.uint32(1)),
                ),
            )
            halves[h] = hash32(x, k1, k2)
        for lev in range(nlevels):
            row = masks[lev]
            kind = kinds[lev, b]
            if kind == BIT_SKIP:
                continue
            if kind == BIT_ZERO:
                for i in range(n):
                    row[i] &= rand[i]
            elif kind == BIT_ONE:
                for i in range(n):
                    row[i] |= rand[i]
            else:
                t = thr[lev, b]
                for i in range(n):
                    m = row[i]
                    u = rand[i]
                    row[i] = (m & u) | (t & (m | u))
    for lev in range(nlevels):
        always = thr[lev, NOISE_BITS]
        row = masks[lev]
        for i in range(n):
            row[i] |= always


@njit(nogil=True, cache=True)
def _count_words(counts, q, words, n):
    """Add words[0 .. n - 1] into the bit-sliced count of row ``q``: carry-save adders sum eight
    words at a time into ones, twos and fours (five operations per pair), and only the eights
    ripple into the count."""
    ones = twos = fours = np.uint64(0)
    i = 0
    while i + 8 <= n:
        u = ones ^ words[i]
        twos_a = (ones & words[i]) | (u & words[i + 1])
        ones = u ^ words[i + 1]
        u = ones ^ words[i + 2]
        twos_b = (ones & words[i + 2]) | (u & words[i + 3])
        ones = u ^ words[i + 3]
        u = twos ^ twos_a
        fours_a = (twos & twos_a) | (u & twos_b)
        twos = u ^ twos_b
        u = ones ^ words[i + 4]
        twos_a = (ones & words[i + 4]) | (u & words[i + 5])
        ones = u ^ words[i + 5]
        u = ones ^ words[i + 6]
        twos_b = (ones & words[i + 6]) | (u & words[i + 7])
        ones = u ^ words[i + 7]
        u = twos ^ twos_a
        fours_b = (twos & twos_a) | (u & twos_b)
        twos = u ^ twos_b
        u = fours ^ fours_a
        eights = (fours & fours_a) | (u & fours_b)
        fours = u ^ fours_b
        _count(counts, q, 3, eights)
        i += 8
    while i < n:
        _count(counts, q, 0, words[i])
        i += 1
    _count(counts, q, 0, ones)
    _count(counts, q, 1, twos)
    _count(counts, q, 2, fours)


@njit(nogil=True, cache=True)
def _hold(planes, aux, masks2, hold, second, a, n, ncells, rule):
    """hold[i] = the lanes whose vehicle at cell a + i stays stopped by its rule's start condition
    (TT, TT_MOD: stopped with g = 1, TT_MOD if draw 1 fires; BJH: stopped with g >= 1, not marked,
    draw 1 fires). ``second``: plane 0 of cell 1 at the step's start (cell K + 1 for vmax = 1,
    beyond the mirror)."""
    vmax = planes.shape[0] - 1
    occ = planes[0, a : a + n + 1]
    moving = planes[1, a : a + n]
    draws = masks2[0]
    if rule == RULE_BJH:
        mark = aux[a : a + n]
        for i in range(n):
            hold[i] = occ[i] & ~moving[i] & ~occ[i + 1] & ~mark[i] & draws[i]
        return
    m = min(n, ncells + vmax - 2 - a)  # the cells whose c + 2 is in the planes
    ahead2 = planes[0, a + 2 : a + 2 + m]
    for i in range(m):
        hold[i] = occ[i] & ~moving[i] & ~occ[i + 1] & ahead2[i]
    for i in range(m, n):
        hold[i] = occ[i] & ~moving[i] & ~occ[i + 1] & second
    if rule == RULE_TT_MOD:
        for i in range(n):
            hold[i] &= draws[i]


@njit(nogil=True, cache=True)
def _rules(planes, new, masks, fire, gap, r2, a, n, level, vmax, rule, hold):
    """R1-R3 at cells a .. a + n - 1: new[j, vmax + i] = [v >= j] after R3 of the vehicle at a + i
    (new[0]: the occupied cells), by ``rule`` (``RULE_*``; ``hold``: :func:`_hold`'s, for TT,
    TT_MOD and BJH). (Every loop runs over views from index 0, which LLVM vectorises; an offset
    index would be wrapped, as a negative one, at every access.)"""
    occ = planes[0, a : a + n + vmax + 1]
    # R1: each vehicle's fire mask is its previous speed's level's.
    for v in range(vmax + 1):
        lev = masks[level[v]]
        here = planes[v, a : a + n]
        if v < vmax:
            above = planes[v + 1, a : a + n]
            if v == 0:
                for i in range(n):
                    fire[i] = here[i] & ~above[i] & lev[i]
            else:
                for i in range(n):
                    fire[i] |= here[i] & ~above[i] & lev[i]
        else:
            for i in range(n):
                fire[i] |= here[i] & lev[i]
    prev = new[0, vmax : vmax + n]
    ahead = occ[1:]
    for i in range(n):
        o = occ[i]
        prev[i] = o
        g = ~ahead[i]
        gap[i] = g
        r2[i] = o & g  # R2's [v >= 1]
    if rule == RULE_TT or rule == RULE_TT_MOD or rule == RULE_BJH:
        for i in range(n):
            r2[i] &= ~hold[i]
    if rule == RULE_FI:  # [v >= j] = G_j, whatever the previous speed; the noise at vmax only
        for j in range(1, vmax):
            row = new[j, vmax : vmax + n]
            ahead = occ[j + 1 :]
            for i in range(n):
                row[i] = r2[i]
                r2[i] &= ~ahead[i]
    else:
        for j in range(1, vmax):
            row = new[j, vmax : vmax + n]
            plane = planes[j, a : a + n]
            ahead = occ[j + 1 :]
            for i in range(n):
                g = gap[i] & ~ahead[i]  # G_(j + 1)
                gap[i] = g
                nxt = plane[i] & g  # R2's [v >= j + 1]
                row[i] = nxt | (r2[i] & ~fire[i])  # R3's [v >= j]
                r2[i] = nxt
    row = new[vmax, vmax : vmax + n]
    if rule == RULE_CRUISE:  # at vmax before and after R2 (g >= vmax): no noise
        top = planes[vmax, a : a + n]
        for i in range(n):
            row[i] = r2[i] & (~fire[i] | top[i])
    else:
        for i in range(n):
            row[i] = r2[i] & ~fire[i]


@njit(nogil=True, cache=True, inline="always")
def _look_width(vmax):
    """The cells beyond a block VE reads: its leaders' gaps reach vmax + 2 cells ahead, and the
    gap planes of cells up to vmax ahead another vmax + 1."""
    return 2 * vmax + 2


@njit(nogil=True, cache=True)
def _look(planes, head, look, a, n, ncells, ahead):
    """look[j, i] = plane j at cell (a + i) mod K of the step's start, i < n + ``ahead``: the
    block's cells and those ahead from ``planes``, the ring's first cells (already moved) from
    ``head``, the step start's copy of them."""
    vmax = planes.shape[0] - 1
    width = n + ahead
    inside = min(width, ncells - a)
    for j in range(vmax + 1):
        row = look[j]
        src = planes[j, a : a + inside]
        for i in range(inside):
            row[i] = src[i]
        for i in range(inside, width):
            row[i] = head[j, (a + i) % ncells]


@njit(nogil=True, cache=True)
def _anticipation(look, new, masks, fire, ext, reach, r2, n, level, vmax):
    """VE's R1-R3 for the block whose cells (and those ahead) ``look`` holds: new[j, vmax + i] as
    :func:`_rules` gives it. [v >= j] after R2 = [v(t-1) >= j - 1] AND [g + v_anti >= j], the
    latter G_j OR, over the gaps g' < j, [g = g'] AND [v_anti >= j - g'] of the leader at
    c + g' + 1, where [v_anti >= m] = (m <= vmax - 1) AND [v_l >= m] AND G_(m + 1)."""
    occ = look[0]
    cells = n + vmax + 1  # the cells whose gap planes the block reads (its own and its leaders')
    ones = ~np.uint64(0)
    for i in range(cells):
        ext[0, i] = ones
    for k in range(1, vmax + 2):  # ext[k, i] = G_k at cell a + i
        below = ext[k - 1]
        row = ext[k]
        ahead = occ[k:]
        for i in range(cells):
            row[i] = below[i] & ~ahead[i]
    for v in range(vmax + 1):  # R1, as _rules
        lev = masks[level[v]]
        here = look[v]
        if v < vmax:
            above = look[v + 1]
            if v == 0:
                for i in range(n):
                    fire[i] = here[i] & ~above[i] & lev[i]
            else:
                for i in range(n):
                    fire[i] |= here[i] & ~above[i] & lev[i]
        else:
            for i in range(n):
                fire[i] |= here[i] & lev[i]
    prev = new[0, vmax : vmax + n]
    for i in range(n):
        prev[i] = occ[i]
    for j in range(1, vmax + 1):
        gj = ext[j]
        for i in range(n):
            reach[i] = gj[i]  # [g + v_anti >= j]
        for gp in range(j):
            m = j - gp
            if m > vmax - 1:
                continue
            here_gap = ext[gp]
            lead = occ[gp + 1 :]
            lead_speed = look[m, gp + 1 :]
            lead_gap = ext[m + 1, gp + 1 :]
            for i in range(n):
                reach[i] |= here_gap[i] & lead[i] & lead_speed[i] & lead_gap[i]
        slower = look[j - 1]
        if j > 1:
            row = new[j - 1, vmax : vmax + n]
            for i in range(n):
                nxt = slower[i] & reach[i]  # R2's [v >= j]
                row[i] = nxt | (r2[i] & ~fire[i])  # R3's [v >= j - 1]
                r2[i] = nxt
        else:
            for i in range(n):
                r2[i] = slower[i] & reach[i]
    row = new[vmax, vmax : vmax + n]
    for i in range(n):
        row[i] = r2[i] & ~fire[i]


@njit(nogil=True, cache=True)
def _headway(look, new, masks, level, masks2, gates, ext, accel, dec, n, vmax, reach):
    """TOCA's R1-R3 for the block whose cells (and ``reach`` cells ahead) ``look`` holds:
    new[j, vmax + i] as :func:`_rules` gives it."""
    occ = look[0]
    ones = ~np.uint64(0)
    for i in range(n):
        ext[0, i] = ones
    for k in range(1, reach + 1):  # ext[k, i] = G_k at cell a + i
        below = ext[k - 1]
        row = ext[k]
        ahead = occ[k:]
        for i in range(n):
            row[i] = below[i] & ~ahead[i]
    for i in range(n):
        accel[i] = 0
        dec[i] = 0
    for v in range(vmax):  # R1: g > v H, that is g >= m
        here = look[v]
        above = look[v + 1]
        for m in range(gates.shape[2]):
            lanes = gates[0, v, m]
            if lanes:
                g = ext[m]
                for i in range(n):
                    accel[i] |= here[i] & ~above[i] & g[i] & lanes
    draws = masks[level[0]]
    prev = new[0, vmax : vmax + n]
    for i in range(n):
        accel[i] &= draws[i]
        prev[i] = occ[i]
    for j in range(1, vmax + 1):  # R2: [v >= j] = ([v >= j] OR accelerated [v >= j - 1]) AND G_j
        row = new[j, vmax : vmax + n]
        here = look[j]
        below = look[j - 1]
        g = ext[j]
        for i in range(n):
            row[i] = (here[i] | (accel[i] & below[i])) & g[i]
    for v in range(1, vmax + 1):  # R3's condition: v > 0 and g < v H, that is not g >= m
        here = new[v, vmax : vmax + n]
        for m in range(1, gates.shape[2]):
            lanes = gates[1, v, m]
            if lanes:
                g = ext[m]
                if v < vmax:
                    above = new[v + 1, vmax : vmax + n]
                    for i in range(n):
                        dec[i] |= here[i] & ~above[i] & ~g[i] & lanes
                else:
                    for i in range(n):
                        dec[i] |= here[i] & ~g[i] & lanes
    draws = masks2[0]
    for i in range(n):
        dec[i] &= draws[i]
    for j in range(1, vmax):  # R3: one slower where dec (ascending: [v >= j + 1] not yet changed)
        row = new[j, vmax : vmax + n]
        up = new[j + 1, vmax : vmax + n]
        for i in range(n):
            row[i] = up[i] | (row[i] & ~dec[i])
    row = new[vmax, vmax : vmax + n]
    for i in range(n):
        row[i] &= ~dec[i]


@njit(nogil=True, cache=True)
def _move(planes, new, a, n, vmax):
    """R4 for the cells a .. a + n - 1 of the new state: plane j at cell c is the OR over speeds
    v >= j of the vehicles of exact speed v at cell c - v (new[., vmax + i - v]; its first vmax
    columns hold the block before's last cells), built from plane vmax down."""
    top = planes[vmax, a : a + n]
    fast = new[vmax, :n]
    for i in range(n):
        top[i] = fast[i]
    for j in range(vmax - 1, -1, -1):
        out = planes[j, a : a + n]
        above = planes[j + 1, a : a + n]
        here = new[j, vmax - j : vmax - j + n]
        faster = new[j + 1, vmax - j : vmax - j + n]
        for i in range(n):
            out[i] = above[i] | (here[i] & ~faster[i])


@njit(nogil=True, cache=True)
def steps(
    planes,
    spare,
    nsteps,
    t_first,
    key,
    thr,
    kinds,
    lowbit,
    level,
    rule,
    thr2,
    kinds2,
    lowbit2,
    aux,
    gates,
    measure,
    zeros_from,
    bounds,
    segment_counts,
    lane_vehicles,
    crossings0,
    m2,
    counts,
    depth,
    jcounts,
    tail,
):
    """Advance every lane by ``nsteps`` steps (steps t_first .. t_first + nsteps - 1, 1-based).

    Parameters
    ----------
    planes : uint64[vmax + 1, K + vmax]
        The state, updated in place (thermometer planes; columns K .. K + vmax - 1 of plane 0
        mirror columns 0 .. vmax - 1).
    spare : uint64[vmax + 1, BLOCK + vmax]
        Scratch: the new speeds of a block and of the vmax cells before it.
    key : uint64
        The word's noise key.
    thr : uint64[levels, NOISE_BITS + 1]
        Bit plane b of every lane's threshold T of each noise level (row NOISE_BITS: T = 2**16);
        ``lowbit`` the lowest bit set in any; ``level[v]`` the level of previous speed v.
        ``kinds`` (int64, same shape) says which planes are all zeros, all ones or mixed.
    rule : int
        The rule (``RULE_*``); ``thr2``, ``kinds2``, ``lowbit2`` (one level) the second draw's
        noise (TT_MOD, BJH, TOCA); ``aux`` (uint64[K]) BJH's marks, updated in place, and
        ``gates`` (uint64[2, vmax + 1, M + 1]) TOCA's gap thresholds by lane (else unused).
    measure : bool
        Measure every step of the call: ``crossings0[r]`` (lane r's crossings of boundary 0),
        ``m2[r]`` (the sum of M2's numerator), ``counts`` (stopped vehicles; zero gaps before the
        move of the steps from index ``zeros_from`` on). ``segment_counts`` (int64[L, 64]: the
        lanes' vehicles in segment l, which starts at cell ``bounds[l]``) must hold the counts of
        the state the call starts from; ``lane_vehicles`` (int64[64]) are the lanes' N.
    depth : int
        G: with G > 0 a measured step also counts the joint (speed, gap) below G into ``jcounts``
        (uint64[COUNT_BITS, len(joint_rows(vmax, G))], bit-major) and from G on into ``tail`` (int64[64,
        vmax + 1, K] and a spare lane's, flat); see joint_rows.
    """
    vmax = planes.shape[0] - 1
    ncells = planes.shape[1] - vmax
    nlevels = thr.shape[0]
    nseg = bounds.shape[0]
    masks = np.zeros((nlevels, BLOCK), np.uint64)
    rand = np.zeros(BLOCK, np.uint64)
    fire = np.zeros(BLOCK, np.uint64)
    gap = np.zeros(BLOCK, np.uint64)
    r2 = np.zeros(BLOCK, np.uint64)
    holds = rule == RULE_TT or rule == RULE_TT_MOD or rule == RULE_BJH
    masks2 = np.zeros((1, BLOCK), np.uint64)
    hold = np.zeros(BLOCK, np.uint64)
    ve = rule == RULE_VE
    toca = rule == RULE_TOCA
    second_draw = holds or toca
    width = _look_width(vmax) if ve else (max(gates.shape[2] - 1, vmax) if toca else 0)
    head = np.zeros((vmax + 1, min(ncells, width)), np.uint64)
    look = np.zeros((vmax + 1, BLOCK + width if ve or toca else 0), np.uint64)
    ext = np.zeros((max(vmax + 2, width + 1), BLOCK + vmax + 1 if ve or toca else 0), np.uint64)
    new = spare
    joint = measure and depth > 0
    nq = jcounts.shape[1]
    jhead = np.zeros(depth + 1, np.uint64)
    jext = np.zeros(BLOCK + depth + 1, np.uint64)
    words = np.zeros((BLOCK, nq), np.uint64)
    vertical = np.zeros((10, nq), np.uint64)
    opened = np.zeros(1, np.uint64)
    origin = np.zeros(LANES + 1, np.int64)  # and the spare lane's
    origin[LANES] = LANES * (vmax + 1) * ncells
    first = np.zeros(LANES, np.int64)
    nonempty = np.uint64(0)
    for r in range(LANES):
        if lane_vehicles[r] > 0:
            nonempty |= _U1 << np.uint64(r)
    for s in range(nsteps):
        t = t_first + s
        k1, k2 = step_keys(key, t)
        count_zeros = measure and s >= zeros_from
        new[:, :vmax] = 0  # the cells before cell 0 (the ring's last) come at the end
        second = planes[0, 1]  # (ncells > vmax >= 1)
        if ve or toca:
            head[:, :] = planes[:, : head.shape[1]]
        if joint:
            _joint_start(planes, jhead, opened, first, nonempty, depth, ncells)
        for a in range(0, ncells, BLOCK):
            n = min(BLOCK, ncells - a)
            if lowbit < NOISE_BITS:
                _noise(masks, rand, a, n, k1, k2, thr, kinds, lowbit)
            else:
                for lev in range(nlevels):
                    masks[lev, :n] = thr[lev, NOISE_BITS]
            if second_draw:
                if lowbit2 < NOISE_BITS:  # draw 1: the random words of cells K + c
                    _noise(masks2, rand, ncells + a, n, k1, k2, thr2, kinds2, lowbit2)
                else:
                    masks2[0, :n] = thr2[0, NOISE_BITS]
            if holds:
                _hold(planes, aux, masks2, hold, second, a, n, ncells, rule)
            if ve:
                _look(planes, head, look, a, n, ncells, width)
                _anticipation(look, new, masks, fire, ext, gap, r2, n, level, vmax)
            elif toca:
                _look(planes, head, look, a, n, ncells, width)
                _headway(look, new, masks, level, masks2, gates, ext, fire, gap, n, vmax, width)
            else:
                _rules(planes, new, masks, fire, gap, r2, a, n, level, vmax, rule, hold)
            if rule == RULE_BJH:  # marked: it held now, or it was and stays stopped
                mark = aux[a : a + n]
                moving = new[1, vmax : vmax + n]
                for i in range(n):
                    mark[i] = hold[i] | (mark[i] & ~moving[i])
            if measure:
                occ = planes[0]
                here, moving = new[0], new[1]
                for i in range(n):
                    rand[i] = here[vmax + i] & ~moving[vmax + i]
                _count_words(counts, COUNT_STOPPED, rand, n)
                if count_zeros:
                    for i in range(n):
                        rand[i] = occ[a + i] & occ[a + i + 1]
                    _count_words(counts, COUNT_ZERO_GAP, rand, n)
                if joint:
                    _joint_block(
                        planes, new, jhead, jext, gap, words, vertical, jcounts, tail, opened, origin,
                        a, n, vmax, depth, ncells,
                    )  # fmt: skip
            # In place: no cell of this block is read again but through plane 0's mirror.
            _move(planes, new, a, n, vmax)
            for j in range(vmax + 1):  # the block's last vmax cells, for the next block
                for i in range(vmax):
                    new[j, i] = new[j, n + i]
        if joint:
            _joint_end(tail, opened, origin, first, ncells)
        # The first vmax cells also receive the moves from the ring's last cells.
        for j in range(vmax + 1):
            for c in range(vmax):
                acc = np.uint64(0)
                for v in range(max(j, c + 1), vmax + 1):
                    above = new[v + 1, vmax + c - v] if v < vmax else np.uint64(0)
                    acc |= new[v, vmax + c - v] & ~above
                planes[j, c] |= acc
        for j in range(vmax):
            planes[0, ncells + j] = planes[0, j]
        if measure:
            _crossings(planes, bounds, segment_counts, crossings0, vmax, ncells, ve)
            for r in range(LANES):
                total = 0
                for seg in range(nseg):
                    d = nseg * segment_counts[seg, r] - lane_vehicles[r]
                    total += d * d
                m2[r] += total
    return nsteps


@njit(nogil=True, cache=True, inline="always")
def _crossings(planes, bounds, segment_counts, crossings0, vmax, ncells, several):
    """Carry the segments' counts over the step's crossings of their boundaries (at most one
    vehicle of a lane crosses a boundary in a step, unless ``several``: then the vehicles at
    b + e, e < vmax, each count), and count boundary 0's."""
    nseg = bounds.shape[0]
    for seg in range(nseg):
        b = bounds[seg]
        before = seg - 1 if seg > 0 else nseg - 1
        crossed = np.uint64(0)
        for e in range(vmax):
            c = b + e
            if c >= ncells:
                c -= ncells
            crossed |= planes[e + 1, c]
            if several or e == vmax - 1:
                while crossed:
                    r = _cttz(crossed)
                    segment_counts[seg, r] += 1
                    segment_counts[before, r] -= 1
                    if b == 0:
                        crossings0[r] += 1
                    crossed &= crossed - _U1


# -- the joint (speed, gap) counts behind the distributions --------------------------------------
# With ``depth`` G > 0 a measured step also counts, per lane, the joint (v(t), g_s(t-1)) of the
# scalar kernel's Tally (the new speed of each vehicle and its gap before the move):
#
# - below G, bit-sliced: C(j, g) = the vehicles with v(t) >= j and g_s(t-1) >= g, one count of
#   each (j, g) of :func:`joint_rows` (the speed planes themselves for g <= j < G: a vehicle never
#   moves beyond its gap; the gap planes occupied AND G_g for j = 0; their ANDs for 1 <= j < g);
#   the joint below G is their inclusion-exclusion (engine.ensemble.words). The rows of a block
#   sit side by side, words[cell, row], so that the carry-save adders run over the rows at once.
# - from G on, sparse: a vehicle whose gap is G or more (plane occupied AND G_G) opens its lane's
#   gap, the lane's next vehicle in the ring closes it, and the pair (v, g) goes to ``tail[r, v,
#   g]`` (the gaps that wrap past the ring's end close at the lane's first vehicle).


def joint_rows(vmax: int, depth: int) -> list[tuple[int, int]]:
    """The (j, g) of each row of the joint's bit-sliced counts, in the kernel's order. (The speed
    planes C(j, j) of j >= G cancel out of the joint below G: not counted.)"""
    rows = [(j, j) for j in range(1, min(vmax, depth - 1) + 1)]
    for g in range(1, depth + 1):
        rows.append((0, g))
        rows.extend((j, g) for j in range(1, min(vmax, g - 1) + 1))
    return rows


@njit(nogil=True, cache=True)
def _joint_block(planes, new, head, ext, gap, words, acc, jcounts, tail, opened, origin, a, n, vmax, depth, ncells):
    """Count the joint of the vehicles at cells a .. a + n - 1 (``new``: their speeds after R3,
    ``planes[0]``: the occupancy before the move, unmoved from cell a on; ``head``: cells 0 .. G
    of it, taken before the step moved them). ``opened[0]``: the lanes whose gap is open;
    ``tail``: the flat counts of the gaps from G on (int64[64 (vmax + 1) K])."""
    # ext[i] = occupancy before the move of cell a + i, i <= n + G (the ring's first cells again
    # past its end).
    m = n + depth + 1
    split = min(m, ncells - a)
    occ = planes[0, a : a + split]
    for i in range(split):
        ext[i] = occ[i]
    for i in range(split, m):
        ext[i] = head[a + i - ncells]
    far_row = words.shape[1] - 1 - min(vmax, depth - 1)  # (0, G): occupied AND G_G
    # words[i, q] = the word of row q (joint_rows) at cell a + i; gap[i] = occupied AND G_g.
    speeds = min(vmax, depth - 1)
    for j in range(1, speeds + 1):
        plane = new[j, vmax : vmax + n]
        for i in range(n):
            words[i, j - 1] = plane[i]
    for i in range(n):
        gap[i] = ext[i]
    row = speeds
    for g in range(1, depth + 1):
        ahead = ext[g : g + n]
        for i in range(n):
            x = gap[i] & ~ahead[i]
            gap[i] = x
            words[i, row] = x
        row += 1
        for j in range(1, min(vmax, g - 1) + 1):
            plane = new[j, vmax : vmax + n]
            for i in range(n):
                words[i, row] = plane[i] & gap[i]
            row += 1
    _count_rows(jcounts, words, acc, n)
    # The gaps of G and more, one by one: the pair (v, g) of a gap opened at cell c_o and closed
    # at c is tail[r, v, g], g = c - c_o - 1, at origin[r] + c of the flat counts.
    lanes = opened[0]
    stride = np.int64(ncells)
    lane_stride = np.int64(vmax + 1) * stride
    for i in range(n):
        c = a + i
        closing = ext[i] & lanes
        f = words[i, far_row]
        if closing | f:
            lanes = (lanes & ~closing) | f
            # Eight bits at a time, without a branch: past the last one, lane 64 (a spare lane
            # of the counts, its origin at its own first count) takes the count.
            while closing:
                for _ in range(8):
                    tail[origin[_cttz64(closing)] + c] += 1
                    closing &= closing - _U1
            v = vmax  # the lanes opening a gap, fastest first (f: those of speed v or less)
            while f:
                fast = f & new[v, vmax + i] if v > 0 else f  # of speed v
                f &= ~fast
                base = np.int64(v) * stride - c - 1
                while fast:
                    for _ in range(4):
                        r = _cttz64(fast)
                        origin[r] = np.int64(r) * lane_stride + base
                        fast &= fast - _U1
                v -= 1
            origin[LANES] = LANES * lane_stride
    opened[0] = lanes


@njit(nogil=True, cache=True)
def _count_rows(jcounts, words, acc, n):
    """Add words[0 .. n - 1, q] into the bit-sliced count of row q, jcounts[:, q], for every q:
    carry-save adders over eight cells and a 9-bit count per row (``acc``, uint64[10, rows]:
    scratch; a block has at most 2**9 - 1 cells), then a ripple-carry adder into ``jcounts``
    (bit-major: uint64[COUNT_BITS, rows]), all rows side by side (loops LLVM vectorises)."""
    nq = words.shape[1]
    acc[:] = 0
    ones, twos, fours = acc[0], acc[1], acc[2]
    a3, a4, a5, a6, a7, a8 = acc[3], acc[4], acc[5], acc[6], acc[7], acc[8]
    i = 0
    while i + 8 <= n:
        w0, w1, w2, w3 = words[i], words[i + 1], words[i + 2], words[i + 3]
        w4, w5, w6, w7 = words[i + 4], words[i + 5], words[i + 6], words[i + 7]
        for q in range(nq):
            o = ones[q]
            u = o ^ w0[q]
            twos_a = (o & w0[q]) | (u & w1[q])
            o = u ^ w1[q]
            u = o ^ w2[q]
            twos_b = (o & w2[q]) | (u & w3[q])
            o = u ^ w3[q]
            t = twos[q]
            u = t ^ twos_a
            fours_a = (t & twos_a) | (u & twos_b)
            t = u ^ twos_b
            u = o ^ w4[q]
            twos_a = (o & w4[q]) | (u & w5[q])
            o = u ^ w5[q]
            u = o ^ w6[q]
            twos_b = (o & w6[q]) | (u & w7[q])
            o = u ^ w7[q]
            u = t ^ twos_a
            fours_b = (t & twos_a) | (u & twos_b)
            t = u ^ twos_b
            f = fours[q]
            u = f ^ fours_a
            carry = (f & fours_a) | (u & fours_b)
            fours[q] = u ^ fours_b
            ones[q] = o
            twos[q] = t
            x = a3[q]
            a3[q] = x ^ carry
            carry &= x
            x = a4[q]
            a4[q] = x ^ carry
            carry &= x
            x = a5[q]
            a5[q] = x ^ carry
            carry &= x
            x = a6[q]
            a6[q] = x ^ carry
            carry &= x
            x = a7[q]
            a7[q] = x ^ carry
            a8[q] ^= carry & x
        i += 8
    for k in range(i, n):  # the last n % 8 cells, one word at a time
        w = words[k]
        for q in range(nq):
            carry = w[q]
            for b in range(9):
                x = acc[b, q]
                acc[b, q] = x ^ carry
                carry &= x
    # jcounts[:, q] += acc[:, q]: a ripple-carry adder, rows side by side.
    carry_row = acc[9]
    carry_row[:] = 0
    for b in range(jcounts.shape[0]):
        out = jcounts[b]
        if b < 9:
            add = acc[b]
            for q in range(nq):
                x = out[q]
                y = add[q]
                c = carry_row[q]
                u = x ^ y
                out[q] = u ^ c
                carry_row[q] = (x & y) | (c & u)
        else:
            for q in range(nq):
                x = out[q]
                c = carry_row[q]
                out[q] = x ^ c
                carry_row[q] = x & c


@njit(nogil=True, cache=True)
def _joint_start(planes, head, opened, first, nonempty, depth, ncells):
    """Before a step moves anything: ``head`` = the occupancy of cells 0 .. G (round the ring
    again on rings of G cells or fewer), each non-empty lane's first vehicle, no gap open."""
    for m in range(depth + 1):
        head[m] = planes[0, m % ncells]
    seen = np.uint64(0)
    for c in range(ncells):
        fresh = planes[0, c] & ~seen
        while fresh:
            r = _cttz(fresh)
            first[r] = c
            fresh &= fresh - _U1
        seen |= planes[0, c]
        if seen == nonempty:
            break
    opened[0] = 0


@njit(nogil=True, cache=True)
def _joint_end(tail, opened, origin, first, ncells):
    """Close the gaps still open at the ring's end at their lane's first vehicle."""
    lanes = opened[0]
    while lanes:
        r = _cttz(lanes)
        tail[origin[r] + first[r] + ncells] += 1
        lanes &= lanes - _U1
    opened[0] = 0
