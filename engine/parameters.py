"""Validated, frozen parameters of a VDR-TCA run.

Owns the model parameters (lattice, noise, initial condition, seed, p schedule) and the measurement
parameters (transient, window, M2 segments, time-gap pairing), with the validation every entry point
(Python API, CLI, GUI) shares. Errors are :class:`ParameterError` (a ``ValueError``) that name the
parameter, so the CLI can name the option and the GUI the field.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

from .schema import (
    LIVE,
    MAX_CELLS,
    MEASUREMENT,
    Field,
    ParameterError,
    Schema,
    check_int,
    check_probability,
    shown,
)

#: Initial conditions: random places, evenly spread (cell floor(i K / N)), one compact jam from
#: cell 0, or TCA+'s "homogeneous" (a vehicle every vmax + length cells from cell 0, the surplus
#: at random free places: below k = 1 / (vmax + 1) a platoon, not an even spread).
INITIAL_CONDITIONS = ("random", "homogeneous", "jam", "tcaplus")
INITIAL_CONDITION_LABELS = ("random", "homogeneous", "compact jam", "TCA+ homogeneous")
INITIAL_SPEEDS = ("vmax", "zero")
#: Random streams R3 can draw from (engine.kernels): ``fast`` (a 32-bit counter-based hash, the
#: default) and ``reference`` (SplitMix64, 53-bit uniforms, the one the first releases used).
NOISE_STREAMS = ("fast", "reference")

MAX_VMAX = 30
MAX_SEED = 2**64 - 1

#: The VDR-TCA's parameters (the model's schema, see engine.schema and engine.models).
MODEL_FIELDS = Schema(
    [
        Field(
            "cells",
            "Cells K",
            "int",
            300,
            1,
            MAX_CELLS,
            unit="cells",
            option="--cells",
            metavar="K",
            tip="ring length in cells (7.5 m each)",
        ),
        Field(
            "density",
            "Density k",
            "probability",
            0.2,
            option="--density",
            metavar="k",
            required=True,
            tip="global density k = N / K",
        ),
        Field(
            "vehicles",
            "Vehicles N",
            "int",
            60,
            0,
            MAX_CELLS,
            option="--vehicles",
            metavar="N",
            required=True,
            tip="vehicles on the ring, at most K",
        ),
        Field(
            "vmax",
            "vmax",
            "int",
            5,
            1,
            MAX_VMAX,
            unit="cells/step",
            option="--vmax",
            tip="maximum speed, cells/step",
        ),
        Field(
            "p0",
            "p0 (slow-to-start)",
            "probability",
            0.0,
            live=True,
            option="--p0",
            tip="slow-to-start probability: the noise of stopped vehicles",
        ),
        Field(
            "p",
            "p (slowdown)",
            "probability",
            1.0,
            live=True,
            option="--p",
            tip="slowdown probability: the noise of moving vehicles",
        ),
        Field(
            "p_by_speed",
            "p_v by speed",
            "numbers",
            None,
            live=True,
            option="--p-by-speed",
            metavar="P0,P1,...",
            tip="optional p_0,...,p_vmax by previous speed; overrides p0 and p",
        ),
        Field(
            "init",
            "Initial condition",
            "choice",
            "random",
            choices=INITIAL_CONDITIONS,
            option="--init",
            choice_labels=INITIAL_CONDITION_LABELS,
            tip="random places, homogeneous (evenly spaced), one compact jam, or TCA+'s homogeneous "
            "(every vmax + 1 cells from cell 0, the surplus at random)",
        ),
        Field(
            "v0",
            "Initial speed",
            "choice",
            "vmax",
            choices=INITIAL_SPEEDS,
            option="--v0",
            tip="every vehicle's speed at t = 0 (R2 clamps it to the gap)",
        ),
        Field(
            "seed",
            "Seed",
            "int",
            0,
            0,
            MAX_SEED,
            option="--seed",
            tip="seed of the initial placement and the noise",
        ),
        Field(
            "rng",
            "Random stream",
            "choice",
            "fast",
            choices=NOISE_STREAMS,
            option="--rng",
            tip="the random stream of R3: fast, or reference (the first releases')",
        ),
    ]
)
_F = MODEL_FIELDS
_M = MEASUREMENT


@dataclass(frozen=True)
class NoiseRamp:
    """A linear schedule for the slowdown probability p (the noise of moving vehicles).

    For step ``t`` (1-based, counted from the initial configuration) the slowdown probability is
    ``p_start`` up to ``start_step``, rises linearly to ``p_end`` at ``start_step + duration`` and
    stays there: ``p(t) = p_start + (p_end - p_start) * clip((t - start_step) / duration, 0, 1)``.
    The slow-to-start probability p0 is not ramped.
    """

    p_start: float
    p_end: float
    duration: int
    start_step: int = 0

    def __post_init__(self):
        object.__setattr__(self, "p_start", check_probability("ramp", self.p_start))
        object.__setattr__(self, "p_end", check_probability("ramp", self.p_end))
        steps = LIVE["duration"]  # the live view's ramp field has the same range
        object.__setattr__(self, "duration", check_int("ramp", self.duration, int(steps.lo), int(steps.hi)))
        object.__setattr__(self, "start_step", check_int("ramp", self.start_step, 0, int(steps.hi)))

    def slowdown_probability(self, step: int) -> float:
        """The slowdown probability used in step ``step`` (1-based)."""
        frac = min(max((step - self.start_step) / self.duration, 0.0), 1.0)
        return self.p_start + (self.p_end - self.p_start) * frac


@dataclass(frozen=True)
class ModelParameters:  # the VDR-TCA's; RuleParameters below holds every other model's
    """Everything that defines one VDR-TCA trajectory.

    Build with :meth:`create`, which accepts a density or a vehicle count and the paper's (p0, p)
    pair or a per-speed noise vector. The instance is immutable and picklable.

    Attributes
    ----------
    cells : int
        K, the number of cells of the ring.
    vehicles : int
        N, the number of vehicles, 0 <= N <= K.
    vmax : int
        Maximum speed in cells per step.
    p_by_speed : tuple of float, length vmax + 1
        p_v, the randomisation probability chosen by R1 for a vehicle whose previous speed is v.
    init : {'random', 'homogeneous', 'jam'}
        Initial condition.
    v0 : {'vmax', 'zero'}
        Initial speed of every vehicle (R2 clamps it to the gap in the first step).
    seed : int
        Seed of the initial placement and of the noise stream, 0 <= seed < 2**64.
    ramp : NoiseRamp or None
        Optional schedule of p (the p_v for v >= 1) over time; ``None`` keeps ``p_by_speed``.
    rng : {'fast', 'reference'}
        The random stream of R3 (see :mod:`engine.kernels`): both are counter based, so runs are
        reproducible and independent of threads and chunks; they give statistically the same
        results but different trajectories for the same seed.
    """

    cells: int
    vehicles: int
    vmax: int = _F["vmax"].default
    p_by_speed: tuple = (_F["p0"].default,) + (_F["p"].default,) * _F["vmax"].default
    init: str = _F["init"].default
    v0: str = _F["v0"].default
    seed: int = _F["seed"].default
    ramp: NoiseRamp | None = field(default=None)
    rng: str = _F["rng"].default

    #: The model's id (engine.models) and its vehicles' length in cells.
    model: ClassVar[str] = "vdr-tca"
    length: ClassVar[int] = 1

    def __post_init__(self):
        cells = _F["cells"].check(self.cells)
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "vehicles", check_int("vehicles", self.vehicles, 0, cells))
        vmax = _F["vmax"].check(self.vmax)
        object.__setattr__(self, "vmax", vmax)
        try:
            pv = tuple(self.p_by_speed)
        except TypeError:
            raise ParameterError("p_by_speed", "must be a sequence of vmax + 1 numbers") from None
        if len(pv) != vmax + 1:
            raise ParameterError(
                "p_by_speed", f"needs vmax + 1 = {vmax + 1} values (p_0..p_vmax), got {len(pv)}"
            )
        object.__setattr__(self, "p_by_speed", tuple(check_probability("p_by_speed", p) for p in pv))
        for name in ("init", "v0", "seed"):
            object.__setattr__(self, name, _F[name].check(getattr(self, name)))
        if self.ramp is not None and not isinstance(self.ramp, NoiseRamp):
            raise ParameterError("ramp", "must be a NoiseRamp or None")
        object.__setattr__(self, "rng", _F["rng"].check(self.rng))

    @classmethod
    def create(
        cls,
        cells: int = _F["cells"].default,
        *,
        density: float | None = None,
        vehicles: int | None = None,
        vmax: int = _F["vmax"].default,
        p0: float = _F["p0"].default,
        p: float = _F["p"].default,
        p_by_speed=None,
        init: str = _F["init"].default,
        v0: str = _F["v0"].default,
        seed: int = _F["seed"].default,
        ramp: NoiseRamp | None = None,
        rng: str = _F["rng"].default,
    ) -> ModelParameters:
        """Build parameters the way a user states them.

        Exactly one of ``density`` (k, N = round(k K)) and ``vehicles`` (N) is given. ``p_by_speed``
        (p_0..p_vmax) overrides ``p0`` and ``p``; otherwise p_0 = p0 and p_v = p for v >= 1.
        """
        cells = _F["cells"].check(cells)
        if (density is None) == (vehicles is None):
            raise ParameterError("density", "give exactly one of density and vehicles")
        if density is not None:
            vehicles = vehicles_for_density(density, cells)
        vmax = _F["vmax"].check(vmax)
        if p_by_speed is None:
            pv = (_F["p0"].check(p0),) + (_F["p"].check(p),) * vmax
        else:
            pv = tuple(p_by_speed)
        return cls(cells, vehicles, vmax, pv, init, v0, seed, ramp, rng)

    @property
    def density(self) -> float:
        """Global density k = N / K."""
        return self.vehicles / self.cells

    @property
    def p0(self) -> float:
        """Slow-to-start probability p_0."""
        return self.p_by_speed[0]

    @property
    def p(self) -> float | None:
        """The common slowdown probability of moving vehicles, or None if the p_v differ."""
        rest = set(self.p_by_speed[1:])
        return self.p_by_speed[1] if len(rest) == 1 else None

    def field_values(self) -> dict:
        """The value of each of :data:`MODEL_FIELDS` that gives these parameters back: ``p_by_speed``
        is None when the moving vehicles' p_v are one p (else ``p`` is the fastest's, ignored)."""
        common = self.p is not None
        return {
            "cells": self.cells,
            "density": self.density,
            "vehicles": self.vehicles,
            "vmax": self.vmax,
            "p0": self.p0,
            "p": self.p if common else self.p_by_speed[-1],
            "p_by_speed": None if common else self.p_by_speed,
            "init": self.init,
            "v0": self.v0,
            "seed": self.seed,
            "rng": self.rng,
        }

    def with_changes(self, **changes) -> ModelParameters:
        """A copy with some fields replaced (validated again).

        Besides the fields, accepts ``p0`` and ``p`` (set p_0, or every p_v with v >= 1),
        ``density`` (sets N = round(k K)) and ``model`` (another model's parameters:
        engine.models.convert). Changing ``vmax`` without a new ``p_by_speed`` keeps p0
        and p when the current vector has a common p.
        """
        changes = dict(changes)
        if changes.get("model", self.model) != self.model:
            from . import models

            return models.convert(self, changes.pop("model")).with_changes(**changes)
        changes.pop("model", None)
        cells = _F["cells"].check(changes.get("cells", self.cells))
        if "density" in changes:
            changes["vehicles"] = vehicles_for_density(changes.pop("density"), cells)
        elif "cells" in changes and "vehicles" not in changes:
            changes["vehicles"] = vehicles_for_density(self.density, cells)
        vmax = _F["vmax"].check(changes.get("vmax", self.vmax))
        if "p_by_speed" not in changes:
            p0 = changes.pop("p0", self.p0)
            p = changes.pop("p", self.p)
            if p is None:
                if vmax != self.vmax:
                    raise ParameterError("p_by_speed", "give p_by_speed when changing vmax")
                pv = (p0,) + self.p_by_speed[1:]
            else:
                pv = (p0,) + (p,) * vmax
            changes["p_by_speed"] = pv
        else:
            changes.pop("p0", None)
            changes.pop("p", None)
        return replace(self, **changes)

    def label(self, vehicles: bool = True) -> str:
        """A short human-readable description, e.g. for a legend or a window title; without N
        (``vehicles=False``) for a curve of a density sweep, whose N is each point's."""
        noise = (
            f"p0={self.p0:g}, p={self.p:g}"
            if self.p is not None
            else "p_v=(" + ", ".join(f"{x:g}" for x in self.p_by_speed) + ")"
        )
        count = f"N={self.vehicles}, " if vehicles else ""
        return f"K={self.cells}, {count}vmax={self.vmax}, {noise}, {self.init}"


