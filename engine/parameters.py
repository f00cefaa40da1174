"""Validated, frozen parameters of a VDR-TCA run.

Owns the model parameters (lattice, noise, initial condition, seed, p schedule) and the measurement
parameters (transient, window, M2 segments, time-gap pairing), with the validation every entry point
(Python API, CLI, GUI) shares. Errors are :class:`ParameterError` (a ``ValueError``) that name the
parameter, so the CLI can name the option and the GUI the field.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace

INITIAL_CONDITIONS = ("random", "homogeneous", "jam")
INITIAL_SPEEDS = ("vmax", "zero")
TIME_GAP_PAIRINGS = ("pre", "post")
#: Random streams R3 can draw from (engine.kernels): ``fast`` (a 32-bit counter-based hash, the
#: default) and ``reference`` (SplitMix64, 53-bit uniforms, the one the first releases used).
NOISE_STREAMS = ("fast", "reference")

MAX_CELLS = 10_000_000
MAX_VMAX = 30
MAX_SEED = 2**64 - 1


class ParameterError(ValueError):
    """An invalid parameter value.

    Attributes
    ----------
    name : str
        The parameter's name as in :class:`ModelParameters` / :class:`Measurement`
        (``cells``, ``vehicles``, ``density``, ``vmax``, ``p0``, ``p``, ``p_by_speed``, ``init``,
        ``v0``, ``seed``, ``ramp``, ``rng``, ``transient``, ``steps``, ``segments``, ``time_gap``, ``distributions``).
    """

    def __init__(self, name: str, message: str):
        super().__init__(f"{name}: {message}")
        self.name = name
        self.reason = message


def parse_number(text: str):
    """A typed-in value as an int or float if it is one, else the text itself, so that the
    validation that follows names the parameter and its allowed range (CLI options, GUI fields)."""
    text = text.strip()
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def shown(value) -> str:
    """``repr(value)`` for a message, kept to one short line (huge numbers, long or multi-line text)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        text = (
            str(int(value))
            if abs(int(value)) < 10**30
            else f"an integer of {len(str(abs(int(value))))} digits"
        )
        return text
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        ivalue = int(value)
    elif isinstance(value, float) and value.is_integer():
        ivalue = int(value)
    else:
        raise ParameterError(name, f"must be an integer in [{lo}, {hi}], got {shown(value)}")
    if not lo <= ivalue <= hi:
        raise ParameterError(name, f"must be an integer in [{lo}, {hi}], got {shown(ivalue)}")
    return ivalue


def _probability(name: str, value) -> float:
    try:
        fvalue = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, f"must be a number in [0, 1], got {shown(value)}") from None
    except OverflowError:  # an integer too large for a float
        raise ParameterError(name, f"must be a number in [0, 1], got {shown(value)}") from None
    if isinstance(value, bool) or not math.isfinite(fvalue) or not 0.0 <= fvalue <= 1.0:
        raise ParameterError(name, f"must be a number in [0, 1], got {shown(value)}")
    return fvalue


