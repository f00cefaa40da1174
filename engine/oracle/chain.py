"""The exact Markov chain of a model on a tiny ring (or a tiny open road: :func:`exact_road`,
from engine.kernels.open_naive's step), enumerated from its rules.

A step of a model is its pure-Python twin's (engine.kernels.vdr_naive.step for the VDR-TCA,
engine.kernels.zoo_naive.step for the zoo), run on *symbolic* uniforms: each draw is a uniform
on [lo, hi), and every comparison with a probability (``xi < p``) or every ``int(xi * n)`` that
the interval does not decide splits it, one branch per outcome. Running the step once per
branch, depth first, gives every outcome of the step with its exact probability (the product of
its draws' interval lengths): the rules are read as written, nothing is re-implemented here.

From the start state (the model's own placement, engine.simulation.initial_state) the reachable
states are enumerated (a state: the speeds, the per-vehicle state of the rules that have one,
and the gaps, in ring order from the vehicle at the lowest cell; the ring's translations are one
state), and the stationary distribution pi of the lazy chain (P + I) / 2 (the same pi; it has no
period): its matrix squared 64 times (2**64 steps) for up to DENSE_STATES states, else power
iteration to a tolerance. The exact observables are then expectations under
pi: the flow (the distance travelled per step, over K), the mean speed, the stopped fraction
and the speed distribution, as a long run of the kernel measures them.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine.kernels import open_naive, vdr_naive, zoo_naive
from engine.models import ModelParameters, registry
from engine.simulation import initial_state

#: States a chain may have, and steps of the twin its enumeration may run: beyond either it is
#: refused (a tiny ring's chain has some thousands of states and takes seconds).
MAX_STATES = 20_000
MAX_WALKS = 2_000_000
#: Chains of at most this many states are solved by squaring their matrix (exact however slowly
#: they mix); larger ones by power iteration.
DENSE_STATES = 1500


class _Draw:
    """A uniform on [lo, hi): its comparisons are decided by the enumeration."""

    __slots__ = ("lo", "hi", "walk")

    def __init__(self, walk):
        self.lo, self.hi, self.walk = 0.0, 1.0, walk

    def __lt__(self, p):
        return self.walk.below(self, float(p))

    def __le__(self, p):  # (a uniform equals p with probability 0)
        return self.walk.below(self, float(p))

    def __gt__(self, p):
        return not self.walk.below(self, float(p))

    def __ge__(self, p):
        return not self.walk.below(self, float(p))

    def __mul__(self, n):
        return _Scaled(self, n)

    __rmul__ = __mul__


class _Scaled:
    __slots__ = ("draw", "n")

    def __init__(self, draw, n):
        self.draw, self.n = draw, n

    def __int__(self):
        return self.draw.walk.floor_of(self.draw, self.n)


class _Walk:
    """One path through a step's decisions: those of ``prefix`` first, then the first choice of
    every new one (its other choices become the prefixes still to walk)."""

    def __init__(self, prefix):
        self.prefix, self.made, self.todo, self.draws = prefix, [], [], {}

    def draw(self, key, t, counter):
        """The stream's uniform number ``counter`` (one symbolic draw per counter, as a stream)."""
        d = self.draws.get(counter)
        if d is None:
            d = self.draws[counter] = _Draw(self)
        return d

    def _choose(self, n):
        k = len(self.made)
        if k < len(self.prefix):
            choice = self.prefix[k]
        else:
            choice = 0
            self.todo.extend([*self.made, c] for c in range(1, n))
        self.made.append(choice)
        return choice

    def below(self, d, p):
        if p <= d.lo:
            return False
        if p >= d.hi:
            return True
        if self._choose(2) == 0:
            d.hi = p
            return True
        d.lo = p
        return False

    def floor_of(self, d, n):
        ks = list(range(math.floor(d.lo * n), math.ceil(d.hi * n)))
        if len(ks) > 1:
            k = ks[self._choose(len(ks))]
            d.lo, d.hi = max(d.lo, k / n), min(d.hi, (k + 1) / n)
            return k
        return ks[0]

    def probability(self):
        return math.prod(d.hi - d.lo for d in self.draws.values())


def outcomes(step, limit: int = MAX_WALKS):
    """Every outcome of ``step(draw)`` (``draw(key, t, counter)``: a stream) with its probability,
    as a dict outcome -> probability (outcomes must be hashable); ValueError after ``limit`` walks."""
    out: dict = {}
    todo = [[]]
    walks = 0
    while todo:
        walks += 1
        if walks > limit:
            raise ValueError(f"over {limit:,} outcomes to enumerate: the oracle takes tiny rings")
        walk = _Walk(todo.pop())
        result = step(walk.draw)
        todo.extend(walk.todo)
        out[result] = out.get(result, 0.0) + walk.probability()
    return out