#: The parameters every model has (the lattice, the start, the noise stream), in this order.
COMMON_FIELDS = ("cells", "density", "vehicles", "vmax", "init", "v0", "seed", "rng")


@dataclass(frozen=True)
class RuleParameters:
    """Everything that defines one trajectory of a model of the zoo (every model but the
    VDR-TCA, whose parameters are :class:`ModelParameters`).

    Build with :meth:`create` (or ``engine.models.get(id).create``). Immutable and picklable; the
    model's own parameters (``p``, ``p_t``, ``headway`` ...) read as attributes.

    Attributes
    ----------
    model : str
        The model's id (engine.models).
    cells, vehicles, vmax, init, v0, seed, rng
        As :class:`ModelParameters`; N vehicles of the model's length must fit in K cells, and a
        model with a fixed vmax (rule 184, the original Takayasu-Takayasu, TASEP) has that one.
    values : tuple of (name, value)
        The model's own parameters, in its schema's order.
    """

    model: str
    cells: int
    vehicles: int
    vmax: int
    init: str = _F["init"].default
    v0: str = _F["v0"].default
    seed: int = _F["seed"].default
    rng: str = _F["rng"].default
    values: tuple = ()
    #: Only the VDR-TCA's p can follow a schedule.
    ramp: ClassVar[None] = None

    def __post_init__(self):
        spec = self.spec
        fields = spec.fields
        cells = fields["cells"].check(self.cells)
        object.__setattr__(self, "cells", cells)
        most = cells // spec.length
        if spec.length > 1 and isinstance(self.vehicles, int) and not isinstance(self.vehicles, bool):
            if self.vehicles > most:  # say why the range is what it is
                raise ParameterError(
                    "vehicles",
                    f"at most K / {spec.length} = {most} vehicles of {spec.length} cells fit on "
                    f"{cells} cells, got {self.vehicles}",
                )
        object.__setattr__(self, "vehicles", check_int("vehicles", self.vehicles, 0, most))
        if "vmax" in spec.fixed:
            if self.vmax != spec.fixed["vmax"]:
                raise ParameterError(
                    "vmax", f"is {spec.fixed['vmax']} in {spec.name}, got {shown(self.vmax)}"
                )
        else:
            object.__setattr__(self, "vmax", fields["vmax"].check(self.vmax))
        for name in ("init", "v0", "seed", "rng"):
            object.__setattr__(self, name, fields[name].check(getattr(self, name)))
        given = dict(self.values)
        unknown = set(given) - set(spec.own)
        if unknown:
            name = sorted(unknown)[0]
            raise ParameterError(name, f"is not a parameter of {spec.name}")
        values = tuple((name, fields[name].check(given.get(name, fields[name].default))) for name in spec.own)
        object.__setattr__(self, "values", values)
        spec.check(self)

    @property
    def spec(self):
        """The model (engine.models.Model)."""
        from . import models

        return models.get(self.model)

    def __getattr__(self, name):
        if name.startswith("__") or name == "values":
            raise AttributeError(name)
        for key, value in self.values:
            if key == name:
                return value
        raise AttributeError(f"{self.model} has no parameter {name!r}")

    @classmethod
    def create(
        cls,
        model: str,
        cells: int | None = None,
        *,
        density: float | None = None,
        vehicles: int | None = None,
        vmax: int | None = None,
        init: str | None = None,
        v0: str | None = None,
        seed: int | None = None,
        rng: str | None = None,
        ramp=None,
        **own,
    ) -> RuleParameters:
        """Build parameters the way a user states them: exactly one of ``density`` and
        ``vehicles``; what is not given takes the model's default; ``own`` are the model's own
        parameters by name."""
        from . import models

        spec = models.get(model)
        fields = spec.fields
        if ramp is not None:
            raise ParameterError("ramp", f"only the VDR-TCA's p follows a schedule, not {spec.name}'s")
        cells = fields["cells"].check(fields["cells"].default if cells is None else cells)
        if (density is None) == (vehicles is None):
            raise ParameterError("density", "give exactly one of density and vehicles")
        if density is not None:
            vehicles = vehicles_for_density(density, cells)
            most = cells // spec.length
            if vehicles > most:  # the density asked for, refused as the density
                raise ParameterError(
                    "density",
                    f"at most 1/{spec.length} = {most / cells:g} for vehicles of {spec.length} cells "
                    f"({most} on {cells} cells), got {density:g}",
                )
        common = {"init": init, "v0": v0, "seed": seed, "rng": rng}
        common = {k: spec.fixed.get(k, fields[k].default) if value is None else value for k, value in common.items()}
        if vmax is None:
            vmax = spec.fixed.get("vmax", fields["vmax"].default if "vmax" in fields else 1)
        return cls(model, cells, vehicles, vmax, values=tuple(own.items()), **common)

    @property
    def length(self) -> int:
        """Cells per vehicle."""
        return self.spec.length

    @property
    def density(self) -> float:
        """Global density k = N / K (vehicles per cell)."""
        return self.vehicles / self.cells

    def field_values(self) -> dict:
        """The value of each of the model's fields (its schema, engine.models) that gives these
        parameters back."""
        out = {name: getattr(self, name) for name in COMMON_FIELDS if name in self.spec.fields}
        out["density"] = self.density
        return {**out, **dict(self.values)}

    def with_changes(self, **changes) -> RuleParameters:
        """A copy with some fields replaced (validated again): the common ones, the model's own
        (by name) and ``density`` (sets N = round(k K)). ``model`` converts to another model
        (engine.models.convert)."""
        changes = dict(changes)
        if "model" in changes and changes["model"] != self.model:
            from . import models

            return models.convert(self, changes.pop("model")).with_changes(**changes)
        changes.pop("model", None)
        cells = self.spec.fields["cells"].check(changes.get("cells", self.cells))
        if "density" in changes:
            changes["vehicles"] = vehicles_for_density(changes.pop("density"), cells)
        elif "cells" in changes and "vehicles" not in changes:
            changes["vehicles"] = vehicles_for_density(self.density, cells)
        if changes.get("ramp") is not None:
            raise ParameterError("ramp", f"only the VDR-TCA's p follows a schedule, not {self.spec.name}'s")
        changes.pop("ramp", None)
        values = dict(self.values)
        for name in list(changes):
            if name in values or (name not in COMMON_FIELDS and name != "values"):
                values[name] = changes.pop(name)
        return replace(self, values=tuple(values.items()), **changes)

    def label(self, vehicles: bool = True) -> str:
        """A short human-readable description, e.g. for a legend or a window title; without N
        (``vehicles=False``) for a curve of a density sweep, whose N is each point's."""
        own = ", ".join(
            f"{name}={value:g}" if isinstance(value, float) else f"{name}={value}"
            for name, value in self.values
        )
        return (
            f"{self.spec.name}: K={self.cells}" + (f", N={self.vehicles}" if vehicles else "") + f", vmax={self.vmax}"
            + (f", {own}" if own else "")
            + f", {self.init}"
        )


