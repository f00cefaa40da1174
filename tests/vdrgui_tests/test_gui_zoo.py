"""Every model of the registry in the app (pytest-qt, offscreen): the Model choice rebuilds each
dock's model rows, keeping what was typed and following the defaults; a zoo model runs live and
the inspector speaks its rule; a sweep over a family of models draws a curve per model; a bad
value in a zoo model's own field is refused next to it and Reset does not restart."""

import numpy as np
import pytest
from PySide6 import QtWidgets

from engine import models
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.derived import curve_labels
from engine.sweep.result import SweepResult
from engine.sweep.runner import run_point
from engine.sweep.spec import SweepSpec, parse_families_text
from vdrgui import report
from vdrgui.docks import forms
from vdrgui.plots.panels import FundamentalPanel
from vdrgui.workers.live import LiveConfig

PARAMS = ModelParameters.create(100, vehicles=20, p0=0.5, p=0.3, seed=5)


@pytest.fixture
def window(open_window):
    return open_window(PARAMS)


def _rows(dock) -> list[str]:
    """The schema fields of a dock's form, top to bottom."""
    form, boxes = dock.form, dock.inputs.boxes
    names = []
    for row in range(form.rowCount()):
        item = form.itemAt(row, QtWidgets.QFormLayout.ItemRole.FieldRole)
        names += [n for n, box in boxes.items() if item is not None and item.widget() is box]
    return names


def _choose(dock, model_id):
    box = dock.fields["model"]
    box.setCurrentIndex(box.findData(model_id))


@pytest.mark.parametrize("which", ["params_dock", "sweep_dock"])
def test_the_model_choice_rebuilds_the_model_rows(qtbot, window, which):
    """Every model chosen in turn in one dock (one window: each choice rebuilds the rows the
    choice before left)."""
    dock = getattr(window, which)
    form = "live" if which == "params_dock" else "sweep"
    for model_id in models.MODELS:
        _choose(dock, model_id)
        expected = [f.name for _, f in forms.form_fields(form, model_id)]
        assert _rows(dock) == expected, model_id
        assert set(dock.inputs.schema_fields) == set(expected), model_id
        for _, field in forms.form_fields(form, model_id):
            assert dock.inputs.labels[field.name].text() == field.label, (model_id, field.name)
            assert dock.inputs.schema_fields[field.name] == field, (model_id, field.name)
            if field.name in models.get(model_id).own and field.name not in ("p", "p0"):
                want = field.default if field.type == "choice" else field.text(field.default)
                assert dock.value(field.name) == want, (model_id, field.name)
        if dock.validate() is None:  # the start's K = 100 (kept) is too short for N = 20 long vehicles
            shown = [n for n, e in dock.errors.items() if not e.isHidden()]
            assert models.get(model_id).length > 1 and shown in (["vehicles"], ["density"], ["densities"]), (model_id, shown)
        # p schedule: the VDR-TCA's alone
        if which == "params_dock":
            assert dock.fields["schedule"].isEnabled() == (model_id == "vdr-tca"), model_id
            if model_id != "vdr-tca":
                assert "only the VDR-TCA" in dock.fields["schedule"].toolTip(), model_id


def _type(dock, name: str, text: str) -> None:
    """Type ``text`` into a field as a person does (textEdited: the user's)."""
    widget = dock.fields[name]
    widget.setText(text)
    widget.textEdited.emit(text)
    widget.editingFinished.emit()


@pytest.mark.parametrize("which", ["params_dock", "sweep_dock"])
def test_switching_keeps_typed_values_and_follows_defaults(qtbot, window, which):
    dock = getattr(window, which)
    for name, default in (("cells", "300"), ("vehicles", "60"), ("p0", "0")):  # the VDR-TCA's defaults
        if name in dock.fields:
            dock.inputs.set(name, default)
            dock.fields[name].editingFinished.emit()
    _type(dock, "p", "0.3")  # typed (the VDR-TCA's default is 1)
    _type(dock, "seed", "77")
    _choose(dock, "kkw")
    assert dock.value("cells") == "4500" and dock.value("vmax") == "60"  # defaults follow
    assert dock.value("p") == "0.3" and dock.value("seed") == "77"  # typed, valid: kept
    assert dock.value("p_a1") == "0.2" and "p_by_speed" not in dock.fields
    _type(dock, "vmax", "200")  # typed, valid for KKW (vmax <= 1000) but not for BJH
    _choose(dock, "bjh")
    assert dock.value("cells") == "300"  # KKW's default -> BJH's
    assert dock.value("vmax") == "5"  # not valid for BJH: its default
    assert dock.value("p") == "0.3" and dock.value("p_s") == "0.5" and "p_a1" not in dock.fields
    _choose(dock, "vdr-tca")
    assert dock.value("p") == "0.3" and dock.value("p0") == "0" and "p_s" not in dock.fields
    if which == "params_dock":
        assert dock.value("vehicles") == "60" and dock.value("density") == "0.2"


