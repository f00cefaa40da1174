"""A word of up to 64 runs: each lane its own start, vehicle count and noise, one kernel call.

A lane is a run's parameters: the VDR-TCA's (ModelParameters) or a zoo model's (RuleParameters)
whose rule the kernel has (:func:`lane_rule`; the runs of a word share it, K and vmax).

:func:`run_word` is to the ensemble kernel what engine.runs.run is to the scalar one: it places
each lane's vehicles exactly as the scalar run of the same parameters does
(engine.simulation.initial_state, from the lane's own seed), runs the transient and the window
on the word's noise key, and returns each lane's :class:`engine.measure.observables.Summary`
through the same :class:`~engine.measure.observables.Tally`: flow, speed, stopped fraction, M1,
M2 and, measured with distributions, each lane's exact joint (v(t), g_s(t-1)) counts behind the
speed spread, the gap statistics, the three distributions and the time-gap median (bit-sliced
below :data:`DEPTH`, the longer gaps one by one: engine.ensemble.kernel.joint_rows).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from engine.ensemble import kernel
from engine.kernels.layout import UPDATES
from engine.measure.measurement import Measurement
from engine.measure.observables import Summary, Tally
from engine.models import ModelParameters
from engine.simulation import derive_streams, initial_state

LANES = kernel.LANES
NOISE_BITS = kernel.NOISE_BITS
#: Words a kernel call may add into one bit-sliced count (kernel.COUNT_BITS) with room to spare.
_CALL_WORDS = 1 << 30
#: The largest G: the gaps below G are counted bit-sliced, per (speed, gap) class, the longer ones
#: vehicle by vehicle. Each word takes the G of :func:`depth` (any G gives the same counts).
DEPTH = 16
#: The cost model behind :func:`depth`, ns per cell-word on the machine of docs/performance.md: a
#: row of the bit-sliced counts, and a gap of G or more (opened and closed one by one).
ROW_NS, GAP_NS = 1.3, 7.0
#: Bytes of a word's joint counts of the gaps from G on (int64[64 + 1, vmax + 1, K]) beyond which
#: its distributions stay on the scalar kernel (K = 43,018 cells at vmax = 5).
JOINT_BYTES = 1 << 27


#: Why the zoo's other rules (engine.kernels.layout.RULES) do not run on the ensemble kernel.
NOT_ON_THE_ENSEMBLE = {
    "tasep": "updates its vehicles one after another in its sequential schemes (the parallel one runs as the STCA)",
    "er": "updates its vehicles one after another (TCA+'s ordered sequential scheme); a word updates every cell at once",
    "cochinos": "moves with one speed and keeps another: the planes carry one speed, which the move, the "
    "crossings and the stopped count read as the distance (a plane of the kept surplus moved along would "
    "do; not built)",
    "hs": "has vehicles of 2 cells and an optimal-velocity table scaled by lambda (not built)",
    "bl": "has vehicles of 5 cells and reads its leader's brake light and speed (not built)",
    "kkw": "has vehicles of 15 cells, vmax 60 and reads its leader's speed (not built)",
}


def lane_rule(params):
    """The kernel's rule of ``params`` (kernel.RULE_*), p' by previous speed (draw 0) and the
    second draw's p; None when the kernel does not run its model (:data:`NOT_ON_THE_ENSEMBLE`).

    The VDR-TCA and the zoo entries whose rule is the VDR-TCA's with other parameters run as it:
    the STCA (``stca``: CA-184, the deterministic NaSch, the STCA) and the parallel TASEP (the
    STCA with vmax = 1), p' = p at every speed."""
    if isinstance(params, ModelParameters):
        return kernel.RULE_VDR, tuple(params.p_by_speed), 0.0
    if params.spec.plugin is not None:  # (a plugin's rule is a scalar function: engine.kernels.plugin)
        return None
    rule, vmax = params.spec.rule, params.vmax
    prm = params.spec.vector(params)
    if rule == "stca" or (rule == "tasep" and prm["update"] == UPDATES.index("parallel")):
        return kernel.RULE_VDR, (prm["p"],) * (vmax + 1), 0.0
    if rule == "cruise":
        return kernel.RULE_CRUISE, (prm["p_stopped"],) + (prm["p_moving"],) * vmax, 0.0
    if rule == "fi":
        return kernel.RULE_FI, (prm["p"],) * (vmax + 1), 0.0
    if rule == "tt":
        return kernel.RULE_TT, (0.0,) * (vmax + 1), 0.0
    if rule == "tt-mod":
        return kernel.RULE_TT_MOD, (prm["p"],) * (vmax + 1), prm["p_t"]
    if rule == "bjh":
        return kernel.RULE_BJH, (prm["p"],) * (vmax + 1), prm["p_s"]
    if rule == "ve":
        return kernel.RULE_VE, (prm["p"],) * (vmax + 1), 0.0
    if rule == "toca":
        return kernel.RULE_TOCA, (prm["p_ac"],) * (vmax + 1), prm["p_dc"]
    return None


