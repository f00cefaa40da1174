"""Phase diagrams: a 2-D grid over two model parameters (e.g. p0 x p), each cell a whole density
sweep from every initial condition asked for (by default a homogeneous start and a compact jam:
the two branches of the hysteresis loop), reduced to the values that tell the phases apart.

A :class:`PhaseSpec` is one :class:`~engine.sweep.spec.SweepSpec` whose curves are the product
x value x y value x branch (:meth:`PhaseSpec.curve`), so it runs on every compute backend with the
seeds of any sweep (``point_seed(root, curve, point, replica)``): a phase diagram is the same bit
for bit on threads, on one or many Dask workers, and any of its cells or points can be re-run on
its own. :func:`cell_values` reduces one cell's curves (through engine.sweep.derived), and
:class:`PhaseMaps` holds every cell's values as maps that fill in as cells finish.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from engine import models, units
from engine.measure.measurement import Measurement
from engine.models import INITIAL_CONDITIONS, ModelParameters, RuleParameters
from engine.models.road import Road
from engine.schema import PHASE, SWEEP, ParameterError, shown
from engine.sweep import derived
from engine.sweep.spec import FAMILY_KEYS, MAX_POINTS, MAX_RUNS, RATES, Curve, SweepSpec, check_family_value

#: Parameters a phase diagram's axes may vary: the family parameters but the model and the start
#: (the branches are the starts); an open road's alpha and beta among them.
AXIS_KEYS = tuple(k for k in FAMILY_KEYS if k not in ("model", "init"))
#: Values one axis may have.
MAX_AXIS_VALUES = 1000
#: Two branches differ (hysteresis) where their flows differ by more than this fraction of the
#: capacity (engine.schema PHASE "tolerance"): well above the run-to-run spread of a measured flow
#: (docs/conventions.md, Phase diagrams), well below the capacity drop of the paper's metastable
#: case (about 40 % at p0 = 0.5, p = 0.01).
HYSTERESIS_TOLERANCE = PHASE["tolerance"].default
#: The branches of a phase diagram by default: the free (homogeneous) and the congested (jam) one.
DEFAULT_BRANCHES = ("homogeneous", "jam")
#: On an open road a cell is one run (from one start) and its phase is maximal current where its
#: current is within this fraction of the map's plateau (engine.sweep.derived.open_phases): the
#: plateau is the map's largest current, which stands about 2.5 standard deviations above the
#: maximal-current cells' mean (a hundred of them), and one run's J spreads by 0.5 % at L = 1000,
#: T = 2000 (docs/conventions.md, Phase diagrams), so 3 % keeps them 3.5 deviations inside; it is
#: below the 4 % by which the TASEP's current falls two steps of a 21-point axis from alpha = 1/2.
OPEN_TOLERANCE = 0.03


@dataclass(frozen=True)
class Quantity:
    """One derived value of a phase-diagram cell: its name (a CSV ``quantity``), unit and meaning."""

    name: str
    label: str
    unit: str
    meaning: str


#: Every value :func:`cell_values` gives, in the order of the CSV.
QUANTITIES = (
    Quantity("capacity", "Capacity", "veh/step", "the largest flow of the free branch (the first start)"),
    Quantity("capacity_vph", "Capacity", "veh/h", "the capacity in vehicles per hour"),
    Quantity("critical_density", "Critical density", "veh/cell", "the density of the capacity"),
    Quantity(
        "capacity_drop", "Capacity drop", "veh/step",
        "the free branch's flow minus the congested branch's (the last start) at the critical density",
    ),
    Quantity("capacity_drop_vph", "Capacity drop", "veh/h", "the capacity drop in vehicles per hour"),
    Quantity(
        "hysteresis_low", "Hysteresis from", "veh/cell",
        "the lowest density where the branches' flows differ by more than the tolerance",
    ),
    Quantity(
        "hysteresis_high", "Hysteresis to", "veh/cell",
        "the highest density where the branches' flows differ by more than the tolerance",
    ),
    Quantity(
        "hysteresis_width", "Hysteresis width", "veh/cell",
        "hysteresis_high - hysteresis_low; 0 when the branches agree everywhere",
    ),
    Quantity(
        "wave_speed", "Backward wave speed", "cells/step",
        "the slope of the congested branch q(k) beyond the capacity (engine.measure.analysis.congested_wave_speed)",
    ),
    Quantity("wave_speed_kmh", "Backward wave speed", "km/h", "the wave speed in km/h (the model's cells)"),
    Quantity(
        "transitions", "Regime transitions", "count",
        "interior densities of the congested branch where M2 drops to about 0 (analysis.m2_transitions)",
    ),
    Quantity("first_transition", "First transition", "veh/cell", "the lowest of those densities"),
)
#: Every value of a cell of an open road's diagram (:func:`cell_values`), in the order of the CSV.
OPEN_QUANTITIES = (
    Quantity("current", "Current J", "veh/step", "the mean current through the road's cell boundaries (the flow)"),
    Quantity("current_vph", "Current J", "veh/h", "the current in vehicles per hour"),
    Quantity("density", "Mean density", "veh/cell", "the vehicles on the road over its cells, over the measured steps"),
    Quantity(
        "bulk_density", "Bulk density", "veh/cell",
        "the mean of the density profile over the middle half of the road (engine.sweep.result.bulk_density)",
    ),
    Quantity("entry_rate", "Entry rate", "veh/step", "vehicles entering per step"),
    Quantity("exit_rate", "Exit rate", "veh/step", "vehicles leaving per step"),
    Quantity(
        "phase", "Phase", "phase",
        "0 low density, 1 high density, 2 maximal current: from the current and the bulk density against the "
        "whole map's (engine.sweep.derived.open_phases)",
    ),
)
QUANTITY_NAMES = tuple(q.name for q in QUANTITIES)
OPEN_QUANTITY_NAMES = tuple(q.name for q in OPEN_QUANTITIES)
_QUANTITY = {q.name: q for q in (*QUANTITIES, *OPEN_QUANTITIES)}


def quantity(name: str) -> Quantity:
    try:
        return _QUANTITY[name]
    except KeyError:
        known = ", ".join(dict.fromkeys((*QUANTITY_NAMES, *OPEN_QUANTITY_NAMES)))
        raise ParameterError("quantity", f"unknown {shown(name)}; known: {known}") from None


@dataclass(frozen=True)
class Axis:
    """One axis of a phase diagram: a parameter and its values (in order)."""

    name: str
    values: tuple

    def __post_init__(self):
        if self.name not in AXIS_KEYS:
            raise ParameterError("axis", f"an axis varies one of {', '.join(AXIS_KEYS)}, not {shown(self.name)}")
        values = tuple(self.values)
        if not 1 <= len(values) <= MAX_AXIS_VALUES:
            raise ParameterError(self.name, f"an axis has 1 ... {MAX_AXIS_VALUES} values, got {len(values)}")
        values = tuple(check_family_value(self.name, v) for v in values)
        if len(set(values)) != len(values):
            raise ParameterError(self.name, f"the axis has a value twice: {', '.join(str(v) for v in values)}")
        object.__setattr__(self, "values", values)

    @property
    def text(self) -> str:
        """The ``NAME=V1,V2,...`` text :func:`parse_axis` reads back as this axis."""
        return f"{self.name}={','.join(f'{v:g}' if isinstance(v, float) else str(v) for v in self.values)}"


def parse_axis(text: str, option: str = "axis") -> Axis:
    """``NAME=START:STOP:COUNT`` (inclusive, like numpy.linspace) or ``NAME=V1,V2,...``; an
    integer parameter (vmax) takes integers only. ParameterError named ``option``."""
    name, sep, values = text.partition("=")
    name = models.parameter_name(name)  # (the option's spelling too: p-t, lambda)
    if not sep or not values.strip():
        raise ParameterError(option, f"expected NAME=START:STOP:COUNT or NAME=V1,V2,...; got {shown(text)}")
    if name not in AXIS_KEYS:
        raise ParameterError(option, f"an axis varies one of {', '.join(AXIS_KEYS)}, not {shown(name)}")
    integer = name == "vmax" or is_int_parameter(name)
    try:
        if ":" in values:
            parts = values.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            if not 1 <= count <= MAX_AXIS_VALUES:
                raise ParameterError(option, f"COUNT must be in [1, {MAX_AXIS_VALUES}], got {count}")
            if not (math.isfinite(start) and math.isfinite(stop)):
                raise ValueError
            grid = np.linspace(start, stop, count)
            if integer:
                if not np.allclose(grid, np.round(grid)):
                    raise ParameterError(option, f"{name} takes integers: {shown(values)} gives {grid.tolist()}")
                parsed = [int(round(v)) for v in grid]
            else:
                parsed = [round(float(v), 12) for v in grid]  # 0.1 * 3 prints as 0.3
        else:
            parsed = [int(v) if integer else float(v) for v in values.split(",")]
    except ParameterError:
        raise
    except ValueError:
        kind = "integers" if integer else "numbers"
        raise ParameterError(
            option, f"expected {name}=START:STOP:COUNT or {name}=V1,V2,... of {kind}; got {shown(text)}"
        ) from None
    try:
        return Axis(name, tuple(parsed))
    except ParameterError as exc:
        reason = exc.reason if exc.name == name else f"{name}: {exc.reason}"
        raise ParameterError(option, f"{name} {reason}" if reason.startswith("must") else reason) from None


def is_int_parameter(name: str) -> bool:
    return any(name in m.fields and m.fields[name].type == "int" for m in models.MODELS.values())


def parse_branches(text: str) -> tuple[str, ...]:
    """A comma list of starts (the branches), e.g. ``homogeneous,jam``, checked
    (:func:`check_branches`)."""
    return check_branches(tuple(s.strip() for s in text.split(",") if s.strip()))


def check_branches(branches) -> tuple[str, ...]:
    """The starts of a phase diagram: at least one, each an initial condition, none twice."""
    branches = tuple(branches)
    if not branches:
        raise ParameterError("branches", f"give at least one start ({', '.join(INITIAL_CONDITIONS)})")
    for b in branches:
        if b not in INITIAL_CONDITIONS:
            raise ParameterError("branches", f"unknown start {shown(b)}; known: {', '.join(INITIAL_CONDITIONS)}")
    if len(set(branches)) != len(branches):
        raise ParameterError("branches", f"a start is given twice: {', '.join(branches)}")
    return branches


@dataclass(frozen=True)
class PhaseSpec:
    """A phase diagram: every (x, y) cell is a density sweep (``vehicles``) of ``base`` with
    x.name = x value and y.name = y value, from each start of ``branches``.

    ``tolerance``: the fraction of the capacity by which two branches' flows must differ to count
    as hysteresis (:data:`HYSTERESIS_TOLERANCE`). ``kernel``: the sweep's (SweepSpec.kernel).

    On an open road (``road.ends``; an axis may be its ``alpha`` or ``beta``) a cell is one run
    from ``vehicles`` (one count: the start, 0 an empty road) and one start (``branches``), its
    values :data:`OPEN_QUANTITIES`; ``tolerance`` is then the maximal-current phase's
    (:data:`OPEN_TOLERANCE`, engine.sweep.derived.open_phases). None: the road's default.
    """

    base: ModelParameters | RuleParameters
    vehicles: tuple
    x: Axis
    y: Axis
    measurement: Measurement = field(default_factory=Measurement)
    branches: tuple = DEFAULT_BRANCHES
    replicas: int = 1
    road: Road | None = None
    tolerance: float | None = None
    kernel: str = SWEEP["kernel"].default

    def __post_init__(self):
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        if self.road is not None and not isinstance(self.road, Road):
            raise ParameterError("road", f"must be a Road, got {shown(self.road)}")
        if self.tolerance is None:
            object.__setattr__(self, "tolerance", OPEN_TOLERANCE if self.open else HYSTERESIS_TOLERANCE)
        if isinstance(self.measurement, Measurement) and hasattr(self.base, "cells"):
            object.__setattr__(self, "measurement", self.measurement.for_ring(self.base.cells))
        object.__setattr__(self, "branches", check_branches(self.branches))
        if self.x.name == self.y.name:
            raise ParameterError("y", f"the two axes vary the same parameter ({self.x.name})")
        if isinstance(self.base, ModelParameters | RuleParameters):
            model = models.of(self.base)
            for which, axis in (("x", self.x), ("y", self.y)):
                if axis.name in RATES:
                    if not self.open:
                        raise ParameterError(which, f"{axis.name}: an entry or exit rate needs an open road (--road open)")
                elif not model.takes(axis.name):
                    raise ParameterError(which, f"{axis.name}: {model.not_a_parameter(axis.name).reason}")
        if self.open:
            if len(self.branches) != 1:
                raise ParameterError("branches", f"an open road's cell is one run from one start, got {len(self.branches)}")
            if len(self.vehicles) != 1:
                raise ParameterError(
                    "vehicles", f"an open road's cell starts from one count of vehicles (0: empty), got {len(self.vehicles)}"
                )
        object.__setattr__(self, "tolerance", float(PHASE["tolerance"].check(self.tolerance)))
        SWEEP["kernel"].check(self.kernel)
        if len(self.vehicles) > MAX_POINTS:
            raise ParameterError("densities", f"at most {MAX_POINTS} densities")
        # The grid's size before any cell is built (a 1000 x 1000 grid took 25 s and 990 MB to refuse).
        cells = len(self.x.values) * len(self.y.values)
        runs = cells * len(self.branches) * len(self.vehicles) * self.replicas
        if runs > MAX_RUNS:
            raise ParameterError(
                "axes",
                f"{len(self.x.values)} x {len(self.y.values)} cells x {len(self.branches)} start(s) x "
                f"{len(self.vehicles)} densities x {self.replicas} replica(s) = {runs:,} runs, over the "
                f"limit of {MAX_RUNS:,} runs per sweep",
            )
        self.sweep  # noqa: B018  (checks every cell's parameters now)

    @property
    def open(self) -> bool:
        """Whether the cells are runs on an open road."""
        return self.road is not None and self.road.open

    @property
    def quantities(self) -> tuple[Quantity, ...]:
        """The values of each cell: :data:`OPEN_QUANTITIES` on an open road, else :data:`QUANTITIES`."""
        return OPEN_QUANTITIES if self.open else QUANTITIES

    @property
    def quantity_names(self) -> tuple[str, ...]:
        return tuple(q.name for q in self.quantities)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.x.values), len(self.y.values)

    def curve(self, ix: int, iy: int, branch: int) -> int:
        """The index of a cell's branch among the sweep's curves."""
        return (ix * len(self.y.values) + iy) * len(self.branches) + branch

    def cell_of(self, curve: int) -> tuple[int, int, int]:
        """(ix, iy, branch) of a curve of the sweep."""
        cell, branch = divmod(curve, len(self.branches))
        ix, iy = divmod(cell, len(self.y.values))
        return ix, iy, branch

    @cached_property
    def sweep(self) -> SweepSpec:
        """The density sweep behind the whole diagram: one curve per cell and branch."""
        curves = []
        for xv in self.x.values:
            for yv in self.y.values:
                for b in self.branches:
                    changes = ((self.x.name, xv), (self.y.name, yv), ("init", b))
                    curves.append(Curve(", ".join(f"{k}={v}" for k, v in changes), changes))
        try:
            return SweepSpec(
                self.base.with_changes(vehicles=0), self.vehicles, self.measurement,
                curves=tuple(curves), replicas=self.replicas, road=self.road, group=len(self.branches),
                kernel=self.kernel,
            )  # fmt: skip
        except ParameterError as exc:
            if exc.name == "curves":  # a cell's parameters: name the axes
                raise ParameterError("axes", exc.reason) from None
            raise

    def cell_params(self, ix: int, iy: int, branch: int = 0):
        return self.sweep.curve_params(self.curve(ix, iy, branch))


def cell_done(result, spec: PhaseSpec, ix: int, iy: int) -> bool:
    """Whether every run of a cell (all its branches, points and replicas) has finished."""
    first = spec.curve(ix, iy, 0)
    return bool(result.completed[first : first + len(spec.branches)].all())


def cell_sweep(result, spec: PhaseSpec, ix: int, iy: int):
    """One cell's branches as a sweep result of their own (a ``SweepResult`` of
    ``len(spec.branches)`` curves, labelled by their starts; the runs, seeds and completion of
    ``result``'s curves ``spec.curve(ix, iy, b)``), to draw as any fundamental diagram. Curve
    ``b`` of it is curve ``spec.curve(ix, iy, b)`` of ``result``."""
    from engine.sweep.result import SweepResult

    first = spec.curve(ix, iy, 0)
    cells = slice(first, first + len(spec.branches))
    curves = tuple(Curve(b, c.changes) for b, c in zip(spec.branches, spec.sweep.curves[cells], strict=True))
    sub = SweepSpec(
        spec.sweep.base, spec.vehicles, spec.measurement, curves=curves, replicas=spec.replicas, road=spec.road,
        kernel=spec.kernel,
    )  # fmt: skip
    return SweepResult(
        spec=sub, scalars={name: a[cells] for name, a in result.scalars.items()}, seeds=result.seeds[cells],
        speed_counts=result.speed_counts[cells], space_gap_counts=result.space_gap_counts[cells],
        time_gap_counts=result.time_gap_counts[cells], completed=result.completed[cells], elapsed=result.elapsed,
        word_seeds=result.word_seeds[cells], lanes=result.lanes[cells],
    )  # fmt: skip


def cell_values(result, spec: PhaseSpec, ix: int, iy: int) -> dict[str, float]:
    """The derived values (:data:`QUANTITIES`) of one cell from its finished runs (replica means),
    reduced by engine.sweep.derived.cell_values; NaN where a value is not defined: the capacity
    drop and hysteresis with one branch, the wave speed with fewer than 3 congested points, the
    first transition with none."""
    nb = len(spec.branches)
    first = spec.curve(ix, iy, 0)
    params = spec.cell_params(ix, iy)
    if spec.open:  # one run (its replica means); the phase needs the whole map (PhaseMaps)
        mean = {name: float(result.mean(name)[first, 0]) for name in ("flow", "density", "bulk_density", "entry_rate", "exit_rate")}
        return {
            "current": mean["flow"], "current_vph": float(units.flow_vph(mean["flow"])), "density": mean["density"],
            "bulk_density": mean["bulk_density"], "entry_rate": mean["entry_rate"], "exit_rate": mean["exit_rate"],
            "phase": math.nan,
        }  # fmt: skip
    out = dict.fromkeys(QUANTITY_NAMES, math.nan)
    out.update(
        derived.cell_values(
            result.densities, result.mean("flow")[first : first + nb], result.mean("m2")[first + nb - 1],
            cell_m=models.of(params).cell_length_m, packing=1.0 / params.length,
            segment_length=spec.base.cells // spec.measurement.segments, tolerance=spec.tolerance,
        )
    )  # fmt: skip
    return out


class PhaseMaps:
    """Every cell's derived values as float64[nx, ny] maps (NaN until the cell's runs are all
    done), filled in as points arrive: :meth:`add` a point result, and the cell it completes is
    reduced at once."""

    def __init__(self, spec: PhaseSpec, result=None):
        from engine.sweep.result import SweepResult

        self.spec = spec
        self.result = SweepResult.empty(spec.sweep) if result is None else result
        self.maps = {name: np.full(spec.shape, np.nan) for name in spec.quantity_names}
        self.done = np.zeros(spec.shape, bool)
        for ix, iy in np.ndindex(spec.shape):
            self._reduce(ix, iy, phases=False)
        self._phases()

    def _reduce(self, ix: int, iy: int, phases: bool = True) -> bool:
        if self.done[ix, iy] or not cell_done(self.result, self.spec, ix, iy):
            return False
        for name, value in cell_values(self.result, self.spec, ix, iy).items():
            self.maps[name][ix, iy] = value
        self.done[ix, iy] = True
        if phases:
            self._phases()
        return True

    def _phases(self) -> None:
        """An open road's phase map, anew from the finished cells (it depends on the whole map)."""
        if self.spec.open:
            self.maps["phase"] = derived.open_phases(self.maps["current"], self.maps["bulk_density"], self.spec.tolerance)

    def add(self, point) -> tuple[int, int] | None:
        """Add a point result (a ``PointResult`` of the sweep): the (ix, iy) of the cell it
        completed, or None."""
        self.result.add(point)
        ix, iy, _ = self.spec.cell_of(point.curve)
        return (ix, iy) if self._reduce(ix, iy) else None

    @property
    def complete(self) -> bool:
        return bool(self.done.all())
