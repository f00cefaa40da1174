"""A slow, obviously correct VDR-TCA step in pure Python, for comparison with the Numba kernel.

It shares nothing with the engine but the definition of the random stream (SplitMix64 output
number t * 2**32 + i from the run's key), re-implemented here with Python integers.
"""

from __future__ import annotations

MASK = (1 << 64) - 1


def uniform(key: int, t: int, i: int) -> float:
    """xi for vehicle i in step t: SplitMix64 output number t * 2**32 + i, top 53 bits in [0, 1)."""
    z = (key + ((t << 32 | i) + 1) * 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    z ^= z >> 31
    return (z >> 11) / 2.0**53


def step(x: list[int], v: list[int], cells: int, vmax: int, p_by_speed, key: int, t: int):
    """One synchronous R1-R4 update (step t, 1-based). Vehicle i's leader is vehicle (i + 1) % N.

    Returns new positions, new speeds and the gaps R2 used.
    """
    n = len(x)
    gaps = [(x[(i + 1) % n] - x[i] - 1) % cells for i in range(n)]
    new_v = []
    for i in range(n):
        p_prime = p_by_speed[v[i]]  # R1
        speed = min(v[i] + 1, gaps[i], vmax)  # R2
        if uniform(key, t, i) < p_prime:  # R3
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