def refusal(params, measurement: Measurement) -> str | None:
    """Why the runs of ``params`` measured so cannot go into a word (None: they can)."""
    if lane_rule(params) is None:
        why = (
            f"is a plugin's model (from {params.spec.package}): its rule runs on the scalar kernel only"
            if params.spec.plugin is not None
            else NOT_ON_THE_ENSEMBLE.get(params.spec.rule, "is not one of its rules")
        )
        return f"the ensemble kernel does not run {params.spec.name}: it {why}"
    if params.ramp is not None:
        return "a p schedule changes p' every step: the ensemble kernel takes constant noise"
    if params.rng != "fast":
        return f"the {params.rng} noise stream is the scalar kernel's (the ensemble kernel draws its own words)"
    if params.cells <= params.vmax:
        return "the ensemble kernel needs a ring longer than vmax"
    if measurement.distributions:
        if lane_rule(params)[0] != kernel.RULE_VDR:  # (checked against the scalar Tally for it alone)
            return f"the distributions of {params.spec.name} are the scalar kernel's (the ensemble counts the VDR-TCA's rule's)"
        if measurement.time_gap == "post":
            return "the time gaps paired after the move (--time-gap post) are the scalar kernel's"
        if _joint_bytes(params.cells, params.vmax) > JOINT_BYTES:
            return (
                f"the distributions of a ring over {JOINT_BYTES // _joint_bytes(1, params.vmax):,} cells "
                f"at vmax = {params.vmax} are the scalar kernel's (a word's joint counts would take over "
                f"{JOINT_BYTES >> 20} MB)"
            )
    return None


def _joint_bytes(cells: int, vmax: int) -> int:
    return 8 * (LANES + 1) * (vmax + 1) * cells  # the lanes' and the kernel's spare lane


def word_key(word_seed: int) -> np.uint64:
    """The noise key of a word: the key a scalar run with seed ``word_seed`` would have."""
    return derive_streams(int(word_seed))[1]


def threshold(p: float) -> int:
    """T = ceil(p 2**16): a draw U fires iff U + T >= 2**16."""
    return math.ceil(p * (1 << NOISE_BITS))


def thresholds(lanes: Sequence, draw: int = 0):
    """The kernel's noise arguments of draw ``draw`` for ``lanes``: (thr, kinds, lowbit, level).

    Draw 0: every lane's p' by previous speed (:func:`lane_rule`) becomes T = ceil(p' 2**16); the
    previous speeds whose thresholds agree in every lane share a level (two for the paper's
    (p0, p)). Draw 1: the second draw's p, one level."""
    vmax = lanes[0].vmax
    table = np.zeros((vmax + 1 if draw == 0 else 1, LANES), np.int64)  # T of each previous speed, lane
    for r, params in enumerate(lanes):
        _, by_speed, second = lane_rule(params)
        table[:, r] = [threshold(p) for p in (by_speed if draw == 0 else (second,))]
    rows, level = np.unique(table, axis=0, return_inverse=True)
    thr = np.zeros((rows.shape[0], NOISE_BITS + 1), np.uint64)
    for lev, row in enumerate(rows):
        for b in range(NOISE_BITS + 1):
            word = 0
            for r in range(LANES):
                word |= ((int(row[r]) >> b) & 1) << r
            thr[lev, b] = word
    kinds = np.where(
        thr == 0, kernel.BIT_ZERO, np.where(thr == np.uint64(2**64 - 1), kernel.BIT_ONE, kernel.BIT_MIXED)
    )
    for lev in range(thr.shape[0]):  # below a level's lowest set bit its carry stays 0
        set_bits = np.flatnonzero(thr[lev, :NOISE_BITS])
        kinds[lev, : set_bits[0] if set_bits.size else NOISE_BITS] = kernel.BIT_SKIP
    low = [b for b in range(NOISE_BITS) if thr[:, b].any()]
    lowbit = low[0] if low else NOISE_BITS
    return thr, kinds.astype(np.int64), lowbit, np.asarray(level, np.int64).reshape(table.shape[0])