@pytest.mark.parametrize("which", ["params_dock", "sweep_dock"])
def test_a_presets_values_are_not_typed_a_new_model_gets_its_own_defaults(qtbot, open_window, which):
    """Issue 21, item 2: after the launch preset (Fig. 2: p = 0.01, p0 = 0.75), KKW got p = 0.01
    instead of its 0.04, and TASEP "p (no hop) 0.01": the preset's values counted as typed."""
    from vdrgui.window.mainwindow import DEFAULT_RUN

    win = open_window(DEFAULT_RUN.params)
    dock = getattr(win, which)
    if which == "sweep_dock":
        dock.show_base(DEFAULT_RUN.params)  # a preset's values shown in the Sweep dock
    assert dock.value("p") == f"{DEFAULT_RUN.params.p:g}" != "1"
    kkw = models.get("kkw").fields
    for start in ("vdr-tca", "vdr-cc"):  # KKW's p0 no longer depends on the model one came from
        _choose(dock, start)
        _choose(dock, "kkw")
        assert (dock.value("p"), dock.value("p0")) == (f"{kkw['p'].default:g}", f"{kkw['p0'].default:g}")
    _choose(dock, "tasep")
    assert dock.value("p") == f"{models.get('tasep').fields['p'].default:g}" == "0"
    _type(dock, "p", "0.2")  # typed, and every model takes it: kept
    _choose(dock, "bjh")
    assert dock.value("p") == "0.2"


def test_a_family_over_models_on_the_sweep_docks_defaults_runs_each_at_its_own_p(qtbot, window):
    dock = window.sweep_dock
    _choose(dock, "vdr-tca")
    for name, f in forms.form_fields("sweep", "vdr-tca"):
        if name == "model":
            dock.inputs.show(f.name, f.default)  # the Sweep dock's defaults: VDR-TCA, p = 1
    _type(dock, "families", "model=stca,vdr-tca,bjh")
    spec, _kind = dock.build()
    assert [spec.curve_params(c).p for c in range(3)] == [0.1, 1.0, 0.1]
    note = dock.families_note
    assert not note.isHidden() and "STCA p = 0.1" in note.text() and "BJH p = 0.1" in note.text()
    dock.raise_()
    dock.scroll.ensureWidgetVisible(note)
    qtbot.waitUntil(note.isVisible)
    qtbot.wait(50)  # laid out: the whole note shown (a wrapped label in a dock was squeezed)
    assert [c for c in report.clipped_widgets(window) if c["objectName"] == "sweepFamiliesNote"] == []
    _type(dock, "p", "0.5")  # typed: every model runs at it, and the note says it is kept
    spec, _kind = dock.build()
    assert [spec.curve_params(c).p for c in range(3)] == [0.5, 0.5, 0.5]
    assert "typed, so kept: p" in note.text()


