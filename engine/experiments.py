"""The paper's figures, and the model zoo's classic ones, as named experiments: their runs and
parameters, defined once.

The CLI (``vdr-tca experiment``), the GUI's presets and the figure renderer (``vdrgui figure``) all
read this table (docs/conventions.md, "The paper's figures"), so a figure is computed the same way everywhere.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from engine import models
from engine.kinds import Kind
from engine.measure.measurement import Measurement
from engine.models import ModelParameters, NoiseRamp
from engine.models.road import OnRamp, OpenEnds, Road, SlowZone, TrafficLight
from engine.runs import Cancelled, run
from engine.sweep.result import SweepResult
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec


@dataclass(frozen=True)
class TimeSpaceRun:
    """One time-space diagram: ``rows`` steps shown after ``transient`` steps, on a ring with
    ``road``'s bottlenecks (engine.models.road) if any."""

    label: str
    params: ModelParameters
    rows: int = 580
    transient: int = 0
    road: Road | None = None


@dataclass(frozen=True)
class Experiment:
    """One figure of the paper (or a model's classic figure).

    Attributes
    ----------
    name : str
        Shared by ``vdrgui figure NAME``, ``vdr-tca experiment NAME`` and the GUI's preset menu.
    title : str
        One line, as in the figure list.
    kind : Kind
        What is drawn (engine.kinds).
    paper : str
        Which figure(s) of the paper it reproduces, and what they show (for a model's figure: its
        source and parameters).
    sweep : SweepSpec or None
        The density sweep behind a fundamental diagram, distribution or order parameter plot.
    timespace : tuple of TimeSpaceRun
        The diagrams of a time-space figure.
    plots : tuple of str
        The panels: 'kq', 'kv' (fundamental diagrams), 'speed', 'space_gap', 'time_gap'
        (distributions), 'm1', 'm2' (order parameters), 'tx' (time-space).
    sections : tuple of float
        Densities of the cross-section histograms of a distributions figure.
    """

    name: str
    title: str
    kind: Kind
    paper: str
    sweep: SweepSpec | None = None
    timespace: tuple = ()
    plots: tuple = ()
    sections: tuple = ()

    @property
    def work(self) -> int:
        """Vehicle-updates needed to compute this figure."""
        total = 0
        if self.sweep is not None:
            total += sum(t.work for t in self.sweep.tasks())
        for ts in self.timespace:
            total += max(ts.params.vehicles, 1) * (ts.transient + ts.rows)
        return total

    def on_kernel(self, kernel: str) -> Experiment:
        """The same experiment with its sweep's runs on ``kernel`` (engine.sweep.spec.SweepSpec.kernel)."""
        if self.sweep is None or self.sweep.kernel == kernel:
            return self
        return replace(self, sweep=replace(self.sweep, kernel=kernel))

    def scaled(self, factor: float) -> Experiment:
        """The same experiment with transient and measured steps multiplied by ``factor``
        (at least 1 measured step), for quick previews and tests. Time-space figures are kept."""
        if self.sweep is None or factor == 1:
            return self
        m = self.sweep.measurement
        m2 = replace(m, transient=int(m.transient * factor), steps=max(1, int(m.steps * factor)))
        return replace(self, sweep=replace(self.sweep, measurement=m2))


def _params(cells, p0, p, *, vmax=5, init="random", vehicles=0, seed=0, ramp=None) -> ModelParameters:
    return ModelParameters.create(
        cells, vehicles=vehicles, vmax=vmax, p0=p0, p=p, init=init, seed=seed, ramp=ramp
    )


def _curves(name: str, values, label: Callable) -> tuple:
    return tuple(Curve(label(v), ((name, v),)) for v in values)


# Density grids: K = 1000 with k = 0.01 .. 1 (100 points); K = 300 with k = 1/150 .. 1 (150 points,
# the paper's "150 steps"), which hits the transition densities 1/3, 0.4 and 2/3 exactly.
_GRID_1000 = tuple(range(10, 1001, 10))
_GRID_300 = tuple(range(2, 301, 2))
_GRID_INITIAL = tuple(range(10, 331, 10)) + (333,)

