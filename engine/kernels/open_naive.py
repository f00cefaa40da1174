"""The pure-Python twin of one step of an open road (docs/conventions.md, "Open roads"): a slow,
obviously correct step written from the specification, for the bit-for-bit checks against
engine.kernels.open and for the exact oracle (engine.oracle.chain.exact_open runs it on symbolic
uniforms).

The road has L = ``cells`` cells 0 ... L - 1, vehicles in road order (index 0 the most upstream; a
vehicle of ``length`` cells occupies x ... x + length - 1). The parallel rules run through the
*ghost*, a virtual leader beyond the front vehicle (a standing vehicle at cell L when the exit is
blocked, one at L + 2**20 at vmax when it is open); the rules are engine.kernels.zoo_naive's, read
as they are. The sequential updates (the TASEP's random-sequential and backward-ordered ones,
Emmerich-Rank) have their own boundary steps; a light or a slow zone bounds their live gaps as
the parallel rules' (the models refuse bottlenecks with a sequential update, engine.models.road:
this twin's only use of them is the oracle's).

``road`` is a plain dict: ``alpha``, ``beta`` (floats), ``entry_speed`` ("vmax" or "gap"),
``light`` ((position, red, green, offset) or None), ``zone`` ((start, end, vmax) or None),
``on_ramp`` ((start, end, rate) or None).

Imports nothing but the standard library, engine.kernels.zoo_naive and engine.kernels.vdr_naive.
"""

from __future__ import annotations

from engine.kernels import zoo_naive
from engine.kernels.vdr_naive import STREAMS

#: The stream's numbers of a step's boundary draws (above every vehicle's d (n + 1) + i).
DRAW_EXIT, DRAW_ENTRY, DRAW_RAMP = 2**32 - 1, 2**32 - 2, 2**32 - 3
#: How far beyond the road's end the ghost stands when the exit is open.
GHOST = 1 << 20


def _uniforms(rng, key, t):
    stream = rng if callable(rng) else STREAMS[rng]  # (a callable: the oracle's symbolic draws)
    return lambda counter: stream(key, t, counter)


def _bounded(gap, front, road, t):
    """The gap a rule sees with the road's bottlenecks: on red the stop line b is a standing vehicle
    for a vehicle whose front is below it (the bound binds only the nearest upstream one, whose gap
    reaches the line); in the slow zone a gap is at most the zone's vmax."""
    light = road.get("light")
    if light is not None:
        b, red, green, offset = light
        if (t - 1 + offset) % (red + green) < red and front < b:
            gap = min(gap, b - 1 - front)
    zone = road.get("zone")
    if zone is not None and zone[0] <= front < zone[1]:
        gap = min(gap, zone[2])
    return gap


def _entry_free(x, length):
    """Cells 0 ... length - 1 are empty (no vehicle, or the upstream-most one's rear at >= length)."""
    return not x or x[0] >= length


def _merge_speed(x, at, length, vmax):
    """The speed of a vehicle placed with its rear at ``at`` before the vehicles ``x`` (all ahead of
    it): min(vmax, its gap), vmax with no vehicle ahead."""
    return min(vmax, x[0] - at - length) if x else vmax


def _on_ramp(x, v, aux, cells, length, vmax, road, u):
    """The on-ramp's merge (in place): with probability RATE a vehicle merges into the longest run of
    empty cells inside the section (the most downstream of equal ones), if it has length cells.
    Returns 1 if a vehicle merged."""
    ramp = road.get("on_ramp")
    if ramp is None:
        return 0
    start, end, rate = ramp
    busy = [False] * cells
    for r in x:
        for c in range(r, min(r + length, cells)):
            busy[c] = True
    best, best_first, run = 0, -1, 0
    for c in range(start, end):
        run = 0 if busy[c] else run + 1
        if run >= best and run > 0:  # (>=: the most downstream of equal runs)
            best, best_first = run, c - run + 1
    if best < length or not u(DRAW_RAMP) < rate:
        return 0
    at = best_first + (best - length) // 2
    k = sum(1 for r in x if r < at)
    x.insert(k, at)
    v.insert(k, _merge_speed(x[k + 1 :], at, length, vmax))
    aux.insert(k, 0)
    return 1


