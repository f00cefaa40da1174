"""The derived values of a sweep: which values it has, under which rules, and their words.

:data:`DERIVED` has one row per value (the capacity of each curve, the backward wave speed, the
hysteresis loop, a phase cell's capacity drop, the regimes and the transitions M2 finds): its name,
unit, words, the rule under which it exists, the plots that show it, and the function that finds
it in a ``SweepResult``. :func:`values` gives the values one plot shows as data (:class:`Value`,
each with its text line or none), :func:`lines` the text lines of several plots: what the app's
result views show, and what every sidecar writes (the app's exports, ``vdrgui figure``,
``vdr-tca sweep``); :func:`records` the same values as plain data for a sidecar.
:func:`cell_values` reduces one cell of a phase diagram (``engine.sweep.phase.QUANTITIES``);
:func:`open_phases` names the phase of each cell of an open road's (alpha, beta) map. A sweep on an
open road has none of the density sweep's values (its points are not densities of a ring).

``engine.measure.analysis`` does the curve math; this module decides what is derived from which curves.
The plots are named as ``engine.experiments`` names them: ``kq`` (flow against density), ``kv``
(speed), ``m1``, ``m2``. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from engine import models, units
from engine.measure import analysis

#: The plots against density that show derived values, in the order their lines are given.
PLOTS = ("kq", "kv", "m1", "m2")
#: The regimes' numerals (the paper's I ... IV).
ROMAN = ("I", "II", "III", "IV")
#: Points a curve needs measured for its capacity, for the hysteresis loop (each of its two
#: curves), and for the backward wave speed.
CAPACITY_MIN_POINTS = 3
HYSTERESIS_MIN_POINTS = 5
WAVE_SPEED_MIN_POINTS = 6
#: The words of a curve's highest flow when it lies at the densest point measured (the flow is
#: still rising there: the capacity is not in the range swept).
AT_THE_END = "highest flow (at the end of the densities swept: no capacity in range)"


@dataclass(frozen=True)
class Value:
    """One derived value of a sweep: its row's ``name``, the ``curve`` it belongs to (None: the
    sweep's), its ``data`` (numbers, lists, names: plain JSON) and its ``text`` line (None: drawn
    but not said)."""

    name: str
    curve: int | None
    data: dict
    text: str | None


@dataclass(frozen=True)
class Derived:
    """One row of :data:`DERIVED`: its ``name``, the ``unit`` of each field of its data, its
    words (``label``), the ``rule`` under which it exists, the ``plots`` that show it; ``find``
    gives its values in a sweep (:class:`Sweep`)."""

    name: str
    unit: str
    label: str
    rule: str
    plots: tuple[str, ...]
    find: Callable[[Sweep], list[Value]] = field(repr=False)


def curve_labels(spec) -> tuple[str, ...]:
    """Each curve's label, its model by name (``model=bjh`` as ``BJH``; a curve of another model
    than the VDR-TCA that does not vary the model begins with its name)."""
    out = []
    for i, c in enumerate(spec.curves):
        params = spec.curve_params(i)
        if not c.label:
            out.append(params.label(vehicles=False))  # (N is each point's, not the curve's)
            continue
        label = c.label
        for name, value in c.changes:
            if name == "model":
                label = label.replace(f"model={value}", models.get(value).name)
        name = models.of(params).name
        if (
            "model" not in dict(c.changes)
            and models.of(params).id != models.DEFAULT_MODEL
            and not label.startswith(name)
        ):
            label = f"{name} {label}"
        out.append(label)
    return tuple(out)


class Sweep:
    """What the rows read of a ``SweepResult``: per curve the points measured (``done``: at least
    one replica), the replica means, the curves' parameters; ``cell``: a phase cell's values
    (:func:`cell_values`) when the sweep is one cell's branches (``engine.sweep.phase.cell_sweep``)."""

    def __init__(self, result, cell: dict | None = None):
        self.result, self.spec, self.cell = result, result.spec, cell
        self.k = result.densities
        self.done = result.completed.any(axis=2)

    @cached_property
    def flow(self):
        return self.result.mean("flow")

    @cached_property
    def params(self) -> list:
        return [self.spec.curve_params(c) for c in range(len(self.spec.curves))]

    @cached_property
    def labels(self) -> tuple[str, ...]:
        return curve_labels(self.spec)

    @cached_property
    def cell_m(self) -> float:
        """The metres of a cell of the sweep's base model (its real units)."""
        return models.of(self.spec.base).cell_length_m

    @cached_property
    def transitions(self) -> list:
        """Each curve's regime transitions (analysis.curve_regime_transitions) or None."""
        return [analysis.curve_regime_transitions(self.result, c) for c in range(len(self.spec.curves))]


