"""The sweep dock: what to sweep (experiment, model, lattice, noise, densities, families,
measurement) and the Start / Cancel controls with progress and remaining time. The fields are the
engine's schema (``engine.models.form_fields("sweep")``, through :class:`~vdrgui.form_dock.FormDock`);
values are validated by the engine and its reason appears under the field that answers for it.
"""

from __future__ import annotations

from PySide6 import QtCore

from engine import Kind, models
from engine.parameters import Measurement
from engine.schema import MEASUREMENT, ParameterError
from engine.sweep.spec import (
    SweepSpec,
    density_grid,
    families_text,
    parse_families_text,
    parse_vehicles,
    vehicles_for_densities,
)

from .form_dock import FormDock


class SweepDock(FormDock):
    """Signals: ``start_requested(spec, kind)`` and ``cancel_requested()``."""

    start_requested = QtCore.Signal(object, str)

    def __init__(self, parent=None):
        super().__init__("Sweep", "sweep", "sweep", parent)
        # An order-parameter sweep shows M1 and M2 only: by default it skips the distributions.
        self.fields["kind"].currentIndexChanged.connect(
            lambda: self.inputs.show("distributions", self.value("kind") != Kind.ORDER)
        )

    def show_spec(self, spec: SweepSpec, kind: str):
        """Fill the fields from a sweep (a preset or a re-opened result)."""
        b = spec.base
        self._set("kind", kind)
        self.show_base(b)
        # Evenly spread counts as START:STOP:COUNT (when that gives exactly these counts back),
        # which fits the field: a list of 100 counts does not.
        grid = density_grid(spec.vehicles, b.cells)
        self._set("densities", grid or "")
        self._set("vehicles", "" if grid else ",".join(str(n) for n in spec.vehicles))
        text = families_text(spec.curves)
        self._set("families", text)
        # Unless the field is edited, the sweep keeps these curves as they are (with their labels).
        self._shown_curves = (text, spec.curves)
        for field in MEASUREMENT:
            self._set(field.name, getattr(spec.measurement, field.name))
        self._set("replicas", spec.replicas)
        self._clear_errors()

    def build(self) -> tuple[SweepSpec, str]:
        read = self.inputs.read
        model = models.get(read("model"))
        base = model.create(**{n: read(n) for n in self._model_fields}, vehicles=0)
        if read("vehicles"):
            vehicles = parse_vehicles(read("vehicles"), base.cells)
        else:
            vehicles = vehicles_for_densities(read("densities"), base.cells)
        fam_text = read("families")
        shown = getattr(self, "_shown_curves", None)
        if shown is not None and fam_text == shown[0]:
            curves = shown[1]
        else:
            curves = parse_families_text(fam_text)
        measurement = Measurement(**{f.name: read(f.name) for f in MEASUREMENT})
        if read("kind") == Kind.DISTRIBUTIONS and not measurement.distributions:
            raise ParameterError("distributions", "a distributions sweep needs them measured")
        spec = SweepSpec(base, vehicles, measurement, curves=curves, replicas=read("replicas"))
        return spec, read("kind")

    def request_start(self):
        built = self.validate()
        if built is not None:
            self.start_requested.emit(*built)