def test_a_zoo_model_runs_live_and_the_inspector_speaks_its_rule(qtbot, window):
    dock, c = window.params_dock, window.controller
    _choose(dock, "bjh")
    _type(dock, "vehicles", "30")
    with qtbot.waitSignal(c.reset_done, timeout=60_000):
        dock.request_reset()
    assert models.of(c.params).id == "bjh" and c.params.vehicles == 30
    assert window.windowTitle().endswith("BJH") and window.status_model.full_text().startswith("BJH")
    t = c.buffer.time
    c.step(1)
    qtbot.waitUntil(lambda: c.buffer.state()[3] is not None and c.buffer.state()[3].step == t + 1, timeout=20_000)
    window.frames.select_vehicle(0)
    window.inspector_dock.show()
    window.frames.refresh()
    insp = window.inspector_dock
    record = c.buffer.state()[3]
    assert set(record.case_labels()) <= set(models.get("bjh").cases)
    assert insp.values["case"].text() == f"case: {record.case_labels()[0]}"
    assert "BJH's rule" in insp.heading.text() and models.get("bjh").update in insp.rule.text()
    assert insp.values["p_prime"].isHidden() and insp.record_view.names["r2"].text() == "v before noise"
    header = insp.table.horizontalHeader()
    titles = [insp.model.headerData(i, 1) for i in range(insp.model.columnCount()) if not header.isSectionHidden(i)]
    assert "p'" not in titles and "R3" not in titles
    case_col = insp.model.COLUMNS.index("case")
    shown = {insp.model.data(insp.model.index(r, case_col)) for r in range(insp.model.rowCount())}
    assert shown == set(record.case_labels())
    # A live field of the zoo model applies at once, without a reset.
    resets = []
    c.reset_done.connect(resets.append)
    dock.inputs.set("p_s", "0.9")
    dock.fields["p_s"].editingFinished.emit()
    qtbot.waitUntil(lambda: c.params.p_s == 0.9, timeout=20_000)
    assert resets == [] and dock.pending.text() == ""
    # Back to the VDR-TCA: its words again.
    _choose(dock, "vdr-tca")
    with qtbot.waitSignal(c.reset_done, timeout=60_000):
        dock.request_reset()
    c.step(1)
    qtbot.waitUntil(lambda: c.buffer.state()[3] is not None and c.buffer.state()[3].case is None, timeout=20_000)
    window.frames.refresh()
    assert "R1–R4" in insp.heading.text() and insp.rule.isHidden()
    assert not insp.values["p_prime"].isHidden()


def test_multi_cell_model_in_real_units(qtbot, window):
    dock, c = window.params_dock, window.controller
    _choose(dock, "kkw")
    dock.inputs.set("cells", "4500")  # (the start's K = 100 was kept)
    dock.fields["cells"].editingFinished.emit()
    with qtbot.waitSignal(c.reset_done, timeout=60_000):
        dock.request_reset()
    assert c.params.cells == 4500 and c.params.length == 15
    assert window.canvas.cell_m == 0.5 and window.readout_dock.cell_m == 0.5
    assert "15 cells" in window.legend.note.text()
    c.step(3)
    qtbot.waitUntil(lambda: c.buffer.time == 3, timeout=20_000)
    window.frames.refresh()
    # A click on any cell of a vehicle selects it.
    x = c.buffer.state()[1]
    window.frames.select_at(-1, int(x[2]) + 7)
    assert window.frames.selected == 2


def test_bad_value_in_a_zoo_field_is_refused_next_to_it(qtbot, window):
    dock, c = window.params_dock, window.controller
    _choose(dock, "toca")
    with qtbot.waitSignal(c.reset_done, timeout=60_000):
        dock.request_reset()
    resets = []
    c.reset_done.connect(resets.append)
    dock.inputs.set("headway", "9")  # H in [0, 5]
    dock.fields["headway"].editingFinished.emit()
    err = dock.errors["headway"]
    assert not err.isHidden() and "[0, 5]" in err.text()
    dock.request_reset()  # refused: no restart
    dock.inputs.set("p_ac", "2")
    dock.fields["p_ac"].editingFinished.emit()
    assert not dock.errors["p_ac"].isHidden() and not dock.errors["headway"].isHidden()
    dock.request_reset()
    QtWidgets.QApplication.processEvents()
    assert resets == [] and c.params.headway == 1.15


def test_a_sweep_over_models_draws_a_curve_per_model(qtbot, window):
    sd = window.sweep_dock
    sd.inputs.set("families", "model=stca,bjh,vdr-tca")
    sd.inputs.set("cells", "100")
    sd.inputs.set("densities", "0.1:0.9:5")
    sd.inputs.set("transient", "20")
    sd.inputs.set("steps", "50")
    built = sd.validate()
    assert built is not None
    spec, kind = built
    assert window.runs.start(spec, kind, "models")
    qtbot.waitUntil(
        lambda: window.sweep_controller.result is not None and window.sweep_controller.result.complete,
        timeout=120_000,
    )
    view = window.views[kind]
    qtbot.waitUntil(lambda: view.result is not None and view.result.complete, timeout=20_000)
    panel = view.panels[0]
    labels = [name for _, name in panel.legend_entries()]
    assert [t for t in labels if t in ("STCA", "BJH", "VDR-TCA")] == ["STCA", "BJH", "VDR-TCA"], labels
    curves = [item for item, name in panel.legend_entries() if name in ("STCA", "BJH", "VDR-TCA")]
    qtbot.waitUntil(lambda: all(item.getData()[0] is not None and len(item.getData()[0]) == 5 for item in curves))