def _capacities(s: Sweep) -> list[Value]:
    out = []
    for c in range(len(s.spec.curves)):
        d = s.done[c]
        if d.sum() < CAPACITY_MIN_POINTS:
            continue
        kc, qc = analysis.capacity(s.k[d], s.flow[c][d])
        at_end = kc >= float(np.nanmax(s.k[d]))  # still rising: no maximum in the range
        text = (
            f"{AT_THE_END if at_end else 'capacity'} "
            f"{s.labels[c]}: q = {qc:.3f} veh/step ({units.flow_vph(qc):.0f} veh/h) at k = {kc:.3f}"
        )
        data = {"k": kc, "q": qc, "q_vph": float(units.flow_vph(qc)), "in_range": not at_end}
        out.append(Value("capacity", c, data, text))
    return out


def _wave_speeds(s: Sweep) -> list[Value]:
    out = []
    for c in range(len(s.spec.curves)):
        d = s.done[c]
        if s.params[c].init != "jam" or d.sum() < WAVE_SPEED_MIN_POINTS:
            continue
        try:
            w = analysis.congested_wave_speed(s.k[d], s.flow[c][d], cell_m=s.cell_m, packing=1 / s.params[c].length)
        except ValueError:
            continue
        xs = np.array(w.k_range)
        stderr_kmh = units.speed_kmh(w.stderr, s.cell_m)
        text = (
            f"backward wave speed (regression on '{s.spec.curves[c].label}', k in "
            f"[{xs[0]:.2f}, {xs[1]:.2f}]): {w.kmh:.2f} ± {stderr_kmh:.2f} km/h"
        )
        data = {
            "slope": w.slope, "intercept": w.intercept, "stderr": w.stderr, "kmh": w.kmh,
            "stderr_kmh": float(stderr_kmh), "k_from": float(xs[0]), "k_to": float(xs[1]), "points": w.points,
        }  # fmt: skip
        out.append(Value("wave_speed", c, data, text))
    return out


def _hysteresis(s: Sweep) -> list[Value]:
    inits = [p.init for p in s.params]
    if "homogeneous" not in inits or "jam" not in inits:
        return []
    h, j = inits.index("homogeneous"), inits.index("jam")
    dh, dj = s.done[h], s.done[j]
    if dh.sum() < HYSTERESIS_MIN_POINTS or dj.sum() < HYSTERESIS_MIN_POINTS:
        return []
    if s.cell is not None and not np.isfinite(s.cell.get("hysteresis_low", np.nan)):
        return []  # a phase cell whose branches agree within its tolerance: no loop
    arrows = analysis.hysteresis_arrows(s.k[dh], s.flow[h][dh], s.k[dj], s.flow[j][dj])
    drops = [y for direction, _x, y in arrows if direction == "drop"]
    # The drop arrow is halfway down the drop: twice its way down is the drop's height.
    drop = float(2 * (np.nanmax(s.flow[h][dh]) - drops[0])) if drops else None
    data = {"free": h, "jam": j, "arrows": [list(a) for a in arrows], "drop": drop}
    return [Value("hysteresis", None, data, None)]


def _capacity_drop(s: Sweep) -> list[Value]:
    if s.cell is None or not np.isfinite(s.cell.get("capacity_drop", np.nan)):
        return []
    data = {"k": s.cell["critical_density"], "q": s.cell["capacity"], "drop": s.cell["capacity_drop"]}
    return [Value("capacity_drop", None, data, None)]


def _regimes(s: Sweep) -> list[Value]:
    for c, found in enumerate(s.transitions):
        if found is None:
            continue
        regimes = analysis.regimes(found)
        names = ", ".join(f"{ROMAN[i]} {n}" for i, (n, _a, _b) in enumerate(regimes))
        text = (
            "regime transitions (M2 minima of p0 = 0, p = 1): k = "
            + ", ".join(f"{x:.4f}" for x in found)
            + f" ({names} between them)"
        )
        data = {
            "transitions": [float(x) for x in found],
            "regimes": [{"numeral": ROMAN[i], "name": n, "from": a, "to": b} for i, (n, a, b) in enumerate(regimes)],
        }
        return [Value("regimes", c, data, text)]  # the first curve that shows them
    return []


