"""The model registry: the traffic cellular automata the explorer runs, by id.

A :class:`Model` is its parameter schema (:mod:`engine.schema` fields), the class that validates
and holds its parameters, the module of its rules kernels, the module of its pure-Python twin
(the slow, obviously correct step the kernels are checked against bit for bit), and what a
person needs to know of it: name, citation, update scheme, cell length and time step. The
command line (``--model``), the docks, presets, saved sweeps and sidecars carry a model's id;
files written without one are the VDR-TCA's (:data:`DEFAULT_MODEL`).

The VDR-TCA is the first entry; the model zoo adds its entries here.

Must not import Qt, pyqtgraph or vdrgui; the kernels (numba) are imported only when asked for
(:meth:`Model.kernel_module`), so that reading the registry is cheap.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from types import ModuleType

from . import units
from .parameters import COMMON_FIELDS, MAX_VMAX, MODEL_FIELDS, ModelParameters, RuleParameters
from .schema import (
    CLUSTER,
    COMMAND,
    COMPUTE,
    DETECTORS,
    FORMS,
    LIVE,
    MEASUREMENT,
    PHASE,
    ROAD,
    SWEEP,
    VIDEO,
    Field,
    ParameterError,
    Schema,
    shown,
)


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
    kernels, naive : str
        The modules of its rules kernels and of its pure-Python twin.
    rule, rule_name : int, str
        Its rule in engine.rules (``RULE_*``) and in engine.rules_naive (None, "" for the
        VDR-TCA, whose kernel is engine.kernels).
    length : int
        Cells per vehicle.
    fixed : dict
        Parameters it fixes, which no dock offers and no option sets: ``vmax`` of rule 184, and
        ``v0`` of a rule that reads no speed of the step before (rule 184, TASEP: their vehicles
        have no speed to start from).
    cases : tuple of str
        The names of its rule's cases (engine.rules: the per-vehicle record's case column).
    vector : callable
        Its parameters -> the float vector engine.rules' kernel of its rule takes.
    provenance : str
        What its definition here was checked against (docs/models.md).
    sequential : bool
        Its vehicles move one after another within a step (Emmerich-Rank, TASEP's sequential
        schemes), not all from state t.
    bottlenecks : bool
        It takes a traffic light and a slow zone (engine.road): its rule uses the gap only as a
        bound on the new speed, so a bottleneck acting on the gap is exact.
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
    kernels: str
    naive: str
    rule: int | None = None
    rule_name: str = ""
    length: int = 1
    fixed: dict = field(default_factory=dict)
    cases: tuple = ()
    vector: Callable | None = None
    provenance: str = ""
    sequential: bool = False
    bottlenecks: bool = False

    def kernel_module(self) -> ModuleType:
        """The module of its rules kernels (imports numba)."""
        return importlib.import_module(self.kernels)

    def naive_module(self) -> ModuleType:
        """The module of its pure-Python twin."""
        return importlib.import_module(self.naive)

    @property
    def own(self) -> tuple[str, ...]:
        """Its own parameters: the fields beyond the common ones (engine.parameters.COMMON_FIELDS)."""
        return tuple(f.name for f in self.fields if f.name not in COMMON_FIELDS)

    def create(self, cells=None, **kw):
        """Its parameters the way a person states them (exactly one of ``density`` and
        ``vehicles``; the rest defaults to this model's)."""
        if self.parameters is ModelParameters:
            return ModelParameters.create(self.fields["cells"].default if cells is None else cells, **kw)
        return RuleParameters.create(self.id, cells, **kw)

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
    kernels="engine.kernels",
    naive="engine.naive",
    bottlenecks=True,  # through engine.rules' copy of its rule (RULE_VDR)
)


