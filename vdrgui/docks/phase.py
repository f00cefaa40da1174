"""The Phase diagram dock: a grid over two parameters, each cell a density sweep from each start
(engine.sweep.phase), and the Start / Cancel controls with progress and remaining time. The fields are
the engine's schema (``vdrgui.docks.forms.form_fields("phase")``, through
:class:`~vdrgui.docks.form_dock.FormDock`, as in the Sweep dock); a refusal appears under its field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from PySide6 import QtCore

from engine import models
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.models.road import OpenEnds, Road, parse_road
from engine.schema import MEASUREMENT, PHASE, SWEEP
from engine.sweep.phase import OPEN_TOLERANCE, Axis, PhaseSpec, parse_axis, parse_branches
from engine.sweep.spec import density_grid, vehicles_for_densities

from .form_dock import FormDock, shown_measurement

#: The Presets menu's first phase diagram (``vdrgui --preset phase-p0-p``).
PRESET_NAME = "phase-p0-p"


def _p0_p() -> PhaseSpec:
    """6 × 6 cells of the VDR-TCA on K = 300, each a sweep of 30 densities (k = 1/30 … 1) from a
    homogeneous start and from a jam, T0 = 500, T = 2000: about 10 s on two cores."""
    base = ModelParameters.create(300, vehicles=0, seed=0)
    return PhaseSpec(
        base,
        vehicles_for_densities("0.03333:1:30", 300),
        parse_axis("p0=0:1:6"),
        parse_axis("p=0:1:6"),
        Measurement(transient=500, steps=2000),
    )


def _tasep_open() -> PhaseSpec:
    """11 × 11 (alpha, beta) cells of the random-sequential TASEP on an open road of L = 300, each
    one run from an empty road, T0 = 3000 (10 L: a high-density region two steps from beta = 1/2
    crosses the road at 1/2 - beta = 0.1 cells a step), T = 3000; tolerance 0.03 (the spread of J
    at this L and T is about 1 %): about 5 s on two cores. Its map shows DEHP's phases: low density
    below alpha = beta < 1/2, high density above, maximal current for alpha, beta >= 1/2."""
    base = models.get("tasep").create(300, vehicles=0, seed=0)
    return PhaseSpec(
        base, (0,), parse_axis("alpha=0:1:11"), parse_axis("beta=0:1:11"), Measurement(3000, 3000, distributions=False),
        branches=(base.init,), road=Road(ends=OpenEnds(0.5, 0.5)), tolerance=0.03,
    )  # fmt: skip


def _nasch_open() -> PhaseSpec:
    """21 × 21 (alpha, beta) cells of the NaSch model (STCA, vmax = 5, p = 0.5) on an open road of
    L = 500, vehicles entering at vmax (Cheybani, Kertész, Schreckenberg 2001), one run each from an
    empty road, T0 = 1500, T = 3000; tolerance 0.05: about 5 s on two cores. (At p = 0.25 the entry,
    a vehicle every other step at most, stays below the ring's capacity: no maximal current.)"""
    base = models.get("stca").create(500, vehicles=0, vmax=5, p=0.5, seed=0)
    return PhaseSpec(
        base, (0,), parse_axis("alpha=0:1:21"), parse_axis("beta=0:1:21"), Measurement(1500, 3000, distributions=False),
        branches=(base.init,), road=Road(ends=OpenEnds(0.5, 0.5)), tolerance=0.05,
    )  # fmt: skip


@dataclass(frozen=True)
class Preset:
    """A phase diagram of the Presets menu: its menu text, tip and spec."""

    label: str
    tip: str
    spec: Callable[[], PhaseSpec]


#: The Presets menu's phase diagrams by name (``vdrgui --preset NAME``), in the menu's order.
PRESETS = {
    PRESET_NAME: Preset(
        "Phase diagram (p0 × p)",
        "6 × 6 cells of p0 and p, each a sweep of 30 densities from a free and a jammed start (K = 300): about 10 s",
        _p0_p,
    ),
    "phase-tasep-open": Preset(
        "Phase diagram of the open TASEP (α × β)",
        "11 × 11 cells of the entry and exit rates, the random-sequential TASEP on an open road of 300 cells: the "
        "low-density, high-density and maximal-current phases; about 5 s",
        _tasep_open,
    ),
    "phase-nasch-open": Preset(
        "Phase diagram of the open NaSch road (α × β)",
        "21 × 21 cells of the entry and exit rates, the NaSch model (vmax 5, p 0.5) on an open road of 500 cells; "
        "about 5 s",
        _nasch_open,
    ),
}


def preset_spec(name: str = PRESET_NAME) -> PhaseSpec:
    """The phase diagram of the Presets menu's ``name`` (:data:`PRESETS`)."""
    return PRESETS[name].spec()


def axis_text(axis: Axis) -> str:
    """The axis as its field shows it: ``NAME=START:STOP:COUNT`` when that gives these values
    back (engine.sweep.phase.parse_axis), else ``NAME=V1,V2,...``."""
    v = axis.values
    if len(v) >= 3:
        text = f"{axis.name}={v[0]:g}:{v[-1]:g}:{len(v)}"
        try:
            if parse_axis(text).values == v:
                return text
        except ValueError:
            pass
    return axis.text


class PhaseDock(FormDock):
    """Signals: ``start_requested(spec)`` (an engine.sweep.phase.PhaseSpec) and ``cancel_requested()``."""

    start_requested = QtCore.Signal(object)

    def __init__(self, parent=None):
        # "Phase", not "Phase diagram": the four docks' tabs fit the left side of a small screen.
        super().__init__("phase", "phase", parent)
        self.fields["road"].currentIndexChanged.connect(lambda _i: self._road_changed())
        self._road_rows()

    def _road_rows(self) -> None:
        """A ring's rows (its densities and starts) on a ring, an open road's (its fixed rates)
        on an open road: an open road's cell is one run from the empty road."""
        opened = self.value("road") == "open"
        for name in ("densities", "branches"):
            if name in self.fields:
                self.inputs.row_visible(name, not opened)
        for name in ("alpha", "beta"):
            if name in self.fields:
                self.inputs.row_visible(name, opened)

    def _road_changed(self) -> None:
        """The tolerance at one road's default becomes the other's (hysteresis on a ring, the
        maximal-current phase's on an open road: engine.sweep.phase.OPEN_TOLERANCE); the rows
        follow the road (:meth:`_road_rows`)."""
        self._road_rows()
        ring, open_ = PHASE["tolerance"].default, OPEN_TOLERANCE
        now, to = (ring, open_) if self.value("road") == "open" else (open_, ring)
        try:
            if float(self.value("tolerance")) == now:
                self._set("tolerance", to)
        except ValueError:
            pass

    def _road(self):
        read = self.inputs.read
        return parse_road("", "", road=read("road"), alpha=read("alpha"), beta=read("beta"))

    def _parts(self):
        """The fields read and checked, as PhaseSpec's parts: (base, vehicles, x, y, measurement,
        branches, road); raises ParameterError. On an open road a cell is one run of an empty road
        from the model's start (the densities and the starts are a ring's)."""
        read = self.inputs.read
        model = models.get(read("model"))
        base = model.create(**{n: read(n) for n in self._model_fields}, vehicles=0)
        x, y = parse_axis(read("x_axis"), "x_axis"), parse_axis(read("y_axis"), "y_axis")
        road = self._road()
        if road is not None and road.open:
            branches, vehicles = (base.init,), (0,)
        else:
            branches = parse_branches(read("branches"))
            vehicles = vehicles_for_densities(read("densities"), base.cells)
        measurement = Measurement(**{f.name: read(f.name) for f in MEASUREMENT if f.name in self.fields})
        return base, vehicles, x, y, measurement, branches, road

    def build(self) -> PhaseSpec:
        base, vehicles, x, y, measurement, branches, road = self._parts()
        read = self.inputs.read
        return PhaseSpec(
            base, vehicles, x, y, measurement, branches=branches, replicas=read("replicas"),
            tolerance=read("tolerance"), kernel=read("kernel"), road=road,
        )  # fmt: skip

    def estimate(self) -> dict | None:
        """From the fields' sizes alone: a valid grid may have 200,000 runs, too many to build as
        one types."""
        from engine.sweep.runner import estimate_sizes

        base, vehicles, x, y, measurement, branches, road = self._parts()
        if road is not None and road.open:  # its vehicles vary: a full road's work (PointTask.work)
            vehicles = (base.cells // base.length,)
        replicas = SWEEP["replicas"].check(self.inputs.read("replicas"))
        return estimate_sizes(len(x.values) * len(y.values) * len(branches), vehicles, measurement, replicas)

    def show_spec(self, spec: PhaseSpec) -> None:
        """Fill the fields from a phase diagram (the preset)."""
        self.show_base(spec.base)
        ends = spec.road.ends if spec.open else None
        self._set("road", "open" if ends is not None else "ring")
        if ends is not None:
            self._set("alpha", ends.alpha)
            self._set("beta", ends.beta)
        self._set("x_axis", axis_text(spec.x))
        self._set("y_axis", axis_text(spec.y))
        cells = spec.base.cells
        if not spec.open:  # (an open road's one start and count are not these fields')
            self._set("branches", ",".join(spec.branches))
            grid = density_grid(spec.vehicles, cells)
            self._set("densities", grid or ",".join(f"{n / cells:.17g}" for n in spec.vehicles))
        for field in MEASUREMENT:
            if field.name in self.fields:
                self._set(field.name, shown_measurement(spec.measurement, field.name, cells))
        self._set("replicas", spec.replicas)
        self._set("tolerance", spec.tolerance)
        self._set("kernel", spec.kernel)
        self._clear_errors()

    def request_start(self):
        built = self.validate()
        if built is None:
            self.start_refused()
        else:
            self.start_requested.emit(built)

    def show_finished(self, kept: int, total: int, in_words: int = 0, cells: tuple[int, int] | None = None):
        """As the Sweep dock, and how many of the cells are done (``cells``: done, all)."""
        super().show_finished(kept, total, in_words)
        if cells is not None:
            self.status.setText(f"{self.status.text()}; {cells[0]} of {cells[1]} cells")


