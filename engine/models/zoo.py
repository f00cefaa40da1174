"""The model zoo: every model but the VDR-TCA (docs/models.md), one entry each, and the class
that validates and holds their parameters (:class:`RuleParameters`).

Each entry names the rule of engine.kernels.zoo that steps it and its pure-Python twin in
engine.kernels.zoo_naive. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import ClassVar

from engine import units
from engine.kernels.layout import RULES, UPDATES
from engine.models import plugins
from engine.models.model import COMMON, COMMON_FIELDS, MAX_VMAX, Model, vehicles_for_density
from engine.schema import Field, ParameterError, Schema, check_int, shown

_F = COMMON  # the fields every model has, as this module's entries take them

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
    values : tuple of pairs
        The model's own parameters as (name, value) pairs, in its schema's order.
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
    def spec(self) -> Model:
        """The model (its entry in :data:`ZOO`)."""
        return model_of_the_zoo(self.model)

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
        spec = model_of_the_zoo(model)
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
        (by name) and ``density`` (sets N = round(k K)); ``model`` only as this one's (another
        model's parameters: engine.models.convert)."""
        changes = dict(changes)
        if changes.pop("model", self.model) != self.model:
            raise ParameterError("model", "another model's parameters come from engine.models.convert")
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



# -- the model zoo (engine.kernels.zoo) ---------------------------------------------------------------


def _p(
    default: float, tip: str = "slowdown probability of a moving vehicle", label: str = "p (slowdown)"
) -> Field:
    return Field("p", label, "probability", default, live=True, option="--p", tip=tip)


def _p0(default: float, tip: str = "slowdown probability of a stopped vehicle") -> Field:
    return Field("p0", "p0 (slow-to-start)", "probability", default, live=True, option="--p0", tip=tip)


def _prob(name: str, label: str, default: float, tip: str) -> Field:
    return Field(
        name, label, "probability", default, live=True, option="--" + name.replace("_", "-"), tip=tip
    )


def _variant() -> Field:
    return Field(
        "variant",
        "Variant",
        "choice",
        "published",
        choices=("published", "tcaplus"),
        choice_labels=("published", "TCA+'s"),
        option="--variant",
        tip="the rule as published, or as TCA+ implements it (docs/models.md)",
    )


def _schema(
    own=(),
    *,
    vmax: int | None = 5,
    vmax_hi: int = MAX_VMAX,
    cells: int = 300,
    cell_m: float = 7.5,
    length: int = 1,
) -> Schema:
    """The common fields (engine.models.COMMON_FIELDS; vmax None: fixed by the model) with
    this model's defaults, its own fields after vmax."""
    size = f"{cell_m:g} m" if length == 1 else f"{cell_m:g} m; a vehicle is {length} cells"
    out = [
        replace(_F["cells"], default=cells, tip=f"ring length in cells ({size})"),
        replace(
            _F["density"],
            tip="global density k = N / K, vehicles per cell"
            + (f" (at most 1/{length})" if length > 1 else ""),
        ),
        replace(
            _F["vehicles"],
            tip="vehicles on the ring" + (f", at most K / {length}" if length > 1 else ", at most K"),
        ),
    ]
    if vmax is not None:
        out.append(replace(_F["vmax"], default=vmax, hi=vmax_hi))
    out += list(own)
    out += [
        replace(
            _F["init"],
            tip="random places, homogeneous (evenly spaced), one compact jam, or TCA+'s homogeneous "
            "(a vehicle every vmax + length cells from cell 0, the surplus at random)",
        ),
        replace(_F["v0"], tip="every vehicle's speed at t = 0 (the rules cut it to the gap)"),
        _F["seed"],
        replace(_F["rng"], tip="the random stream of the rules' draws: fast, or reference"),
    ]
    return Schema(out)


_STCA_CASES = ("brakes to the gap", "accelerates", "keeps its speed")
_TCAPLUS = "M. Maerivoet's TCA+ (Java), class "


