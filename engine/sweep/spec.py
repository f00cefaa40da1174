"""What a density sweep is: its spec (base parameters, vehicle counts, measurement, a family of
curves, replicas), the parsing of densities, vehicle counts and families, and its independent
tasks, each with its own seed.

A sweep is a list of independent, picklable :class:`PointTask` s (curve, point, replica), each with
its own seed derived from the root seed (:func:`point_seed`), so the same sweep gives the same
numbers on any number of threads, in any order, on a process pool or a cluster, and any point can be
re-run on its own.

Runs nothing (that is :mod:`engine.sweep.runner`). Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from engine import models
from engine.measure.measurement import Measurement
from engine.models import INITIAL_CONDITIONS, MAX_VMAX, ModelParameters, RuleParameters, vehicles_for_density
from engine.models.road import Road
from engine.schema import SWEEP, ParameterError, check_choice, check_int, check_probability, shown

#: At most this many densities (points) in a sweep.
MAX_POINTS = 1_000_000
#: At most this many runs (curves x points x replicas) in one sweep: every run costs about 3 kB of
#: bookkeeping (its task, seed, future and result) and 1 ms of set-up before and besides its steps,
#: so this bounds those to about 0.6 GB and a few minutes.
MAX_RUNS = 200_000


def spawned_seed(root_seed: int, *spawn_key: int) -> int:
    """``SeedSequence(root_seed, spawn_key=spawn_key).generate_state(1, uint64)[0]``: the seed of a
    sweep's run (:func:`point_seed`) or word (engine.sweep.words.word_seed)."""
    return int(np.random.SeedSequence(root_seed, spawn_key=spawn_key).generate_state(1, np.uint64)[0])


def point_seed(root_seed: int, curve: int, point: int, replica: int) -> int:
    """The seed of one sweep point: ``SeedSequence(root_seed, spawn_key=(curve, point, replica))``."""
    return spawned_seed(root_seed, curve, point, replica)


def parse_rates(text: str, name: str) -> tuple[float, ...]:
    """An open road's swept rate's values (``--alphas``, ``--betas``: ``name``): ``START:STOP:COUNT``
    (inclusive, rounded to 12 digits: 0.15, not 0.15000000000000002) or a comma list, each in [0, 1]."""
    try:
        values = parse_densities(str(text))
    except ParameterError as exc:
        raise ParameterError(name, exc.reason.replace("densities must", "rates must")) from None
    return tuple(round(v, 12) for v in values)


def parse_densities(spec: str) -> tuple[float, ...]:
    """``start:stop:count`` (inclusive, like ``numpy.linspace``) or a comma list of densities."""
    text = spec.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            if not 1 <= count <= MAX_POINTS:
                raise ParameterError("densities", f"count must be in [1, {MAX_POINTS}], got {shown(count)}")
            for k in (start, stop):
                if not math.isfinite(k) or not 0.0 <= k <= 1.0:
                    raise ParameterError("densities", f"densities must be in [0, 1], got {k:g}")
            values = tuple(float(x) for x in np.linspace(start, stop, count))
        else:
            values = tuple(float(x) for x in text.split(","))
    except ParameterError:
        raise
    except ValueError:
        raise ParameterError(
            "densities", f"expected START:STOP:COUNT or a comma list of numbers, got {spec!r}"
        ) from None
    for k in values:
        if not math.isfinite(k) or not 0.0 <= k <= 1.0:
            raise ParameterError("densities", f"densities must be in [0, 1], got {k:g}")
    return values


def vehicles_for_densities(text: str, cells: int) -> tuple[int, ...]:
    """The vehicle counts of a density specification (:func:`parse_densities`) on a ring of
    ``cells`` cells, N = round(k K) each (:func:`engine.models.vehicles_for_density`)."""
    return tuple(vehicles_for_density(k, cells) for k in parse_densities(text))