def vehicles_for_density(density: float, cells: int) -> int:
    """N = round(k K) (round half to even, as Python's ``round``), validated: the one place a
    vehicle count comes from a density (docks, command line, sweeps)."""
    return int(round(_F["density"].check(density) * cells))


def m2_segments(cells: int) -> int:
    """L, the number of M2 segments for a ring of ``cells`` cells when none is given (the live
    readout, a sweep or run without ``--segments``): the paper's 10 when it divides K, else the
    largest divisor of K below 10. The one place this default is decided."""
    return max(d for d in range(1, 11) if cells % d == 0)


@dataclass(frozen=True)
class Measurement:
    """How a run is measured: discard ``transient`` steps, then measure ``steps`` steps.

    Attributes
    ----------
    transient : int
        T0, steps discarded before measuring.
    steps : int
        T_sim, measured steps (every observable is taken after R4 of each of them).
    segments : int or None
        L, the number of equal segments for M2; must divide K. None (not given): the ring's,
        :func:`m2_segments` (:meth:`for_ring`; a sweep, a phase diagram and a run decide it so).
    time_gap : {'pre', 'post'}
        Pairing of the time gap: ``pre`` = gap before the move / new speed (default), ``post`` =
        gap after the move / new speed.
    distributions : bool
        Accumulate the joint (speed, gap) counts behind the speed spread, every space-gap and
        time-gap statistic and the distributions (default). ``False`` measures only flow, mean
        speed, stopped fraction, M1 and M2 -- about twice as fast on small rings, where the
        counting costs as much as the rules -- and leaves the others NaN.
    """

    transient: int = _M["transient"].default
    steps: int = _M["steps"].default
    segments: int = _M["segments"].default
    time_gap: str = _M["time_gap"].default
    distributions: bool = _M["distributions"].default

    def __post_init__(self):
        for name in ("transient", "steps", "segments", "time_gap", "distributions"):
            if name == "segments" and self.segments is None:
                continue
            object.__setattr__(self, name, _M[name].check(getattr(self, name)))

    def for_ring(self, cells: int) -> Measurement:
        """This measurement with its M2 segments decided for a ring of ``cells`` cells: the L
        given, else :func:`m2_segments` (which fits every ring)."""
        return self if self.segments is not None else replace(self, segments=m2_segments(cells))

    def check(self, params: ModelParameters) -> None:
        """Raise :class:`ParameterError` if this measurement does not fit ``params`` (an L that
        was given and does not divide K; an L not given fits every ring)."""
        if self.segments is not None and params.cells % self.segments:
            raise ParameterError(
                "segments",
                f"the number of cells ({params.cells}) must be divisible by the number of "
                f"M2 segments ({self.segments})",
            )