def _zoo(
    id,
    name,
    title,
    citation,
    update,
    rule,
    fields,
    vector,
    cases,
    provenance,
    *,
    length=1,
    cell_m=units.CELL_LENGTH_M,
    fixed=None,
    sequential=False,
    checks=(),
) -> Model:
    return Model(
        id=id,
        name=name,
        title=title,
        citation=citation,
        update=update,
        cell_length_m=cell_m,
        time_step_s=units.TIME_STEP_S,
        fields=fields,
        parameters=RuleParameters,
        rule=rule,
        length=length,
        fixed=fixed or {},
        cases=cases,
        vector=vector,
        provenance=provenance,
        checks=checks,
        sequential=sequential,
        bottlenecks=rule in _GAP_BOUND_RULES,
    )


#: The rules (engine.kernels.layout.RULES) whose only use of the gap is as a bound on the new
#: speed: a bottleneck acting on the gap is exact for them.
_GAP_BOUND_RULES = ("stca", "cruise", "tasep")

_NASCH = (
    "K. Nagel and M. Schreckenberg, A cellular automaton model for freeway traffic, J. Phys. I France 2, "
    "2221 (1992)"
)
_PARALLEL = "synchronous (parallel): every vehicle reads state t, "
ZOO = (
    _zoo(
        "ca184",
        "CA-184",
        "elementary cellular automaton rule 184 (deterministic, vmax = 1)",
        "S. Wolfram, Theory and Applications of Cellular Automata (World Scientific, 1986); exact flow "
        "q = min(k, 1 - k): H. Fuks, Phys. Rev. E 60, 197 (1999)",
        _PARALLEL + "v = min(1, g), then moves",
        "stca",
        _schema(vmax=None),
        lambda p: {"p": 0.0},
        _STCA_CASES,
        "the rule itself; TCA+'s 'CA-184' is the deterministic NaSch with vmax = 5 (nasch-det)",
        fixed={"vmax": 1, "v0": "vmax"},
        checks=(
            "q = min(k, 1 - k) after the transient from random, homogeneous and jammed starts, to 1e-12 "
            "(Fuks 1999; tests/engine_tests/models/test_zoo.py)",
        ),
    ),
    _zoo(
        "nasch-det",
        "deterministic NaSch",
        "Nagel-Schreckenberg without noise (p = 0)",
        _NASCH,
        _PARALLEL + "v = min(v + 1, g, vmax), then moves",
        "stca",
        _schema(),
        lambda p: {"p": 0.0},
        _STCA_CASES,
        _TCAPLUS + "CA184 (a StochasticTCA with p = 0)",
        checks=(
            "q = min(vmax k, 1 - k) in the long-time limit, to 1e-12 for vmax = 2 and 5 "
            "(tests/engine_tests/models/test_zoo.py)",
        ),
    ),
    _zoo(
        "stca",
        "STCA",
        "stochastic traffic cellular automaton (Nagel-Schreckenberg)",
        _NASCH,
        _PARALLEL + "R1 v = min(v + 1, g, vmax), R2 with probability p one slower, R3 moves",
        "stca",
        _schema([_p(0.1)]),
        lambda p: {"p": p.p},
        _STCA_CASES,
        _TCAPLUS + "StochasticTCA",
        checks=(
            "bit for bit the VDR-TCA with p0 = p, on both random streams "
            "(tests/engine_tests/models/test_zoo.py)",
            "for vmax = 1 (the parallel TASEP) q = (1 - sqrt(1 - 4 (1 - p) k (1 - k))) / 2 "
            "(Schreckenberg, Schadschneider, Nagel and Ito 1995), within four standard errors of six "
            "replicas on K = 2000 (tests/engine_tests/models/test_zoo.py)",
        ),
    ),
    _zoo(
        "stca-cc",
        "STCA-CC",
        "STCA with cruise control",
        "K. Nagel and M. Paczuski, Emergent traffic jams, Phys. Rev. E 51, 2909 (1995)",
        _PARALLEL + "a vehicle at vmax with g >= vmax keeps vmax without noise; every other one follows the "
        "STCA",
        "cruise",
        _schema([_p(0.1)]),
        lambda p: {"p_stopped": p.p, "p_moving": p.p},
        _STCA_CASES + ("cruise control: keeps vmax, no noise",),
        _TCAPLUS + "StochasticCCTCA",
    ),
    _zoo(
        "vdr-cc",
        "VDR-CC",
        "VDR-TCA with cruise control (reconstructed)",
        "reconstructed from how TCA+ calls its VDRCCTCA class (not in the published sources): the cruise "
        "control of Nagel and Paczuski, Phys. Rev. E 51, 2909 (1995), on the VDR-TCA",
        _PARALLEL + "a vehicle at vmax with g >= vmax keeps vmax without noise; every other one follows the "
        "VDR-TCA (p0 when stopped, p when moving)",
        "cruise",
        _schema([_p0(0.5), _p(0.1)]),
        lambda p: {"p_stopped": p.p0, "p_moving": p.p},
        _STCA_CASES + ("cruise control: keeps vmax, no noise",),
        "reconstructed: TCA+ constructs VDRCCTCA(state, vmax, p, p0) but its class is not in the source",
    ),
    _zoo(
        "fi",
        "Fukui-Ishibashi",
        "Fukui-Ishibashi model (instantaneous acceleration)",
        "M. Fukui and Y. Ishibashi, J. Phys. Soc. Jpn. 65, 1868 (1996); B.-H. Wang et al., "
        "arXiv:cond-mat/9804269",
        _PARALLEL + "v = min(vmax, g) at once; a vehicle at vmax is delayed by one with probability p",
        "fi",
        _schema([_p(0.1, "delay probability of a vehicle at vmax", "p (delay at vmax)")]),
        lambda p: {"p": p.p},
        ("limited by the gap", "at vmax"),
        _TCAPLUS + "FukuiIshibashiTCA",
        checks=(
            "q = 1 - k for k >= 1/vmax (every gap below vmax after the transient, no delay acts; Wang, "
            "Wang, Hui and Hu 1998), to 1e-12 (tests/engine_tests/models/test_zoo.py)",
        ),
    ),
    _zoo(
        "tt",
        "T\u00b2 (original)",
        "Takayasu-Takayasu slow-to-start (deterministic, vmax = 1)",
        "M. Takayasu and H. Takayasu, 1/f noise in a traffic model, Fractals 1, 860 (1993)",
        _PARALLEL + "v = min(v, g); a stopped vehicle starts (v = 1) only with g >= 2",
        "tt",
        _schema(vmax=None),
        lambda p: {},
        ("stopped", "starts (g >= 2)", "moving"),
        _TCAPLUS + "OriginalTakayasuTCA",
        fixed={"vmax": 1},
        checks=(
            "bistable: at k = 1/2 stopped vehicles one cell apart never start (q = 0), the same density "
            "moving at v = 1 flows at q = 1/2 forever (tests/engine_tests/models/test_zoo.py)",
        ),
    ),
    _zoo(
        "tt-mod",
        "T\u00b2 (stochastic)",
        "Takayasu-Takayasu slow-to-start, stochastic",
        "A. Schadschneider and M. Schreckenberg, Traffic flow models with 'slow-to-start' rules, Ann. Phys. "
        "(Leipzig) 6, 541 (1997)",
        _PARALLEL
        + "a stopped vehicle with g = 1 starts with probability 1 - p_t; otherwise v = min(v + 1, g, "
        "vmax); then NaSch noise p",
        "tt-mod",
        _schema(
            [
                _p(0.1),
                _prob(
                    "p_t",
                    "p_t (start, g = 1)",
                    0.5,
                    "probability that a stopped vehicle with one empty cell ahead does not start",
                ),
            ]
        ),
        lambda p: {"p": p.p, "p_t": p.p_t},
        ("waits to start (g = 1)", "starts (g = 1)", "accelerates or brakes"),
        _TCAPLUS + "TakayasuTCA",
    ),
    _zoo(
        "toca",
        "TOCA",
        "time-oriented cellular automaton",
        "W. Brilon and N. Wu, Evaluation of cellular automata for traffic flow simulation on freeway and urban "
        "streets, in Traffic and Mobility (Springer, 1999)",
        _PARALLEL + "R1 with probability p_ac one faster if g > v H, R2 v = min(v, g), R3 with probability "
        "p_dc one slower if g < v H, R4 v <= vmax",
        "toca",
        _schema(
            [
                Field(
                    "headway",
                    "H (headway)",
                    "number",
                    1.15,
                    0,
                    5,
                    unit="s",
                    option="--headway",
                    tip="the time headway H the rules compare g / v with",
                ),
                _prob("p_ac", "p_ac (accelerate)", 0.9, "probability of accelerating when g > v H"),
                _prob("p_dc", "p_dc (decelerate)", 0.9, "probability of slowing down when g < v H"),
            ]
        ),
        lambda p: {"headway": p.headway, "p_ac": p.p_ac, "p_dc": p.p_dc},
        ("accelerates", "brakes to the gap", "keeps its speed"),
        _TCAPLUS + "TimeOrientedTCA (its defaults H = 1.15 s, p_ac = p_dc = 0.9)",
    ),
    _zoo(
        "bjh",
        "BJH",
        "Benjamin-Johnson-Hui slow-to-start",
        "S. C. Benjamin, N. F. Johnson and P. M. Hui, Cellular automata models of traffic flow along a highway "
        "containing a junction, J. Phys. A 29, 3119 (1996)",
        _PARALLEL + "a stopped vehicle waits one step with probability p_s at its first opportunity to start "
        "(g >= 1) and goes at its second; otherwise v = min(v + 1, vmax, g); then NaSch noise p",
        "bjh",
        _schema(
            [
                _p(0.1),
                _prob(
                    "p_s",
                    "p_s (slow-to-start)",
                    0.5,
                    "probability that a stopped vehicle waits at its first opportunity to start",
                ),
            ]
        ),
        lambda p: {"p": p.p, "p_s": p.p_s},
        ("waits at its first opportunity", "NaSch"),
        "the rule as quoted from the 1996 paper (docs/models.md); not in TCA+",
    ),
    _zoo(
        "tasep",
        "TASEP",
        "totally asymmetric simple exclusion process (vmax = 1)",
        "N. Rajewsky, L. Santen, A. Schadschneider and M. Schreckenberg, The asymmetric exclusion process: "
        "comparison of update procedures, J. Stat. Phys. 92, 151 (1998)",
        "random-sequential by default (N picks of a random vehicle per step, each moving at once), or "
        "backward-ordered sequential, or parallel: a vehicle hops with probability 1 - p if the cell ahead "
        "is empty",
        "tasep",
        _schema(
            [
                _p(
                    0.0,
                    "probability that a vehicle able to hop does not (hop probability 1 - p)",
                    "p (no hop)",
                ),
                Field(
                    "update",
                    "Update",
                    "choice",
                    "random-sequential",
                    choices=("random-sequential", "backward-sequential", "parallel"),
                    option="--update",
                    tip="random-sequential (N random picks per step), backward-ordered sequential, or parallel",
                ),
            ],
            vmax=None,
        ),
        lambda p: {
            "p": p.p,
            "update": UPDATES.index(p.update),
        },
        _STCA_CASES + ("not picked in this step",),
        _TCAPLUS + "TASEP (which runs with the GUI's vmax; here vmax = 1)",
        fixed={"vmax": 1, "v0": "vmax"},
        sequential=True,  # (its parallel scheme too: the bound it sets is the looser one)
        checks=(
            "random-sequential: q = N (K - N) / (K (K - 1)) on a ring of K cells, within four standard "
            "errors (tests/engine_tests/models/test_zoo.py)",
            "backward-ordered sequential: J = q_h k (1 - k) / (1 - q_h k) with q_h = 1 - p (Rajewsky et "
            "al. 1998), within four standard errors (tests/engine_tests/models/test_zoo.py)",
            "random-sequential on a tiny ring: its exact chain has the uniform measure "
            "(tests/engine_tests/oracle/test_chain.py)",
            "on an open road: the exact currents of Derrida, Evans, Hakim and Pasquier "
            "(random-sequential) and the parallel and backward-ordered phases against the oracle "
            "(tests/engine_tests/oracle/test_open.py)",
        ),
    ),
    _zoo(
        "er",
        "Emmerich-Rank",
        "Emmerich-Rank model (TCA+'s scheme)",
        "H. Emmerich and E. Rank, An improved cellular automaton model for traffic flow simulation, Physica A "
        "234, 676 (1997)",
        "ordered sequential (TCA+): upstream from the vehicle with the largest gap, each on the gap left by its "
        "leader's move; v + 1 if v < g, then the gap-velocity matrix for g <= 10, then noise p",
        "er",
        _schema([_p(0.1)], vmax_hi=5),
        lambda p: {"p": p.p},
        ("slowed by the gap-velocity matrix", "accelerates", "keeps its speed"),
        _TCAPLUS + "EmmerichRankTCA (its update scheme; the paper's is not checked)",
        sequential=True,
        checks=(
            "the gap-velocity matrix entry by entry against the published table "
            "(tests/engine_tests/models/test_zoo.py)",
        ),
    ),
    _zoo(
        "cochinos",
        "Cochinos",
        "Cochinos' TCA (as TCA+ defines it)",
        "defined in M. Maerivoet's TCA+ (source of the name unknown)",
        _PARALLEL + "moves with its speed cut to the gap; keeps one more for the next step if g > v + 1 (a "
        "step's delay in accelerating, none in braking); deterministic",
        "cochinos",
        _schema(),
        lambda p: {},
        ("brakes to the gap", "moves, accelerates next step", "moves at its speed"),
        _TCAPLUS + "CochinosTCA (origin unknown)",
    ),
    _zoo(
        "ve",
        "VE",
        "velocity-effect model (anticipation of the leader's move)",
        "X. Li, Q. Wu and R. Jiang, Cellular automaton model considering the velocity effect of a car on "
        "the successive car, Phys. Rev. E 64, 066128 (2001)",
        _PARALLEL + "v = min(v + 1, vmax), then v = min(v, g + v_anti) with the leader's least next speed "
        "v_anti = min(vmax - 1, v_l, max(0, g_l - 1)), then noise p; collision free",
        "ve",
        _schema([_p(0.1)]),
        lambda p: {"p": p.p},
        _STCA_CASES + ("uses the leader's anticipated move",),
        "the rule as restated from the paper by the OpenGMS and veinsdocs pages (the paper's formulae "
        "not read); not in TCA+",
    ),
    _zoo(
        "hs",
        "Helbing-Schreckenberg",
        "Helbing-Schreckenberg optimal-velocity CA (multi-cell)",
        "D. Helbing and M. Schreckenberg, Cellular automata simulating experimental properties of traffic flow, "
        "Phys. Rev. E 59, R2505 (1999)",
        _PARALLEL
        + "v + floor(lambda (V(g) - v)), at least 0 and at most g, then noise p; vehicles of 2 cells "
        "of 2.5 m",
        "hs",
        _schema(
            [
                _p(0.001),
                Field(
                    "lam",
                    "lambda (sensitivity)",
                    "number",
                    1 / 1.3,
                    0,
                    1,
                    open_lo=True,
                    option="--lambda",
                    tip="relaxation towards the optimal velocity V(g) per step",
                ),
            ],
            vmax=15,
            vmax_hi=15,
            cells=600,
            cell_m=2.5,
            length=2,
        ),
        lambda p: {"p": p.p, "lam": p.lam},
        ("slows towards V(g)", "speeds up towards V(g)", "at V(g)"),
        _TCAPLUS + "HelbingSchreckenbergTCA, with the v <= g clip it lacks",
        length=2,
        cell_m=2.5,
        checks=(
            "the optimal velocity V(g) entry by entry against the published table "
            "(tests/engine_tests/models/test_zoo.py)",
            "its kernel against its exact chain on a slowly mixing tiny ring "
            "(tests/engine_tests/oracle/test_chain.py)",
        ),
    ),
    _zoo(
        "bl",
        "brake-light",
        "brake-light model of Knospe et al. (multi-cell)",
        "W. Knospe, L. Santen, A. Schadschneider and M. Schreckenberg, Towards a realistic microscopic "
        "description of highway traffic, J. Phys. A 33, L477 (2000), arXiv:cond-mat/0012204",
        _PARALLEL + "noise p_b when the leader's brake light is on and it is close, p0 when stopped, else p; "
        "anticipates the leader's move; vehicles of 5 cells of 1.5 m",
        "bl",
        _schema(
            [
                _prob("p_b", "p_b (brake light)", 0.94, "slowdown probability when the leader brakes nearby"),
                _p0(0.5),
                _p(0.1),
                Field(
                    "cutoff",
                    "h (cut-off)",
                    "number",
                    6.0,
                    0,
                    100,
                    unit="s",
                    option="--cutoff",
                    tip="time horizon of the brake light's effect: t_s = min(v, h)",
                ),
                Field(
                    "gap_security",
                    "gap security",
                    "int",
                    7,
                    0,
                    1000,
                    unit="cells",
                    option="--gap-security",
                    tip="cells subtracted from the leader's anticipated move",
                ),
                _variant(),
            ],
            vmax=20,
            vmax_hi=100,
            cells=1500,
            cell_m=1.5,
            length=5,
        ),
        lambda p: {
            "p_b": p.p_b,
            "p0": p.p0,
            "p": p.p,
            "cutoff": p.cutoff,
            "gap_security": p.gap_security,
            "tcaplus": 1.0 if p.variant == "tcaplus" else 0.0,
        },
        (
            "brakes",
            "accelerates",
            "keeps its speed",
            "brakes, light ahead",
            "accelerates, light ahead",
            "keeps its speed, light ahead",
        ),
        _TCAPLUS + "BrakeLightTCA; the published rule sets the light whenever p_b fires",
        length=5,
        cell_m=1.5,
    ),
    _zoo(
        "kkw",
        "KKW",
        "Kerner-Klenov-Wolf synchronised-flow CA (multi-cell)",
        "B. S. Kerner, S. L. Klenov and D. E. Wolf, Cellular automata approach to three-phase traffic theory, "
        "J. Phys. A 35, 9971 (2002)",
        _PARALLEL + "free acceleration when g > k v, else it adapts to the leader's speed; one draw gives "
        "-b, +a or 0; capped at v + a; vehicles of 15 cells of 0.5 m",
        "kkw",
        _schema(
            [
                _p(0.04),
                _p0(0.425),
                _prob("p_a1", "p_a1 (accel, slow)", 0.2, "acceleration probability below v_p"),
                _prob("p_a2", "p_a2 (accel, fast)", 0.052, "acceleration probability at v_p and above"),
                Field(
                    "v_p",
                    "v_p",
                    "int",
                    28,
                    0,
                    1000,
                    unit="cells/step",
                    option="--v-p",
                    tip="speed at which the acceleration probability changes",
                ),
                Field(
                    "k_sync",
                    "k_sync (D = d + k v)",
                    "number",
                    2.55,
                    0,
                    100,
                    option="--k-sync",
                    tip="the synchronisation distance is D = d + k v",
                ),
                Field(
                    "accel",
                    "a",
                    "int",
                    1,
                    1,
                    100,
                    unit="cells/step\u00b2",
                    option="--accel",
                    tip="acceleration",
                ),
                Field(
                    "decel",
                    "b",
                    "int",
                    1,
                    1,
                    100,
                    unit="cells/step\u00b2",
                    option="--decel",
                    tip="deceleration",
                ),
                _variant(),
            ],
            vmax=60,
            vmax_hi=1000,
            cells=4500,
            cell_m=0.5,
            length=15,
        ),
        lambda p: {
            "accel": p.accel,
            "decel": p.decel,
            "k_sync": p.k_sync,
            "p": p.p,
            "p0": p.p0,
            "p_a1": p.p_a1,
            "p_a2": p.p_a2,
            "v_p": p.v_p,
            "d0": 45.0 if p.variant == "tcaplus" else 0.0,
            "tcaplus": 1.0 if p.variant == "tcaplus" else 0.0,
        },
        ("free acceleration", "synchronising"),
        "MovSim's KKW (Treiber, Kesting) for the published form; TCA+'s KernerKlenovWolfTCA for the variant "
        "(D0 = 60 cells, cap v~ + a)",
        length=15,
        cell_m=0.5,
        checks=(
            "with the noise off, a ring at equal speed v with every gap in [v, k v] is stationary "
            "whatever the gaps (three-phase theory's band of homogeneous states), and one gap beyond it "
            "is not (tests/engine_tests/models/test_zoo.py)",
        ),
    ),
)