# -- the model zoo (engine.rules) ---------------------------------------------------------------
_F = MODEL_FIELDS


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
    """The common fields (engine.parameters.COMMON_FIELDS; vmax None: fixed by the model) with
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
    rule_name,
    fields,
    vector,
    cases,
    provenance,
    *,
    length=1,
    cell_m=units.CELL_LENGTH_M,
    fixed=None,
    sequential=False,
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
        kernels="engine.rules",
        naive="engine.rules_naive",
        rule=rule,
        rule_name=rule_name,
        length=length,
        fixed=fixed or {},
        cases=cases,
        vector=vector,
        provenance=provenance,
        sequential=sequential,
        bottlenecks=rule in _GAP_BOUND_RULES,
    )


#: The rules (engine.rules: RULE_STCA, RULE_STCA_CC, RULE_VDR_CC, RULE_TASEP) whose only use of
#: the gap is as a bound on the new speed: a bottleneck acting on the gap is exact for them.
_GAP_BOUND_RULES = (0, 1, 2, 8)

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
        0,
        "stca",
        _schema(vmax=None),
        lambda p: (0.0,),
        _STCA_CASES,
        "the rule itself; TCA+'s 'CA-184' is the deterministic NaSch with vmax = 5 (nasch-det)",
        fixed={"vmax": 1, "v0": "vmax"},
    ),
    _zoo(
        "nasch-det",
        "deterministic NaSch",
        "Nagel-Schreckenberg without noise (p = 0)",
        _NASCH,
        _PARALLEL + "v = min(v + 1, g, vmax), then moves",
        0,
        "stca",
        _schema(),
        lambda p: (0.0,),
        _STCA_CASES,
        _TCAPLUS + "CA184 (a StochasticTCA with p = 0)",
    ),
    _zoo(
        "stca",
        "STCA",
        "stochastic traffic cellular automaton (Nagel-Schreckenberg)",
        _NASCH,
        _PARALLEL + "R1 v = min(v + 1, g, vmax), R2 with probability p one slower, R3 moves",
        0,
        "stca",
        _schema([_p(0.1)]),
        lambda p: (p.p,),
        _STCA_CASES,
        _TCAPLUS + "StochasticTCA",
    ),
    _zoo(
        "stca-cc",
        "STCA-CC",
        "STCA with cruise control",
        "K. Nagel and M. Paczuski, Emergent traffic jams, Phys. Rev. E 51, 2909 (1995)",
        _PARALLEL + "a vehicle at vmax with g >= vmax keeps vmax without noise; every other one follows the "
        "STCA",
        2,
        "cruise",
        _schema([_p(0.1)]),
        lambda p: (p.p, p.p),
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
        2,
        "cruise",
        _schema([_p0(0.5), _p(0.1)]),
        lambda p: (p.p0, p.p),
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
        3,
        "fi",
        _schema([_p(0.1, "delay probability of a vehicle at vmax", "p (delay at vmax)")]),
        lambda p: (p.p,),
        ("limited by the gap", "at vmax"),
        _TCAPLUS + "FukuiIshibashiTCA",
    ),
    _zoo(
        "tt",
        "T\u00b2 (original)",
        "Takayasu-Takayasu slow-to-start (deterministic, vmax = 1)",
        "M. Takayasu and H. Takayasu, 1/f noise in a traffic model, Fractals 1, 860 (1993)",
        _PARALLEL + "v = min(v, g); a stopped vehicle starts (v = 1) only with g >= 2",
        4,
        "tt",
        _schema(vmax=None),
        lambda p: (),
        ("stopped", "starts (g >= 2)", "moving"),
        _TCAPLUS + "OriginalTakayasuTCA",
        fixed={"vmax": 1},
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
        5,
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
        lambda p: (p.p, p.p_t),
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
        6,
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
        lambda p: (p.headway, p.p_ac, p.p_dc),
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
        7,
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
        lambda p: (p.p, p.p_s),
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
        8,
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
        lambda p: (p.p, ("parallel", "random-sequential", "backward-sequential").index(p.update)),
        _STCA_CASES + ("not picked in this step",),
        _TCAPLUS + "TASEP (which runs with the GUI's vmax; here vmax = 1)",
        fixed={"vmax": 1, "v0": "vmax"},
        sequential=True,  # (its parallel scheme too: the bound it sets is the looser one)
    ),
    _zoo(
        "er",
        "Emmerich-Rank",
        "Emmerich-Rank model (TCA+'s scheme)",
        "H. Emmerich and E. Rank, An improved cellular automaton model for traffic flow simulation, Physica A "
        "234, 676 (1997)",
        "ordered sequential (TCA+): upstream from the vehicle with the largest gap, each on the gap left by its "
        "leader's move; v + 1 if v < g, then the gap-velocity matrix for g <= 10, then noise p",
        9,
        "er",
        _schema([_p(0.1)], vmax_hi=5),
        lambda p: (p.p,),
        ("slowed by the gap-velocity matrix", "accelerates", "keeps its speed"),
        _TCAPLUS + "EmmerichRankTCA (its update scheme; the paper's is not checked)",
        sequential=True,
    ),
    _zoo(
        "cochinos",
        "Cochinos",
        "Cochinos' TCA (as TCA+ defines it)",
        "defined in M. Maerivoet's TCA+ (source of the name unknown)",
        _PARALLEL + "moves with its speed cut to the gap; keeps one more for the next step if g > v + 1 (a "
        "step's delay in accelerating, none in braking); deterministic",
        10,
        "cochinos",
        _schema(),
        lambda p: (),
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
        11,
        "ve",
        _schema([_p(0.1)]),
        lambda p: (p.p,),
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
        12,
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
        lambda p: (p.p, p.lam),
        ("slows towards V(g)", "speeds up towards V(g)", "at V(g)"),
        _TCAPLUS + "HelbingSchreckenbergTCA, with the v <= g clip it lacks",
        length=2,
        cell_m=2.5,
    ),
    _zoo(
        "bl",
        "brake-light",
        "brake-light model of Knospe et al. (multi-cell)",
        "W. Knospe, L. Santen, A. Schadschneider and M. Schreckenberg, Towards a realistic microscopic "
        "description of highway traffic, J. Phys. A 33, L477 (2000), arXiv:cond-mat/0012204",
        _PARALLEL + "noise p_b when the leader's brake light is on and it is close, p0 when stopped, else p; "
        "anticipates the leader's move; vehicles of 5 cells of 1.5 m",
        13,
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
        lambda p: (p.p_b, p.p0, p.p, p.cutoff, p.gap_security, 1.0 if p.variant == "tcaplus" else 0.0),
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
        14,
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
        lambda p: (
            p.accel,
            p.decel,
            p.k_sync,
            p.p,
            p.p0,
            p.p_a1,
            p.p_a2,
            p.v_p,
            45.0 if p.variant == "tcaplus" else 0.0,
            1.0 if p.variant == "tcaplus" else 0.0,
        ),
        ("free acceleration", "synchronising"),
        "MovSim's KKW (Treiber, Kesting) for the published form; TCA+'s KernerKlenovWolfTCA for the variant "
        "(D0 = 60 cells, cap v~ + a)",
        length=15,
        cell_m=0.5,
    ),
)


#: Every model, by id.
MODELS: dict[str, Model] = {m.id: m for m in (VDR_TCA, *ZOO)}

#: The model of a file or a command that names none.
DEFAULT_MODEL = VDR_TCA.id


def _parameter_names() -> dict[str, str]:
    """Every spelling of a parameter -> its name: the name (``lam``, ``p_t``), the option
    (``--lambda``, ``--p-t``) with or without its dashes, and the option's words joined by ``_``
    (``p_t``), from every model's schema."""
    out: dict[str, str] = {"model": "model"}
    for m in MODELS.values():
        for f in m.fields:
            out.setdefault(f.name, f.name)
        for f in m.fields:
            if f.option:
                word = f.option.lstrip("-")
                for spelling in (f.option, word, word.replace("-", "_")):
                    out.setdefault(spelling, f.name)
    return out


