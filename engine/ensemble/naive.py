"""The ensemble kernel's pure-Python twin: every lane run alone, vehicle by vehicle, as the
paper's rules say, with the lane's bits of the same random words (for the tests: bit for bit).

Nothing of the bit planes is here: a lane is a list of positions and speeds, R1-R4 are the
scalar twin's step (engine.kernels.vdr_naive.step) but for the draw: vehicle i at cell c in
step t fires iff U + T >= 2**16, U = sum_b bit ``lane`` of random word (c, b) << b and T the
lane's threshold of the vehicle's previous speed (engine.ensemble.kernel's docstring). The
measurements are taken straight from their definitions after every measured step.

Imports nothing but the standard library and the scalar twin.
"""

from __future__ import annotations

from engine.kernels.vdr_naive import MASK32, hash32, splitmix64

NOISE_BITS = 16


def random_word(key: int, t: int, c: int, b: int) -> int:
    """Random word (cell c, bit b) of step t under the word's ``key``."""
    s = splitmix64(key, t)
    k1, k2 = s & MASK32, s >> 32
    idx = 2 * (c * NOISE_BITS + b)
    return hash32(idx + 1, k1, k2) << 32 | hash32(idx, k1, k2)


def draw(key: int, t: int, c: int, lane: int) -> int:
    """U of the vehicle of lane ``lane`` at cell c in step t."""
    return sum(((random_word(key, t, c, b) >> lane) & 1) << b for b in range(NOISE_BITS))


def step(x, v, cells, vmax, thresholds, key, t, lane):
    """One synchronous R1-R4 update of one lane (``thresholds[v]``: T of previous speed v)."""
    n = len(x)
    gaps = [(x[(i + 1) % n] - x[i] - 1) % cells for i in range(n)]
    new_v = []
    for i in range(n):
        speed = min(v[i] + 1, gaps[i], vmax)  # R2
        if draw(key, t, x[i], lane) + thresholds[v[i]] >= 1 << NOISE_BITS:  # R1, R3
            speed = max(0, speed - 1)
        new_v.append(speed)
    return [(x[i] + new_v[i]) % cells for i in range(n)], new_v


def run_lane(x, v, cells, vmax, thresholds, key, lane, transient, steps, segments):
    """Lane ``lane`` from (x, v) (ring order, ascending): its state after the run and the sums
    over the window: distance travelled, stopped vehicles, zero gaps, M2's numerator, and
    ``joint[v][g]``: the vehicle-steps with new speed v and space gap g before the move."""
    seg_len = cells // segments
    sums = {"travelled": 0, "stopped": 0, "zero_gaps": 0, "m2": 0}
    joint = [[0] * cells for _ in range(vmax + 1)]
    for t in range(1, transient + steps + 1):
        gaps = [(x[(i + 1) % len(x)] - x[i] - 1) % cells for i in range(len(x))]
        x, v = step(x, v, cells, vmax, thresholds, key, t, lane)
        if t <= transient:
            continue
        for speed, gap in zip(v, gaps, strict=True):
            joint[speed][gap] += 1
        occupied = set(x)
        sums["travelled"] += sum(v)
        sums["stopped"] += sum(1 for s in v if s == 0)
        sums["zero_gaps"] += sum(1 for c in x if (c + 1) % cells in occupied)
        counts = [0] * segments
        for c in x:
            counts[c // seg_len] += 1
        sums["m2"] += sum((segments * n - len(x)) ** 2 for n in counts)
    sums["joint"] = joint
    return x, v, sums