_ZOO = {m.id: m for m in ZOO}

#: Ids no plugin may take: the zoo's, the VDR-TCA's (engine.models.vdr, which this module does not
#: import; tests/engine_tests/plugins checks that it is the VDR-TCA's id) and the kernels' rules'.
BUILT_IN_IDS = frozenset({"vdr-tca", *_ZOO, *RULES})

_plugged: dict[str, Model] = {}  # plugins' models added for a while (engine.testing.check_model)
_plugin_lock = threading.RLock()
_plugin_table: tuple | None = None


def plugin_entry(found: plugins.PluginModel, package: str) -> Model:
    """The registry's entry of a plugin's model (ValueError or ParameterError when its schema is bad)."""
    fields = _schema(list(found.own), vmax=found.vmax, vmax_hi=found.vmax_hi, cells=found.cells, cell_m=found.cell_m)
    for f in found.own:  # (its own fields' defaults, checked as a user's would be)
        f.check(f.default)
    return Model(
        id=found.id,
        name=found.name,
        title=found.title,
        citation=found.citation,
        update=found.update,
        cell_length_m=float(found.cell_m),
        time_step_s=units.TIME_STEP_S,
        fields=fields,
        parameters=RuleParameters,
        rule=found.id,
        cases=tuple(found.cases) or ("the rule",),
        vector=found.values,
        provenance=found.provenance,
        plugin=found,
        package=package,
    )