def _transitions(s: Sweep) -> list[Value]:
    out = []
    for c, found in enumerate(s.transitions):
        if found is None:
            continue
        text = "transitions where M2 drops to zero (p0 = 0, p = 1): k = " + ", ".join(f"{x:.4f}" for x in found)
        out.append(Value("transitions", c, {"transitions": [float(x) for x in found]}, text))
    return out


_EXTREME = (
    "the VDR-TCA's extreme case p0 = 0, p = 1 (analysis.is_extreme_case) with at least "
    f"{analysis.TRANSITION_MIN_POINTS} points measured from k <= 0.25 to k >= 0.75 and three small M2 minima "
    "(analysis.curve_regime_transitions)"
)

#: Every derived value of a sweep, in the order of its lines. A curve's points are those with at
#: least one replica finished.
DERIVED = (
    Derived(
        "capacity", "k veh/cell, q veh/step, q_vph veh/h", "capacity",
        f"each curve with at least {CAPACITY_MIN_POINTS} points: its point of maximum flow (said "
        f"'{AT_THE_END}' when that is at its densest point)",
        ("kq",), _capacities,
    ),
    Derived(
        "wave_speed", "slope, intercept, stderr cells/step; kmh, stderr_kmh km/h; k_from, k_to veh/cell",
        "backward wave speed",
        f"each curve started from a jam with at least {WAVE_SPEED_MIN_POINTS} points and 3 on its congested "
        "branch (analysis.congested_wave_speed)",
        ("kq",), _wave_speeds,
    ),
    Derived(
        "hysteresis", "arrows [direction, k veh/cell, q veh/step], drop veh/step", "hysteresis loop",
        f"a curve started homogeneous and one from a jam (the first of each), each with at least "
        f"{HYSTERESIS_MIN_POINTS} points (analysis.hysteresis_arrows); in a phase cell, only where its "
        "branches differ (hysteresis_low defined)",
        ("kq",), _hysteresis,
    ),
    Derived(
        "capacity_drop", "k veh/cell, q and drop veh/step", "capacity drop",
        "a phase cell's, where it is defined (cell_values: the free branch's capacity minus the "
        "congested branch's flow at the critical density)",
        ("kq",), _capacity_drop,
    ),
    Derived(
        "regimes", "veh/cell", "regime transitions",
        f"the first curve of {_EXTREME}: the regimes FFT, DCT, DAT, HCT between its transitions",
        ("kq", "kv"), _regimes,
    ),
    Derived(
        "transitions", "veh/cell", "transitions where M2 drops to zero",
        f"each curve of {_EXTREME}",
        ("m1", "m2"), _transitions,
    ),
)  # fmt: skip
_ROW = {row.name: row for row in DERIVED}


def row(name: str) -> Derived:
    return _ROW[name]


def values(result, plot: str, cell: dict | None = None) -> list[Value]:
    """The derived values ``plot`` (one of :data:`PLOTS`; any other has none) shows of
    ``result``, in the order of :data:`DERIVED` then of the curves. ``cell``: the values of the
    phase cell whose branches ``result`` is (:func:`cell_values`). None on an open road."""
    if result.spec.open:
        return []
    s = Sweep(result, cell)
    return [v for r in DERIVED if plot in r.plots for v in r.find(s)]


def _shown(result, plots) -> list[Value]:
    """The values of ``plots`` (in the order of :data:`PLOTS`), each once (none on an open road)."""
    if result.spec.open:
        return []
    s, out, seen = Sweep(result), [], set()
    for plot in (p for p in PLOTS if p in plots):
        for r in DERIVED:
            if plot in r.plots and r.name not in seen:
                seen.add(r.name)
                out.extend(r.find(s))
    return out


def lines(result, plots=PLOTS) -> list[str]:
    """The text lines of the derived values ``plots`` show (in the order of :data:`PLOTS`), each
    line once: what the app shows under a result view and every sidecar writes as ``derived``."""
    return list(dict.fromkeys(v.text for v in _shown(result, plots) if v.text is not None))


def records(result, plots=PLOTS) -> list[dict]:
    """The derived values ``plots`` show, as plain data (a sidecar's ``derived_values``): each
    with its ``name``, ``unit``, ``curve`` (null: the sweep's), data and ``text`` (null: none)."""
    return [
        {"name": v.name, "unit": _ROW[v.name].unit, "curve": v.curve, **v.data, "text": v.text}
        for v in _shown(result, plots)
    ]


