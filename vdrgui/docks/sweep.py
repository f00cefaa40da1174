"""The sweep dock: what to sweep (experiment, model, lattice, noise, densities, families,
measurement), where the runs go (its Compute section, :class:`~vdrgui.docks.compute.Compute`),
and the Start / Cancel controls with progress and remaining time. The fields are the engine's
schema (``vdrgui.docks.forms.form_fields("sweep")``, through :class:`~vdrgui.docks.form_dock.FormDock`,
and the ``COMPUTE`` group); values are validated by the engine and its reason appears under the field that answers for it.
"""

from __future__ import annotations

from PySide6 import QtCore

from engine import Kind, models
from engine.measure.measurement import Measurement
from engine.models.road import parse_road
from engine.schema import MEASUREMENT, ParameterError
from engine.sweep.spec import (
    SweepSpec,
    density_grid,
    families_text,
    parse_families_text,
    parse_rates,
    parse_vehicles,
    vehicles_for_densities,
    with_model_defaults,
)

from ..widgets.notes import WrappedNote
from .compute import Compute
from .form_dock import FormDock, shown_measurement


class SweepDock(FormDock):
    """Signals: ``start_requested(spec, kind)`` and ``cancel_requested()``.

    ``settings``: the app's QSettings, where the Compute setting is read from and kept (None: the
    defaults, kept nowhere)."""

    start_requested = QtCore.Signal(object, str)

    def __init__(self, parent=None, settings=None):
        super().__init__("sweep", "sweep", parent)
        # An order-parameter sweep shows M1 and M2 only: by default it skips the distributions.
        self.fields["kind"].currentIndexChanged.connect(
            lambda: self.inputs.show("distributions", self.value("kind") != Kind.ORDER)
        )
        self.fields["road"].currentIndexChanged.connect(lambda _i: self._road_rows())
        self._road_rows()
        self.compute = Compute(settings, reveal=self.scroll.ensureWidgetVisible)
        self.add_section(self.compute)
        # Beside the families: what a family over models runs each model with.
        self.families_note = WrappedNote("", objectName="sweepFamiliesNote")
        self.families_note.setStyleSheet("color: #505050;")
        self.families_note.hide()
        self.inputs.boxes["families"].layout().addWidget(self.families_note)
        self.fields["families"].textEdited.connect(lambda _t: self.note_families())
        self.fields["model"].currentIndexChanged.connect(lambda _i: self.note_families())
        for name in self._model_fields:
            if hasattr(self.fields[name], "textEdited"):
                self.fields[name].textEdited.connect(lambda _t: self.note_families())
        self.note_families()

    def sweep_not_started(self) -> None:
        """A sweep asked for while the Compute setting is refused (the reason is under its field)."""
        self.raise_()
        if not self.cancel_button.isEnabled():  # (a sweep running goes on, its progress shown)
            self._where, self._notice = "", ""
            self._status("not started: the Compute setting is refused (the reason is under its field)")

    def shutdown(self) -> None:
        """Wait for a connection check still asking (the window is closing)."""
        self.compute.shutdown()

    # -- fields ------------------------------------------------------------------------------
    def show_spec(self, spec: SweepSpec, kind: str):
        """Fill the fields from a sweep (a preset or a re-opened result)."""
        b = spec.base
        self._set("kind", kind)
        self.show_base(b)
        # Evenly spread counts as START:STOP:COUNT (when that gives exactly these counts back),
        # which fits the field: a list of 100 counts does not.
        ends = spec.road.ends if spec.open else None
        self._set("road", "open" if ends is not None else "ring")
        if ends is not None:
            self._set("alpha", ends.alpha)
            self._set("beta", ends.beta)
        for rate in ("alpha", "beta"):
            values = spec.rates if spec.rate == rate else ()
            self._set(f"{rate}s", ",".join(f"{v:g}" for v in values))
        if spec.rate is not None:  # an open road's points: the rates; its start, one count
            self._set("vehicles", "" if set(spec.vehicles) == {0} else ",".join(str(n) for n in dict.fromkeys(spec.vehicles)))
        else:
            grid = density_grid(spec.vehicles, b.cells)
            self._set("densities", grid or "")
            self._set("vehicles", "" if grid else ",".join(str(n) for n in spec.vehicles))
        text = families_text(spec.curves)
        self._set("families", text)
        # Unless the field is edited, the sweep keeps these curves as they are (with their labels).
        self._shown_curves = (text, spec.curves)
        for field in MEASUREMENT:
            self._set(field.name, shown_measurement(spec.measurement, field.name, b.cells))
        self._set("replicas", spec.replicas)
        self._set("kernel", spec.kernel)
        self._clear_errors()

    def _road_rows(self) -> None:
        """A ring's points (its densities) on a ring, an open road's (the rates it sweeps, the
        fixed one) on an open road; the vehicles stay (an open road's start)."""
        opened = self.value("road") == "open"
        self.inputs.row_visible("densities", not opened)
        for name in ("alphas", "betas", "alpha", "beta"):
            self.inputs.row_visible(name, opened)

    def _typed_model_fields(self) -> frozenset[str]:
        return self.inputs.typed_names(self._model_fields)

    def note_families(self) -> None:
        """Say beside the families field what a family over models runs each model with (each
        model's own defaults for the parameters not typed: engine.sweep.spec.with_model_defaults)."""
        text = ""
        try:
            curves = parse_families_text(self.value("families"))
            base = models.get(self.value("model")).create(vehicles=0)
        except ParameterError:
            curves, base = (), None
        if any("model" in dict(c.changes) for c in curves):
            typed = sorted(self._typed_model_fields())
            parts = []
            for model in dict.fromkeys(dict(c.changes).get("model") for c in curves):
                defaults = models.own_defaults(base, model, typed) if model else {}
                if defaults:
                    own = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in defaults.items())
                    parts.append(f"{models.get(model).name} {own}")
            text = "Each model runs at its own defaults for what you did not type"
            if typed:
                text += f" (typed, so kept: {', '.join(typed)})"
            text += (": " + "; ".join(parts)) if parts else "."
        self.families_note.setText(text)
        self.families_note.setVisible(bool(text))

    def build(self) -> tuple[SweepSpec, str]:
        read = self.inputs.read
        model = models.get(read("model"))
        base = model.create(**{n: read(n) for n in self._model_fields}, vehicles=0)
        road = parse_road("", "", road=read("road"), alpha=read("alpha"), beta=read("beta"))  # (checked by SweepSpec)
        rate, rates = self._rates(road)
        if read("vehicles"):
            vehicles = parse_vehicles(read("vehicles"), base.cells)
        elif rate is not None:
            vehicles = (0,)  # an open road's start: empty
        else:
            vehicles = vehicles_for_densities(read("densities"), base.cells)
        fam_text = read("families")
        shown = getattr(self, "_shown_curves", None)
        if shown is not None and fam_text == shown[0]:
            curves = shown[1]
        else:  # a family over models: each model's defaults for what was not typed
            curves = with_model_defaults(parse_families_text(fam_text), base, self._typed_model_fields())
        measurement = Measurement(**{f.name: read(f.name) for f in MEASUREMENT})
        if read("kind") == Kind.DISTRIBUTIONS and not measurement.distributions:
            raise ParameterError("distributions", "a distributions sweep needs them measured")
        if rate is not None and read("kind") != Kind.FUNDAMENTAL:
            raise ParameterError("kind", "an open road's sweep is a fundamental one: J and the density against the rate")
        spec = SweepSpec(
            base, vehicles, measurement, curves=curves, replicas=read("replicas"), kernel=read("kernel"), road=road,
            rate=rate, rates=rates,
        )  # fmt: skip
        return spec, read("kind")

    def _rates(self, road) -> tuple[str | None, tuple]:
        """The rate an open road's sweep sweeps and its values (the Entry rates α field, or the
        exit rates β); on a ring none (a rate typed there is refused under its field)."""
        read = self.inputs.read
        given = [rate for rate in ("alpha", "beta") if read(f"{rate}s").strip()]
        if road is None or not road.open:
            if given:
                raise ParameterError(f"{given[0]}s", "sweeps the rate of an open road: choose Road: Open road")
            return None, ()
        if not given:
            raise ParameterError("alphas", "an open road's points are its entry rates (or its exit rates below)")
        if len(given) == 2:
            raise ParameterError("betas", "sweep one rate: the entry's or the exit's (clear one of the two)")
        return given[0], parse_rates(read(f"{given[0]}s"), f"{given[0]}s")

    def estimate(self) -> dict | None:
        from engine.sweep.runner import estimate

        return estimate(self.build()[0])

    def request_start(self):
        built = self.validate()
        if built is None:
            self.start_refused()
        else:
            self.start_requested.emit(*built)