def density_grid(vehicles, cells: int) -> str | None:
    """The inverse of :func:`parse_densities` for the counts it gives: ``START:STOP:COUNT``
    densities whose vehicle counts (N = round(k K)) are exactly ``vehicles``, or None (the Sweep
    dock shows a preset's 100 evenly spread counts so)."""
    n = len(vehicles)
    if n < 3 or cells <= 0:
        return None
    for digits in (4, 6, 10, 17):
        text = f"{vehicles[0] / cells:.{digits}g}:{vehicles[-1] / cells:.{digits}g}:{n}"
        try:
            counts = vehicles_for_densities(text, cells)
        except ParameterError:
            return None
        if counts == tuple(vehicles):
            return text
    return None


def parse_vehicles(text: str, cells: int) -> tuple[int, ...]:
    """A comma list of vehicle counts, each in [0, cells]."""
    try:
        values = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise ParameterError("vehicles", f"expected comma-separated integers, got {shown(text)}") from None
    if len(values) > MAX_POINTS:
        raise ParameterError("vehicles", f"at most {MAX_POINTS} vehicle counts, got {len(values)}")
    for n in values:
        if not 0 <= n <= cells:
            raise ParameterError("vehicles", f"must be integers in [0, {cells}], got {shown(n)}")
    return values


_FAMILY_TYPES = {"p": float, "p0": float, "vmax": int, "init": str, "model": str, "alpha": float, "beta": float}
#: The open road's rates (engine.models.road.OpenEnds): what an open road's sweep may sweep
#: (``SweepSpec.rate``) and a family or a phase diagram's axis may vary; they change each run's
#: road, not its model's parameters, and need an open road.
RATES = ("alpha", "beta")


def _own_family_types() -> dict:
    """Every zoo model's own parameters, typed as their fields (a family may vary them too)."""
    conv = {"int": int, "probability": float, "number": float, "choice": str}
    out = {}
    for m in models.MODELS.values():
        for name in m.own:
            f = m.fields[name]
            if f.type in conv:
                out.setdefault(name, conv[f.type])
    return out


_FAMILY_TYPES.update({k: v for k, v in _own_family_types().items() if k not in _FAMILY_TYPES})
#: The parameters a family of curves may vary (``--family NAME=...``, a curve's ``changes``): the
#: model, p, p0, vmax, init, an open road's alpha and beta, and any model's own parameters
#: (checked against the base's model).
FAMILY_KEYS = tuple(_FAMILY_TYPES)
_FAMILY_HINT = "p, p0, vmax, init, model, alpha, beta (open roads) or a model's own parameter"


def _own_fields(name: str):
    """The fields of that name in the models (their options name them)."""
    return [m.fields[name] for m in models.MODELS.values() if name in m.fields]


def family_type(name: str):
    """How a family member's value of ``name`` is read from text (int, float or str)."""
    return _FAMILY_TYPES[name]


def check_family_value(name: str, value):
    """A family member's value, validated like the option that sets it (:class:`ParameterError`
    named after that parameter): p and p0 in [0, 1], vmax an integer in [1, 30] (a model's own
    range is checked when the curve is applied), init a start, model a registered model."""
    if name in ("p", "p0", *RATES):
        return check_probability(name, value)
    if name == "vmax":
        return check_int(
            "vmax",
            value,
            1,
            max(MAX_VMAX, *(m.fields["vmax"].hi for m in models.MODELS.values() if "vmax" in m.fields)),
        )
    if name == "init":
        return check_choice("init", value, INITIAL_CONDITIONS)
    if name == "model":
        return models.get(value).id
    if name in _FAMILY_TYPES:
        return value
    raise ParameterError("curves", f"a family varies {_FAMILY_HINT}, not {shown(name)}")


