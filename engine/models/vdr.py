"""The VDR-TCA: its parameters (lattice, noise, initial condition, seed, p schedule) with the
validation every entry point (Python API, CLI, GUI) shares, and its entry in the registry.

Errors are :class:`ParameterError` (a ``ValueError``) that name the parameter, so the CLI can
name the option and the GUI the field. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

from engine import units
from engine.models.model import COMMON, Model, vehicles_for_density
from engine.schema import LIVE, Field, ParameterError, Schema, check_int, check_probability

#: The VDR-TCA's parameters (the model's schema, see engine.schema and engine.models).
MODEL_FIELDS = Schema(
    [
        COMMON["cells"],
        COMMON["density"],
        COMMON["vehicles"],
        COMMON["vmax"],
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
        COMMON["init"],
        COMMON["v0"],
        COMMON["seed"],
        COMMON["rng"],
    ]
)
_F = MODEL_FIELDS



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
class ModelParameters:  # the VDR-TCA's; engine.models.zoo.RuleParameters holds every other model's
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
        The random stream of R3 (see :mod:`engine.kernels.vdr`): both are counter based, so runs are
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
        ``density`` (sets N = round(k K)); ``model`` only as this one's (another model's
        parameters: engine.models.convert). Changing ``vmax`` without a new ``p_by_speed`` keeps p0
        and p when the current vector has a common p.
        """
        changes = dict(changes)
        if changes.pop("model", self.model) != self.model:
            raise ParameterError("model", "another model's parameters come from engine.models.convert")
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


VDR_TCA = Model(
    id="vdr-tca",
    name="VDR-TCA",
    title="velocity dependent randomization traffic cellular automaton",
    citation=(
        "S. Maerivoet and B. De Moor, Advancing density waves and phase transitions in a velocity "
        "dependent randomization traffic cellular automaton, Phys. Rev. E 70, 016101 (2004), "
        "arXiv:cond-mat/0304126"
    ),
    update=(
        "synchronous (parallel) update of every vehicle: R1 picks the noise p' from the previous "
        "speed (p0 when stopped, p otherwise), R2 accelerates by one and brakes to the gap, R3 "
        "slows by one with probability p', R4 moves"
    ),
    cell_length_m=units.CELL_LENGTH_M,
    time_step_s=units.TIME_STEP_S,
    fields=MODEL_FIELDS,
    parameters=ModelParameters,
    checks=(
        "p0 = 0, p = 1 (deterministic once placed), exactly: q(1/3) = q(2/3) = 1/3 and q(0.4) = 0.2; "
        "region I at speed 1 with zero spread, II q = 1 - 2k, III q = k/2, IV q = 1 - k; M1 = 0 up to "
        "k = 0.4; M2 = 0 at the three transitions, its minima find them (tests/engine_tests/test_paper.py)",
        "vmax = 1 moves the first transition to k = 2/3; a homogeneous start keeps every vehicle at "
        "vmax - 1 (tests/engine_tests/test_paper.py)",
        "p0 = 0.5, p = 0.01 (the paper's normal case): the metastable free branch and the capacity "
        "drop from a homogeneous start and a superjam, a backward wave speed of -14.0 km/h (the paper: "
        "about -13.5) and a median time gap of 1.2 s at the critical density (tests/engine_tests/test_paper.py)",
        "its tuned kernel against its pure-Python twin bit for bit on both random streams "
        "(tests/engine_tests/kernels/test_reference.py), and the ensemble kernel's lanes against the scalar "
        "kernel (tests/engine_tests/ensemble/)",
    ),
    bottlenecks=True,  # through engine.kernels.zoo's copy of its rule ("vdr" in engine.kernels.layout.RULES)
)


