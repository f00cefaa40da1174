"""The parameter schema is the one declaration of every parameter: each field appears in the docks
and on the command line that show it, with its label, range, default and choices, and nothing
appears there that the schema does not declare (so each of those is declared once)."""

from __future__ import annotations

import argparse

import pytest
from PySide6 import QtWidgets

from engine import cli, models
from engine.cli import options as cli_options
from engine.measure.measurement import Measurement
from engine.models import MODEL_FIELDS, ModelParameters
from engine.schema import CLUSTER, COMMAND, MEASUREMENT, PHASE, SWEEP, Field, ParameterError, Schema
from vdrgui.docks import forms
from vdrgui.docks.parameters import ParameterDock
from vdrgui.docks.sweep import SweepDock

DOCKS = {"live": ParameterDock, "sweep": SweepDock}
#: Options that are not parameters: where outputs go, what to list, help.
NOT_PARAMETERS = {"-h", "--help", "--out", "--history", "--list", "--all", "--version"}


def _type(dock, name: str, text: str) -> None:
    """Type ``text`` into a field as a person does (k or N typed is what the count comes from)."""
    widget = dock.fields[name]
    widget.setText(text)
    if isinstance(widget, QtWidgets.QLineEdit):
        widget.textEdited.emit(text)


def _above(field: Field) -> str | None:
    """A text just outside the field's range, or None if it has none."""
    if field.type == "int":
        return str(int(field.hi) + 1)
    if field.type == "probability":
        return "1.5"
    if field.type == "number":
        return "0" if field.open_lo else str(field.lo - 1)
    return None


@pytest.mark.parametrize("form", ["live", "sweep"])
def test_a_dock_shows_its_forms_fields_with_their_labels_defaults_ranges_and_choices(qtbot, form):
    dock = DOCKS[form]()
    qtbot.addWidget(dock)
    fields = [f for _, f in forms.form_fields(form)]
    assert list(dock.fields) == [f.name for f in fields]  # these fields, in this order, no others
    for f in fields:
        widget = dock.fields[f.name]
        assert dock.inputs.labels[f.name].text() == f.label
        assert f.tip in widget.toolTip()
        if f.type in ("choice", "flag"):
            assert isinstance(widget, QtWidgets.QComboBox)
            items = [(widget.itemData(i), widget.itemText(i)) for i in range(widget.count())]
            assert items == list(f.choice_items), f.name
            shown = widget.currentData()
            assert shown == (f.default if f.type == "choice" else f.choices[0 if f.default else 1])
        else:
            assert widget.text() == f.text(f.default), f.name
        if f.type in ("int", "number"):
            assert f.range_text() in widget.toolTip(), f.name
        assert ("applies at once" in widget.toolTip()) == f.live, f.name


@pytest.mark.parametrize("form", ["live", "sweep"])
def test_a_dock_refuses_a_value_out_of_range_under_its_field(qtbot, form):
    dock = DOCKS[form]()
    qtbot.addWidget(dock)
    if form == "live":  # the ramp's fields are read only when it is on
        dock.inputs.set("schedule", "ramp")
    checked = []
    for _, f in forms.form_fields(form):
        bad = _above(f)
        if bad is None:
            continue
        before = dock.value(f.name)
        _type(dock, f.name, bad)
        assert dock.validate() is None, f.name
        shown = {n: e.text() for n, e in dock.errors.items() if not e.isHidden()}
        assert list(shown) == [f.name], (f.name, shown)
        if f.name != "vehicles":  # N <= K: the engine names the range this ring allows
            assert shown[f.name].startswith(f"must be {f.range_text()}"), (f.name, shown)
        _type(dock, f.name, before)
        assert dock.validate() is not None, f.name
        checked.append(f.name)
    assert len(checked) >= 8


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _schema_fields() -> list[Field]:
    """Every option's field: the model options are every model's fields (cli_options.model_fields: one
    per name, its default the model's), the others their groups'."""
    others = [f for name, group in models.groups().items() if name != "model" for f in group]
    return [f for f in [*cli_options.model_fields().values(), *others] if f.option]


def test_every_option_is_a_schema_field_or_not_a_parameter():
    options = {f.option for f in _schema_fields()}
    for name, p in _subparsers().items():
        for action in p._actions:
            for opt in action.option_strings:
                assert opt in options or opt in NOT_PARAMETERS, (name, opt)


@pytest.mark.parametrize("command", ["run", "sweep", "histograms", "experiment"])
def test_options_are_made_from_their_fields(command):
    """Each parameter option is its field's: the field's name as dest, its help (range and
    default), its default."""
    p = _subparsers()[command]
    seen = set()
    for action in p._actions:
        options = [o for o in action.option_strings if o not in NOT_PARAMETERS]
        if not options:
            continue
        (field,) = [f for f in _schema_fields() if f.option in options and f.help() == action.help]
        seen.add(field.name)
        assert action.dest == field.name, field.option
        if field.type == "flag":
            assert action.default is field.default, field.option
        elif field.name == "families":  # repeatable: a list of families
            assert action.default == []
        elif field.name in cli_options.model_fields():  # the model's default, unless given
            assert action.default is None, field.option
        elif field.name in cli_options.PATH_DEFAULT:  # a file: not given is None, a given '' is refused
            assert action.default is None and field.default == "", field.option
        else:
            assert action.default == (None if field.required else field.default), field.option
        if field.type in ("int", "number", "probability"):
            assert field.range_text() in action.help, field.option
        if field.type == "choice":
            assert action.metavar == "|".join(field.choices)
    model = {f.name for f in MODEL_FIELDS} | {"model"}
    measured = model | {f.name for f in MEASUREMENT}
    assert seen >= {
        "run": measured | {"p_ramp", "history_rows"},
        "sweep": (measured - {"density"}) | {"densities", "replicas", "families", "threads"},
        "histograms": (measured - {"density"}) | {"densities", "replicas", "families", "threads"},
        "experiment": {"scale", "threads"},
    }[command]