def parse_families(families: Sequence[str]) -> tuple[Curve, ...]:
    """Curves from ``NAME=V1,V2,...`` items (NAME in :data:`FAMILY_KEYS`); several items sweep
    their product (``model`` applied first, so that ``model=stca,bjh; p=0.2,0.4`` sets each
    model's p). No items: one curve with no changes."""
    if not families:
        return (Curve(""),)
    axes = []
    for item in families:
        name, sep, values = item.partition("=")
        name = models.parameter_name(name)  # (the option's spelling too: p-t, lambda)
        if not sep or name not in _FAMILY_TYPES or not values.strip():
            raise ParameterError(
                "curves", f"expected NAME=V1,V2,... with NAME {_FAMILY_HINT}; got {shown(item)}"
            )
        if any(name == axis[0][0] for axis in axes):
            raise ParameterError("curves", f"{name} is given twice; give all its values in one --family")
        axis = []
        for text in values.split(","):
            try:
                value = _FAMILY_TYPES[name](text.strip())
            except ValueError:
                raise ParameterError("curves", f"bad value in {shown(item)}") from None
            try:
                axis.append((name, check_family_value(name, value)))
            except ParameterError as exc:
                option = next((f.option for f in _own_fields(name)), "--" + name)
                raise ParameterError("curves", f"{name}={text.strip()}: {exc.reason} (as for {option})") from None
        axes.append(axis)
    count = math.prod(len(axis) for axis in axes)
    if count > MAX_RUNS:
        raise ParameterError(
            "curves", f"{count} curves (the product of the families), over the limit of {MAX_RUNS}"
        )
    axes.sort(key=lambda axis: axis[0][0] != "model")  # the model first: the others are its
    curves = [()]
    for axis in axes:  # the product of all families
        curves = [c + (kv,) for c in curves for kv in axis]
    return tuple(Curve(", ".join(f"{k}={v}" for k, v in c), c) for c in curves)


def with_model_defaults(curves: Sequence[Curve], base, given) -> tuple[Curve, ...]:
    """``curves`` with each curve that changes the model to another than ``base``'s running
    that model at its own defaults for the parameters the user did not give (``given``: the
    names of ``base``'s parameters the user set, typed in a dock or given as options), as
    explicit changes after the model's (engine.models.own_defaults): the default base of a dock
    is the VDR-TCA's p = 1, at which STCA and BJH never move. A value the curve itself sets (a
    family ``p=...`` beside the models) stays; the labels stay."""
    out = []
    for c in curves:
        changes = dict(c.changes)
        if "model" not in changes:
            out.append(c)
            continue
        defaults = models.own_defaults(base, changes["model"], given)
        added = tuple((k, v) for k, v in defaults.items() if k not in changes)
        out.append(replace(c, changes=tuple(c.changes) + added) if added else c)
    return tuple(out)


def parse_families_text(text: str) -> tuple[Curve, ...]:
    """Curves from one line of ``NAME=V1,V2,...`` items separated by ``;`` (the Sweep dock's
    field), as :func:`parse_families` reads the items; an empty line: one curve, no changes."""
    return parse_families([item for item in (x.strip() for x in text.split(";")) if item])


def families_text(curves: Sequence[Curve]) -> str:
    """The line :func:`parse_families_text` reads, for ``curves``: when they are the product of
    families (as :func:`parse_families` makes them), those families (``p=0.1,0.5; vmax=3,5``),
    which read back as the same curves (with labels of that form); other curves (the paper's
    hand-made families) are shown one ``NAME=V,...`` group per curve, which does not read back as
    them."""
    changes = [tuple(tuple(kv) for kv in c.changes) for c in curves]
    axes: dict[str, list] = {}
    for change in changes:
        for name, value in change:
            values = axes.setdefault(name, [])
            if value not in values:
                values.append(value)
    product = [()]
    for name, values in axes.items():
        product = [c + ((name, v),) for c in product for v in values]
    if changes == product:
        return "; ".join(f"{name}={','.join(str(v) for v in values)}" for name, values in axes.items())
    groups = (",".join(f"{name}={v}" for name, v in change) for change in changes)
    return "; ".join(group for group in groups if group)  # (a curve of no changes shows nothing)