def test_a_zoo_sweep_names_its_model_and_converts_with_its_cells(qtbot):
    spec = SweepSpec(
        models.get("hs").create(100, vehicles=0),
        (10, 20),
        Measurement(10, 20),
        curves=parse_families_text("p=0.1,0.2"),
    )
    assert curve_labels(spec) == ("Helbing-Schreckenberg p=0.1", "Helbing-Schreckenberg p=0.2")
    panel = FundamentalPanel("speed", real_units=True)
    result = SweepResult.empty(spec)
    for task in spec.tasks():
        result.add(run_point(task))
    panel.update(result)
    item = panel.legend_entries()[0][0]
    speeds = result.mean("speed")[0]
    assert np.allclose(item.yData, speeds * 2.5 * 3.6)  # km/h from cells of 2.5 m


def test_every_bad_field_of_another_model_is_shown_at_once(window, qtbot):
    """Switched to TOCA (the VDR-TCA running), three bad own fields are all refused under their
    fields at once, and the running model is kept."""
    dock = window.params_dock
    running = window.controller.params
    _choose(dock, "toca")
    for name, text in (("headway", "-1"), ("p_ac", "abc"), ("p_dc", "7")):
        dock.fields[name].setText(text)
    assert dock.validate() is None
    shown = {name for name in ("headway", "p_ac", "p_dc") if not dock.errors[name].isHidden()}
    assert shown == {"headway", "p_ac", "p_dc"}
    assert "got -1" in dock.errors["headway"].text() and "got 7" in dock.errors["p_dc"].text()
    assert window.controller.params == running


def test_a_live_change_shows_in_the_status_bar(window, qtbot):
    """A live p change of a running zoo model is named in the status bar at once."""
    c = window.controller
    with qtbot.waitSignal(c.reset_done, timeout=60_000):
        window.start_live(LiveConfig(models.get("stca").create(100, vehicles=20, p=0.1), 0))
    assert "p=0.1," in window.status_model.toolTip()
    with qtbot.waitSignal(c.noise_changed, timeout=10_000):
        c.set_noise(p=0.5)
    assert "p=0.5," in window.status_model.toolTip()


def test_a_curve_still_rising_at_the_last_density_has_no_capacity(qtbot):
    """The highest flow of a curve that rises to the end of the densities swept is not called a
    capacity; a curve with its maximum inside the range is."""
    spec = SweepSpec(
        models.get("stca").create(300, vehicles=0, p=0.1),
        (6, 12, 18, 24, 120, 240),
        Measurement(transient=200, steps=200),
        curves=parse_families_text("p=0.1"),
    )
    result = SweepResult.empty(spec)
    for task in spec.tasks():
        result.add(run_point(task))
    panel = FundamentalPanel("flow", real_units=False)
    panel.update(result)
    assert panel.derived_text.startswith("capacity STCA p=0.1")
    rising = SweepSpec(spec.base, (6, 12, 18), spec.measurement, curves=spec.curves)
    result = SweepResult.empty(rising)
    for task in rising.tasks():
        result.add(run_point(task))
    panel.update(result)
    assert panel.derived_text.startswith("highest flow (at the end of the densities swept: no capacity")


def test_a_model_switch_with_no_count_typed_takes_the_new_models_count(qtbot, window):
    """The start's N (shown, not typed) is not the user's: a KKW (K = 4500) gets its own
    vehicle count and k from it; a typed N is kept."""
    dock = window.params_dock
    _choose(dock, "kkw")
    kkw = {f.name: f.default for f in models.get("kkw").fields}
    assert (dock.inputs.read("cells"), dock.inputs.read("vehicles")) == (kkw["cells"], kkw["vehicles"])
    assert dock.inputs.read("density") == pytest.approx(kkw["vehicles"] / kkw["cells"], abs=1e-6)
    _choose(dock, "vdr-tca")
    _type(dock, "vehicles", "40")
    _choose(dock, "stca")
    assert dock.inputs.read("vehicles") == 40