_FD = Measurement(transient=1000, steps=10_000)
_HIST = Measurement(transient=500, steps=50_000)
# The order-parameter figures plot M1 and M2 only: their runs skip the distributions.
_ORDER = Measurement(transient=1000, steps=100_000, distributions=False)

_P_FAMILY = (0.0, 0.25, 0.5, 0.75, 0.9, 1.0)
_M2_FAMILY = (0.1, 0.25, 0.5, 0.75, 0.9, 1.0)

_REGION_DENSITIES = (
    ("k = 0.2 (FFT)", 60),
    ("k = 1/3 (FFT, transition I-II)", 100),
    ("k = 1/3 + 1/K (DCT)", 101),
    ("k = 0.4 (DCT, transition II-III)", 120),
    ("k = 0.4 + 1/K (DAT)", 121),
    ("k = 2/3 (DAT, transition III-IV)", 200),
    ("k = 2/3 + 1/K (HCT)", 201),
    ("k = 0.85 (HCT)", 255),
)

# -- the model zoo's classic figures (engine.models; docs/models.md) ---------------------------------
_ZOO_FD = Measurement(transient=1000, steps=5000)


def _zoo(model_id: str, cells: int, **kw):
    return models.get(model_id).create(cells, vehicles=0, **kw)


def _both_branches(model_id: str, cells: int, title: str, source: str) -> Experiment:
    """A model's (k,q) and (k,v) diagrams at its defaults from a homogeneous start and from a
    compact jam, at 60 densities up to its packing 1 / length."""
    most = cells // models.get(model_id).length
    grid = tuple(sorted({max(1, round(most * (i + 1) / 60)) for i in range(60)}))
    starts = (
        Curve("homogeneous start", (("init", "homogeneous"),)),
        Curve("compact jam", (("init", "jam"),)),
    )
    return Experiment(
        f"{model_id}-fd",
        title,
        Kind.FUNDAMENTAL,
        source,
        sweep=SweepSpec(_zoo(model_id, cells), grid, _ZOO_FD, curves=starts),
        plots=("kq", "kv"),
    )


