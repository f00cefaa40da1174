"""Sweeps and phase diagrams on an open road in the app (pytest-qt, offscreen): the Sweep dock's
rates and their refusals, J and the density drawn against the swept rate, the Phase dock over alpha
and beta, the phase map with its phases named, a cell opened live on its road, and the presets."""

from dataclasses import replace

import numpy as np
import pytest
from PySide6 import QtCore, QtGui

from engine import Kind, models
from engine.measure.measurement import Measurement
from engine.models.road import OpenEnds, Road
from engine.sweep import derived
from engine.sweep.phase import OPEN_QUANTITY_NAMES, OPEN_TOLERANCE, PhaseMaps, PhaseSpec, parse_axis
from engine.sweep.runner import run_sweep
from engine.sweep.spec import SweepSpec
from vdrgui.docks.phase import PRESETS, preset_spec
from vdrgui.views.phase import value_text

LEFT = QtCore.Qt.MouseButton.LeftButton
ROAD = Road(ends=OpenEnds(0.5, 0.8))


def _sweep_fields(dock, **texts):
    values = {"model": "tasep", "cells": "60", "transient": "50", "steps": "200", "road": "open", "alphas": "0:1:5",
              "betas": "", "beta": "0.8", "kernel": "scalar"} | texts  # fmt: skip
    for name, text in values.items():
        dock.inputs.set(name, text)
    return dock


def test_the_sweep_dock_sweeps_alpha_on_an_open_road(qtbot, window):
    dock = _sweep_fields(window.sweep_dock)
    spec, kind = dock.validate()
    assert kind == Kind.FUNDAMENTAL and spec.open and spec.rate == "alpha"
    assert spec.rates == (0.0, 0.25, 0.5, 0.75, 1.0) and spec.vehicles == (0,) * 5
    assert spec.road.ends.beta == 0.8 and models.of(spec.base).id == "tasep"
    dock.show_spec(spec, kind)  # (a preset or a re-opened sweep): the same spec back
    assert dock.validate()[0] == spec


@pytest.mark.parametrize(
    "texts, answer",
    [
        ({"road": "ring", "alphas": "0:1:3"}, "alphas"),  # a rate on a ring
        ({"alphas": ""}, "alphas"),  # an open road's points: none
        ({"betas": "0.5"}, "betas"),  # both rates
        ({"alphas": "0:2:3"}, "alphas"),
        ({"alphas": "nan"}, "alphas"),
        ({"beta": "1.5"}, "beta"),
        ({"vehicles": "1,2"}, "vehicles"),
        ({"kind": Kind.ORDER}, "kind"),
    ],
)
def test_the_sweep_dock_refuses_bad_rates_under_their_field(qtbot, window, texts, answer):
    dock = _sweep_fields(window.sweep_dock, **texts)
    assert dock.validate() is None
    shown = [n for n, e in dock.errors.items() if not e.isHidden()]
    assert shown == [answer], shown
    assert dock.errors[answer].text() and "Traceback" not in dock.errors[answer].text()


def test_an_open_sweep_draws_j_and_the_density_against_the_rate(qtbot, window):
    spec = SweepSpec(models.get("tasep").create(60, vehicles=0, seed=2), (0,), Measurement(50, 200), road=ROAD,
                     rate="alpha", rates=(0.1, 0.5, 0.9), kernel="scalar")  # fmt: skip
    assert window.runs.start(spec, Kind.FUNDAMENTAL, "open")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    view = window.runs.view(Kind.FUNDAMENTAL)
    result = view.result
    flow, speed = view.panels
    for panel, name in ((flow, "flow"), (speed, "density")):
        x, y = panel._curves[0].getData()
        np.testing.assert_array_equal(x, spec.rates)
        np.testing.assert_array_equal(y, result.mean(name)[0])
    assert "α" in flow.plot.getAxis("bottom").labelText and "J" in flow.plot.getAxis("left").labelText
    assert "open road of L = 60" in view.title.text() and "values of alpha" in view.title.text()
    assert "current J and the mean density against alpha" in view.derived.text()


def _open_phase(n=3, cells=40):
    base = models.get("tasep").create(cells, vehicles=0, seed=1)
    return PhaseSpec(base, (0,), parse_axis(f"alpha=0.1:1:{n}"), parse_axis(f"beta=0.1:1:{n}"),
                     Measurement(100, 300, distributions=False), branches=("random",), road=ROAD, kernel="scalar")  # fmt: skip


def test_the_phase_dock_builds_an_alpha_beta_map_with_the_open_tolerance(qtbot, window):
    dock = window.phase_dock
    for name, text in {"model": "tasep", "cells": "40", "transient": "100", "steps": "300", "kernel": "scalar",
                       "x_axis": "alpha=0.1:1:3", "y_axis": "beta=0.1:1:3", "beta": "0.8", "seed": "1"}.items():  # fmt: skip
        dock.inputs.set(name, text)
    assert dock.value("tolerance") == "0.05"
    dock.inputs.set("road", "open")
    assert float(dock.value("tolerance")) == OPEN_TOLERANCE  # the open road's default
    spec = dock.validate()
    assert spec == replace(_open_phase(), measurement=spec.measurement) and spec.tolerance == OPEN_TOLERANCE
    assert (spec.measurement.transient, spec.measurement.steps) == (100, 300)
    dock.inputs.set("road", "ring")
    assert dock.value("tolerance") == "0.05"
    assert dock.validate() is None and not dock.errors["x_axis"].isHidden()  # alpha on a ring
    dock.show_spec(_open_phase())
    assert dock.validate() == _open_phase()


