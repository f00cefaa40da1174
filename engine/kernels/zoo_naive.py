"""The pure-Python twins of the model zoo's rules (engine.kernels.zoo): one slow, obviously correct
step per rule, written from each model's definition (docs/models.md), for the bit-for-bit checks
against the kernels.

A step takes the state (positions in ring order, speeds, the per-vehicle ``aux`` state), the
lattice (cells, vehicle length, vmax), the rule's parameters by name and the noise (key, step t,
stream), and returns the new positions, speeds and aux, the gaps of state t and each vehicle's
distance travelled. The d-th uniform drawn for vehicle i is number d N + i of the step
(engine.kernels.zoo), from engine.kernels.vdr_naive's re-implementation of the streams.

Imports nothing but the standard library and engine.kernels.vdr_naive.
"""

from __future__ import annotations

import math

from engine.kernels.vdr_naive import STREAMS

ER_MATRIX = [[0] * 6, [0, 1, 1, 1, 1, 1], [0, 1, 2, 2, 2, 2], [0, 1, 2, 3, 3, 3]]
ER_MATRIX += [[0, 1, 2, 3, 4, 4]] * 6 + [[0, 1, 2, 3, 4, 5]]


def hs_optimal(g: int) -> int:
    """Helbing-Schreckenberg's optimal velocity V(g)."""
    for upper, speed in ((1, 0), (3, 1), (5, 2)):
        if g <= upper:
            return speed
    if g <= 13:
        return g - 3
    for upper, speed in ((15, 11), (18, 12), (23, 13), (36, 14)):
        if g <= upper:
            return speed
    return 15


def gaps(x, cells, length):
    n = len(x)
    return [(x[(i + 1) % n] - x[i] - length) % cells if n > 1 else cells - length for i in range(n)]


def step(rule, x, v, aux, cells, length, vmax, prm, key, t, rng="fast"):
    """One step of ``rule`` (engine.models: Model.rule) from state t to t + 1; ``rule`` may be a
    plugin's twin (engine.kernels.plugin: a parallel rule of one vehicle that gives its new speed)."""
    n = len(x)
    uniform = rng if callable(rng) else STREAMS[rng]  # (a callable: a stream of one's own, engine.oracle)

    def xi(i, d=0):
        return uniform(key, t, d * n + i)

    g = gaps(x, cells, length)
    aux = list(aux)
    if callable(rule):  # a plugin's twin
        new_v = [rule(i, v[i], g[i], v[(i + 1) % n], g[(i + 1) % n], aux, vmax, prm, xi, n) for i in range(n)]
        return [(x[i] + new_v[i]) % cells for i in range(n)], new_v, aux, g, new_v
    if rule in SEQUENTIAL:
        new_x, new_v, dist = SEQUENTIAL[rule](x, v, cells, vmax, prm, xi, n)
        return new_x, new_v, aux, g, dist
    if rule == "bl":  # reads its leader's light: every vehicle from state t at once
        new_v, aux = _brake_light_all(x, v, aux, g, vmax, prm, xi, n)
        return [(x[i] + new_v[i]) % cells for i in range(n)], new_v, aux, g, new_v
    new_v, dist = [], []
    for i in range(n):
        lead = (i + 1) % n
        speed, moved = PARALLEL[rule](i, v[i], g[i], v[lead], g[lead], aux, vmax, prm, xi, n)
        new_v.append(speed)
        dist.append(speed if moved is None else moved)
    new_x = [(x[i] + dist[i]) % cells for i in range(n)]
    return new_x, new_v, aux, g, dist


# Each parallel rule: (i, v, g, v_leader, g_leader, aux, vmax, prm, xi, N) -> (new speed, distance
# or None when it is the new speed). BJH sets its own aux[i] and reads no other vehicle's; the
# brake-light rule, which reads its leader's, is _brake_light_all.