_MODEL_FIGURES = (
    Experiment(
        "nasch-fd",
        "Nagel-Schreckenberg (STCA): the (k,q) fundamental diagram for p = 0 ... 0.75",
        Kind.FUNDAMENTAL,
        "The classic NaSch fundamental diagram (Nagel and Schreckenberg 1992): vmax = 5, K = 1000, random "
        "start; p = 0 is the deterministic min(5k, 1 - k).",
        sweep=SweepSpec(
            _zoo("stca", 1000, p=0.1),
            _GRID_1000,
            _ZOO_FD,
            curves=_curves("p", (0.0, 0.1, 0.25, 0.5, 0.75), lambda p: f"p = {p:g}"),
        ),
        plots=("kq", "kv"),
    ),
    Experiment(
        "exact-fd",
        "The exactly solved models: rule 184, deterministic NaSch, TASEP",
        Kind.FUNDAMENTAL,
        "Rule 184 q = min(k, 1 - k); deterministic NaSch (vmax = 5) q = min(5k, 1 - k); NaSch vmax = 1 "
        "(parallel TASEP, p = 0.5) q = (1 - sqrt(1 - 2k(1 - k))) / 2; random-sequential TASEP q = N(K - N) "
        "/ (K(K - 1)): K = 1000 (docs/models.md).",
        sweep=SweepSpec(
            _zoo("stca", 1000),
            _GRID_1000,
            _ZOO_FD,
            curves=(
                Curve("rule 184", (("model", "ca184"),)),
                Curve("deterministic NaSch, vmax = 5", (("model", "nasch-det"),)),
                Curve("parallel TASEP, p = 0.5", (("model", "tasep"), ("update", "parallel"), ("p", 0.5))),
                Curve("random-sequential TASEP", (("model", "tasep"), ("p", 0.0))),
            ),
        ),
        plots=("kq",),
    ),
    Experiment(
        "models-fd",
        "Single-cell models side by side at p = 0.1 (slow-to-start, cruise control, anticipation)",
        Kind.FUNDAMENTAL,
        "STCA, STCA with cruise control, VDR-TCA (p0 = 0.5), VDR-CC (p0 = 0.5), BJH (p_s = 0.5), stochastic "
        "Takayasu-Takayasu (p_t = 0.5), Fukui-Ishibashi, TOCA and Emmerich-Rank, each at its defaults with "
        "p = 0.1: K = 1000, vmax = 5, from a homogeneous start, so that the metastable free branches show.",
        sweep=SweepSpec(
            _zoo("stca", 1000, p=0.1, init="homogeneous"),
            _GRID_1000[::2],
            _ZOO_FD,
            curves=(
                Curve("STCA", (("model", "stca"),)),
                Curve("STCA-CC", (("model", "stca-cc"),)),
                Curve("VDR-TCA, p0 = 0.5", (("model", "vdr-tca"), ("p0", 0.5))),
                Curve("VDR-CC, p0 = 0.5", (("model", "vdr-cc"), ("p0", 0.5))),
                Curve("BJH, p_s = 0.5", (("model", "bjh"),)),
                Curve("T\u00b2 stochastic, p_t = 0.5", (("model", "tt-mod"),)),
                Curve("Fukui-Ishibashi", (("model", "fi"),)),
                Curve("TOCA", (("model", "toca"),)),
                Curve("Emmerich-Rank", (("model", "er"),)),
            ),
        ),
        plots=("kq", "kv"),
    ),
    _both_branches(
        "hs",
        600,
        "Helbing-Schreckenberg: both branches of the fundamental diagram",
        "Helbing and Schreckenberg 1999 at their parameters (2.5 m cells, vehicles of 2 cells, vmax = 15, "
        "p = 0.001, lambda = 1/1.3), K = 600, from a homogeneous start and from a compact jam.",
    ),
    _both_branches(
        "bl",
        1500,
        "Brake-light model: both branches of the fundamental diagram",
        "Knospe et al. 2000 at their parameters (1.5 m cells, vehicles of 5 cells, vmax = 20, p_b = 0.94, "
        "p0 = 0.5, p = 0.1, h = 6, gap security 7), K = 1500, from a homogeneous start and from a compact jam.",
    ),
    _both_branches(
        "kkw",
        4500,
        "Kerner-Klenov-Wolf: free flow, synchronised flow and jams",
        "Kerner, Klenov and Wolf 2002 at their parameters (0.5 m cells, vehicles of 15 cells, vfree = 60, "
        "k = 2.55, p = 0.04, p0 = 0.425, p_a1 = 0.2, p_a2 = 0.052, v_p = 28), K = 4500: the homogeneous start "
        "keeps free and synchronised flow over a wide range of densities (the 2D region of states), the "
        "compact jam gives the lower branch.",
    ),
    Experiment(
        "kkw-tx",
        "Kerner-Klenov-Wolf: a time-space diagram of synchronised flow",
        Kind.TIMESPACE,
        "KKW at its parameters, K = 4500 (2.25 km), k = 0.02 per cell (40 vehicles/km; kkw-fd: between the "
        "branches) from a homogeneous start at vfree: the flow synchronises at about 29 cells/step "
        "(52 km/h), near v_p, and stays free of standstill, where a compact jam at this density "
        "keeps a wide moving jam.",
        timespace=(
            TimeSpaceRun(
                "KKW, 90 vehicles on 2.25 km",
                models.get("kkw").create(4500, vehicles=90, init="homogeneous", seed=3),
                rows=580,
                transient=600,
            ),
        ),
        plots=("tx",),
    ),
)