def _inject(x, v, aux, length, vmax, road):
    """A vehicle at the entry (in place): rear at cell 0, state 0, at vmax or at the gap's speed."""
    speed = vmax if road.get("entry_speed", "vmax") == "vmax" else _merge_speed(x, 0, length, vmax)
    x.insert(0, 0)
    v.insert(0, speed)
    aux.insert(0, 0)


def road(alpha, beta, entry_speed="vmax", light=None, zone=None, on_ramp=None) -> dict:
    """A road as :func:`step` takes it: the rates, the entry speed, and the light (position, red,
    green, offset), the slow zone (start, end, vmax) and the on-ramp (start, end, rate) or None."""
    return {"alpha": alpha, "beta": beta, "entry_speed": entry_speed, "light": light, "zone": zone, "on_ramp": on_ramp}


def step(rule, x, v, aux, cells, length, vmax, prm, road, key, t, rng="fast"):
    """One step t of an open road of ``cells`` cells (the move from state t - 1 to state t).

    ``rule``: a name of engine.kernels.layout.RULES ("vdr": prm = {"p_by_speed": (p0, p1, ...)});
    ``prm``: the rule's parameters by name, as engine.kernels.zoo_naive.step takes them; ``rng``:
    "fast", "reference" or a callable(key, t, counter).

    Returns (new_x, new_v, new_aux, travelled, entered, exited): travelled is the distance
    travelled inside the road (each vehicle's min(distance, L - its front before the move), plus
    length - 1 per vehicle injected at the entry); entered counts the injected and the merged
    vehicles, exited those that left past cell L - 1.
    """
    x, v, aux = list(x), list(v), list(aux)
    u = _uniforms(rng, key, t)
    if rule == "tasep" and prm["update"] == "random-sequential":
        travelled = entered = exited = 0
        for j in range(cells + 1):
            d, e, o = pick(x, v, aux, cells, length, vmax, prm, road, u, j, t)
            travelled, entered, exited = travelled + d, entered + e, exited + o
        entered += _on_ramp(x, v, aux, cells, length, vmax, road, u)
        return x, v, aux, travelled, entered, exited
    if rule == "er" or rule == "tasep" and prm["update"] == "backward-sequential":
        return _backward(rule, x, v, aux, cells, length, vmax, prm, road, u, t)
    return _parallel(rule, x, v, aux, cells, length, vmax, prm, road, u, t)


def _parallel(rule, x, v, aux, cells, length, vmax, prm, road, u, t):
    n = len(x)

    def xi(i, d=0):  # vehicle i's d-th uniform; the ghost is vehicle n
        return u(d * (n + 1) + i)

    is_open = u(DRAW_EXIT) < road["beta"]  # 1. the exit, and the ghost beyond the front vehicle
    ghost = (cells + GHOST, vmax) if is_open else (cells, 0)
    inject = _entry_free(x, length) and u(DRAW_ENTRY) < road["alpha"]  # 2. the entry
    xs, vs, auxs = [*x, ghost[0]], [*v, ghost[1]], [*aux, 0]
    g = [_bounded(xs[i + 1] - xs[i] - length, xs[i] + length - 1, road, t) for i in range(n)] + [0]
    dist = []  # 3. the rule, on the n vehicles and the ghost (vehicle n: its own result discarded)
    if rule == "bl":
        for i in range(n):
            speed, light = zoo_naive.brake_light(
                i, vs[i], g[i], auxs[i], vs[i + 1], g[i + 1], auxs[i + 1], vmax, prm, xi, n + 1
            )
            v[i], aux[i] = speed, light
            dist.append(speed)
    else:
        one = zoo_naive.PARALLEL["stca" if rule == "tasep" else rule]
        for i in range(n):
            speed, moved = one(i, vs[i], g[i], vs[i + 1], g[i + 1], auxs, vmax, prm, xi, n + 1)
            v[i] = speed
            dist.append(speed if moved is None else moved)
        aux = auxs[:n]  # (BJH sets its own)
    travelled = exited = 0
    for i in range(n):  # 4. the move; the vehicles past cell L - 1 leave
        front = x[i] + length - 1
        travelled += min(dist[i], cells - front)
        x[i] += dist[i]
        exited += int(x[i] + length - 1 >= cells)
    kept = n - exited
    x, v, aux = x[:kept], v[:kept], aux[:kept]
    if inject:  # 5. the injection decided in 2
        _inject(x, v, aux, length, vmax, road)
        travelled += length - 1
    entered = int(inject) + _on_ramp(x, v, aux, cells, length, vmax, road, u)  # 6. the on-ramp
    return x, v, aux, travelled, entered, exited