def _stca(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    speed = min(v + 1, g, vmax)
    if speed > 0 and xi(i) < prm.get("p", 0.0):  # rule 184, deterministic NaSch: no p
        speed -= 1
    return speed, None


def _vdr(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    """The VDR-TCA (engine.kernels.vdr_naive.step's R1-R4 for one vehicle): p' = p_by_speed[v]."""
    speed = min(v + 1, g, vmax)
    if xi(i) < prm["p_by_speed"][v]:
        speed = max(0, speed - 1)
    return speed, None


def _cruise(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    if v == vmax and g >= vmax:
        return vmax, None
    p = prm.get("p0", prm["p"]) if v == 0 else prm["p"]
    speed = min(v + 1, g, vmax)
    if speed > 0 and xi(i) < p:
        speed -= 1
    return speed, None


def _fukui_ishibashi(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    speed = min(vmax, g)
    if speed == vmax and xi(i) < prm["p"]:
        speed -= 1
    return speed, None


def _takayasu(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    speed = min(v, g)
    if speed == 0 and g >= 2:
        speed = 1
    return speed, None


def _takayasu_modified(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    if v == 0 and g == 1:
        speed = 0 if xi(i, 0) < prm["p_t"] else 1
    else:
        speed = min(v + 1, g, vmax)
    if speed > 0 and xi(i, 1) < prm["p"]:
        speed -= 1
    return speed, None


def _toca(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    h = prm["headway"]
    speed = v
    if v < vmax and g > v * h and xi(i, 0) < prm["p_ac"]:
        speed = v + 1
    speed = min(speed, g)
    if speed > 0 and g < speed * h and xi(i, 1) < prm["p_dc"]:
        speed -= 1
    return min(speed, vmax), None


def _bjh(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    if v == 0 and g >= 1 and aux[i] == 0 and xi(i, 1) < prm["p_s"]:
        aux[i] = 1  # waits at its first opportunity
        return 0, None
    speed = min(v + 1, vmax, g)
    if speed > 0 and xi(i, 0) < prm["p"]:
        speed -= 1
    if speed > 0:
        aux[i] = 0
    return speed, None


def _cochinos(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    keep = v + 1 if v < vmax and g > v + 1 else v
    move = v
    if v > g - 1:
        move = keep = g
    if move > vmax:
        move = keep = vmax
    return keep, move


def _velocity_effect(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    anti = min(vmax - 1, vl, max(0, gl - 1)) if n > 1 else 0
    speed = min(v + 1, vmax, g + anti)
    if speed > 0 and xi(i) < prm["p"]:
        speed -= 1
    return speed, None


def _helbing_schreckenberg(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    speed = v + math.floor(prm["lam"] * (hs_optimal(g) - v))
    speed = min(max(speed, 0), g, vmax)
    if speed > 0 and xi(i) < prm["p"]:
        speed -= 1
    return speed, None


def _kkw(i, v, g, vl, gl, aux, vmax, prm, xi, n):
    a, b, k = prm["accel"], prm["decel"], prm["k_sync"]
    tcaplus = prm["variant"] == "tcaplus"
    extra = 45 if tcaplus else 0  # TCA+'s D0 = 60 cells against d = 15
    if n == 1 or g > k * v + extra:
        vc = v + a
    else:
        vc = v + a if vl > v else (v - b if vl < v else v)
    vt = min(vmax, g, vc)
    if not tcaplus:
        vt = max(vt, 0)
    p_b = prm["p0"] if v == 0 else prm["p"]
    p_a = prm["p_a1"] if v < prm["v_p"] else prm["p_a2"]
    r = xi(i)
    eta = -b if r < p_b else (a if r < min(p_b + p_a, 1.0) else 0)
    cap = vt + a if tcaplus else v + a
    return max(0, min(vmax, g, vt + eta, cap)), None


def _brake_light_all(x, v, aux, g, vmax, prm, xi, n):
    """Knospe et al.: every vehicle from state t (speeds, gaps, lights) at once."""
    new_v, new_aux = [], []
    for i in range(n):
        lead = (i + 1) % n
        leader = (v[lead], g[lead], aux[lead]) if n > 1 else (0, g[i], 0)
        speed, light = brake_light(i, v[i], g[i], aux[i], *leader, vmax, prm, xi, n)
        new_v.append(speed)
        new_aux.append(light)
    return new_v, new_aux


def brake_light(i, vi, gi, bi, vl, gl, bl, vmax, prm, xi, n):
    """One vehicle of the brake-light rule, from its (speed, gap, light) and its leader's: its new
    speed and light (engine.kernels.open_naive gives the front vehicle the ghost as its leader)."""
    t_s = min(vi, prm["cutoff"])
    t_h = gi / vi if vi > 0 else math.inf
    braking = bl == 1 and t_h < t_s
    p = prm["p_b"] if braking else (prm["p0"] if vi == 0 else prm["p"])
    speed = min(vi + 1, vmax) if (bl == 0 and bi == 0) or t_h >= t_s else vi
    anti = min(gl, vl) if n > 1 else 0
    speed = min(speed, gi + max(anti - prm["gap_security"], 0))
    light = 1 if speed < vi else 0
    if xi(i) < p:
        slowed = max(speed - 1, 0)
        if braking and (prm["variant"] != "tcaplus" or slowed < speed):
            light = 1
        speed = slowed
    return speed, light


def tasep_speed(v, gap, vmax, p, r):
    """The TASEP's (NaSch's) new speed on ``gap``, its noise p tested on the uniform r."""
    speed = min(v + 1, gap, vmax)
    if speed > 0 and r < p:
        speed -= 1
    return speed


def er_speed(v, gap, vmax, p, r):
    """Emmerich-Rank's new speed on ``gap``: v + 1 if v < g, the gap-velocity matrix for g <= 10,
    then its noise p tested on the uniform r."""
    speed = v + 1 if v < vmax and v < gap else v
    if gap <= 10:
        speed = min(speed, ER_MATRIX[gap][speed])
    if speed > 0 and r < p:
        speed -= 1
    return speed


def _tasep(x, v, cells, vmax, prm, xi, n):
    x, v, dist = list(x), list(v), [0] * n
    if prm["update"] == "parallel":
        g = gaps(x, cells, 1)
        new_v = [_stca(i, v[i], g[i], 0, 0, None, vmax, prm, xi, n)[0] for i in range(n)]
        return [(x[i] + new_v[i]) % cells for i in range(n)], new_v, new_v
    if n == 0:
        return x, v, dist
    lowest = min(range(n), key=lambda i: x[i])
    for j in range(n):
        if prm["update"] == "random-sequential":
            i = min(int(xi(j, 0) * n), n - 1)
            r = xi(j, 1)
        else:  # backward-ordered: from the vehicle at the highest cell down
            i = (lowest - 1 - j) % n
            r = xi(i)
        speed = tasep_speed(v[i], gaps(x, cells, 1)[i], vmax, prm["p"], r)
        v[i] = speed
        x[i] = (x[i] + speed) % cells
        dist[i] += speed
    return x, v, dist


def _emmerich_rank(x, v, cells, vmax, prm, xi, n):
    x, v = list(x), list(v)
    if n == 0:
        return x, v, []
    g = gaps(x, cells, 1)
    first = max(range(n), key=lambda i: (g[i], -x[i]))
    for j in range(n):
        i = (first - j) % n
        speed = er_speed(v[i], gaps(x, cells, 1)[i], vmax, prm["p"], xi(i))  # live: its leader has moved
        v[i] = speed
        x[i] = (x[i] + speed) % cells
    return x, v, list(v)


PARALLEL = {
    "stca": _stca,
    "vdr": _vdr,
    "cruise": _cruise,
    "fi": _fukui_ishibashi,
    "tt": _takayasu,
    "tt-mod": _takayasu_modified,
    "toca": _toca,
    "bjh": _bjh,
    "cochinos": _cochinos,
    "ve": _velocity_effect,
    "hs": _helbing_schreckenberg,
    "kkw": _kkw,
}
SEQUENTIAL = {"tasep": _tasep, "er": _emmerich_rank}
#: Every rule :func:`step` steps, by the names of engine.kernels.layout.RULES.
STEPPED = (*PARALLEL, *SEQUENTIAL, "bl")