# -- bottlenecks (engine.models.road) ---------------------------------------------------------------------
_LIGHT = TrafficLight(150, red=60, green=90)
_BOTTLENECK_FIGURES = (
    Experiment(
        "light-tx",
        "A queue behind a traffic light: it forms on red and dissolves on green",
        Kind.TIMESPACE,
        "A traffic light at cell 150 (red 60 s, green 90 s) on a ring of K = 300 at k = 0.15, from a random "
        "start after 300 s: the STCA (p = 0.2) and the VDR-TCA (p0 = 0.5, p = 0.2), whose slow-to-start "
        "rule discharges the queue more slowly, so that it is still there when the light turns red again.",
        timespace=(
            TimeSpaceRun("STCA, p = 0.2", _zoo("stca", 300, p=0.2).with_changes(vehicles=45, seed=2),
                         rows=580, transient=300, road=Road(light=_LIGHT)),  # fmt: skip
            TimeSpaceRun("VDR-TCA, p0 = 0.5, p = 0.2", _params(300, 0.5, 0.2, vehicles=45, seed=2),
                         rows=580, transient=300, road=Road(light=_LIGHT)),  # fmt: skip
        ),
        plots=("tx",),
    ),
    Experiment(
        "zone-tx",
        "A jam at a slow zone: vehicles queue where the speed limit starts",
        Kind.TIMESPACE,
        "The STCA (p = 0.1) on K = 300 at k = 0.2 with a slow zone at cells 150-199 (vmax 2): upstream of it "
        "a dense queue, inside it slow flow at the zone's capacity, downstream free flow.",
        timespace=(
            TimeSpaceRun("STCA, p = 0.1, zone 150-199 at vmax 2", _zoo("stca", 300, p=0.1).with_changes(vehicles=60, seed=4),
                         rows=580, transient=300, road=Road(zone=SlowZone(150, 200, 2))),  # fmt: skip
        ),
        plots=("tx",),
    ),
)