@dataclass(frozen=True)
class Exact:
    """The exact stationary observables of a tiny ring (per step, as the kernel's window means)."""

    states: int
    flow: float
    speed: float
    stopped_fraction: float
    speed_distribution: tuple  # P(v) for v = 0 .. vmax, over vehicles
    #: A deterministic rule's orbit from the start: the steps before its cycle and the cycle's length
    #: (the stationary distribution is uniform on the cycle); None for a random one.
    preperiod: int | None = None
    period: int | None = None


def _canonical(x, v, aux, cells, length=1, where=False):
    """The state as (speed, aux, gap) of each vehicle, in ring order from the lowest cell (and
    that cell, ``where``: for the rules that read where the ring starts)."""
    n = len(x)
    if n == 0:
        return ()
    if where:
        return (min(x), *_canonical(x, v, aux, cells, length))
    order = sorted(range(n), key=lambda i: x[i])
    xs = [x[i] for i in order]
    return tuple(
        (v[i], aux[i], (xs[(j + 1) % n] - xs[j] - length) % cells if n > 1 else cells - length)
        for j, i in enumerate(order)
    )


def _positions(state, length=1, where=False):
    """Cells of the vehicles of a canonical state, the first at cell 0 (or at its cell)."""
    x, c = [], 0
    if where and state:
        c, state = state[0], state[1:]
    for _, _, gap in state:
        x.append(c)
        c += gap + length
    return x


def _stepper(params, budget):
    """(state) -> {(next state, distance travelled): probability}, from the model's twin;
    ``budget[0]``: the walks left to the whole enumeration."""
    cells = params.cells
    if isinstance(params, ModelParameters):
        pv = list(params.p_by_speed)

        def step(state):
            x, v = _positions(state), [s[0] for s in state]

            def one(draw):
                budget[0] -= 1
                nx, nv, _ = vdr_naive.step(x, v, cells, params.vmax, pv, 0, 1, draw)
                return _canonical(nx, nv, [0] * len(nx), cells), sum(nv)

            return outcomes(one, budget[0])

        return step
    model = registry.of(params)
    prm, length = dict(params.values), params.length
    where = model.rule in zoo_naive.SEQUENTIAL  # (their order starts from a cell of the ring)
    rule = model.rule
    if model.plugin is not None:  # its twin, on its parameter vector by slot name
        rule, prm = model.plugin.twin_rule(), model.plugin.values(params)

    def step(state):
        x = [c % cells for c in _positions(state, length, where)]
        body = state[1:] if where else state
        v, aux = [s[0] for s in body], [s[1] for s in body]

        def one(draw):
            budget[0] -= 1
            nx, nv, naux, _, dist = zoo_naive.step(rule, x, v, aux, cells, length, params.vmax, prm, 0, 1, draw)
            return _canonical(nx, nv, naux, cells, length, where), sum(dist)

        return outcomes(one, budget[0])

    return step


def _reachable(start, step, what: str):
    """The states reachable from ``start`` (state 0) under ``step`` (a state -> {(next state,
    payload): probability}) and the transitions: (states, rows, cols, probs, payloads), a
    transition's payload what the step gives with its next state; ValueError beyond MAX_STATES
    (the oracle takes tiny ``what``)."""
    index, states = {start: 0}, [start]
    rows, cols, probs, payloads = [], [], [], []
    i = 0
    while i < len(states):
        for (nxt, payload), p in step(states[i]).items():
            j = index.get(nxt)
            if j is None:
                if len(states) >= MAX_STATES:
                    raise ValueError(f"over {MAX_STATES} states: the oracle takes tiny {what}")
                j = index[nxt] = len(states)
                states.append(nxt)
            rows.append(i)
            cols.append(j)
            probs.append(p)
            payloads.append(payload)
        i += 1
    return states, np.asarray(rows), np.asarray(cols), np.asarray(probs), payloads