@dataclass(frozen=True)
class Curve:
    """One family member of a sweep: changes applied to the base parameters, and a legend label."""

    label: str
    changes: tuple = ()  # ((name, value), ...) accepted by the parameters' with_changes

    def apply(self, base):
        """The base's parameters with these changes (``model`` first: a conversion,
        engine.models.convert); the rates (:data:`RATES`) change the road (:meth:`on_road`)."""
        changes = {k: v for k, v in self.changes if k not in RATES}
        if not changes:
            return base
        if "model" in changes:
            base = models.convert(base, changes.pop("model"))
        model = models.of(base)
        for name in changes:
            if not model.takes(name):
                raise model.not_a_parameter(name)
        return base.with_changes(**changes) if changes else base

    @property
    def rates(self) -> dict:
        """The open road's rates this curve sets (``alpha``, ``beta``)."""
        return {k: v for k, v in self.changes if k in RATES}

    def on_road(self, road: Road | None) -> Road | None:
        """``road`` with this curve's rates (:attr:`rates`); the road itself when it sets none."""
        return with_rates(road, **self.rates)


def with_rates(road: Road | None, **rates) -> Road | None:
    """``road`` (an open one when ``rates`` are given) with its ends' ``alpha`` and/or ``beta``
    replaced."""
    if not rates:
        return road
    return replace(road, ends=replace(road.ends, **rates))