_OPEN_ROAD_FIGURES = (
    Experiment(
        "open-tx",
        "An open road: vehicles enter, and a jam grows back from a half-blocked exit",
        Kind.TIMESPACE,
        "The STCA (vmax = 5, p = 0.25) on an open road of L = 300 cells from empty: vehicles enter with "
        "alpha = 0.5 a step (at vmax) and leave past the last cell, the exit blocked with probability "
        "1 - beta = 0.8 a step (docs/conventions.md, \"Open roads\"). The free flow fills the road, then a jam "
        "grows back from the exit: the high-density phase.",
        timespace=(
            TimeSpaceRun("STCA, alpha = 0.5, beta = 0.2", _zoo("stca", 300, p=0.25).with_changes(vehicles=0, seed=3),
                         rows=580, road=Road(ends=OpenEnds(0.5, 0.2))),  # fmt: skip
        ),
        plots=("tx",),
    ),
    Experiment(
        "onramp-tx",
        "An on-ramp on an open road: the merging vehicles hold the traffic back upstream of it",
        Kind.TIMESPACE,
        "The STCA (vmax = 5, p = 0.25) on an open road of L = 300 cells with alpha = 0.5, beta = 1 and an "
        "on-ramp over cells 200-219 where a vehicle merges with probability 0.3 a step (Diedrich, Santen, "
        "Schadschneider, Zittartz 2000): downstream of the ramp the road is at capacity, upstream a "
        "congested region holds the inflow at the plateau left by the ramp's merges.",
        timespace=(
            TimeSpaceRun("STCA, alpha = 0.5, on-ramp 200-219 at 0.3",
                         _zoo("stca", 300, p=0.25).with_changes(vehicles=0, seed=3), rows=580, transient=600,
                         road=Road(ends=OpenEnds(0.5, 1.0), on_ramp=OnRamp(200, 220, 0.3))),  # fmt: skip
        ),
        plots=("tx",),
    ),
    Experiment(
        "onramp-plateau",
        "The on-ramp's plateau: past some inflow the current upstream of the ramp no longer grows",
        Kind.FUNDAMENTAL,
        "The STCA (vmax = 5, p = 0.25) on an open road of L = 600 cells, beta = 1, an on-ramp over cells "
        "400-419 where a vehicle merges with probability 0.2 a step, swept over the entry rate alpha: the "
        "current upstream of the ramp (the entries at the road's start) grows with alpha until the ramp's "
        "merges fill what the road downstream carries, then stays at that plateau (Diedrich, Santen, "
        "Schadschneider, Zittartz 2000); the mean density jumps there, as the congestion the ramp holds "
        "back fills the road upstream.",
        sweep=SweepSpec(
            _zoo("stca", 600, p=0.25, seed=8), (0,), Measurement(transient=12_000, steps=20_000, distributions=False),
            road=Road(ends=OpenEnds(0.5, 1.0), on_ramp=OnRamp(400, 420, 0.2)), rate="alpha",
            rates=tuple(round(0.05 * i, 2) for i in range(1, 21)),
        ),  # fmt: skip
        plots=("kq", "kv"),
    ),
    Experiment(
        "open-tasep-tx",
        "The TASEP on an open road at alpha = beta = 1: the maximal-current phase",
        Kind.TIMESPACE,
        "The random-sequential TASEP on an open road of L = 200 cells, alpha = beta = 1, from an empty road after "
        "2000 steps: the bulk at density 1/2 and the current J = (L + 2) / (2 (2L + 1)), about 1/4 (Derrida, "
        "Evans, Hakim and Pasquier 1993), the density falling from the entry to the exit.",
        timespace=(
            TimeSpaceRun("TASEP, alpha = beta = 1", _zoo("tasep", 200, seed=5), rows=580, transient=2000,
                         road=Road(ends=OpenEnds(1.0, 1.0))),  # fmt: skip
        ),
        plots=("tx",),
    ),
    Experiment(
        "open-nasch-tx",
        "The Nagel-Schreckenberg model (vmax = 5) on an open road",
        Kind.TIMESPACE,
        "The STCA (NaSch, vmax = 5, p = 0.25) on an open road of L = 400 cells, alpha = beta = 1, vehicles "
        "entering at vmax (Cheybani, Kertesz and Schreckenberg 2000), from an empty road after 1000 steps: "
        "the maximal-current phase, whose current is the ring's capacity at the same p.",
        timespace=(
            TimeSpaceRun("STCA, p = 0.25, alpha = beta = 1", _zoo("stca", 400, p=0.25, seed=6), rows=580,
                         transient=1000, road=Road(ends=OpenEnds(1.0, 1.0))),  # fmt: skip
        ),
        plots=("tx",),
    ),
)

EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            "tx-normal",
            "Time-space diagram under normal conditions: a compact jam forms",
            Kind.TIMESPACE,
            "Fig. 2: p0 = 0.5, p = 0.01, K = 300 at the critical density; a homogeneous start "
            "breaks down into a compact jam surrounded by free flow. The breakdown of this "
            "metastable state is a rare event (for most seeds it comes after the 580 steps "
            "shown); seed 1208 is one where it comes early, at step 24.",
            timespace=(
                TimeSpaceRun(
                    "p0 = 0.5, p = 0.01, k = 1/6",
                    _params(300, 0.5, 0.01, init="homogeneous", vehicles=50, seed=1208),
                ),
            ),
            plots=("tx",),
        ),
        Experiment(
            "fd-normal",
            "(k,q) fundamental diagram with both hysteresis branches (normal conditions)",
            Kind.FUNDAMENTAL,
            "Fig. 3: p0 = 0.5, p = 0.01, K = 1000; the free-flow branch from a homogeneous start, "
            "the congested branch from a compact superjam; capacity drop and hysteresis.",
            sweep=SweepSpec(
                _params(1000, 0.5, 0.01),
                _GRID_1000,
                _FD,
                curves=(
                    Curve("Homogeneous state", (("init", "homogeneous"),)),
                    Curve("Superjam", (("init", "jam"),)),
                ),
            ),
            plots=("kq", "kv"),
        ),
        Experiment(
            "hist-normal",
            "Speed, space-gap and time-gap distributions over all densities (normal conditions)",
            Kind.DISTRIBUTIONS,
            "Figs. 4-6: p0 = 0.5, p = 0.01, K = 300, 150 densities, T0 = 500, T = 5e4, random "
            "start; sections at k = 0.1325 and k = 0.4. (A random start puts the capacity drop "
            "near k = 0.135 with a median time gap of 1.2 s there, as the paper reports; a "
            "homogeneous start would stay metastable up to k = 1/6 with a median of 1.0 s.)",
            sweep=SweepSpec(_params(300, 0.5, 0.01), _GRID_300, _HIST),
            plots=("speed", "space_gap", "time_gap"),
            sections=(0.1325, 0.4),
        ),
        Experiment(
            "tx-p-ramp",
            "Time-space diagram while p rises from 0 to 1",
            Kind.TIMESPACE,
            "Fig. 7: p0 = 0, K = 300, k = 0.1667, p ramped linearly from 0 to 1 over the 580 "
            "steps shown; backward waves slow down, stand still near p = 0.5, then move forward.",
            timespace=(
                TimeSpaceRun(
                    "p0 = 0, p: 0 -> 1, k = 0.1667",
                    _params(
                        300, 0.0, 0.0, init="homogeneous", vehicles=50, ramp=NoiseRamp(0.0, 1.0, duration=580)
                    ),
                ),
            ),
            plots=("tx",),
        ),
        Experiment(
            "fd-initial",
            "Light densities: homogeneous versus random start (p0 = 0, p = 1)",
            Kind.FUNDAMENTAL,
            "Fig. 8: p0 = 0, p = 1, K = 1000, k in [0, 1/3]; vmax = 3, 4, 5 from a homogeneous "
            "start (all at vmax - 1) and vmax = 5 from a random start (all at the slowest speed).",
            sweep=SweepSpec(
                _params(1000, 0.0, 1.0),
                _GRID_INITIAL,
                _FD,
                curves=(
                    Curve("vmax = 5 (homog.)", (("vmax", 5), ("init", "homogeneous"))),
                    Curve("vmax = 4 (homog.)", (("vmax", 4), ("init", "homogeneous"))),
                    Curve("vmax = 3 (homog.)", (("vmax", 3), ("init", "homogeneous"))),
                    Curve("vmax = 5 (random)", (("vmax", 5), ("init", "random"))),
                ),
            ),
            plots=("kq",),
        ),
        Experiment(
            "fd-p-family",
            "(k,q) and (k,v) for p = 0 .. 1 with regions I-IV (p0 = 0)",
            Kind.FUNDAMENTAL,
            "Figs. 9-10: p0 = 0, vmax = 5, K = 1000, random start; at p = 1 four regions appear, "
            "with transitions at k = 1/3, 0.4 and 2/3.",
            sweep=SweepSpec(
                _params(1000, 0.0, 1.0),
                _GRID_1000,
                _FD,
                curves=_curves("p", _P_FAMILY, lambda p: f"p = {p:.2f}"),
            ),
            plots=("kq", "kv"),
        ),
        Experiment(
            "hist-extreme",
            "Speed, space-gap and time-gap distributions over all densities (p0 = 0, p = 1)",
            Kind.DISTRIBUTIONS,
            "Figs. 11-13: p0 = 0, p = 1, K = 300, 150 densities, T0 = 500, T = 5e4, random start; "
            "plateaus in regions I, III and IV.",
            sweep=SweepSpec(_params(300, 0.0, 1.0), _GRID_300, _HIST),
            plots=("speed", "space_gap", "time_gap"),
            sections=(0.2, 0.5),
        ),
        Experiment(
            "tx-regions",
            "Time-space diagrams of the four regimes FFT, DCT, DAT, HCT and their transitions",
            Kind.TIMESPACE,
            "Figs. 14-17: p0 = 0, p = 1, K = 300, random start, after a transient of 1000 steps.",
            timespace=tuple(
                TimeSpaceRun(label, _params(300, 0.0, 1.0, vehicles=n), transient=1000)
                for label, n in _REGION_DENSITIES
            ),
            plots=("tx",),
        ),
        Experiment(
            "fd-vmax-family",
            "(k,q) and (k,v) for vmax = 1, 2, 5 (p0 = 0, p = 0.9)",
            Kind.FUNDAMENTAL,
            "Figs. 18-19: p0 = 0, p = 0.9, K = 1000; with vmax = 1 the first transition moves "
            "to k = 2/3 and the others vanish.",
            sweep=SweepSpec(
                _params(1000, 0.0, 0.9),
                _GRID_1000,
                _FD,
                curves=_curves("vmax", (1, 2, 5), lambda v: f"vmax = {v}"),
            ),
            plots=("kq", "kv"),
        ),
        Experiment(
            "m1",
            "Order parameter M1 (nearest-neighbour correlation) against density",
            Kind.ORDER,
            "Fig. 20: (p0, p) = (0.5, 0.01) and (0, 1), K = 300, T0 = 1e3, T = 1e5, random start.",
            sweep=SweepSpec(
                _params(300, 0.0, 1.0),
                _GRID_300,
                _ORDER,
                curves=(
                    Curve("p0 = 0.5  p = 0.01", (("p0", 0.5), ("p", 0.01))),
                    Curve("p0 = 0.0  p = 1.00", (("p0", 0.0), ("p", 1.0))),
                ),
            ),
            plots=("m1",),
        ),
        Experiment(
            "m2",
            "Order parameter M2 (variance of local densities) against density",
            Kind.ORDER,
            "Fig. 21: p0 = 0, p = 0.1 .. 1, K = 300, L = 10 segments, T0 = 1e3, T = 1e5, random "
            "start; at p = 1, M2 drops to zero at every transition.",
            sweep=SweepSpec(
                _params(300, 0.0, 1.0),
                _GRID_300,
                _ORDER,
                curves=_curves("p", _M2_FAMILY, lambda p: f"p = {p:.2f}"),
            ),
            plots=("m2",),
        ),
        *_MODEL_FIGURES,
        *_BOTTLENECK_FIGURES,
        *_OPEN_ROAD_FIGURES,
    )
}


