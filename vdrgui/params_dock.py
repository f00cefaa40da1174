"""The parameter dock: every model parameter as a field, validated by the engine.

Each field is a line edit; the engine's :class:`~engine.parameters.ParameterError` names the
parameter, and its reason is shown under that field. Noise (p0, p, p_v) applies at once to the
running model; everything else is collected and applies on Reset.
"""

from __future__ import annotations

from PySide6 import QtCore, QtWidgets

from engine.parameters import (
    INITIAL_CONDITIONS,
    INITIAL_SPEEDS,
    NOISE_STREAMS,
    ModelParameters,
    NoiseRamp,
    ParameterError,
    parse_number,
)

from .fields import LONGEST_SEED, Dock, DockScrollArea, FieldForm
from .live import LiveConfig


class ParameterDock(Dock):
    """Signals: ``noise_edited(dict)`` for live changes, ``reset_requested(LiveConfig)``."""

    noise_edited = QtCore.Signal(dict)
    reset_requested = QtCore.Signal(object)

    LIVE = ("p0", "p", "p_by_speed")

    def __init__(self, parent=None):
        super().__init__("Parameters", parent)
        self.setObjectName("parameterDock")
        body = QtWidgets.QWidget()
        self.form = QtWidgets.QFormLayout(body)
        self.form.setFieldGrowthPolicy(QtWidgets.QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        # A narrow dock puts a field that does not fit beside its label under it.
        self.form.setRowWrapPolicy(QtWidgets.QFormLayout.RowWrapPolicy.WrapLongRows)
        self.inputs = FieldForm(self.form, "field_", "error_")
        self.fields, self.errors = self.inputs.fields, self.inputs.errors
        self._add_line("cells", "Cells K", "300", "ring length in cells (7.5 m each)")
        self._add_line("density", "Density k", "0.2", "k = N / K; edits N")
        self._add_line("vehicles", "Vehicles N", "60", "edits k")
        self._add_line("vmax", "vmax", "5", "maximum speed, cells/step")
        self._add_line("p0", "p0 (slow-to-start)", "0", "noise of stopped vehicles; applies at once")
        self._add_line("p", "p (slowdown)", "1", "noise of moving vehicles; applies at once")
        self._add_line("p_by_speed", "p_v by speed", "", "optional p_0,...,p_vmax; overrides p0 and p")
        self._add_combo("init", "Initial condition", INITIAL_CONDITIONS)
        self._add_combo("v0", "Initial speed", INITIAL_SPEEDS)
        self._add_line("seed", "Seed", "0", "0 <= seed < 2^64", fit=LONGEST_SEED)
        self._add_combo("rng", "Random stream", NOISE_STREAMS)
        self._add_line("transient", "Transient T0", "0", "steps run before the display starts")
        self._add_combo("schedule", "p schedule", ("constant", "ramp"))
        self._add_line("p_start", "ramp p start", "0", "")
        self._add_line("p_end", "ramp p end", "1", "")
        self._add_line("duration", "ramp over T steps", "580", "")
        self.pending = QtWidgets.QLabel("")
        self.pending.setObjectName("pendingLabel")
        self.pending.setStyleSheet("color: #a05a00;")
        self.form.addRow(self.pending)
        self.reset_button = QtWidgets.QPushButton("Apply && Reset")
        self.reset_button.setObjectName("resetButton")
        self.reset_button.clicked.connect(self.request_reset)
        self.form.addRow(self.reset_button)
        self.setWidget(DockScrollArea(body))
        self._live_params: ModelParameters | None = None
        self._syncing = False
        #: Which of k and N the vehicle count comes from: the one edited last (K keeps k). A value
        #: refused in it is never replaced by the other's old one.
        self._count_from = "vehicles"
        for name, source in (("density", "density"), ("vehicles", "vehicles"), ("cells", "density")):
            self.fields[name].textEdited.connect(lambda _t, s=source: setattr(self, "_count_from", s))
        self.fields["density"].editingFinished.connect(lambda: self._link("density"))
        self.fields["vehicles"].editingFinished.connect(lambda: self._link("vehicles"))
        self.fields["cells"].editingFinished.connect(lambda: self._link("density"))
        self.fields["schedule"].currentTextChanged.connect(self._schedule_shown)
        self._schedule_shown()

    # -- building ----------------------------------------------------------------------------
    def _add_line(self, name, label, default, tip, fit=""):
        edit = self.inputs.line(name, label, default, tip, fit)
        edit.editingFinished.connect(lambda n=name: self._edited(n))

    def _add_combo(self, name, label, choices):
        combo = self.inputs.combo(name, label, choices)
        combo.currentTextChanged.connect(lambda _t, n=name: self._edited(n))

    def _schedule_shown(self):
        ramp = self.value("schedule") == "ramp"
        for name in ("p_start", "p_end", "duration"):
            self.inputs.row_visible(name, ramp)

    # -- values ------------------------------------------------------------------------------
    def value(self, name):
        return self.inputs.value(name)

    def set_value(self, name, value):
        self._syncing = True
        try:
            self.inputs.set(name, value)
        finally:
            self._syncing = False

    def show_params(self, params: ModelParameters, transient: int = 0):
        """Fill the fields from live parameters (after a reset or a preset)."""
        self.set_value("cells", params.cells)
        self.set_value("vehicles", params.vehicles)
        self.set_value("density", round(params.density, 6))
        self.set_value("vmax", params.vmax)
        self.set_value("p0", params.p0)
        if params.p is not None:
            self.set_value("p", params.p)
            self.set_value("p_by_speed", "")
        else:
            self.set_value("p_by_speed", ",".join(f"{x:g}" for x in params.p_by_speed))
        self.set_value("init", params.init)
        self.set_value("v0", params.v0)
        self.set_value("seed", params.seed)
        self.set_value("rng", params.rng)
        self.set_value("transient", transient)
        if params.ramp is not None:
            self.set_value("schedule", "ramp")
            self.set_value("p_start", params.ramp.p_start)
            self.set_value("p_end", params.ramp.p_end)
            self.set_value("duration", params.ramp.duration)
        else:
            self.set_value("schedule", "constant")
        self._live_params = params
        self._count_from = "vehicles"  # k and N agree again
        self._clear_errors()
        self._update_pending()

    def _clear_errors(self):
        self.inputs.clear_errors()

    def _show_error(self, name: str, reason: str):
        self.inputs.show_error({"ramp": "p_start"}.get(name, name), reason, fallback="cells")

    def build(self, instead: dict[str, str] | None = None) -> tuple[ModelParameters, int]:
        """The parameters and transient in the fields (or, for the fields named in ``instead``,
        those texts); raises ParameterError naming the field."""
        instead = instead or {}

        def value(name):
            return instead[name] if name in instead else self.value(name)

        pv_text = value("p_by_speed")
        if pv_text:
            try:
                pv = tuple(float(x) for x in pv_text.split(","))
            except ValueError:
                raise ParameterError(
                    "p_by_speed", f"expected comma-separated numbers, got {pv_text!r}"
                ) from None
        else:
            pv = None
        ramp = None
        if value("schedule") == "ramp":
            try:
                ramp = NoiseRamp(
                    parse_number(value("p_start")),
                    parse_number(value("p_end")),
                    duration=parse_number(value("duration")),
                )
            except ParameterError as exc:
                raise ParameterError("ramp", exc.reason) from None
            except TypeError:
                raise ParameterError("ramp", "ramp values must be numbers") from None
        params = ModelParameters.create(
            parse_number(value("cells")),
            **{self._count_from: parse_number(value(self._count_from))},
            vmax=parse_number(value("vmax")),
            p0=parse_number(value("p0")),
            p=parse_number(value("p")),
            p_by_speed=pv,
            init=value("init"),
            v0=value("v0"),
            seed=parse_number(value("seed")),
            ramp=ramp,
            rng=value("rng"),
        )
        transient = parse_number(value("transient"))
        if not isinstance(transient, int) or isinstance(transient, bool) or not 0 <= transient <= 10**9:
            raise ParameterError(
                "transient", f"must be an integer in [0, 1000000000], got {value('transient')!r}"
            )
        return params, transient

    def validate(self) -> tuple[ModelParameters, int] | None:
        """Build and show the reason next to every offending field; None if one is invalid.

        The engine names one field per refusal: that field is then read as the running model
        has it, and the rest is built again, until no new field is refused."""
        self._clear_errors()
        refused: dict[str, str] = {}
        instead: dict[str, str] = {}
        while True:
            try:
                built = self.build(instead)
            except ParameterError as exc:
                fields = self._fields_of(exc.name)
                if exc.name in refused or self._live_params is None:
                    refused.setdefault(exc.name, exc.reason)
                    break
                refused[exc.name] = exc.reason
                instead.update(self._live_texts(fields))
                continue
            break
        for name, reason in refused.items():
            self._show_error(name, reason)
        return None if refused else built

    @staticmethod
    def _fields_of(name: str) -> tuple[str, ...]:
        """The fields an error of the engine's ``name`` is about."""
        return {
            "ramp": ("p_start", "p_end", "duration"),
            "density": ("density", "vehicles"),
            "vehicles": ("density", "vehicles"),
        }.get(name, (name,))

    def _live_texts(self, fields) -> dict[str, str]:
        """The running model's values of ``fields``, as the fields would show them."""
        p = self._live_params
        ramp = p.ramp
        texts = {
            "cells": p.cells,
            "density": p.density,
            "vehicles": p.vehicles,
            "vmax": p.vmax,
            "p0": p.p0,
            "p": p.p if p.p is not None else p.p_by_speed[-1],
            "p_by_speed": "" if p.p is not None else ",".join(f"{x:g}" for x in p.p_by_speed),
            "seed": p.seed,
            "transient": 0,
            "p_start": ramp.p_start if ramp else 0,
            "p_end": ramp.p_end if ramp else 1,
            "duration": ramp.duration if ramp else 580,
        }
        return {f: str(texts[f]) for f in fields if f in texts}

    # -- reactions ---------------------------------------------------------------------------
    def _link(self, source: str):
        """Keep k and N consistent: the edited one wins."""
        if self._syncing:
            return
        try:
            cells = parse_number(self.value("cells"))
            if source == "density":
                p = ModelParameters.create(cells, density=parse_number(self.value("density")))
                self.set_value("vehicles", p.vehicles)
            else:
                p = ModelParameters.create(cells, vehicles=parse_number(self.value("vehicles")))
                self.set_value("density", round(p.density, 6))
        except ParameterError as exc:
            self._clear_errors()
            self._show_error(exc.name, exc.reason)

    def _edited(self, name: str):
        if self._syncing:
            return
        if name == "schedule":
            self._schedule_shown()
        built = self.validate()
        if built is None:
            return
        params, _ = built
        if name in self.LIVE and self._live_params is not None:
            live = self._live_params
            if params.vmax == live.vmax and params.p_by_speed != live.p_by_speed:
                self.noise_edited.emit({"p_by_speed": params.p_by_speed})
                self._live_params = live.with_changes(p_by_speed=params.p_by_speed)
        self._update_pending()

    def _update_pending(self):
        built = None
        try:
            built = self.build()
        except ParameterError:
            pass
        pending = built is not None and self._live_params is not None and built[0] != self._live_params
        self.pending.setText("Changes apply on Reset (R)." if pending else "")

    def request_reset(self):
        built = self.validate()
        if built is None:
            return
        params, transient = built
        self.reset_requested.emit(LiveConfig(params, transient))