def parameter_name(text: str) -> str:
    """The parameter ``text`` names in any spelling :func:`_parameter_names` knows (``lambda``,
    ``--lambda`` -> ``lam``; ``p-t`` -> ``p_t``), else ``text`` stripped: a family's, an axis's and
    a preset's names, one table from the schema."""
    text = text.strip() if isinstance(text, str) else text
    return PARAMETER_NAMES.get(text, text) if isinstance(text, str) else text


def get(model_id: str) -> Model:
    """The model ``model_id`` (ParameterError naming ``model`` if there is none)."""
    try:
        return MODELS[model_id]
    except (KeyError, TypeError):
        raise ParameterError(
            "model", f"unknown model {shown(model_id)}; known: {', '.join(MODELS)}"
        ) from None


def of(params) -> Model:
    """The model whose parameters ``params`` are."""
    if not isinstance(params, ModelParameters | RuleParameters):
        raise TypeError(f"not the parameters of a registered model: {type(params).__name__}")
    return get(params.model)


def convert(params, model_id: str):
    """``params`` as ``model_id``'s: the lattice, vehicles, start and seed kept, vmax kept where
    the target's range allows (else its default), parameters of the same name (p, p0) kept, the
    others at the target's defaults."""
    target = get(model_id)
    source = of(params)
    if source is target:
        return params
    fields = target.fields
    values = params.field_values()
    kw = {name: values[name] for name in ("init", "v0", "seed", "rng") if name not in target.fixed}
    if "vmax" in fields and "vmax" not in target.fixed:
        try:
            kw["vmax"] = fields["vmax"].check(params.vmax)
        except ParameterError:
            pass
    for name in _carried(target)[1:]:
        if name in values and values[name] is not None and name in fields:
            kw[name] = values[name]
    return target.create(params.cells, vehicles=params.vehicles, **kw)