@dataclass(frozen=True)
class SweepSpec:
    """A density sweep.

    Attributes
    ----------
    base : ModelParameters or RuleParameters
        Model, lattice, noise, initial condition; ``base.seed`` is the root seed,
        ``base.vehicles`` is ignored.
    vehicles : tuple of int
        N of every point (density k = N / K).
    measurement : Measurement
    curves : tuple of Curve
        The family; one curve without changes by default.
    replicas : int
        Independent runs per point.
    road : engine.models.road.Road or None
        Bottlenecks on every run's ring (a traffic light, a slow zone), or an open road
        (``road.ends``: its entry and exit rates; a curve may change them, :data:`RATES`).
    rate : {'alpha', 'beta'} or None
        On an open road, the rate the points sweep: point j runs with that rate ``rates[j]``
        (the other rate the road's, or its curve's), from ``vehicles[j]`` vehicles (one count
        is every point's start). None: the points are vehicle counts (on an open road, starts).
    rates : tuple of float
        The swept rate's values, one per point (with ``rate``).
    local_tiles : (int, int) or None
        Measure Edie's tiles of L cells by T steps in every run (the local (k, q) points).
    kernel : {'scalar', 'ensemble'}
        The kernel the runs take: ``ensemble`` packs the runs it takes 64 to a word
        (engine.sweep.words); its noise differs from the scalar kernel's, so the numbers do too.
    group : int
        The order the runs start in (:func:`run_order`), never their numbers: 0, largest first;
        G > 0, G consecutive curves at a time (a phase diagram's cell, its starts), so that
        groups finish one after another. Not kept in files.
    """

    base: ModelParameters | RuleParameters
    vehicles: tuple
    measurement: Measurement = field(default_factory=Measurement)
    curves: tuple = (Curve(""),)
    replicas: int = SWEEP["replicas"].default
    road: Road | None = None
    local_tiles: tuple | None = None
    group: int = 0
    kernel: str = SWEEP["kernel"].default
    rate: str | None = None
    rates: tuple = ()

    def __post_init__(self):
        if not isinstance(self.base, ModelParameters | RuleParameters):
            raise ParameterError("cells", f"base must be a model's parameters, got {shown(self.base)}")
        if not isinstance(self.measurement, Measurement):
            raise ParameterError("steps", f"measurement must be a Measurement, got {shown(self.measurement)}")
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        object.__setattr__(self, "curves", tuple(self.curves))
        if self.road is not None and not isinstance(self.road, Road):
            raise ParameterError("road", f"must be a Road, got {shown(self.road)}")
        self._check_rates()
        if not self.vehicles:
            raise ParameterError("densities", "a sweep needs at least one density")
        if len(self.vehicles) > MAX_POINTS:
            raise ParameterError("densities", f"at most {MAX_POINTS} densities, got {len(self.vehicles)}")
        cells = self.base.cells
        object.__setattr__(self, "measurement", self.measurement.for_ring(cells))  # (L not given: the ring's)
        object.__setattr__(self, "vehicles", tuple(check_int("vehicles", n, 0, cells) for n in self.vehicles))
        if not self.curves:
            raise ParameterError("curves", "a sweep needs at least one curve")
        SWEEP["kernel"].check(self.kernel)
        field = SWEEP["replicas"]  # an int, not an integral float: a count of runs
        if not isinstance(self.replicas, int) or isinstance(self.replicas, bool):
            raise ParameterError("replicas", f"must be {field.range_text()}, got {shown(self.replicas)}")
        field.check(self.replicas)
        runs = len(self.curves) * len(self.vehicles) * self.replicas
        if runs > MAX_RUNS:
            # name what made it large: the replicas, else the family, else the densities
            name = "replicas" if self.replicas > 1 else "curves" if len(self.curves) > 1 else "densities"
            raise ParameterError(
                name,
                f"{len(self.curves)} curve(s) x {len(self.vehicles)} densities x {self.replicas} replica(s)"
                f" = {runs} runs, over the limit of {MAX_RUNS} runs per sweep",
            )
        for c in self.curves:
            if not isinstance(c, Curve):
                raise ParameterError("curves", f"must be Curve objects, got {shown(c)}")
            try:
                params = c.apply(self.base)
            except ParameterError as exc:
                raise ParameterError("curves", f"{c.label or 'a curve'}: {exc}") from None
            self.measurement.check(params)
            model, base_model = models.of(params), models.of(self.base)
            if (model.cell_length_m, model.length) != (base_model.cell_length_m, base_model.length):
                raise ParameterError(
                    "curves",
                    f"{c.label or model.id}: {model.name}'s cells ({model.cell_length_m:g} m, vehicles of "
                    f"{model.length}) and {base_model.name}'s ({base_model.cell_length_m:g} m, vehicles of "
                    f"{base_model.length}) cannot share one ring and density axis; sweep them separately",
                )
            if c.rates and not self.open:
                raise ParameterError("curves", f"{c.label or 'a curve'}: alpha and beta need an open road (--road open)")
            if self.rate is not None and self.rate in c.rates:
                raise ParameterError("curves", f"{c.label or 'a curve'}: {self.rate} is the rate the points sweep")
            if self.road is not None:
                try:
                    models.check_road(c.on_road(self.road), params)
                except ParameterError as exc:
                    if len(self.curves) == 1:
                        raise
                    raise ParameterError(exc.name, f"{c.label or model.id}: {exc.reason}") from None
            most = cells // params.length
            if max(self.vehicles) > most:
                where = f" ({c.label})" if c.label else ""
                raise ParameterError(
                    "densities",
                    f"at most K / {params.length} = {most} vehicles of {params.length} cells fit on "
                    f"{cells} cells{where}: densities up to {most / cells:g}, got {max(self.vehicles) / cells:g}",
                )

        if isinstance(self.group, bool) or not isinstance(self.group, int) or self.group < 0:
            raise ParameterError("curves", f"group must be an integer >= 0, got {shown(self.group)}")
        if self.local_tiles is not None:
            # (here, not at the top: the spec and its codec load no Numba; the detectors' module does)
            from engine.measure.detectors import DetectorSpec

            object.__setattr__(self, "local_tiles", tuple(self.local_tiles))
            try:
                DetectorSpec(tiles=self.local_tiles).check(cells)
            except ParameterError as exc:
                raise ParameterError("local_tiles", exc.reason) from None

    def _check_rates(self) -> None:
        """The swept rate and its values (on an open road), every point's start count."""
        if self.rate is None:
            if self.rates:
                raise ParameterError("rate", "rates without the rate they are (alpha or beta)")
            return
        name = check_choice("rate", self.rate, RATES) + "s"  # (the field that gives them: alphas, betas)
        if not self.open:
            raise ParameterError(name, "a sweep over the entry or exit rate needs an open road (--road open)")
        rates = tuple(self.rates)
        if not 1 <= len(rates) <= MAX_POINTS:
            raise ParameterError(name, f"a sweep has 1 ... {MAX_POINTS} rates, got {len(rates)}")
        object.__setattr__(self, "rates", tuple(float(check_probability(name, v)) for v in rates))
        if len(self.vehicles) == 1:
            object.__setattr__(self, "vehicles", self.vehicles * len(rates))
        elif len(self.vehicles) != len(rates):
            raise ParameterError("vehicles", f"one start count, or one per rate ({len(rates)}), got {len(self.vehicles)}")

    @property
    def open(self) -> bool:
        """Whether the runs are on an open road."""
        return self.road is not None and self.road.open

    @property
    def densities(self) -> np.ndarray:
        """The density N / K of each point's start (a ring's density)."""
        return np.array(self.vehicles, np.float64) / self.base.cells

    @property
    def x_name(self) -> str:
        """What the points are: ``density``, or the rate an open road's sweep sweeps."""
        return self.rate or "density"

    @property
    def x(self) -> np.ndarray:
        """Each point's value of :attr:`x_name`: the density, or the swept rate."""
        return np.array(self.rates, np.float64) if self.rate is not None else self.densities

    def curve_params(self, curve: int) -> ModelParameters | RuleParameters:
        return self.curves[curve].apply(self.base)

    def point_road(self, curve: int, point: int) -> Road | None:
        """The road of a curve's point: the spec's, with the curve's rates and the point's."""
        road = self.curves[curve].on_road(self.road)
        return road if self.rate is None else with_rates(road, **{self.rate: self.rates[point]})

    @cached_property
    def seeds(self) -> np.ndarray:
        """uint64[curve, point, replica]: every run's seed (:func:`point_seed`). Computed once
        (35 us a seed: seconds for the largest sweeps) and kept, also when the spec is pickled to
        a worker process; read-only."""
        seeds = np.zeros((len(self.curves), len(self.vehicles), self.replicas), np.uint64)
        root = self.base.seed
        for index in np.ndindex(seeds.shape):
            seeds[index] = point_seed(root, *index)
        seeds.flags.writeable = False
        return seeds

    def tasks(self) -> list[PointTask]:
        """Every (curve, point, replica) as an independent task, in a fixed order."""
        out = []
        seeds = self.seeds
        for c in range(len(self.curves)):
            cp = self.curve_params(c)
            for j, n in enumerate(self.vehicles):
                road = self.point_road(c, j)
                for r in range(self.replicas):
                    params = cp.with_changes(vehicles=n, seed=int(seeds[c, j, r]))
                    out.append(PointTask(c, j, r, params, self.measurement, road, self.local_tiles))
        return out


