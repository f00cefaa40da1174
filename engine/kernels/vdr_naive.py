"""The VDR-TCA's pure-Python twin: a slow, obviously correct step, for comparison with the Numba
kernel (``engine.models``: each model names its twin; the tests check the kernels against it bit
for bit, and anyone can).

It shares nothing with the engine but the definition of the random streams, re-implemented
here with Python integers: ``reference`` (SplitMix64 output number t * 2**32 + i from the run's
key, top 53 bits), ``fast`` (a keyed 32-bit hash of i with two step keys, the halves of
SplitMix64 output number t, top 31 bits) and ``word`` (lane r of the ensemble kernel's random
words: the draw of the vehicle at cell c, 16 bits of 16 such hashes, :func:`word_uniform`).

Imports nothing but the standard library.
"""

from __future__ import annotations

MASK = (1 << 64) - 1
MASK32 = (1 << 32) - 1


def splitmix64(key: int, counter: int) -> int:
    z = (key + (counter + 1) * 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def uniform(key: int, t: int, i: int) -> float:
    """Reference stream: xi for vehicle i in step t, SplitMix64 output number t * 2**32 + i, top
    53 bits, in [0, 1)."""
    return (splitmix64(key, t << 32 | i) >> 11) / 2.0**53


def hash32(x: int, k1: int, k2: int) -> int:
    """The keyed 32-bit hash of the fast stream (two multiply-xorshift rounds, "lowbias32")."""
    z = (x ^ k1) & MASK32
    z = ((z ^ (z >> 16)) * 0x21F0AAAD) & MASK32
    z = (z ^ (z >> 15)) ^ k2
    z = (z * 0x735A2D97) & MASK32
    return z ^ (z >> 15)


def fast_uniform(key: int, t: int, i: int) -> float:
    """Fast stream: xi for vehicle i in step t, in [0, 1) with 31 bits."""
    s = splitmix64(key, t)
    return (hash32(i, s & MASK32, s >> 32) >> 1) / 2.0**31


def word_uniform(key: int, t: int, c: int, lane: int) -> float:
    """Word stream: xi of the vehicle at cell c in step t in lane ``lane``, in [0, 1) with 16 bits:
    (2**16 - 1 - U) / 2**16, U's bit b being bit ``lane`` of the 64-bit word whose low and high
    halves are the fast hash of 2 (16 c + b) and 2 (16 c + b) + 1 under step t's keys. (xi < p'
    iff U + ceil(p' 2**16) >= 2**16: the ensemble kernel's test.)"""
    s = splitmix64(key, t)
    k1, k2 = s & MASK32, s >> 32
    u = 0
    for b in range(16):
        word = hash32(2 * (16 * c + b) + 1, k1, k2) << 32 | hash32(2 * (16 * c + b), k1, k2)
        u |= ((word >> lane) & 1) << b
    return (0xFFFF - u) / 2.0**16


STREAMS = {"reference": uniform, "fast": fast_uniform}


def step(
    x: list[int], v: list[int], cells: int, vmax: int, p_by_speed, key: int, t: int, rng="fast", lane=None
):
    """One synchronous R1-R4 update (step t, 1-based). Vehicle i's leader is vehicle (i + 1) % N.
    ``rng`` "word" draws lane ``lane``'s word stream (``key``: the word's).

    Returns new positions, new speeds and the gaps R2 used.
    """
    n = len(x)
    gaps = [(x[(i + 1) % n] - x[i] - 1) % cells for i in range(n)]
    new_v = []
    for i in range(n):
        p_prime = p_by_speed[v[i]]  # R1
        speed = min(v[i] + 1, gaps[i], vmax)  # R2
        if callable(rng):  # a stream of one's own (engine.oracle: symbolic uniforms)
            xi = rng(key, t, i)
        else:
            xi = word_uniform(key, t, x[i], lane) if rng == "word" else STREAMS[rng](key, t, i)
        if xi < p_prime:  # R3
            speed = max(0, speed - 1)
        new_v.append(speed)
    new_x = [(x[i] + new_v[i]) % cells for i in range(n)]  # R4
    return new_x, new_v, gaps


def measure(x: list[int], v: list[int], cells: int, segments: int) -> dict:
    """The per-step observables of a configuration, straight from the paper's definitions."""
    n = len(x)
    eta = [0] * cells
    for xi in x:
        eta[xi] = 1
    k = n / cells
    seg_len = cells // segments
    local = [sum(eta[s * seg_len : (s + 1) * seg_len]) / seg_len for s in range(segments)]
    return {
        "flow": k * (sum(v) / n if n else 0.0),
        "m1": sum(eta[i] * eta[(i + 1) % cells] for i in range(cells)) / cells,
        "m2": sum((kl - k) ** 2 for kl in local) / segments,
        "stopped": sum(1 for s in v if s == 0),
    }
