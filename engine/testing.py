"""The shipped checker of a model (docs/models.md, "Writing a model plugin"): what a plugin's own
tests run on its model, and what the explorer's tests run on every plugin they install.

:func:`check_model` runs, on small rings with fixed seeds:

``twin``
    the kernel against the pure-Python twin, bit for bit (positions, speeds and the per-vehicle
    state after every step), on both random streams and three densities;
``invariants``
    vehicles conserved, speeds within [0, vmax], no collision and no overtaking (each gap changes
    by what the leader moved minus what the vehicle moved and stays >= 0), and the flow the
    distance travelled;
``deterministic``
    two runs of one seed give the same measurements;
``law: NAME``
    each exact law the model declares (engine.models.plugins.Law), at three densities;
``oracle``
    the exact stationary flow of a tiny ring (engine.oracle.chain.exact, from the twin) against the
    kernel's replicas, within 4 of their standard errors.

A failure raises AssertionError whose message starts with the model's id and the check's name.
``check_model`` takes a model's id or its entry (an engine.models.Model, or a plugin's
engine.models.plugins.PluginModel not installed: it is then in the registry while it is checked).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
from contextlib import nullcontext

import numpy as np

from engine import models
from engine.kernels import zoo_naive
from engine.measure.measurement import Measurement
from engine.models import plugins, zoo
from engine.oracle import chain
from engine.runs import run
from engine.simulation import Simulation, derive_streams, initial_state

#: The checks :func:`check_model` runs, in order (a law's is ``law: <its name>``).
CHECKS = ("twin", "invariants", "deterministic", "law", "oracle")


def _entry(model):
    """(the registry's entry, a context that registers it while checked)."""
    if isinstance(model, plugins.PluginModel):
        why = plugins.problem(model)
        if why:
            raise AssertionError(f"{model.id}: declaration: {why}")
        if model.id in models.MODELS:
            return models.get(model.id), nullcontext()
        entry = zoo.plugin_entry(model, "(not installed)")
        return entry, zoo.plugged(entry)
    if isinstance(model, models.Model):
        return model, nullcontext()
    return models.get(model), nullcontext()


def _fail(model_id: str, check: str, text: str):
    raise AssertionError(f"{model_id}: {check}: {text}")


def _twin_of(entry):
    """(the twin's rule for zoo_naive.step, its parameters of ``params``)."""
    if entry.plugin is not None:
        return entry.plugin.twin_rule(), entry.plugin.values
    return entry.rule, lambda params: dict(params.values)


def check_twin(entry, values=None, *, cells: int = 60, steps: int = 40, seed: int = 11) -> None:
    """The kernel against the twin, bit for bit, after every step (both streams, three densities)."""
    rule, vector = _twin_of(entry)
    length = entry.length
    for density in (0.1 / length, 0.35 / length, 0.8 / length):
        for rng in ("fast", "reference"):
            params = entry.create(cells * length, density=density, seed=seed, rng=rng, **(values or {}))
            sim = Simulation(params)
            x, v = (a.tolist() for a in initial_state(params))
            aux = [0] * len(x)
            _, key = derive_streams(params.seed)
            prm = vector(params)
            for t in range(1, steps + 1):
                x, v, aux, _, dist = zoo_naive.step(
                    rule, x, v, aux, params.cells, length, params.vmax, prm, int(key), t, params.rng
                )
                sim.advance(1)
                where = f"k = {density:g}, {rng} stream, step {t}"
                for what, mine, twin in (("positions", sim.positions, x), ("speeds", sim.speeds, v), ("aux", sim.aux, aux)):
                    if mine.tolist() != list(twin):
                        _fail(entry.id, "twin", f"the kernel's {what} differ from the twin's ({where}): {mine.tolist()} != {list(twin)}")


def check_invariants(entry, values=None, *, cells: int = 200, steps: int = 200, seed: int = 4) -> None:
    """Vehicles conserved, 0 <= v <= vmax, no collision or overtaking, the flow the distance."""
    length = entry.length
    for density in (0.15 / length, 0.5 / length):
        params = entry.create(cells * length, density=density, seed=seed, **(values or {}))
        sim = Simulation(params)
        n, k = params.vehicles, params.cells
        for t in range(1, steps + 1):
            x0, gaps0 = sim.positions, sim.space_gaps()
            series = sim.advance(1)
            x, v, gaps = sim.positions, sim.speeds, sim.space_gaps()
            where = f"(k = {density:g}, step {t})"
            if x.size != n:
                _fail(entry.id, "invariants", f"{x.size} vehicles after the step, {n} before {where}")
            if not ((v >= 0) & (v <= params.vmax)).all():
                _fail(entry.id, "invariants", f"a speed outside [0, vmax = {params.vmax}]: {v.min()} .. {v.max()} {where}")
            if ((x < 0) | (x >= k)).any():
                _fail(entry.id, "invariants", f"a position off the ring {where}")
            moved = (x.astype(np.int64) - x0) % k
            expected = gaps0 + np.roll(moved, -1) - moved
            if n > 1 and (not (expected >= 0).all() or not np.array_equal(expected, gaps) or gaps.sum() != k - n * length):
                _fail(entry.id, "invariants", f"a collision or an overtaking (a gap below 0 or the order changed) {where}")
            if series[0, 0] != moved.sum():
                _fail(entry.id, "invariants", f"the step's distance {series[0, 0]} is not what the vehicles moved, {moved.sum()} {where}")


def check_deterministic(entry, values=None, *, cells: int = 200, seed: int = 7) -> None:
    """Two runs of one seed measure the same (flow, speed, and the final state)."""
    params = entry.create(cells * entry.length, density=0.3 / entry.length, seed=seed, **(values or {}))
    m = Measurement(transient=50, steps=200)
    a, b = run(params, m), run(params, m)
    if (a.summary.flow, a.summary.speed) != (b.summary.flow, b.summary.speed):
        _fail(entry.id, "deterministic", f"two runs of seed {seed} measured {a.summary.flow!r} and {b.summary.flow!r}")
    s1, s2 = Simulation(params), Simulation(params)
    s1.advance(100)
    s2.advance(100)
    if s1.positions.tolist() != s2.positions.tolist() or s1.speeds.tolist() != s2.speeds.tolist():
        _fail(entry.id, "deterministic", f"two runs of seed {seed} differ after 100 steps")


def check_law(entry, law: plugins.Law, *, cells: int = 200, replicas: int = 8) -> None:
    """The law at three densities: exactly (1e-9) for a deterministic one, else within 4 standard
    errors of ``replicas`` runs."""
    values = dict(law.values)
    for density in (0.08, 0.3, 0.7):
        density /= entry.length
        m = Measurement(transient=20 * cells, steps=4 * cells)
        flows = [
            run(entry.create(cells * entry.length, density=density, seed=seed, **values), m).summary.flow
            for seed in range(1 if law.exact else replicas)
        ]
        params = entry.create(cells * entry.length, density=density, seed=0, **values)
        expected = law.flow(params.cells, params.vehicles, params.vmax)
        mean = float(np.mean(flows))
        if law.exact:
            if abs(mean - expected) > 1e-9:
                _fail(entry.id, f"law: {law.name}", f"k = {params.density:g}: measured q = {mean!r}, the law gives {expected!r}")
            continue
        sem = float(np.std(flows, ddof=1) / math.sqrt(len(flows)))
        if abs(mean - expected) > 4 * sem + 1e-12:
            _fail(entry.id, f"law: {law.name}", f"k = {params.density:g}: q = {mean:.6f} +- {sem:.6f}, the law gives {expected:.6f}")


def check_oracle(entry, values=None, *, cells: int = 8, vehicles: int = 3, vmax: int | None = None, replicas: int = 16) -> None:
    """The kernel's flow on a tiny ring against the exact chain's (from the twin) within 4 standard
    errors of ``replicas`` runs of 20000 steps."""
    kw = dict(values or {})
    if "vmax" in entry.fields and "vmax" not in entry.fixed:
        kw.setdefault("vmax", vmax or min(3, entry.fields["vmax"].hi))
    params = entry.create(cells * entry.length, vehicles=vehicles, seed=0, **kw)
    exact = chain.exact(params).flow
    m = Measurement(transient=500, steps=20_000)
    flows = [run(params.with_changes(seed=seed), m).summary.flow for seed in range(1, replicas + 1)]
    mean, sem = float(np.mean(flows)), float(np.std(flows, ddof=1) / math.sqrt(replicas))
    if abs(mean - exact) > 4 * sem + 1e-12:
        _fail(entry.id, "oracle", f"K = {params.cells}, N = {vehicles}: q = {mean:.6f} +- {sem:.6f}, the exact chain's {exact:.6f}")


def check_model(model, values: dict | None = None, *, oracle: bool = True, laws: bool = True) -> tuple[str, ...]:
    """Run the checks (:data:`CHECKS`) on ``model`` (an id, a registry entry, or a plugin's
    PluginModel) with its own parameters ``values`` (its defaults where not given; the laws
    set their own). Returns the names of the checks passed; raises AssertionError naming the
    first that fails."""
    entry, registered = _entry(model)
    done = []
    with registered:
        check_twin(entry, values)
        done.append("twin")
        check_invariants(entry, values)
        done.append("invariants")
        check_deterministic(entry, values)
        done.append("deterministic")
        for law in entry.plugin.laws if (laws and entry.plugin is not None) else ():
            check_law(entry, law)
            done.append(f"law: {law.name}")
        if oracle:
            check_oracle(entry, values)
            done.append("oracle")
    return tuple(done)