def _carried(target) -> tuple[str, ...]:
    """The parameters :func:`convert` carries over to ``target`` from another model's values
    (vmax first), where both have them."""
    return ("vmax", *(target.own if target.parameters is RuleParameters else ("p0", "p")))


def own_defaults(params, model_id: str, given=()) -> dict:
    """What ``model_id`` runs with instead of ``params``' values, when ``params`` (another
    model's) are converted to it and only the parameters named in ``given`` are the user's: the
    target's default for each parameter :func:`convert` would carry over that is not in
    ``given`` (a family over models, ``model=stca,bjh``, runs each model at its own p, not at
    the base model's default or a preset's). Nothing when ``model_id`` is ``params``' own model
    (its values are the ones shown)."""
    target = get(model_id)
    if of(params) is target:
        return {}
    values = params.field_values()
    return {
        name: target.fields[name].default
        for name in _carried(target)
        if name in target.fields
        and name not in target.fixed
        and name in values
        and name not in given
        and values[name] != target.fields[name].default  # (the same either way: no change)
    }


#: The choice of model: a field of its own in the docks and on the command line.
MODEL_FIELD = Field(
    "model",
    "Model",
    "choice",
    DEFAULT_MODEL,
    choices=tuple(MODELS),
    choice_labels=tuple(m.name for m in MODELS.values()),
    option="--model",
    tip="the traffic cellular automaton: " + "; ".join(f"{m.id}: {m.title}" for m in MODELS.values()),
)


def groups(model_id: str = DEFAULT_MODEL) -> dict[str, Schema]:
    """The schema's groups (engine.schema.GROUPS), the ``model`` group being ``model_id``'s fields."""
    return {
        "registry": Schema([MODEL_FIELD]),
        "model": get(model_id).fields,
        "measurement": MEASUREMENT,
        "sweep": SWEEP,
        "live": LIVE,
        "command": COMMAND,
        "detectors": DETECTORS,
        "road": ROAD,
        "video": VIDEO,
        "phase": PHASE,
        "cluster": CLUSTER,
        "compute": COMPUTE,
    }


def form_fields(form: str, model_id: str = DEFAULT_MODEL) -> tuple[tuple[str, Field], ...]:
    """The fields the dock ``form`` (``live`` or ``sweep``) shows for ``model_id``, in order, as
    (group, field), with that dock's labels and tips (engine.schema.FORMS)."""
    by_group = groups(model_id)
    named = {entry[1] for entry in FORMS[form]}
    out = []
    for entry in FORMS[form]:
        group, name, *changes = entry
        schema = by_group[group]
        if name == "*":  # the model's own fields that no entry names
            out += [(group, f) for f in schema if f.name not in named and f.name not in COMMON_FIELDS]
        elif group == "road" and not get(model_id).bottlenecks:
            continue  # a model that takes no bottleneck shows none
        elif name in schema and name not in get(model_id).fixed:  # a field another model lacks is not shown
            out.append((group, replace(schema[name], **changes[0]) if changes else schema[name]))
    return tuple(out)


#: Every spelling of a parameter -> its name (:func:`parameter_name`).
PARAMETER_NAMES = _parameter_names()