def _backward(rule, x, v, aux, cells, length, vmax, prm, road, u, t):
    """Backward-ordered: the exit first, then the vehicles from the front down, each on its live gap
    (its leader, or the ghost, already moved), leaving at once past cell L - 1; then the entry on
    the live state."""
    n = len(x)
    speed_of = zoo_naive.er_speed if rule == "er" else zoo_naive.tasep_speed
    is_open = u(DRAW_EXIT) < road["beta"]
    ahead = cells + GHOST if is_open else cells  # the rear of the vehicle ahead (the ghost's)
    travelled = exited = 0
    for i in range(n - 1, -1, -1):
        front = x[i] + length - 1
        gap = _bounded(ahead - x[i] - length, front, road, t)
        v[i] = speed_of(v[i], gap, vmax, prm["p"], u(i))
        travelled += min(v[i], cells - front)
        x[i] += v[i]
        if x[i] + length - 1 >= cells:
            exited += 1
        else:
            ahead = x[i]
    x, v, aux = x[: n - exited], v[: n - exited], aux[: n - exited]
    entered = 0
    if _entry_free(x, length) and u(DRAW_ENTRY) < road["alpha"]:
        _inject(x, v, aux, length, vmax, road)
        travelled += length - 1
        entered = 1
    entered += _on_ramp(x, v, aux, cells, length, vmax, road, u)
    return x, v, aux, travelled, entered, exited


def pick(x, v, aux, cells, length, vmax, prm, road, u, j, t):
    """Pick j of a random-sequential step (in place on x, v, aux; ``u(counter)``: the step's
    uniforms): the site k = min(floor(u_j (L + 1)), L); k = 0 the entry, k >= 1 the vehicle at cell
    k - 1 if one stands there. Returns (travelled, entered, exited) of the pick. (engine.oracle.chain
    solves the chain of one pick: a step is L + 1 independent ones.)"""
    span = cells + 1
    k = min(int(u(j) * span), cells)
    if k == 0:
        if _entry_free(x, length) and u(span + j) < road["alpha"]:
            _inject(x, v, aux, length, vmax, road)
            return length - 1, 1, 0
        return 0, 0, 0
    if k - 1 not in x:
        return 0, 0, 0
    i = x.index(k - 1)
    front = x[i] + length - 1
    if i + 1 < len(x):
        ahead = x[i + 1]
    else:
        ahead = cells + GHOST if u(2 * span + j) < road["beta"] else cells
    gap = _bounded(ahead - x[i] - length, front, road, t)
    v[i] = zoo_naive.tasep_speed(v[i], gap, vmax, prm["p"], u(span + j))
    travelled = min(v[i], cells - front)
    x[i] += v[i]
    if x[i] + length - 1 >= cells:
        del x[i], v[i], aux[i]
        return travelled, 0, 1
    return travelled, 0, 0
