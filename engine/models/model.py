"""What every model is: the :class:`Model` record of the registry, the parameters every model
shares (their fields, :data:`COMMON`, in this order: :data:`COMMON_FIELDS`) and the one place a
vehicle count comes from a density.

A model's own parameters, its entry and its parameter class are in ``vdr`` (the VDR-TCA) and
``zoo`` (every other model); ``registry`` puts them together. Numpy-free (the command line's
parser reads it); must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from engine.schema import MAX_CELLS, Field, ParameterError, Schema

#: Initial conditions: random places, evenly spread (cell floor(i K / N)), one compact jam from
#: cell 0, or TCA+'s "homogeneous" (a vehicle every vmax + length cells from cell 0, the surplus
#: at random free places: below k = 1 / (vmax + 1) a platoon, not an even spread).
INITIAL_CONDITIONS = ("random", "homogeneous", "jam", "tcaplus")
INITIAL_CONDITION_LABELS = ("random", "homogeneous", "compact jam", "TCA+ homogeneous")
INITIAL_SPEEDS = ("vmax", "zero")
#: Random streams R3 can draw from (engine.kernels.vdr): ``fast`` (a 32-bit counter-based hash, the
#: default) and ``reference`` (SplitMix64, 53-bit uniforms, the one the first releases used).
NOISE_STREAMS = ("fast", "reference")

MAX_VMAX = 30
MAX_SEED = 2**64 - 1

#: The fields every model has (a model's schema takes them with its own defaults and tips).
COMMON = Schema(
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

#: The parameters every model has (the lattice, the start, the noise stream), in this order.
COMMON_FIELDS = ("cells", "density", "vehicles", "vmax", "init", "v0", "seed", "rng")


@dataclass(frozen=True, eq=False)
class Model:
    """One traffic cellular automaton.

    Attributes
    ----------
    id : str
        Its id in files and on the command line (``vdr-tca``).
    name, title : str
        Its short name (``VDR-TCA``) and what the name stands for.
    citation : str
        Where it was defined.
    update : str
        Its update scheme, in a sentence.
    cell_length_m, time_step_s : float
        ΔX and ΔT: metres per cell, seconds per step.
    fields : Schema
        Its parameters (the ``model`` group of :mod:`engine.schema`).
    parameters : type
        The frozen class that validates and holds them (:meth:`create` builds it the way a
        person states them).
    rule : str or None
        The name of its rule (engine.kernels.layout.RULES: the kernel's code and the slots of its
        parameter vector; the twin in engine.kernels.zoo_naive has the same name); None for the
        VDR-TCA, whose kernel is engine.kernels.vdr.
    length : int
        Cells per vehicle.
    fixed : dict
        Parameters it fixes, which no dock offers and no option sets: ``vmax`` of rule 184, and
        ``v0`` of a rule that reads no speed of the step before (rule 184, TASEP: their vehicles
        have no speed to start from).
    cases : tuple of str
        The names of its rule's cases (engine.kernels.zoo: the per-vehicle record's case column).
    vector : callable
        Its parameters -> the values of its rule's parameter vector, by the slot names of
        engine.kernels.layout.RULES (engine.simulation puts them in the kernel's order).
    provenance : str
        What its definition here was checked against (docs/models.md).
    checks : tuple of str
        What the tests check of it beyond what they check of every model (its kernel against
        its twin bit for bit, the invariants, its exact chain on tiny rings: docs/models.md, "How
        the models are checked"): its exact results and properties, each naming its test. Its
        page in the documentation lists them.
    sequential : bool
        Its vehicles move one after another within a step (Emmerich-Rank, TASEP's sequential
        schemes), not all from state t.
    bottlenecks : bool
        It takes a traffic light and a slow zone (engine.models.road): its rule uses the gap only as a
        bound on the new speed, so a bottleneck acting on the gap is exact.
    plugin : engine.models.plugins.PluginModel or None
        What a plugin declared (its rule, its twin, its laws), for a model a plugin adds
        (engine.models.plugins); None for a built-in one.
    package : str
        The installed package that adds it (a plugin's model), else "".
    """

    id: str
    name: str
    title: str
    citation: str
    update: str
    cell_length_m: float
    time_step_s: float
    fields: Schema
    parameters: type
    rule: str | None = None
    length: int = 1
    fixed: dict = field(default_factory=dict)
    cases: tuple = ()
    vector: Callable | None = None
    provenance: str = ""
    checks: tuple[str, ...] = ()
    sequential: bool = False
    bottlenecks: bool = False
    plugin: object = None
    package: str = ""

    @property
    def own(self) -> tuple[str, ...]:
        """Its own parameters: the fields beyond the common ones (:data:`COMMON_FIELDS`)."""
        return tuple(f.name for f in self.fields if f.name not in COMMON_FIELDS)

    def create(self, cells=None, **kw):
        """Its parameters the way a person states them (exactly one of ``density`` and
        ``vehicles``; the rest defaults to this model's)."""
        if self.rule is None:  # the VDR-TCA (engine.models.vdr.ModelParameters)
            return self.parameters.create(self.fields["cells"].default if cells is None else cells, **kw)
        return self.parameters.create(self.id, cells, **kw)  # engine.models.zoo.RuleParameters

    def check(self, params) -> None:
        """Checks across its parameters beyond each field's own range (none so far)."""

    def takes(self, name: str) -> bool:
        """Whether ``name`` is one of its parameters a person may set (not one it fixes)."""
        return name in self.fields and name not in self.fixed

    def not_a_parameter(self, name: str) -> ParameterError:
        """The refusal of ``name`` for this model (ParameterError ``name``), naming its own options."""
        own = ", ".join(
            f.option for f in self.fields if f.option and f.name not in ("density", "vehicles") and f.name not in self.fixed
        )
        fixed = f" ({name} is {self.fixed[name]} in {self.name})" if name in self.fixed else ""
        return ParameterError(name, f"not a parameter of {self.id}{fixed}; it takes {own}")



def vehicles_for_density(density: float, cells: int) -> int:
    """N = round(k K) (round half to even, as Python's ``round``), validated: the one place a
    vehicle count comes from a density (docks, command line, sweeps)."""
    return int(round(COMMON["density"].check(density) * cells))


