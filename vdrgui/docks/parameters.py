"""The parameter dock: every parameter of the live model as a field, validated by the engine.

The fields are the engine's schema (``vdrgui.docks.forms.form_fields("live")``): each is a line edit
or a choice, and the engine's :class:`~engine.schema.ParameterError` names the parameter, whose
reason is shown under the field that answers for it. Fields marked live (the noise: p0, p, p_v)
apply at once to the running model; everything else is collected and applies on Reset.
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from engine import models
from engine.models import ModelParameters, NoiseRamp, road_from_texts
from engine.models.road import light_text, on_ramp_text, zone_text
from engine.schema import LIVE, RING_ROAD, ROAD, ParameterError

from ..widgets.fields import Dock, DockScrollArea, FieldForm
from ..workers.live import LiveConfig
from . import forms

#: The count of vehicles is given as k or as N, whichever was edited last.
COUNTS = ("density", "vehicles")
RAMP = ("p_start", "p_end", "duration")
#: The road's fields (engine.schema.ROAD) as values_of gives them.
ROAD_FIELDS = tuple(f.name for f in ROAD)
#: What the count of vehicles means on an open road (the tips of k and N, and the note under the Road).
OPEN_COUNT_TIP = "open road: the vehicles at the start (0: an empty road); then they enter at \u03b1 and leave at \u03b2"
OPEN_NOTE = "Open road: k and N are the start's vehicles (0: an empty road); they enter at \u03b1 and leave at \u03b2."


def same_road(a, b) -> bool:
    """Whether two roads (engine.models.road.Road, None: a plain ring) are the same road."""
    return (a if a is not None and not a.empty else None) == (b if b is not None and not b.empty else None)


class ParameterDock(Dock):
    """Signals: ``noise_edited(dict)`` for live changes, ``reset_requested(LiveConfig)``,
    ``reset_refused(text)`` (what the status bar says: the reasons are under their fields)."""

    noise_edited = QtCore.Signal(dict)
    reset_requested = QtCore.Signal(object)
    reset_refused = QtCore.Signal(str)

    def __init__(self, parent=None, live_params=lambda: None, live_road=lambda: None):
        """``live_params()``: the parameters the live model runs with now (the live controller's,
        the one copy of them), or None before the first reset; ``live_road()``: the road it runs
        on (engine.models.road.Road; None or an empty Road: a plain ring)."""
        super().__init__(parent)
        body = QtWidgets.QWidget()
        self.form = QtWidgets.QFormLayout(body)
        self.form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        self.inputs = FieldForm(self.form, "field_", "error_")
        self.fields, self.errors = self.inputs.fields, self.inputs.errors
        self._model = models.DEFAULT_MODEL
        self._rows_of(self._model)
        for _, field in forms.form_fields("live", self._model):
            self._connect(self.inputs.add_field(field), field.name)
        # Under the Road choice (in its row, which every model has): what k and N mean on an
        # open road (shown for an open road only).
        self.open_note = QtWidgets.QLabel(OPEN_NOTE, objectName="openRoadNote")
        self.open_note.setWordWrap(True)
        self.open_note.setStyleSheet("color: #505050;")
        self.inputs.boxes["road"].layout().addWidget(self.open_note)
        self.pending = QtWidgets.QLabel("")
        self.pending.setObjectName("pendingLabel")
        self.pending.setStyleSheet("color: #a05a00;")
        self.pending.setWordWrap(True)
        self.reset_button = QtWidgets.QPushButton("Apply && Reset")
        self.reset_button.setObjectName("resetButton")
        self.reset_button.clicked.connect(self.request_reset)
        # "Changes apply on Reset" and Apply & Reset stay in view under the fields, which
        # scroll (as the Sweep dock's Start): a multi-cell model's rows pushed them below the fold.
        controls = QtWidgets.QWidget(objectName="parameterControls")
        pinned = QtWidgets.QVBoxLayout(controls)
        pinned.setContentsMargins(6, 4, 6, 4)
        pinned.addWidget(self.pending)
        pinned.addWidget(self.reset_button)
        self.pending.setMinimumHeight(self.pending.fontMetrics().lineSpacing())
        outer = QtWidgets.QWidget()
        column = QtWidgets.QVBoxLayout(outer)
        column.setContentsMargins(0, 0, 0, 0)
        column.setSpacing(0)
        self.scroll = DockScrollArea(body)
        column.addWidget(self.scroll, 1)
        column.addWidget(controls)
        self.setWidget(outer)
        self._live_params = live_params
        self._live_road = live_road
        #: The noise sent to the running model and not yet answered (as sent: p_by_speed, or a zoo
        #: model's live fields by name), or None: the model runs it from its next command on, so
        #: the dock compares with it meanwhile.
        self._noise_sent: dict | None = None
        self._syncing = False
        #: Which of k and N the vehicle count comes from: the one edited last (K keeps k). A value
        #: refused in it is never replaced by the other's old one.
        self._count_from = "vehicles"
        for name, source in (("density", "density"), ("vehicles", "vehicles"), ("cells", "density")):
            self.fields[name].textEdited.connect(lambda _t, s=source: setattr(self, "_count_from", s))
        self.fields["density"].editingFinished.connect(lambda: self._link("density"))
        self.fields["vehicles"].editingFinished.connect(lambda: self._link("vehicles"))
        self.fields["cells"].editingFinished.connect(lambda: self._link("density"))
        self._schedule_shown()
        self._road_shown()

    def _connect(self, widget, name: str):
        if isinstance(widget, QtWidgets.QComboBox):
            widget.currentTextChanged.connect(lambda _t, n=name: self._edited(n))
        else:
            widget.editingFinished.connect(lambda n=name: self._edited(n))

    def _rows_of(self, model_id: str):
        """Note which of ``model_id``'s fields apply at once and which are the model's."""
        schema = forms.form_fields("live", model_id)
        #: The fields that apply at once to the running model (the noise).
        self.LIVE = tuple(f.name for _, f in schema if f.live)
        self._model_fields = tuple(f.name for group, f in schema if group == "model")

    def show_model(self, model_id: str):
        """The rows of ``model_id``'s parameters (vdrgui.docks.forms.form_fields): a field both models
        have keeps a value typed in it that the new model takes, one at the old model's default
        takes the new one's (FieldForm.set_fields); k and N are made to agree again."""
        models.get(model_id)
        self._syncing = True
        try:
            self.inputs.show("model", model_id)
            if model_id != self._model:
                self._model = model_id
                self._rows_of(model_id)
                for name in self.inputs.set_fields([f for _, f in forms.form_fields("live", model_id)]):
                    self._connect(self.fields[name], name)
        finally:
            self._syncing = False
        self._schedule_shown()
        self._road_shown()
        if not self.inputs.typed_names(COUNTS):
            # Neither k nor N is the user's: the new model's own vehicle count (a preset's N = 50
            # stayed on a KKW's 4500 cells), k from it.
            default = next(f.default for _, f in forms.form_fields("live", model_id) if f.name == "vehicles")
            self.set_value("vehicles", default)
            self._count_from = "vehicles"
        self._link(self._count_from)  # the count comes from the field it came from

    def _schedule_shown(self):
        """The p schedule is the VDR-TCA's alone: for another model its choice is disabled (its
        tooltip says why) and the ramp's rows hidden; what they hold comes back with the VDR-TCA."""
        vdr = models.get(self._model).parameters is ModelParameters
        box = self.fields["schedule"]
        box.setEnabled(vdr)
        box.setToolTip(
            self.inputs.tip_of(self.inputs.schema_fields["schedule"])
            if vdr
            else f"only the VDR-TCA's p follows a schedule; {models.get(self._model).name} runs with a constant p"
        )
        ramp = vdr and self.value("schedule") == "ramp"
        for name in RAMP:
            self.inputs.row_visible(name, ramp)

    def _road_shown(self):
        """The open road's rows (alpha, beta, the entry speed, the on-ramp) only for an open
        road (on a ring, one that is refused too: the reason under it, and the row to clear),
        with the note on what k and N mean there (and their tips saying so); what the rows hold
        comes back with the open road."""
        opened = self.value("road") == "open"
        refused = getattr(self, "refused", {})  # (none yet while the dock is made)
        for name in forms.OPEN_ROAD:
            # on a ring a row shows only to say why it is refused (an on-ramp, a bad alpha)
            self.inputs.row_visible(name, opened or name in refused)
        self.open_note.setVisible(opened)
        for name in COUNTS:
            tip = self.inputs.tip_of(self.inputs.schema_fields[name])
            self.fields[name].setToolTip(f"{tip}; {OPEN_COUNT_TIP}" if opened else tip)

    # -- values ------------------------------------------------------------------------------
    def value(self, name):
        return self.inputs.value(name)

    def set_value(self, name, value):
        self._syncing = True
        try:
            self.inputs.show(name, value)
        finally:
            self._syncing = False

    @staticmethod
    def values_of(params, transient: int = 0, road=None) -> dict:
        """Every field's value for running ``params`` after ``transient`` steps on ``road``."""
        ramp = params.ramp
        ends = road.ends if road is not None else None
        return {
            "light": light_text(road.light if road else None),
            "slow_zone": zone_text(road.zone if road else None),
            "road": "open" if ends is not None else "ring",
            # a ring keeps the open road's values it had (show_params leaves them)
            **({"alpha": ends.alpha, "beta": ends.beta, "entry_speed": ends.entry_speed} if ends is not None else {}),
            "on_ramp": on_ramp_text(road.on_ramp if road else None),
            "model": models.of(params).id,
            **params.field_values(),
            "density": round(params.density, 6),
            "transient": transient,
            "schedule": "constant" if ramp is None else "ramp",
            "p_start": ramp.p_start if ramp else LIVE["p_start"].default,
            "p_end": ramp.p_end if ramp else LIVE["p_end"].default,
            "duration": ramp.duration if ramp else LIVE["duration"].default,
        }

    def bind(self, controller) -> None:
        """A noise field edited goes to the live run at once (``controller``: the
        LiveController)."""
        self.noise_edited.connect(lambda changes: controller.set_noise(**changes))

    def show_params(self, params, transient: int = 0, road="keep"):
        """Fill the fields from live parameters (after a reset or a preset, or the model's answer
        to a noise edit) and, unless ``"keep"``, the road's bottlenecks (None: none); the rows
        become those of their model."""
        self.show_model(models.of(params).id)
        values = self.values_of(params, transient, None if road == "keep" else road)
        if road == "keep":
            for name in ROAD_FIELDS:
                values.pop(name, None)
        # An answer to an earlier noise edit while a later one is on its way: the noise fields keep
        # the later one, as typed.
        in_flight = self._noise_sent is not None and any(
            getattr(params, name, None) != value for name, value in self._noise_sent.items()
        )
        if not in_flight:
            self._noise_sent = None
        for name in self.fields:
            if name not in values:
                continue
            if in_flight and name in self.LIVE:
                continue
            if name == "p" and values.get("p_by_speed") is not None:
                continue  # p_v differ: the p field keeps what it had
            if name in RAMP and params.ramp is None:
                continue  # no ramp: its fields keep what was typed
            if name == "schedule" and params.ramp is None and models.of(params).parameters is not ModelParameters:
                continue  # another model has none: the VDR-TCA's choice is kept for it
            self.set_value(name, values[name])
        self._schedule_shown()
        self._road_shown()
        self._count_from = "vehicles"  # k and N agree again
        self._clear_errors()
        self._update_pending()

    def _clear_errors(self):
        self.inputs.clear_errors()
        self.refused: dict[str, str] = {}  # the fields refused and why (validate)

    def _show_error(self, name: str, reason: str):
        self.inputs.show_refusal(name, reason, fallback="cells")

    def build(self, instead: dict[str, str] | None = None) -> tuple:
        """The parameters, transient and road (its bottlenecks, or None) in the fields (or, for
        the fields named in ``instead``, those texts); raises ParameterError naming the field."""
        instead = instead or {}

        def read(name):
            field = self.inputs.schema_fields[name]
            return field.parse(instead[name]) if name in instead else self.inputs.read(name)

        model = models.get(read("model"))
        ramp = None
        if model.parameters is ModelParameters and read("schedule") == "ramp":  # each value checked by its field, so refused under it
            p_start, p_end, duration = (LIVE[n].check(read(n)) for n in RAMP)
            ramp = NoiseRamp(p_start, p_end, duration=duration)
        given = {n: read(n) for n in self._model_fields if n not in COUNTS}
        params = model.create(**given, **{self._count_from: read(self._count_from)}, ramp=ramp)
        transient = LIVE["transient"].check(read("transient"))
        # The road: every model's open road, a bottleneck model's light and slow zone (the
        # fields another model lacks are absent).
        ring = {n: read(n) if n in self.inputs.schema_fields else "" for n in RING_ROAD}
        road = road_from_texts(
            ring["light"], ring["slow_zone"], params, **{n: read(n) for n in ROAD_FIELDS if n not in RING_ROAD}
        )
        return params, transient, road

    def validate(self) -> tuple | None:
        """Build and show the reason next to every offending field; None if one is invalid.

        The engine names one field per refusal: that field is then read as the running model
        has it (its default before the model runs), and the rest is built again, until no new
        field is refused."""
        self._clear_errors()
        refused: dict[str, str] = {}
        instead: dict[str, str] = {}
        while True:
            try:
                built = self.build(instead)
            except ParameterError as exc:
                if exc.name in refused:
                    refused.setdefault(exc.name, exc.reason)
                    break
                refused[exc.name] = exc.reason
                instead.update(self._live_texts(self._fields_of(exc.name)))
                continue
            break
        for name, reason in refused.items():
            self._show_error(name, reason)
        self.refused = refused
        self._road_shown()
        return None if refused else built

    def _fields_of(self, name: str) -> tuple[str, ...]:
        """The fields an error of the engine's ``name`` is about (k and N go together)."""
        fields = self.inputs.answering(name)
        return COUNTS if set(fields) & set(COUNTS) else fields

    def _live_texts(self, fields) -> dict[str, str]:
        """The running model's values of ``fields``, as the fields would show them."""
        live = self._live_params()
        schema = self.inputs.schema_fields
        if live is None:  # (the engine not started yet) the defaults stand in
            return {f: schema[f].text(schema[f].default) for f in fields if f in schema}
        values = self.values_of(live)
        values["transient"] = LIVE["transient"].default
        values["density"] = live.density  # whole, not as shown: N follows from it
        # A field the running model lacks (the dock shows another model) stands in with its default,
        # so that the next refusal is found too.
        return {
            f: repr(values[f]) if f == "density" else schema[f].text(values[f] if f in values else schema[f].default)
            for f in fields
            if f in values or f in schema
        }

    # -- reactions ---------------------------------------------------------------------------
    def _link(self, source: str):
        """Keep k and N consistent: the edited one wins. Leaving a field that was not edited
        last (focus passing through N after k was typed) changes nothing: a refused k stays."""
        if self._syncing or source != self._count_from:
            return
        try:
            model = models.get(self.inputs.read("model"))
            p = model.create(self.inputs.read("cells"), **{source: self.inputs.read(source)})
            other = "vehicles" if source == "density" else "density"
            self.set_value(other, self.values_of(p)[other])
        except ParameterError as exc:
            self._clear_errors()
            self._show_error(exc.name, exc.reason)

    def _edited(self, name: str):
        if self._syncing:
            return
        if name == "model":
            self.show_model(self.value("model"))
        if name == "schedule":
            self._schedule_shown()
        built = self.validate()  # (shows the open road's rows for the road chosen)
        if built is None:
            return
        params = built[0]
        live = self._model_params()
        if name in self.LIVE and live is not None and models.of(params) is models.of(live):
            changes = self._noise_changes(params, live)
            if changes:
                # The model answers with its new parameters (noise_changed), shown here.
                self._noise_sent = changes
                self.noise_edited.emit(changes)
        self._update_pending()

    @staticmethod
    def _noise_changes(params, live) -> dict:
        """The live fields of ``params`` that differ from the running model's, as
        Simulation.set_noise takes them: the VDR-TCA's noise as p_by_speed (at the same vmax),
        another model's by name."""
        if isinstance(params, ModelParameters):
            same = params.vmax == live.vmax and params.p_by_speed != live.p_by_speed
            return {"p_by_speed": params.p_by_speed} if same else {}
        fields = models.of(params).fields
        return {
            f.name: getattr(params, f.name)
            for f in fields
            if f.live and getattr(params, f.name) != getattr(live, f.name)
        }

    def _model_params(self):
        """The parameters the live model runs with once it has taken the noise sent to it."""
        live = self._live_params()
        if live is None or self._noise_sent is None:
            return live
        try:
            return live.with_changes(**self._noise_sent)
        except ParameterError:  # sent for parameters the model no longer has (vmax changed)
            return live

    def _update_pending(self):
        built = None
        try:
            built = self.build()
        except ParameterError:
            pass
        live = self._model_params()
        pending = built is not None and live is not None and (built[0] != live or not same_road(built[2], self._live_road()))
        self.pending.setText("Changes apply on Reset (R)." if pending else "")

    def request_reset(self):
        built = self.validate()
        if built is None:
            n = len(self.refused)
            self.reset_refused.emit(f"Reset refused: {n} field{'s need' if n != 1 else ' needs'} correcting (in the Parameters dock)")
            return
        params, transient, road = built
        self._noise_sent = None  # the reset brings the fields' noise, the answer shows it
        self.reset_requested.emit(LiveConfig(params, transient, road=road))
