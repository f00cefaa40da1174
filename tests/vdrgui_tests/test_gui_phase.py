"""The phase-diagram explorer (pytest-qt, offscreen): the Phase dock's refusals, a phase diagram
run through the window's sweep controller filling every cell as engine.sweep.phase computes it, a
clicked cell's fundamental diagram, a clicked point opened live, cancel, and the exports (the
files of ``vdr-tca phase``)."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from PySide6 import QtCore, QtGui

from engine import Kind
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.phase import PhaseMaps, PhaseSpec, parse_axis
from engine.sweep.runner import run_sweep

LEFT = QtCore.Qt.MouseButton.LeftButton
#: The small phase diagram of these tests, as the CLI's options and as the dock's fields.
CLI = ["--cells", "100", "--x", "p0=0,0.5", "--y", "p=0.1:0.5:2", "--densities", "0.1:1:10"]
CLI += ["--transient", "50", "--steps", "200", "--seed", "7"]
FIELDS = {"cells": "100", "x_axis": "p0=0,0.5", "y_axis": "p=0.1:0.5:2", "densities": "0.1:1:10"}
FIELDS |= {"transient": "50", "steps": "200", "seed": "7"}


def small_spec(steps=200) -> PhaseSpec:
    base = ModelParameters.create(100, vehicles=0, seed=7)
    vehicles = tuple(range(10, 101, 10))
    return PhaseSpec(base, vehicles, parse_axis("p0=0,0.5"), parse_axis("p=0.1:0.5:2"), Measurement(50, steps))


def fill_dock(window, fields=FIELDS):
    dock = window.phase_dock
    for name, text in fields.items():
        dock.inputs.set(name, text)
    return dock


def run_phase(qtbot, window, spec):
    assert window.runs.start(spec, Kind.PHASE, "small")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    return window.phase_view


def same_maps(a: PhaseMaps, b: PhaseMaps) -> None:
    assert (a.done == b.done).all()
    for name in a.maps:
        np.testing.assert_array_equal(a.maps[name], b.maps[name], err_msg=name)  # NaN where NaN


def scene_click(qtbot, graphics, vb, x, y):
    pos = graphics.mapFromScene(vb.mapViewToScene(QtCore.QPointF(x, y)))
    qtbot.mouseClick(graphics.viewport(), LEFT, pos=pos)


@pytest.mark.parametrize(
    "field, text, answer",
    [
        ("x_axis", "p0=0:2:3", "x_axis"),  # p0 beyond [0, 1]
        ("x_axis", "q=0:1:3", "x_axis"),  # no such parameter
        ("x_axis", "p0=0:1", "x_axis"),  # not START:STOP:COUNT
        ("y_axis", "p0=0:1:3", "y_axis"),  # the same parameter as the x axis
        ("y_axis", "vmax=1:2:3", "y_axis"),  # vmax takes integers
        ("branches", "homogeneous,nowhere", "branches"),
    ],
)
def test_the_dock_refuses_a_bad_axis_under_its_field(qtbot, window, field, text, answer):
    dock = fill_dock(window, {**FIELDS, field: text})
    started = []
    dock.start_requested.connect(started.append)
    window.phase_dock.raise_()
    qtbot.mouseClick(dock.start_button, LEFT)
    assert not started and not window.sweep_controller.computing
    shown = [n for n, e in dock.errors.items() if not e.isHidden()]
    assert shown == [answer]
    assert dock.errors[answer].text() and "Traceback" not in dock.errors[answer].text()
    dock.inputs.set(field, FIELDS.get(field, "homogeneous,jam"))  # fixed: it goes, the refusal goes
    assert dock.validate() is not None
    assert all(e.isHidden() for e in dock.errors.values())


def test_a_phase_run_fills_every_cell_as_the_engine_computes_it(qtbot, window):
    spec = small_spec()
    fed = []
    window.sweep_controller.result_changed.connect(lambda filling: fed.append(window.phase_view.maps))
    view = run_phase(qtbot, window, spec)
    assert window.tabs.currentWidget() is view
    direct = PhaseMaps(spec, run_sweep(spec.sweep))
    assert view.maps.complete
    same_maps(view.maps, direct)
    same_maps(fed[0], direct)  # the maps the points fed, cell by cell, before the whole result came
    assert fed[0] is not view.maps
    assert "36" not in window.phase_dock.status.text() and "4 of 4 cells" in window.phase_dock.status.text()
    # The map shows the quantity chosen, every cell coloured (none grey: not yet).
    rgba = view.map_panel.image.image
    assert rgba.shape[:2] == (2, 2) and not (rgba == view.map_panel.PENDING).all(axis=-1).any()
    view.quantity.setCurrentIndex(view.quantity.findData("capacity_drop"))
    assert "Capacity drop" in view.map_panel.plot.titleLabel.text


def test_clicking_a_cell_shows_its_curves_and_a_point_opens_live(qtbot, window):
    # On the scalar kernel: the branches' points at k = 0.7 apart, as the click below wants
    # (auto runs these runs with distributions as words of the ensemble kernel).
    spec = replace(small_spec(), kernel="scalar")
    window.resize(1280, 800)
    view = run_phase(qtbot, window, spec)
    qtbot.waitUntil(lambda: view.map_graphics.isVisible())
    QtGui.QGuiApplication.processEvents()
    scene_click(qtbot, view.map_graphics, view.map_panel.plot.getViewBox(), 1, 0)
    assert view.selected == (1, 0)
    assert view.cell_stack.currentWidget() is view.cell_graphics
    flow = view.result.mean("flow")
    curves = view.cell_panel._curves
    assert len(curves) == len(spec.branches)
    for b, item in enumerate(curves):
        x, y = item.getData()
        np.testing.assert_array_equal(y, flow[spec.curve(1, 0, b)])
        np.testing.assert_array_equal(x, view.result.densities)
    assert "p0 = 0.5, p = 0.1" in view.derived.text() and "capacity" in view.derived.text()
    # The clicked cell's values are said once (below the plots), not again in the hover line.
    view._hovered(view.map_panel.plot.getViewBox().mapViewToScene(QtCore.QPointF(1, 0)))
    assert view.hover.text().strip() == ""
    assert (view.hover.text() + view.derived.text()).count("p0 = 0.5, p = 0.1") == 1
    # Hovering another names the cell and its value.
    view._hovered(view.map_panel.plot.getViewBox().mapViewToScene(QtCore.QPointF(0, 1)))
    assert view.hover.text().startswith("p0 = 0, p = 0.5: capacity ")
    # A point of the cell's diagram: the jam branch at k = 0.7 opens that run live.
    QtGui.QGuiApplication.processEvents()
    j = 6
    vb = view.cell_panel.plot.getViewBox()
    with qtbot.waitSignal(window.controller.reset_done, timeout=20_000):
        scene_click(qtbot, view.cell_graphics, vb, view.result.densities[j], flow[spec.curve(1, 0, 1), j])
    task = [t for t in spec.sweep.tasks() if (t.curve, t.point, t.replica) == (spec.curve(1, 0, 1), j, 0)][0]
    assert window.controller.params == task.params
    assert window.controller.params.seed == int(view.result.seeds[spec.curve(1, 0, 1), j, 0])
    assert window.controller.params.init == "jam" and window.tabs.currentIndex() == 0


def test_cancel_stops_and_keeps_the_finished_cells(qtbot, window):
    spec = replace(small_spec(steps=400_000), kernel="scalar")  # cells finishing one by one
    assert window.runs.start(spec, Kind.PHASE, "long")
    view = window.phase_view
    qtbot.waitUntil(lambda: view.maps is not None and view.maps.done.any(), timeout=120_000)
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=30_000):
        qtbot.mouseClick(window.phase_dock.cancel_button, LEFT)
    result = window.sweep_controller.result
    assert not result.complete
    assert view.maps.done.any() and not view.maps.done.all()
    same_maps(view.maps, PhaseMaps(spec, result))
    assert "cancelled" in window.phase_dock.status.text() and "of 4 cells" in window.phase_dock.status.text()
    rgba = view.map_panel.image.image  # [y, x]: the cells not done are grey
    grey = (rgba == view.map_panel.PENDING).all(axis=-1)
    assert (grey.T == ~view.maps.done).all()


def test_export_writes_the_files_of_the_command_line(qtbot, window, tmp_path):
    dock = fill_dock(window)
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        qtbot.mouseClick(dock.start_button, LEFT)
    view = window.phase_view
    assert view.spec == small_spec()
    app, cli = tmp_path / "app.csv", tmp_path / "cli.csv"
    view.write_csv(app)
    subprocess.run(
        [sys.executable, "-m", "engine.cli", "phase", *CLI, "--threads", "2", "--out", str(cli)], check=True, timeout=300
    )
    assert app.read_bytes() == cli.read_bytes()
    assert (tmp_path / "app.points.csv").read_bytes() == (tmp_path / "cli.points.csv").read_bytes()
    a, c = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("app", "cli"))
    for doc in (a, c):  # when, how and on how many threads: the rest is the same
        for key in ("created", "command", "elapsed_s", "threads", "workers", "files"):
            doc.pop(key)
    assert a == c
    png, svg = tmp_path / "phase.png", tmp_path / "phase.svg"
    view.write_png(png)
    view.write_svg(svg)
    assert QtGui.QImage(str(png)).width() == view.plots.width()
    assert svg.read_text().lstrip().startswith("<?xml")


def test_the_preset_is_in_the_menu_and_shows_in_the_dock(qtbot, window):
    action = window.acts["preset_phase"]
    assert action in window.findChild(QtCore.QObject, "menuPresets").actions()
    calls = []
    window.runs.start = lambda spec, kind, name="", sections=(): calls.append((spec, kind, name)) or True
    action.trigger()
    (spec, kind, name), = calls
    assert kind == Kind.PHASE
    assert window.phase_dock.validate() == spec  # the dock shows what runs
    assert spec.shape == (6, 6) and len(spec.vehicles) == 30 and name == "phase-p0-p"
    assert window.runs.view(Kind.PHASE) is window.phase_view


def test_a_phase_diagram_saved_by_the_command_line_opens_without_computing(qtbot, window, tmp_path):
    """vdr-tca phase --save writes a saved sweep holding the phase: File → Open shows the same
    maps (as PhaseMaps of the same runs), the dock its settings, a click its cells; the tab's
    Save writes a file that opens again the same."""
    saved = tmp_path / "cli.npz"
    subprocess.run(
        [sys.executable, "-m", "engine.cli", "phase", *CLI, "--out", str(tmp_path / "cli.csv"), "--save", str(saved)],
        check=True, timeout=300,
    )  # fmt: skip
    assert window.opening.open_sweep(saved)
    assert not window.sweep_controller.computing
    view = window.phase_view
    assert window.tabs.currentWidget() is view and view.spec == small_spec()
    same_maps(view.maps, PhaseMaps(small_spec(), run_sweep(small_spec().sweep, threads=2)))
    assert window.phase_dock.validate() == small_spec()
    assert "opened cli.npz" in window.phase_dock.status.text()
    again = tmp_path / "app.npz"
    view.write_sweep(again)
    window.opening.open_sweep(again)
    same_maps(window.phase_view.maps, PhaseMaps(small_spec(), run_sweep(small_spec().sweep, threads=2)))


def test_a_saved_plain_sweep_is_no_phase_diagram(tmp_path):
    from engine.files.phase import load_phase
    from engine.files.saved import save_sweep_bytes
    from engine.files.strict import FileFormatError

    spec = small_spec(steps=20)
    path = tmp_path / "plain.npz"
    path.write_bytes(save_sweep_bytes(run_sweep(spec.sweep, threads=1)))
    with pytest.raises(FileFormatError, match="not a phase diagram"):
        load_phase(path)
    # a phase whose cells are not the sweep's curves is refused, not shown wrong
    import dataclasses

    from engine.files.phase import phase_spec_to_dict

    other = phase_spec_to_dict(dataclasses.replace(spec, y=parse_axis("p=0.2,0.5")))
    with np.load(path) as npz:  # a file that says so is refused
        members = {k: npz[k] for k in npz.files}
    members["meta"] = np.array(json.dumps({**json.loads(str(members["meta"][()])), "phase": other}))
    np.savez_compressed(path, **members)
    with pytest.raises(FileFormatError, match="not the sweep's curves"):
        load_phase(path)


def test_phase_figure_draws_a_saved_phase_diagram_headless(qtbot, tmp_path, capsys):
    from vdrgui.figures import phase_main

    saved = tmp_path / "ph.npz"
    subprocess.run(
        [sys.executable, "-m", "engine.cli", "phase", *CLI, "--out", str(tmp_path / "ph.csv"), "--save", str(saved)],
        check=True, timeout=300,
    )  # fmt: skip
    png = tmp_path / "fig.png"
    assert phase_main([str(saved), "--out", str(png), "--cell", "0.5,0.5", "--size", "900x400"]) == 0
    image = QtGui.QImage(str(png))
    assert image.width() > 800 and image.height() > 200  # the plots: no toolbar, title or notes
    assert (tmp_path / "fig.svg").read_text().lstrip().startswith("<?xml")
    assert "p0 = 0.5, p = 0.5: capacity" in capsys.readouterr().out
    for bad, says in (
        (["--cell", "0.3,0.5"], "--cell: expected X,Y with X one of the p0 values"),
        (["--quantity", "speed"], "--quantity: unknown 'speed'"),
        (["--size", "10x10"], "--size: expected WxH"),
    ):
        assert phase_main([str(saved), "--out", str(tmp_path / "bad.png"), *bad]) == 2
        assert capsys.readouterr().err.startswith(f"vdrgui phase-figure: error: {says}")
    assert phase_main([str(tmp_path / "ph.csv"), "--out", str(tmp_path / "bad.png")]) == 2
    assert "not a saved VDR-TCA sweep" in capsys.readouterr().err
    assert not (tmp_path / "bad.png").exists()


def test_a_phase_diagram_run_on_dask_names_it_in_its_files(qtbot, window, tmp_path):
    """The Compute setting applies to phase diagrams: on a Dask local cluster the maps are the
    threads' and the exported sidecar and the saved file say where it ran."""
    pytest.importorskip("distributed")
    from engine.files.saved import load_sweep

    dock = window.sweep_dock
    dock.compute.form.set("compute", "dask-local")
    dock.compute.form.fields["local_workers"].setText("1")
    dock.compute.form.fields["local_workers"].editingFinished.emit()
    view = run_phase(qtbot, window, small_spec(steps=50))
    assert "on a Dask local cluster, 1 worker" in window.phase_dock.status.text()
    same_maps(view.maps, PhaseMaps(small_spec(steps=50), run_sweep(small_spec(steps=50).sweep, threads=2)))
    view.write_csv(tmp_path / "p.csv")
    doc = json.loads((tmp_path / "p.json").read_text())
    assert (doc["backend"], doc["workers"]) == ("dask-local", 1)
    view.write_sweep(tmp_path / "p.npz")
    assert load_sweep(tmp_path / "p.npz", with_meta=True)[1]["backend"]["backend"] == "dask-local"