def cell_values(k, flows, m2, *, cell_m: float, packing: float, segment_length: int, tolerance: float) -> dict:
    """The derived values of one phase-diagram cell that it has (``engine.sweep.phase.QUANTITIES``
    names the rest, NaN) from its replica-mean flows per branch (``flows[b]``: the first branch
    is the free one, the last the congested one) and its congested branch's ``m2``, at the
    densities ``k``: the free branch's capacity (its maximum flow) and critical density; with two
    branches or more the capacity drop (the free minus the congested flow at the critical
    density) and the densities where the branches' flows differ by more than ``tolerance`` times
    the capacity (none: width 0); the congested branch's wave speed (3 points or more beyond the
    capacity: analysis.congested_wave_speed, ``cell_m`` the model's cell, ``packing`` 1 / its
    vehicle length) and, with at least analysis.TRANSITION_MIN_POINTS points, the number and the
    first of its interior M2 minima (analysis.m2_transitions, threshold 0.25, segments of
    ``segment_length`` cells)."""
    out = {}
    free, jam = flows[0], flows[-1]
    i_cap = analysis.capacity_index(k, free)
    if i_cap >= 0:
        kc, qc = float(k[i_cap]), float(free[i_cap])
        out.update(capacity=qc, capacity_vph=float(units.flow_vph(qc)), critical_density=kc)
    if len(flows) > 1 and i_cap >= 0 and np.isfinite(jam[i_cap]):
        drop = float(free[i_cap] - jam[i_cap])
        out.update(capacity_drop=drop, capacity_drop_vph=float(units.flow_vph(drop)))
        both = np.isfinite(free) & np.isfinite(jam)
        differ = both & (np.abs(free - jam) > tolerance * out["capacity"])
        if differ.any():
            lo, hi = float(k[differ].min()), float(k[differ].max())
            out.update(hysteresis_low=lo, hysteresis_high=hi, hysteresis_width=hi - lo)
        else:
            out["hysteresis_width"] = 0.0
    try:
        ws = analysis.congested_wave_speed(k, jam, cell_m=cell_m, packing=packing)
        out.update(wave_speed=ws.slope, wave_speed_kmh=ws.kmh)
    except ValueError:
        pass
    found = analysis.m2_transitions(k, m2, segment_length, threshold=0.25)
    if np.isfinite(m2).sum() >= analysis.TRANSITION_MIN_POINTS:
        out["transitions"] = float(found.size)
        if found.size:
            out["first_transition"] = float(found.min())
    return out


#: The phases of an open road, by code (the ``phase`` value of an open road's phase diagram).
OPEN_PHASES = ("low density", "high density", "maximal current")
LOW_DENSITY, HIGH_DENSITY, MAXIMAL_CURRENT = range(len(OPEN_PHASES))


def open_phases(current, bulk, tolerance: float) -> np.ndarray:
    """The phase of each cell of an open road's map (:data:`OPEN_PHASES` codes, float64 of the
    maps' shape, NaN where a cell has no values yet), model-free, from its current J and bulk
    density alone:

    - **maximal current** where J is within ``tolerance`` (a fraction) of the map's plateau, the
      largest J of the map: in that phase J no longer depends on either rate. A plateau, not a
      ridge: those cells must take two values or more of each of the map's axes that has two,
      else J still grows with a rate at the map's edge (the map does not reach the maximal
      current: an entry that cannot inject more, rates that stop short) and none is named so;
    - else **low density** where the bulk density is below the mean bulk density of the cells
      within the tolerance of the plateau (the entry limits the flow), **high density** where it
      is at or above it (the exit limits it).

    None is named (NaN everywhere) while the map's largest current is not positive. On the
    TASEP J = alpha (1 - alpha) approaches its plateau 1/4 quadratically, 1/4 (1 - (1 - 2 alpha)^2): a tolerance eps
    moves the boundary by sqrt(eps) / 2 in alpha (0.087 at the default 0.03), within two steps of a
    21-point axis; the low/high boundary (alpha = beta < 1/2, the bulk densities alpha and 1 -
    beta either side of 1/2) is sharp."""
    current, bulk = np.asarray(current, np.float64), np.asarray(bulk, np.float64)
    out = np.full(current.shape, np.nan)
    known = np.isfinite(current) & np.isfinite(bulk)
    if not known.any():
        return out
    plateau = float(current[known].max())
    if not plateau > 0:
        return out
    top = known & (current >= (1.0 - tolerance) * plateau)
    rho = float(bulk[top].mean())
    out[known] = np.where(bulk[known] < rho, LOW_DENSITY, HIGH_DENSITY)
    cells = np.argwhere(top)
    spread = all(len(np.unique(cells[:, axis])) > 1 for axis in range(top.ndim) if top.shape[axis] > 1)
    if spread:
        out[top] = MAXIMAL_CURRENT
    return out