def exact(params, tolerance: float = 1e-12, max_iterations: int = 1_000_000, dense: bool = True) -> Exact:
    """The exact stationary observables of ``params`` (a tiny ring: its Markov chain from the
    model's own start, engine.simulation.initial_state)."""
    x, v = (a.tolist() for a in initial_state(params))
    model = registry.of(params)
    where = model.rule in zoo_naive.SEQUENTIAL
    start = _canonical(x, v, [0] * len(x), params.cells, getattr(params, "length", 1), where)
    states, rows, cols, probs, dists = _reachable(start, _stepper(params, [MAX_WALKS]), "rings")
    n = len(states)
    travelled = np.bincount(rows, weights=probs * np.asarray(dists), minlength=n)  # E[distance | state]
    pi = np.zeros(n)
    pi[0] = 1.0
    if dense and n <= DENSE_STATES:  # (P + I) / 2 squared 64 times: 2**64 steps, however slowly it mixes
        lazy = np.eye(n) * 0.5
        np.add.at(lazy, (rows, cols), 0.5 * probs)
        for _ in range(64):
            lazy = lazy @ lazy
            lazy /= lazy.sum(axis=1, keepdims=True)  # (its rows' rounding would compound 2**64 times)
        pi = lazy[0] / lazy[0].sum()
        max_iterations = 0
    for _ in range(max_iterations):
        nxt = 0.5 * (pi + np.bincount(cols, weights=pi[rows] * probs, minlength=n))
        if np.abs(nxt - pi).sum() < tolerance:
            pi = nxt
            break
        pi = nxt
    else:
        if max_iterations:
            raise RuntimeError(f"the chain of {n} states did not converge in {max_iterations} steps")
    preperiod = period = None
    if len(rows) == n and (probs == 1.0).all():  # one successor each: the orbit s0, s1, ... and its cycle
        preperiod = int(cols[-1])
        period = n - preperiod
        pi = np.zeros(n)
        pi[preperiod:] = 1.0 / period
    vmax = params.vmax
    counts = np.zeros((n, vmax + 1))
    for k, s in enumerate(states):
        for speed, _, _ in s[1:] if where else s:
            counts[k, speed] += 1
    vehicles = counts[0].sum()
    dist = pi @ counts / max(vehicles, 1)
    return Exact(
        states=n,
        flow=float(pi @ travelled) / params.cells,
        speed=float(dist @ np.arange(vmax + 1)),
        stopped_fraction=float(dist[0]),
        speed_distribution=tuple(float(d) for d in dist),
        preperiod=preperiod,
        period=period,
    )


# ---- open roads (docs/conventions.md, "Open roads") ------------------------------------------------

#: Open chains of at most this many states are solved directly (a dense linear solve), larger ones
#: by power iteration.
DENSE_OPEN = 7000


@dataclass(frozen=True)
class ExactOpen:
    """The exact stationary observables of a tiny open road (per step, as a long run measures them)."""

    states: int
    current: float  # J: the mean distance travelled inside the road per step, over L
    density: float  # the mean number of vehicles on the road, over L
    profile: tuple  # rho(x): the probability that a vehicle's body covers cell x, x = 0 .. L - 1
    entry_rate: float  # vehicles entered per step (at the entry and the on-ramp)
    exit_rate: float  # vehicles exited per step
    speed: float  # the mean speed, pooled over the vehicles on the road
    speed_distribution: tuple  # P(v) for v = 0 .. vmax, over the vehicles on the road


def _stationary(n, rows, cols, probs, tolerance, max_iterations):
    """The stationary distribution of the chain of ``n`` states with the transitions (rows, cols,
    probs) whose state 0 is the start (every state is reachable from it)."""
    if n <= DENSE_OPEN:  # pi (P - I) = 0 with sum(pi) = 1: a dense solve, exact however slowly it mixes
        a = np.zeros((n, n))
        np.add.at(a, (cols, rows), probs)
        a -= np.eye(n)
        a[-1, :] = 1.0  # (one equation is redundant: the normalisation replaces it)
        b = np.zeros(n)
        b[-1] = 1.0
        pi = np.linalg.solve(a, b)
        return np.clip(pi, 0.0, None) / np.clip(pi, 0.0, None).sum()
    pi = np.zeros(n)
    pi[0] = 1.0
    for _ in range(max_iterations):  # the lazy chain (P + I) / 2: the same pi, no period
        nxt = 0.5 * (pi + np.bincount(cols, weights=pi[rows] * probs, minlength=n))
        if np.abs(nxt - pi).sum() < tolerance:
            return nxt
        pi = nxt
    raise RuntimeError(f"the chain of {n} states did not converge in {max_iterations} steps")