def test_the_phase_map_names_its_phases_and_a_cell_opens_live_on_its_road(qtbot, window):
    spec = _open_phase()
    window.resize(1280, 800)
    assert window.runs.start(spec, Kind.PHASE, "open map")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    view = window.phase_view
    assert [view.quantity.itemData(i) for i in range(view.quantity.count())] == list(OPEN_QUANTITY_NAMES)
    assert view.kind == "phase"
    direct = PhaseMaps(spec, run_sweep(spec.sweep))
    np.testing.assert_array_equal(view.maps.maps["phase"], direct.maps["phase"])
    names = {item.toPlainText() for item in view.map_panel._names}
    present = {derived.OPEN_PHASES[int(c)] for c in np.unique(direct.maps["phase"])}
    assert names == present and names
    assert value_text("phase", 2.0) == "maximal current" and value_text("phase", 0.0) == "low density"
    qtbot.waitUntil(lambda: view.map_graphics.isVisible())
    QtGui.QGuiApplication.processEvents()
    vb = view.map_panel.plot.getViewBox()
    with qtbot.waitSignal(window.controller.reset_done, timeout=20_000):
        pos = view.map_graphics.mapFromScene(vb.mapViewToScene(QtCore.QPointF(2, 0)))
        qtbot.mouseClick(view.map_graphics.viewport(), LEFT, pos=pos)
    assert view.selected == (2, 0) and view.cell_stack.isHidden()  # (no cell diagram: the map takes the width)
    assert "alpha = 1, beta = 0.1: phase " in view.derived.text()
    task = [t for t in spec.sweep.tasks() if t.curve == spec.curve(2, 0, 0)][0]
    assert window.controller.params == task.params
    assert window.controller.buffer.road == task.road and task.road.ends == OpenEnds(1.0, 0.1)


@pytest.mark.parametrize("name", ["phase-tasep-open", "phase-nasch-open"])
def test_the_open_road_presets_are_in_the_menu_and_show_in_the_dock(qtbot, window, name):
    action = window.acts[f"preset_{name}"]
    assert action in window.findChild(QtCore.QObject, "menuPresets").actions()
    calls = []
    window.runs.start = lambda spec, kind, n="", sections=(): calls.append((spec, kind, n)) or True
    action.trigger()
    ((spec, kind, started),) = calls
    assert kind == Kind.PHASE and started == name and spec == preset_spec(name) and spec.open
    assert (spec.x.name, spec.y.name) == ("alpha", "beta")
    assert window.phase_dock.validate() == spec  # the dock shows what runs
    assert PRESETS[name].label in action.text()


def test_phase_figure_draws_a_saved_open_map_headless(qtbot, tmp_path, capsys):
    from engine.files.phase import save_phase_bytes
    from vdrgui.figures import phase_main

    spec = _open_phase()
    saved = tmp_path / "open.npz"
    saved.write_bytes(save_phase_bytes(spec, run_sweep(spec.sweep, threads=1), "open"))
    png = tmp_path / "fig.png"
    assert phase_main([str(saved), "--out", str(png), "--cell", "1,1", "--size", "700x400"]) == 0
    assert QtGui.QImage(str(png)).width() > 600
    assert "alpha = 1, beta = 1: phase " in capsys.readouterr().out  # (default: the phase map)
    assert phase_main([str(saved), "--out", str(tmp_path / "bad.png"), "--quantity", "capacity"]) == 2
    assert "--quantity: 'capacity' is not an open road's" in capsys.readouterr().err
    assert not (tmp_path / "bad.png").exists()


def test_the_phase_dock_shows_an_open_road_s_rows_and_hides_a_ring_s(qtbot):
    from vdrgui.docks.phase import PhaseDock

    dock = PhaseDock()
    qtbot.addWidget(dock)
    dock.show()

    def shown(name):
        return dock.fields[name].parentWidget().isVisible() if name in dock.fields else None

    dock._set("road", "open")
    assert shown("densities") is False and shown("branches") is False and shown("alpha") is True
    dock._set("road", "ring")
    assert shown("densities") is True and shown("branches") is True and shown("alpha") is False


def test_the_sweep_dock_shows_the_rates_on_an_open_road_and_the_densities_on_a_ring(qtbot):
    from vdrgui.docks.sweep import SweepDock

    dock = SweepDock()
    qtbot.addWidget(dock)
    dock.show()

    def shown(name):
        return dock.fields[name].parentWidget().isVisible()

    assert dock.value("road") == "ring"
    assert shown("densities") and shown("vehicles") and not any(shown(n) for n in ("alphas", "betas", "alpha", "beta"))
    dock._set("road", "open")
    assert not shown("densities") and shown("vehicles") and all(shown(n) for n in ("alphas", "betas", "alpha", "beta"))
    dock._set("road", "ring")
    assert shown("densities") and not shown("alphas")


def test_a_phase_map_s_names_are_not_reported_as_lying_on_the_data(qtbot):
    import numpy as np
    import pyqtgraph as pg

    from vdrgui.widgets.clipping import text_problems

    view = pg.PlotWidget()
    qtbot.addWidget(view)
    view.resize(400, 300)
    view.show()
    image = pg.ImageItem(np.arange(16, dtype=float).reshape(4, 4))
    view.addItem(image)
    named = pg.TextItem("low density", anchor=(0.5, 0.5))
    named.names_the_data = True
    named.setPos(1.5, 1.5)
    other = pg.TextItem("a stray label", anchor=(0.5, 0.5))
    other.setPos(2.5, 2.5)
    view.addItem(named)
    view.addItem(other)
    qtbot.waitExposed(view)
    on_data = [p["text"] for p in text_problems(view, "v") if p["what"] == "lies on the data"]
    assert "a stray label" in on_data and "low density" not in on_data