def gates(lanes: Sequence) -> np.ndarray:
    """TOCA's gap thresholds (kernel.RULE_TOCA): uint64[2, vmax + 1, M + 1], bit r of
    [0, v, m] set when lane r's R1 condition g > v H is g >= m = floor(v H) + 1 (v < vmax), of
    [1, v, m] when its R3 condition g < v H is g < m = ceil(v H) (v >= 1; m = 0: never), with
    the same floating-point products as the scalar rule; one empty threshold for the other rules."""
    vmax = lanes[0].vmax
    toca = [(r, params.spec.vector(params)["headway"]) for r, params in enumerate(lanes)
            if lane_rule(params)[0] == kernel.RULE_TOCA]  # fmt: skip
    marks = [(0, v, math.floor(v * h) + 1, r) for r, h in toca for v in range(vmax)]
    marks += [(1, v, math.ceil(v * h), r) for r, h in toca for v in range(1, vmax + 1)]
    out = np.zeros((2, vmax + 1, 1 + max((m for _, _, m, _ in marks), default=0)), np.uint64)
    for side, v, m, r in marks:
        out[side, v, m] |= np.uint64(1) << np.uint64(r)
    return out


def pack(lanes: Sequence) -> np.ndarray:
    """The thermometer planes (uint64[vmax + 1, K + vmax]) of each lane's start."""
    cells, vmax = lanes[0].cells, lanes[0].vmax
    planes = np.zeros((vmax + 1, cells + vmax), np.uint64)
    for r, params in enumerate(lanes):
        x, v = initial_state(params)
        bit = np.uint64(1) << np.uint64(r)
        for j in range(vmax + 1):
            planes[j, x[v >= j]] |= bit
    planes[0, cells:] = planes[0, :vmax]
    return planes


def lane_bits(plane: np.ndarray) -> np.ndarray:
    """bool[64, n]: lane r's bits of a row of words."""
    return ((plane[None, :] >> np.arange(LANES, dtype=np.uint64)[:, None]) & np.uint64(1)).astype(bool)