def exact_road(
    rule,
    prm,
    cells,
    road,
    vmax=1,
    length=1,
    speeds=True,
    by_pick=True,
    tolerance=1e-13,
    max_iterations=2_000_000,
):
    """The exact stationary observables of an open road of ``cells`` cells (L; engine.kernels.open_naive's
    step of ``rule`` with the parameters ``prm`` by name and the plain-dict ``road``), from the empty road.

    A state is the tuple of (x, v, aux) of every vehicle, in road order (and, with a traffic light,
    the phase (t - 1) mod its cycle, first). The random-sequential TASEP's step is L + 1 independent
    picks: its chain is the chain of one pick (engine.kernels.open_naive.pick), whose stationary
    distribution is the step's, and a step's counts are L + 1 times a pick's (no light, no on-ramp;
    ``by_pick=False``: the whole steps, (L + 1)^(L + 1) site choices each, for L of 2 or 3 only).

    ``speeds=False`` leaves the speeds out of the state, for the rules whose step does not read them
    (the vmax = 1 rules with v = min(v + 1, g, 1): the TASEP, rule 184): far fewer states. It is
    checked on every state: the step from every vehicle at speed 0 and from every one at vmax must
    give the same outcomes (ValueError otherwise). The speeds are then unknown (NaN).
    """
    sequential = by_pick and rule == "tasep" and prm["update"] == "random-sequential"
    light = road.get("light")
    cycle = light[1] + light[2] if light is not None else 1
    if sequential and (light is not None or road.get("on_ramp") is not None):
        raise ValueError("the oracle's random-sequential TASEP takes no traffic light and no on-ramp")
    budget = [MAX_WALKS]

    def step(state):
        phase, body = state[0], state[1:]
        x, v, aux = [s[0] for s in body], [s[1] for s in body], [s[2] for s in body]

        def one(draw, v):
            budget[0] -= 1
            if sequential:
                nx, nv, naux = list(x), list(v), list(aux)
                u = lambda counter: draw(0, 1, counter)  # noqa: E731
                counts = open_naive.pick(nx, nv, naux, cells, length, vmax, prm, road, u, 0, 1)
            else:
                nx, nv, naux, *counts = open_naive.step(
                    rule, x, v, aux, cells, length, vmax, prm, road, 0, phase + 1, draw
                )
            if not speeds:
                nv = [0] * len(nx)
            return ((phase + 1) % cycle, *zip(nx, nv, naux, strict=True)), tuple(counts)

        if not speeds:
            out = [outcomes(lambda draw, s=speed: one(draw, [s] * len(x)), budget[0]) for speed in (0, vmax)]
            if out[0].keys() != out[1].keys() or any(abs(p - out[1][k]) > 1e-12 for k, p in out[0].items()):
                raise ValueError(f"the step of {rule} reads the speeds: the oracle needs speeds=True")
            return out[0]
        return outcomes(lambda draw: one(draw, v), budget[0])

    states, rows, cols, probs, counts = _reachable((0,), step, "roads")
    n = len(states)
    pi = _stationary(n, rows, cols, probs, tolerance, max_iterations)
    expected = np.zeros((n, 3))  # E[travelled, entered, exited | state]
    np.add.at(expected, rows, probs[:, None] * np.asarray(counts, dtype=float))
    travelled, entered, exited = (pi @ expected) * (cells + 1 if sequential else 1)
    by_speed = np.zeros((n, vmax + 1))
    cover = np.zeros((n, cells))
    for k, s in enumerate(states):
        for x, v, _ in s[1:]:
            by_speed[k, v] += 1
            cover[k, x : x + length] = 1
    pooled = pi @ by_speed
    on_road = pooled.sum()
    dist = pooled / on_road if on_road > 0 else np.zeros(vmax + 1)
    if not speeds:
        dist = np.full(vmax + 1, np.nan)
    return ExactOpen(
        states=n,
        current=float(travelled) / cells,
        density=float(on_road) / cells,
        profile=tuple(float(r) for r in pi @ cover),
        entry_rate=float(entered),
        exit_rate=float(exited),
        speed=float(dist @ np.arange(vmax + 1)),
        speed_distribution=tuple(float(d) for d in dist),
    )


def twin_road(road) -> dict:
    """The twin's road (engine.kernels.open_naive) of an open engine.models.road.Road."""
    if not road.open:
        raise ValueError("the oracle's open chains are an open road's")
    light, zone, ramp = road.light, road.zone, road.on_ramp
    return {
        "alpha": road.ends.alpha,
        "beta": road.ends.beta,
        "entry_speed": road.ends.entry_speed,
        "light": None if light is None else (light.position, light.red, light.green, light.offset),
        "zone": None if zone is None else (zone.start, zone.end, zone.vmax),
        "on_ramp": None if ramp is None else (ramp.start, ramp.end, ramp.rate),
    }


def exact_open(params, road, **kw) -> ExactOpen:
    """:func:`exact_road` of a model's parameters (engine.models: the VDR-TCA's or a zoo model's;
    its ``cells`` are the road's L; the chain starts from the empty road whatever its vehicles) on
    ``road``: the twin's dict or an open engine.models.road.Road."""
    if not isinstance(road, dict):
        road = twin_road(road)
    if isinstance(params, ModelParameters):
        rule, prm, length = "vdr", {"p_by_speed": tuple(params.p_by_speed)}, 1
    else:
        rule, prm, length = registry.of(params).rule, dict(params.values), params.length
    return exact_road(rule, prm, params.cells, road, params.vmax, length, **kw)