@pytest.mark.parametrize(
    "field", [f for f in _schema_fields() if _above(f) is not None and f.name != "history_rows"], ids=lambda f: f.name
)
def test_an_option_out_of_range_is_refused_naming_the_option_and_range(field, tmp_path, capsys):
    bad = [field.option, _above(field)]  # last: it wins over the same option given before
    out = ["--out", str(tmp_path / "x")]
    if field is COMMAND["scale"]:
        argv = ["experiment", "m2", *bad, *out]
    elif field in CLUSTER.fields:  # vdr-tca cluster: its dry run submits nothing, writes nothing
        argv = ["cluster", "slurm", "--dry-run", "--cores", "2", "--memory", "1GB", *bad]
    elif field.name in ("density", "vehicles"):  # the model's count: run alone takes it
        argv = ["run", *bad, *out]
    elif field in PHASE.fields:
        argv = ["phase", "--x", "p0=0,1", "--y", "p=0,1", "--vehicles", "2", "--steps", "10", *bad, *out]
    elif field in SWEEP.fields or field in (COMMAND["threads"], COMMAND["local_cluster"]):
        argv = ["sweep", "--vehicles", "2", "--steps", "10", "--transient", "0", *bad, *out]
    else:
        # a model field: the first model that has it (a zoo model's own); a measurement: the default
        owner = next((m.id for m in models.MODELS.values() if field.name in m.fields), models.DEFAULT_MODEL)
        argv = ["run", "--model", owner, "--density", "0.01", "--steps", "10", "--transient", "0", *bad, *out]
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"vdr-tca: error: {field.option}: must be"), err
    if field.name != "vehicles":  # N <= K: the range this ring allows
        assert field.range_text() in err, err
    assert list(tmp_path.iterdir()) == []


def test_every_parameter_error_names_a_field_or_an_option():
    """The engine's refusals name a parameter that a field answers for, so the docks and the
    command line can put the reason where it belongs."""
    answered = {n for g in models.groups().values() for f in g for n in (f.name, *f.errors)}
    cases = [
        lambda: ModelParameters.create(0, density=0.1),
        lambda: ModelParameters.create(10, vehicles=11),
        lambda: ModelParameters.create(10, density=2),
        lambda: ModelParameters.create(10, density=0.1, vmax=0),
        lambda: ModelParameters.create(10, density=0.1, p0=2),
        lambda: ModelParameters.create(10, density=0.1, p=-1),
        lambda: ModelParameters.create(10, density=0.1, p_by_speed=(0.1,)),
        lambda: ModelParameters.create(10, density=0.1, init="x"),
        lambda: ModelParameters.create(10, density=0.1, v0="x"),
        lambda: ModelParameters.create(10, density=0.1, seed=-1),
        lambda: ModelParameters.create(10, density=0.1, rng="x"),
        lambda: Measurement(transient=-1),
        lambda: Measurement(steps=0),
        lambda: Measurement(segments=0),
        lambda: Measurement(time_gap="x"),
        lambda: Measurement(distributions=1),
        lambda: models.get("x"),
    ]
    for case in cases:
        with pytest.raises(ParameterError) as info:
            case()
        assert info.value.name in answered, info.value


def test_the_engine_takes_its_ranges_and_defaults_from_the_schema():
    p = ModelParameters.create(density=0.2)
    for name in ("cells", "vmax", "init", "v0", "seed", "rng"):
        assert getattr(p, name) == MODEL_FIELDS[name].default
    assert p.p0 == MODEL_FIELDS["p0"].default and p.p == MODEL_FIELDS["p"].default
    m = Measurement()
    for f in MEASUREMENT:
        assert getattr(m, f.name) == f.default
    for f in (MODEL_FIELDS["cells"], MODEL_FIELDS["vmax"], MODEL_FIELDS["seed"]):
        with pytest.raises(ParameterError) as info:
            ModelParameters.create(**{"cells": 10, f.name: int(f.hi) + 1}, density=0.1)
        assert info.value.reason.startswith(f"must be {f.range_text()}"), info.value
    assert COMMAND["threads"].check(4) == 4


def test_schema_lookup_answers_for_other_names():
    s = Schema([Field("a", "A", "int", 1, 0, 2, errors=("b",)), Field("b", "B", "int", 1, 0, 2)])
    assert [f.name for f in s.answering("b")] == ["b", "a"]
    assert [f.name for f in s.answering("a")] == ["a"]
    assert s.answering("c") == ()
    with pytest.raises(ValueError):
        Schema([Field("a", "A", "int"), Field("a", "A", "int")])
    with pytest.raises(ValueError):
        Field("a", "A", "nope")