def plugin_models() -> tuple[dict[str, Model], tuple[plugins.Skipped, ...]]:
    """The installed plugins' models by id, and every plugin kept out (engine.models.plugins:
    broken ones; here, a bad schema or an id that a built-in model or an earlier plugin has),
    made once."""
    global _plugin_table
    with _plugin_lock:
        if _plugin_table is None:
            if plugins._busy:  # (asked while a plugin is being loaded: none yet)
                return dict(_plugged), ()
            found, skipped = plugins.discover()
            table, skipped = {}, list(skipped)
            for item in found:
                owner = table.get(item.model.id)
                if item.model.id in BUILT_IN_IDS:
                    skipped.append(plugins.Skipped(item.name, item.package, f"its id {item.model.id!r} is a built-in model's"))
                    continue
                if owner is not None:
                    skipped.append(
                        plugins.Skipped(item.name, item.package, f"its id {item.model.id!r} is taken by {owner.package}")
                    )
                    continue
                try:
                    table[item.model.id] = plugin_entry(item.model, item.package)
                except (ValueError, TypeError, ParameterError) as exc:
                    skipped.append(plugins.Skipped(item.name, item.package, f"its schema is bad: {exc}"))
            _plugin_table = table, tuple(skipped)
        table, skipped = _plugin_table
        return {**table, **_plugged}, skipped


@contextmanager
def plugged(model: Model):
    """``model`` (a plugin's, not installed) in the registry for the duration (engine.testing)."""
    if model.id in BUILT_IN_IDS or model.id in plugin_models()[0]:
        raise ParameterError("model", f"{model.id!r} is already a registered model")
    _plugged[model.id] = model
    try:
        yield model
    finally:
        _plugged.pop(model.id, None)


def model_of_the_zoo(model_id: str) -> Model:
    """The zoo's model ``model_id``, or a plugin's (ParameterError naming ``model`` if there is
    none; the registry's :func:`engine.models.get` knows every model)."""
    try:
        return _ZOO[model_id]
    except (KeyError, TypeError):
        pass
    try:
        return plugin_models()[0][model_id]
    except (KeyError, TypeError):
        raise ParameterError(
            "model", f"unknown model {shown(model_id)} in the zoo; known: {', '.join(_ZOO)}"
        ) from None
