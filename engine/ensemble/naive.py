"""The ensemble kernel's pure-Python twin: every lane run alone, vehicle by vehicle, as the
paper's rules say, with the lane's bits of the same random words (for the tests: bit for bit).

Nothing of the bit planes is here: a lane is a list of positions and speeds, R1-R4 are the
scalar twin's step (engine.kernels.vdr_naive.step) but for the draw: vehicle i at cell c in
step t fires iff U + T >= 2**16, U = sum_b bit ``lane`` of random word (c, b) << b and T the
lane's threshold of the vehicle's previous speed (engine.ensemble.kernel's docstring); the
second draw of the rules that have one (tt-mod, bjh, toca) is that of cell K + c. The zoo's rules the
kernel has are written from their definitions (docs/models.md), by their names in
engine.kernels.layout.RULES ("vdr" for the VDR-TCA and the models that are its cases). The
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


def step(x, v, cells, vmax, thresholds, key, t, lane, rule="vdr", second=0, aux=None, headway=0.0):
    """One synchronous update of one lane by ``rule`` (``thresholds[v]``: T of previous speed v;
    ``second``: T of the second draw; ``aux``: BJH's "has waited" marks, updated in place;
    ``headway``: TOCA's H)."""
    n = len(x)
    gaps = [(x[(i + 1) % n] - x[i] - 1) % cells for i in range(n)]
    new_v = []
    for i in range(n):
        vi, g = v[i], gaps[i]

        def fires(draw_number, c=x[i], threshold=thresholds[vi]):
            """Draw 0 (T of the previous speed) or draw 1 (the cell K + c's words, T = second)."""
            u = draw(key, t, c + draw_number * cells, lane)
            return u + (threshold if draw_number == 0 else second) >= 1 << NOISE_BITS

        if rule == "fi":  # at once to min(vmax, g), delayed by one at vmax only
            speed = min(vmax, g)
            if speed == vmax and fires(0):
                speed -= 1
        elif rule == "cruise" and vi == vmax and g >= vmax:  # keeps vmax, no noise
            speed = vmax
        elif rule == "tt":  # v = min(v, g); a stopped vehicle starts only with g >= 2
            speed = min(vi, g)
            if speed == 0 and g >= 2:
                speed = 1
        elif rule == "ve":  # min(v + 1, vmax, g + the leader's least next move), then noise
            lead = (i + 1) % n
            anti = min(vmax - 1, v[lead], max(0, gaps[lead] - 1)) if n > 1 else 0
            speed = min(vi + 1, vmax, g + anti)
            if fires(0):
                speed = max(0, speed - 1)
        elif rule == "toca":  # R1 p_ac (draw 0) if g > v H, R2 v <= g, R3 p_dc (draw 1) if g < v H
            h = headway
            speed = vi + 1 if vi < vmax and g > vi * h and fires(0) else vi
            speed = min(speed, g)
            if speed > 0 and g < speed * h and fires(1):
                speed -= 1
        elif rule == "bjh" and vi == 0 and g >= 1 and not aux[i] and fires(1):
            aux[i] = True  # waits at its first opportunity
            speed = 0
        else:
            if rule == "tt-mod" and vi == 0 and g == 1:
                speed = 0 if fires(1) else 1  # starts with probability 1 - p_t
            else:
                speed = min(vi + 1, g, vmax)  # R2
            if fires(0):  # R1, R3
                speed = max(0, speed - 1)
            if rule == "bjh" and speed > 0:
                aux[i] = False
        new_v.append(speed)
    return [(x[i] + new_v[i]) % cells for i in range(n)], new_v


def run_lane(
    x, v, cells, vmax, thresholds, key, lane, transient, steps, segments, rule="vdr", second=0, headway=0.0
):
    """Lane ``lane`` from (x, v) (ring order, ascending): its state after the run and the sums
    over the window: distance travelled, stopped vehicles, zero gaps, M2's numerator, and
    ``joint[v][g]``: the vehicle-steps with new speed v and space gap g before the move."""
    seg_len = cells // segments
    sums = {"travelled": 0, "stopped": 0, "zero_gaps": 0, "m2": 0}
    aux = [False] * len(x)  # no vehicle has waited at t = 0
    joint = [[0] * cells for _ in range(vmax + 1)]
    for t in range(1, transient + steps + 1):
        gaps = [(x[(i + 1) % len(x)] - x[i] - 1) % cells for i in range(len(x))]
        x, v = step(x, v, cells, vmax, thresholds, key, t, lane, rule, second, aux, headway)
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