def _lane_sums(planes: np.ndarray, cells: int, nseg: int):
    """Each lane's sum of positions, vehicles per M2 segment (int64[nseg, 64]) and zero gaps now."""
    positions, pairs = np.zeros(LANES, np.int64), np.zeros(LANES, np.int64)
    segments = np.zeros((nseg, LANES), np.int64)
    kernel.lane_sums(planes[0, : cells + 1], cells // nseg, positions, segments, pairs)
    return positions, segments, pairs


def _counted(counts: np.ndarray) -> np.ndarray:
    """int64[rows, 64]: the bit-sliced counts as numbers."""
    bits = ((counts[:, :, None] >> np.arange(LANES, dtype=np.uint64)) & np.uint64(1)).astype(np.int64)
    return (bits << np.arange(counts.shape[1], dtype=np.int64)[None, :, None]).sum(axis=1)


def _check(lanes: Sequence, measurement: Measurement) -> None:
    if not 1 <= len(lanes) <= LANES:
        raise ValueError(f"a word holds 1 to {LANES} runs, got {len(lanes)}")
    first = lanes[0]
    for params in lanes:
        reason = refusal(params, measurement)
        if reason:
            raise ValueError(reason)
        if (params.cells, params.vmax) != (first.cells, first.vmax):
            raise ValueError("the runs of a word share K and vmax")
        if lane_rule(params)[0] != lane_rule(first)[0]:
            raise ValueError("the runs of a word share the kernel's rule")


#: The rows of :func:`run_sums`: the window's sums of the per-step counts of a run, as
#: engine.measure.observables.Tally.sums holds them.
SUMS = ("travelled", "stopped", "zero_gaps", "m2")


#: Cell-lane updates of one kernel call when the caller may stop the word (about 0.05 s; a
#: quarter of it with distributions, which cost up to four times as much a step).
CHUNK_CELL_LANES = 1 << 28


def run_sums(
    lanes: Sequence,
    measurement: Measurement,
    word_seed: int,
    should_stop=None,
    on_chunk=None,
):
    """Run ``lanes`` (1 to 64 runs of one K and vmax) in one word: the window's sums
    (int64[len(SUMS), len(lanes)]) and the planes of the end state; None when ``should_stop()``
    said so between two kernel calls. ``on_chunk(work)`` is told the vehicle-updates of each call.

    Lane r's result depends on ``word_seed``, r and its own parameters only, never on the chunks."""
    done = run_counts(lanes, measurement, word_seed, should_stop, on_chunk)
    return None if done is None else done[:2]


def run_counts(
    lanes: Sequence[ModelParameters],
    measurement: Measurement,
    word_seed: int,
    should_stop=None,
    on_chunk=None,
    gap_depth: int | None = None,
):
    """:func:`run_sums` and, measured with distributions, each lane's joint counts
    (int64[len(lanes), vmax + 1, K]: ``joint[r, v, g]`` the vehicle-steps of lane r with speed
    v(t) = v and space gap g_s(t-1) = g, as the scalar runs' Tally.joint_pre), else None.
    ``gap_depth``: the G to count with (1 .. K; the same counts for any), else :func:`depth`'s."""
    _check(lanes, measurement)
    first = lanes[0]
    cells = first.cells
    measurement = measurement.for_ring(cells)
    measurement.check(first)
    nseg = measurement.segments
    key = word_key(word_seed)
    thr, kinds, lowbit, level = thresholds(lanes)
    rule = lane_rule(first)[0]
    thr2, kinds2, lowbit2, _ = thresholds(lanes, 1)
    aux = np.zeros(cells if rule == kernel.RULE_BJH else 1, np.uint64)  # BJH's marks: none at t = 0
    thresholds_by_gap = gates(lanes)
    planes = pack(lanes)
    spare = np.zeros((first.vmax + 1, kernel.BLOCK + first.vmax), np.uint64)
    vehicles = np.zeros(LANES, np.int64)
    vehicles[: len(lanes)] = [p.vehicles for p in lanes]
    bounds = np.arange(nseg, dtype=np.int64) * (cells // nseg)
    crossings0 = np.zeros(LANES, np.int64)
    m2 = np.zeros(LANES, np.int64)
    totals = np.zeros((kernel.COUNT_ROWS, LANES), np.int64)
    # the gaps counted one by one, and a spare lane for the kernel (engine.ensemble.kernel)
    tail = np.zeros((LANES + 1, first.vmax + 1, cells) if measurement.distributions else (0, 0, 0), np.int64)
    rows, joint_totals, chosen = [], None, 0
    per_call = max(1, _CALL_WORDS // (cells + 1))
    if should_stop is not None or on_chunk is not None:
        chunk = CHUNK_CELL_LANES // (4 if measurement.distributions else 1)
        per_call = max(1, min(per_call, chunk // (LANES * cells)))
    work = sum(max(p.vehicles, 1) for p in lanes)  # per step, as engine.sweep.spec.PointTask.work

    def advance(first_step, nsteps, measure, segments):
        done = 0
        while done < nsteps:
            if should_stop is not None and should_stop():
                return False
            n = min(per_call, nsteps - done)
            counts = np.zeros((kernel.COUNT_ROWS, kernel.COUNT_BITS), np.uint64)
            jcounts = np.zeros((kernel.COUNT_BITS, len(rows)), np.uint64)
            # The zero gaps before a step's move are M1 of the step before: not the first's.
            zeros_from = 1 if done == 0 else 0
            kernel.steps(
                planes,
                spare,
                n,
                first_step + done,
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
                thresholds_by_gap,
                measure,
                zeros_from,
                bounds,
                segments,
                vehicles,
                crossings0,
                m2,
                counts,
                chosen if measure else 0,
                jcounts,
                tail.reshape(-1),
            )
            totals[:] += _counted(counts)
            if rows:
                joint_totals[:] += _counted(jcounts.T)
            done += n
            if on_chunk is not None:
                on_chunk(work * n)
        return True

    if not advance(1, measurement.transient, False, np.zeros((nseg, LANES), np.int64)):
        return None
    if measurement.distributions:
        chosen = depth(planes, cells, first.vmax) if gap_depth is None else min(gap_depth, cells)
        rows = kernel.joint_rows(first.vmax, chosen)
        joint_totals = np.zeros((len(rows), LANES), np.int64)
    start, segments, _ = _lane_sums(planes, cells, nseg)
    if not advance(measurement.transient + 1, measurement.steps, True, segments):
        return None
    end, _, last_zeros = _lane_sums(planes, cells, nseg)  # (the zero gaps: M1 of the last step)
    sums = np.stack(
        [
            end - start + cells * crossings0,
            totals[kernel.COUNT_STOPPED],
            totals[kernel.COUNT_ZERO_GAP] + last_zeros,
            m2,
        ]
    )
    joint = None
    if chosen:
        joint = _joint(rows, joint_totals, tail[:LANES], vehicles * measurement.steps, first.vmax, chosen)[
            : len(lanes)
        ]
    return sums[:, : len(lanes)], planes, joint


def depth(planes: np.ndarray, cells: int, vmax: int) -> int:
    """The G that costs a word least by :data:`ROW_NS` and :data:`GAP_NS`, from its gaps now (at
    the window's start): a jam wants few rows, free flow long gaps counted bit-sliced."""
    lane, cell = np.nonzero(lane_bits(planes[0, :cells]))  # by lane, then cell
    if not lane.size:
        return 1
    ahead = np.roll(cell, -1)
    last = np.append(lane[1:] != lane[:-1], True)  # each lane's last vehicle: its leader wraps
    firsts = cell[np.flatnonzero(np.append(True, lane[1:] != lane[:-1]))]
    ahead[last] = firsts + cells
    gaps = np.bincount(np.minimum(ahead - cell - 1, DEPTH + 1), minlength=DEPTH + 2)
    longer = gaps[::-1].cumsum()[::-1]  # longer[g] = the gaps of g or more
    best = min(
        range(1, min(DEPTH, cells) + 1),
        key=lambda g: ROW_NS * len(kernel.joint_rows(vmax, g)) + GAP_NS * longer[g] / cells,
    )
    return best


def _joint(rows, counted, tail, vehicle_steps, vmax, depth) -> np.ndarray:
    """int64[64, vmax + 1, K]: the joint of every lane, below G from the counts C(j, g) of
    ``rows`` (kernel.joint_rows; C(j, g) = C(j, j) for g < j: a vehicle never outruns its gap),
    from G on ``tail``'s (``tail`` itself, filled in below G)."""
    # C(j, g); zero for j > vmax, and for j >= G, where any value that does not depend on g cancels
    c = np.zeros((vmax + 2, max(depth, vmax) + 1, LANES), np.int64)
    c[0, 0] = vehicle_steps
    for (j, g), row in zip(rows, counted, strict=True):
        c[j, g] = row
    for j in range(1, min(vmax, depth - 1) + 1):
        c[j, :j] = c[j, j]
    g = slice(0, depth)
    up = slice(1, depth + 1)
    below = c[:-1, g] - c[1:, g] - c[:-1, up] + c[1:, up]  # [v, g, lane], g < G
    tail[:, :, :depth] = np.moveaxis(below, 2, 0)  # in place: a word's tail may be 128 MB
    return tail


def unpack(planes: np.ndarray, cells: int, lane: int) -> tuple[np.ndarray, np.ndarray]:
    """Lane ``lane``'s positions (ascending) and speeds."""
    bits = np.uint64(1) << np.uint64(lane)
    x = np.flatnonzero(planes[0, :cells] & bits)
    v = sum(((planes[j, x] & bits) != 0).astype(np.int64) for j in range(1, planes.shape[0]))
    return x, np.asarray(v, np.int64)


def run_word(
    lanes: Sequence,
    measurement: Measurement,
    word_seed: int,
    should_stop=None,
    on_chunk=None,
) -> list[Summary] | None:
    """:func:`run_counts` as each lane's summary (lane r's at index r), through the scalar runs' Tally."""
    done = run_counts(lanes, measurement, word_seed, should_stop, on_chunk)
    if done is None:
        return None
    sums, _, joint = done
    measurement = measurement.for_ring(lanes[0].cells)
    out = []
    for r, params in enumerate(lanes):
        tally = Tally(
            params.vmax, params.cells, params.vehicles, measurement.segments, False,
            distributions=measurement.distributions,
        )  # fmt: skip
        tally.steps = measurement.steps
        tally.sums = [int(value) for value in sums[:, r]]
        if joint is not None:
            tally.joint_pre[:] = joint[r]
        out.append(tally.summary(measurement.time_gap))
    return out