def run_order(tasks: Sequence[PointTask], group: int = 0) -> list[PointTask]:
    """The order runs start in (every backend): largest first, which keeps every core busy to
    the end; with ``group`` (SweepSpec.group), a group of that many consecutive curves at a time,
    largest first within it, so that a phase diagram's cells finish one after another (and fill
    in its map) while only the last group's tail leaves cores idle. Stable: ties keep the order
    given. Never changes a number: every run has its own seed. (Anything with ``curve`` and
    ``work`` is ordered so: a word of the ensemble kernel, engine.sweep.words.WordTask, too.)"""
    if group:
        return sorted(tasks, key=lambda t: (t.curve // group, -t.work))
    return sorted(tasks, key=lambda t: -t.work)


@dataclass(frozen=True)
class PointTask:
    """One run of a sweep; picklable, self-contained."""

    curve: int
    point: int
    replica: int
    params: ModelParameters | RuleParameters
    measurement: Measurement
    road: Road | None = None
    local_tiles: tuple | None = None

    @property
    def work(self) -> int:
        """Vehicle-updates this task performs (for progress and remaining-time estimates); on an
        open road, whose vehicles vary, a full road's (as engine.runs.run counts its progress)."""
        m = self.measurement
        full = self.params.cells // self.params.length if self.road is not None and self.road.open else 0
        return max(full or self.params.vehicles, 1) * (m.transient + m.steps)
