"""The Phase diagram dock: a grid over two parameters, each cell a density sweep from each start
(engine.sweep.phase), and the Start / Cancel controls with progress and remaining time. The fields are
the engine's schema (``vdrgui.docks.forms.form_fields("phase")``, through
:class:`~vdrgui.docks.form_dock.FormDock`, as in the Sweep dock); a refusal appears under its field.
"""

from __future__ import annotations

from PySide6 import QtCore

from engine import models
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.schema import MEASUREMENT, SWEEP
from engine.sweep.phase import Axis, PhaseSpec, parse_axis, parse_branches
from engine.sweep.spec import density_grid, vehicles_for_densities

from .form_dock import FormDock, shown_measurement

#: The Presets menu's phase diagram (``vdrgui --preset phase-p0-p``).
PRESET_NAME = "phase-p0-p"


def preset_spec() -> PhaseSpec:
    """Presets → Phase diagram (p0 × p): 6 × 6 cells of the VDR-TCA on K = 300, each a sweep of
    30 densities (k = 1/30 … 1) from a homogeneous start and from a jam, T0 = 500, T = 2000: about
    10 s on two cores."""
    base = ModelParameters.create(300, vehicles=0, seed=0)
    return PhaseSpec(
        base,
        vehicles_for_densities("0.03333:1:30", 300),
        parse_axis("p0=0:1:6"),
        parse_axis("p=0:1:6"),
        Measurement(transient=500, steps=2000),
    )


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

    def _parts(self):
        """The fields read and checked, as PhaseSpec's parts: (base, vehicles, x, y, measurement,
        branches); raises ParameterError."""
        read = self.inputs.read
        model = models.get(read("model"))
        base = model.create(**{n: read(n) for n in self._model_fields}, vehicles=0)
        x, y = parse_axis(read("x_axis"), "x_axis"), parse_axis(read("y_axis"), "y_axis")
        branches = parse_branches(read("branches"))
        vehicles = vehicles_for_densities(read("densities"), base.cells)
        measurement = Measurement(**{f.name: read(f.name) for f in MEASUREMENT if f.name in self.fields})
        return base, vehicles, x, y, measurement, branches

    def build(self) -> PhaseSpec:
        base, vehicles, x, y, measurement, branches = self._parts()
        read = self.inputs.read
        return PhaseSpec(
            base, vehicles, x, y, measurement, branches=branches, replicas=read("replicas"),
            tolerance=read("tolerance"), kernel=read("kernel"),
        )  # fmt: skip

    def estimate(self) -> dict | None:
        """From the fields' sizes alone: a valid grid may have 200,000 runs, too many to build as
        one types."""
        from engine.sweep.runner import estimate_sizes

        _base, vehicles, x, y, measurement, branches = self._parts()
        replicas = SWEEP["replicas"].check(self.inputs.read("replicas"))
        return estimate_sizes(len(x.values) * len(y.values) * len(branches), vehicles, measurement, replicas)

    def show_spec(self, spec: PhaseSpec) -> None:
        """Fill the fields from a phase diagram (the preset)."""
        self.show_base(spec.base)
        self._set("x_axis", axis_text(spec.x))
        self._set("y_axis", axis_text(spec.y))
        self._set("branches", ",".join(spec.branches))
        cells = spec.base.cells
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


