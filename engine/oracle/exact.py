"""Closed forms of the open TASEP (issue 24's literature checks), for the oracle's tests and the
phase-diagram work: the random-sequential TASEP's exact current at any L (Derrida, Evans, Hakim and
Pasquier 1993) and its large-L phases, and the parallel TASEP's large-L phases in this lab's
convention (docs/models.md, "Open roads: exact results").

Imports nothing but the standard library.
"""

from __future__ import annotations

import math


def _z(n: int, alpha: float, beta: float) -> float:
    """DEHP's normalisation Z_n (with Z_0 = 1)."""
    if n == 0:
        return 1.0
    total = 0.0
    for p in range(1, n + 1):
        weight = p * math.factorial(2 * n - 1 - p) / (math.factorial(n) * math.factorial(n - p))
        if math.isclose(alpha, beta, rel_tol=0.0, abs_tol=1e-12):  # the limit of the quotient at alpha = beta
            ratio = (p + 1) * beta ** (-p)  # d(b^-(p+1))/d(b^-1) = (p + 1) b^-p
        else:
            ratio = (beta ** (-p - 1) - alpha ** (-p - 1)) / (1 / beta - 1 / alpha)
        total += weight * ratio
    return total


def dehp_current(cells: int, alpha: float, beta: float) -> float:
    """The exact stationary current J_L = Z_{L-1} / Z_L of the random-sequential TASEP on L cells
    (entry rate alpha, hop rate 1, exit rate beta; both rates > 0)."""
    if not (alpha > 0 and beta > 0 and cells >= 1):
        raise ValueError("dehp_current takes L >= 1 and alpha, beta > 0")
    return _z(cells - 1, alpha, beta) / _z(cells, alpha, beta)


def tasep_phase(alpha: float, beta: float) -> tuple[str, float, float]:
    """The random-sequential TASEP's phase for L -> infinity: (name, J, bulk density): low density
    "LD" (alpha < 1/2, alpha < beta) J = alpha (1 - alpha), rho = alpha; high density "HD" (beta <
    1/2, beta < alpha) J = beta (1 - beta), rho = 1 - beta; maximal current "MC" (alpha, beta >= 1/2)
    J = 1/4, rho = 1/2. On the coexistence line alpha = beta < 1/2: "LD/HD", rho = 1/2 (the mean
    over the wandering shock)."""
    if alpha >= 0.5 and beta >= 0.5:
        return "MC", 0.25, 0.5
    if alpha < beta:
        return "LD", alpha * (1 - alpha), alpha
    if beta < alpha:
        return "HD", beta * (1 - beta), 1 - beta
    return "LD/HD", alpha * (1 - alpha), 0.5


def parallel_ring_current(density: float, p: float) -> float:
    """The parallel TASEP's (NaSch vmax = 1, hop probability q = 1 - p) exact current on a large ring:
    J = (1 - sqrt(1 - 4 q rho (1 - rho))) / 2."""
    q = 1.0 - p
    return (1.0 - math.sqrt(max(0.0, 1.0 - 4.0 * q * density * (1.0 - density)))) / 2.0


def _parallel_boundary(a: float, q: float) -> float:
    """The current a boundary of rate a imposes on the parallel TASEP: a (q - a) / (q - a^2)."""
    return a * (q - a) / (q - a * a)


def parallel_tasep_phase(alpha: float, beta: float, p: float) -> tuple[str, float, float]:
    """The parallel TASEP's phase for L -> infinity in this lab's convention (docs/conventions.md,
    "Open roads"): (name, J, bulk density). Hop probability q = 1 - p; a vehicle enters an empty
    first cell with probability alpha (no q), the front vehicle at the last cell leaves with
    probability b = beta q (the ghost open, then the rule's own noise). With s = sqrt(1 - q) = sqrt(p)
    and a_c = 1 - s (de Gier and Nienhuis 1999; Evans, Rajewsky and Speer 1999, whose output rate is
    b): MC when alpha >= a_c and b >= a_c (beta >= 1 / (1 + s)), J = (1 - s) / 2, rho = 1/2; else LD
    (alpha < b) J = alpha (q - alpha) / (q - alpha^2), HD (b < alpha) J = b (q - b) / (q - b^2), the
    bulk density the low or high root of the ring's J(rho) (parallel_ring_current); "LD/HD" on
    alpha = b < a_c (rho = 1/2, the mean over the wandering shock)."""
    q = 1.0 - p
    if not 0.0 < q <= 1.0:
        raise ValueError("parallel_tasep_phase takes p in [0, 1)")
    s = math.sqrt(1.0 - q)
    a_c, b = 1.0 - s, beta * q
    if alpha >= a_c and b >= a_c:
        return "MC", (1.0 - s) / 2.0, 0.5
    rate = min(alpha, b)
    current = _parallel_boundary(rate, q)
    low = (1.0 - math.sqrt(max(0.0, 1.0 - 4.0 * current * (1.0 - current) / q))) / 2.0
    if alpha < b:
        return "LD", current, low
    if b < alpha:
        return "HD", current, 1.0 - low
    return "LD/HD", current, 0.5


def backward_ring_current(density: float, p: float) -> float:
    """The backward-ordered sequential TASEP's exact current on a large ring (Rajewsky, Santen,
    Schadschneider and Schreckenberg 1998): J = q rho (1 - rho) / (1 - q rho), q = 1 - p."""
    q = 1.0 - p
    return q * density * (1.0 - density) / (1.0 - q * density)


def backward_tasep_phase(alpha: float, beta: float, p: float) -> tuple[str, float, float]:
    """The backward-ordered TASEP's phase for L -> infinity in this lab's convention (the entry on
    the live state with probability alpha, the front vehicle leaving with probability b = beta q):
    (name, J, bulk density), as the oracle shows it (docs/models.md). With s = sqrt(p), a_c = 1 - s:
    MC when alpha >= a_c and b >= a_c, J = (1 - s)^2 / q, rho = (1 - s) / q; else LD (alpha < b)
    J = alpha (q - alpha) / (q (1 - alpha)), HD (b < alpha) the same of b; the bulk density the low or
    high root of the ring's J(rho) (backward_ring_current)."""
    q = 1.0 - p
    if not 0.0 < q <= 1.0:
        raise ValueError("backward_tasep_phase takes p in [0, 1)")
    s = math.sqrt(1.0 - q)
    a_c, b = 1.0 - s, beta * q
    if alpha >= a_c and b >= a_c:
        return "MC", (1.0 - s) ** 2 / q, (1.0 - s) / q
    rate = min(alpha, b)
    current = rate * (q - rate) / (q * (1.0 - rate))
    half, disc = (q + current * q) / (2.0 * q), ((q + current * q) ** 2 - 4.0 * q * current)
    root = math.sqrt(max(0.0, disc)) / (2.0 * q)
    if alpha < b:
        return "LD", current, half - root
    if b < alpha:
        return "HD", current, half + root
    return "LD/HD", current, half