def _choice(name: str, value, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(name, f"must be one of {', '.join(choices)}, got {shown(value)}")
    return value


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
        object.__setattr__(self, "p_start", _probability("ramp", self.p_start))
        object.__setattr__(self, "p_end", _probability("ramp", self.p_end))
        object.__setattr__(self, "duration", _int("ramp", self.duration, 1, 10**12))
        object.__setattr__(self, "start_step", _int("ramp", self.start_step, 0, 10**12))

    def slowdown_probability(self, step: int) -> float:
        """The slowdown probability used in step ``step`` (1-based)."""
        frac = min(max((step - self.start_step) / self.duration, 0.0), 1.0)
        return self.p_start + (self.p_end - self.p_start) * frac


@dataclass(frozen=True)
class ModelParameters:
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
    vmax: int = 5
    p_by_speed: tuple = (0.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    init: str = "random"
    v0: str = "vmax"
    seed: int = 0
    ramp: NoiseRamp | None = field(default=None)
    rng: str = "fast"

    def __post_init__(self):
        cells = _int("cells", self.cells, 1, MAX_CELLS)
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "vehicles", _int("vehicles", self.vehicles, 0, cells))
        vmax = _int("vmax", self.vmax, 1, MAX_VMAX)
        object.__setattr__(self, "vmax", vmax)
        try:
            pv = tuple(self.p_by_speed)
        except TypeError:
            raise ParameterError("p_by_speed", "must be a sequence of vmax + 1 numbers") from None
        if len(pv) != vmax + 1:
            raise ParameterError(
                "p_by_speed", f"needs vmax + 1 = {vmax + 1} values (p_0..p_vmax), got {len(pv)}"
            )
        object.__setattr__(self, "p_by_speed", tuple(_probability("p_by_speed", p) for p in pv))
        object.__setattr__(self, "init", _choice("init", self.init, INITIAL_CONDITIONS))
        object.__setattr__(self, "v0", _choice("v0", self.v0, INITIAL_SPEEDS))
        object.__setattr__(self, "seed", _int("seed", self.seed, 0, MAX_SEED))
        if self.ramp is not None and not isinstance(self.ramp, NoiseRamp):
            raise ParameterError("ramp", "must be a NoiseRamp or None")
        object.__setattr__(self, "rng", _choice("rng", self.rng, NOISE_STREAMS))

    @classmethod
    def create(
        cls,
        cells: int = 300,
        *,
        density: float | None = None,
        vehicles: int | None = None,
        vmax: int = 5,
        p0: float = 0.0,
        p: float = 1.0,
        p_by_speed=None,
        init: str = "random",
        v0: str = "vmax",
        seed: int = 0,
        ramp: NoiseRamp | None = None,
        rng: str = "fast",
    ) -> ModelParameters:
        """Build parameters the way a user states them.

        Exactly one of ``density`` (k, N = round(k K)) and ``vehicles`` (N) is given. ``p_by_speed``
        (p_0..p_vmax) overrides ``p0`` and ``p``; otherwise p_0 = p0 and p_v = p for v >= 1.
        """
        cells = _int("cells", cells, 1, MAX_CELLS)
        if (density is None) == (vehicles is None):
            raise ParameterError("density", "give exactly one of density and vehicles")
        if density is not None:
            try:
                k = float(density)
            except (TypeError, ValueError, OverflowError):
                raise ParameterError("density", f"must be a number in [0, 1], got {shown(density)}") from None
            if isinstance(density, bool) or not math.isfinite(k) or not 0.0 <= k <= 1.0:
                raise ParameterError("density", f"must be a number in [0, 1], got {shown(density)}")
            vehicles = vehicles_for_density(k, cells)
        vmax = _int("vmax", vmax, 1, MAX_VMAX)
        if p_by_speed is None:
            pv = (_probability("p0", p0),) + (_probability("p", p),) * vmax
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

    def with_changes(self, **changes) -> ModelParameters:
        """A copy with some fields replaced (validated again).

        Besides the fields, accepts ``p0`` and ``p`` (set p_0, or every p_v with v >= 1) and
        ``density`` (sets N = round(k K)). Changing ``vmax`` without a new ``p_by_speed`` keeps p0
        and p when the current vector has a common p.
        """
        changes = dict(changes)
        cells = _int("cells", changes.get("cells", self.cells), 1, MAX_CELLS)
        if "density" in changes:
            changes["vehicles"] = vehicles_for_density(changes.pop("density"), cells)
        elif "cells" in changes and "vehicles" not in changes:
            changes["vehicles"] = vehicles_for_density(self.density, cells)
        vmax = _int("vmax", changes.get("vmax", self.vmax), 1, MAX_VMAX)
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

    def label(self) -> str:
        """A short human-readable description, e.g. for a legend or a window title."""
        noise = (
            f"p0={self.p0:g}, p={self.p:g}"
            if self.p is not None
            else "p_v=(" + ", ".join(f"{x:g}" for x in self.p_by_speed) + ")"
        )
        return f"K={self.cells}, N={self.vehicles}, vmax={self.vmax}, {noise}, {self.init}"


def vehicles_for_density(density: float, cells: int) -> int:
    """N = round(k K) (round half to even, as Python's ``round``), validated."""
    try:
        k = float(density)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError("density", f"must be a number in [0, 1], got {shown(density)}") from None
    if isinstance(density, bool) or not math.isfinite(k) or not 0.0 <= k <= 1.0:
        raise ParameterError("density", f"must be a number in [0, 1], got {shown(density)}")
    return int(round(k * cells))


@dataclass(frozen=True)
class Measurement:
    """How a run is measured: discard ``transient`` steps, then measure ``steps`` steps.

    Attributes
    ----------
    transient : int
        T0, steps discarded before measuring.
    steps : int
        T_sim, measured steps (every observable is taken after R4 of each of them).
    segments : int
        L, the number of equal segments for M2; must divide K.
    time_gap : {'pre', 'post'}
        Pairing of the time gap: ``pre`` = gap before the move / new speed (default), ``post`` =
        gap after the move / new speed.
    distributions : bool
        Accumulate the joint (speed, gap) counts behind the speed spread, every space-gap and
        time-gap statistic and the distributions (default). ``False`` measures only flow, mean
        speed, stopped fraction, M1 and M2 -- about twice as fast on small rings, where the
        counting costs as much as the rules -- and leaves the others NaN.
    """

    transient: int = 1000
    steps: int = 10_000
    segments: int = 10
    time_gap: str = "pre"
    distributions: bool = True

    def __post_init__(self):
        # transient + steps stay below 2**32, the noise stream's step counter (engine.kernels).
        object.__setattr__(self, "transient", _int("transient", self.transient, 0, 2**31))
        object.__setattr__(self, "steps", _int("steps", self.steps, 1, 2**31))
        object.__setattr__(self, "segments", _int("segments", self.segments, 1, MAX_CELLS))
        object.__setattr__(self, "time_gap", _choice("time_gap", self.time_gap, TIME_GAP_PAIRINGS))
        if not isinstance(self.distributions, bool):
            raise ParameterError("distributions", f"must be True or False, got {shown(self.distributions)}")

    def check(self, params: ModelParameters) -> None:
        """Raise :class:`ParameterError` if this measurement does not fit ``params``."""
        if params.cells % self.segments:
            raise ParameterError(
                "segments",
                f"the number of cells ({params.cells}) must be divisible by the number of "
                f"M2 segments ({self.segments})",
            )