def get(name: str) -> Experiment:
    """The experiment called ``name``; ``KeyError`` with the list of names otherwise."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise KeyError(f"unknown figure {name!r}; known: {', '.join(EXPERIMENTS)}") from None


@dataclass
class TimeSpaceResult:
    run: TimeSpaceRun
    diagram: np.ndarray  # uint8[rows, K]: 0 empty, 1 + v vehicle
    first_step: int


@dataclass
class ExperimentResult:
    experiment: Experiment
    sweep: SweepResult | None = None
    timespace: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        done_ts = len(self.timespace) == len(self.experiment.timespace)
        return done_ts and (self.sweep is None or self.sweep.complete)


def time_space(ts: TimeSpaceRun, should_stop=None) -> TimeSpaceResult:
    """Compute one time-space diagram."""
    res = run(
        ts.params,
        Measurement(transient=ts.transient, steps=ts.rows, segments=1),
        history_rows=ts.rows,
        should_stop=should_stop,
        road=ts.road,
    )
    return TimeSpaceResult(ts, res.history, ts.transient + 1)


def compute(
    experiment: Experiment,
    *,
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    on_point=None,
    backend=None,
) -> ExperimentResult:
    """Compute every run of an experiment (callbacks as in :func:`engine.sweep.runner.run_sweep`).

    ``backend``: an :class:`engine.compute.backends.Backend` the sweep runs on (then ``threads`` is
    not used); by default the local thread pool. The time-space runs stay in this process."""
    out = ExperimentResult(experiment)
    for ts in experiment.timespace:
        try:
            out.timespace.append(time_space(ts, should_stop))
        except Cancelled:
            return out
    if experiment.sweep is not None:
        callbacks = {"progress": progress, "should_stop": should_stop, "on_point": on_point}
        if backend is not None:
            out.sweep = backend.run(experiment.sweep, **callbacks)
        else:
            out.sweep = run_sweep(experiment.sweep, threads=threads, **callbacks)
    return out
