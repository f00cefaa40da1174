"""Sweeps in the app (pytest-qt, offscreen): progress and results in order, cancel, no mixing,
closing mid-sweep, exports read back, presets, opening a point live, headless figures."""

import json
import multiprocessing
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest
from PySide6 import QtGui, QtWidgets

from engine import experiments
from engine.files import presets, tables
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.runs import run
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec
from vdrgui.window.mainwindow import MainWindow

BASE = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.2, seed=3)


def small_spec(steps=300, vehicles=(10, 30, 50, 70, 90)):
    curves = (Curve("p = 0.2", (("p", 0.2),)), Curve("p = 0.6", (("p", 0.6),)))
    return SweepSpec(BASE, vehicles, Measurement(50, steps), curves=curves)


def test_small_sweep_reports_progress_and_every_point(qtbot, window):
    spec = small_spec()
    progress, points = [], []
    assert window.runs.start(spec, "fundamental", "small")
    job = window.sweep_controller.job
    job.progress.connect(lambda j, d, t: progress.append((d, t)))
    job.partial.connect(lambda j, r: points.append((r.curve, r.point)))
    with qtbot.waitSignal(job.returned, timeout=60_000):
        pass
    qtbot.waitUntil(lambda: window.sweep_controller.result.complete)
    assert sorted(points) == [(c, j) for c in range(2) for j in range(5)]
    done = [d for d, _ in progress]
    assert done == sorted(done) and done[-1] == progress[-1][1]
    view = window.views["fundamental"]
    assert view.result.complete
    # What is shown is what the engine computes for each point on its own.
    t = spec.tasks()[3]
    alone = run(t.params, t.measurement).summary
    assert view.result.scalars["flow"][t.curve, t.point, 0] == alone.flow
    assert "capacity" in view.derived.text()
    assert window.sweep_dock.progress.value() == 1000


def test_cancel_stops_and_the_app_stays_usable(qtbot, window):
    long_spec = small_spec(steps=2_000_000, vehicles=tuple(range(10, 100, 10)))
    window.runs.start(long_spec, "fundamental", "long")
    job = window.sweep_controller.job
    qtbot.waitUntil(lambda: window.sweep_controller.result is not None, timeout=20_000)  # it has begun
    window.sweep_controller.cancel()
    with qtbot.waitSignal(job.returned, timeout=20_000):
        pass
    assert not window.sweep_controller.result.complete
    assert "cancelled" in window.sweep_dock.status.text()
    window.runs.start(small_spec(), "order", "after")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        pass
    assert window.views["order"].result.complete


def test_new_sweep_while_one_runs_does_not_mix_results(qtbot, window):
    window.confirm_replace = lambda: True
    a = small_spec(steps=2_000_000)
    b = replace(small_spec(), base=BASE.with_changes(seed=77))
    window.runs.start(a, "fundamental", "a")
    job_a = window.sweep_controller.job
    a_finished = []
    job_a.finished.connect(a_finished.append)
    qtbot.waitUntil(lambda: window.sweep_controller.result is not None, timeout=20_000)  # a has begun
    window.runs.start(b, "fundamental", "b")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        pass
    qtbot.waitUntil(lambda: len(a_finished) == 1, timeout=20_000)  # a's last signal: every late one has come
    res = window.views["fundamental"].result
    assert res.spec == b and res.complete
    for t in b.tasks():
        assert res.scalars["flow"][t.curve, t.point, 0] == run(t.params, t.measurement).summary.flow
    # Declining the question keeps the running sweep.
    window.runs.start(a, "fundamental", "a again")
    running = window.sweep_controller.job
    qtbot.waitUntil(lambda: window.views["fundamental"].result.spec == a, timeout=20_000)
    window.confirm_replace = lambda: False
    assert window.runs.start(b, "fundamental", "declined") is False
    assert window.sweep_controller.job is running and window.views["fundamental"].result.spec == a
    window.sweep_controller.cancel()
    qtbot.waitUntil(lambda: not running.is_running(), timeout=20_000)


def test_closing_during_a_sweep_stops_every_thread(qtbot, qthreads):
    win = MainWindow(autorun=False)
    qtbot.addWidget(win)
    win.show()
    win.runs.start(small_spec(steps=2_000_000), "fundamental", "long")
    job = win.sweep_controller.job
    asked = []
    win.confirm_close = lambda: asked.append(1) or False
    win.close()  # No: nothing is lost
    assert asked and win.isVisible() and win.sweep_controller.computing
    win.confirm_close = lambda: True
    seen = []
    job.progress.connect(lambda *a: seen.append(a))
    qtbot.waitUntil(lambda: len(seen) > 0, timeout=20_000)
    # The sweep runs in a worker process of its own (no GIL shared with the window).
    workers = [p for p in multiprocessing.active_children() if p.name == "vdr-sweep"]
    assert workers and all(p.is_alive() for p in workers)
    win.close()
    assert qthreads.running() == []
    assert not any(p.is_alive() for p in workers)  # the worker stopped, the spare dismissed
    assert not [p for p in multiprocessing.active_children() if p.name == "vdr-sweep"]


def finished_fd_view(qtbot, window):
    """The Fundamental tab after :func:`small_spec` has run to the end, drawn at 1280 x 800."""
    window.runs.start(small_spec(), "fundamental", "fd")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        pass
    window.resize(1280, 800)
    view = window.views["fundamental"]
    view.redraw()
    QtWidgets.QApplication.processEvents()
    return view


def test_exports_read_back(qtbot, window, tmp_path):
    view = finished_fd_view(qtbot, window)
    png, svg, csv = tmp_path / "fd.png", tmp_path / "fd.svg", tmp_path / "fd.csv"
    view.write_png(png)
    view.write_svg(svg)
    view.write_csv(csv)
    img = QtGui.QImage(str(png))
    assert img.width() == view.graphics.width() and img.height() == view.graphics.height()
    pixels = {img.pixel(x, y) for x in range(0, img.width(), 7) for y in range(0, img.height(), 7)}
    assert len(pixels) > 20  # drawn, not blank
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg") and len(list(root.iter())) > 50
    data = np.genfromtxt(csv, names=True, delimiter=",")
    r = view.result
    for c in range(2):
        rows = data[data["curve"] == c]
        assert np.allclose(rows["flow"], r.mean("flow")[c]) and np.allclose(rows["m2"], r.mean("m2")[c])
        assert np.allclose(rows["density"], r.densities)
    meta = json.loads((tmp_path / "fd.json").read_text())
    assert meta["vehicles"] == list(r.spec.vehicles)
    saved = tmp_path / "fd.npz"
    view.write_sweep(saved)
    assert window.opening.open_sweep(saved)
    assert tables.sweep_csv(window.views["fundamental"].result) == tables.sweep_csv(r)


def test_distribution_view_and_sections(qtbot, window, tmp_path):
    window.runs.start(small_spec(), "distributions", "hist", sections=(0.5,))
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        pass
    view = window.views["distributions"]
    view.redraw()
    probs = view.result.probabilities("speed")
    assert np.allclose(probs.sum(axis=2), 1.0)
    assert view.section_panels[0].plot.titleLabel.text.startswith("k = 0.5")
    path = tmp_path / "hist.csv"
    view.write_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("density,quantity,class,probability")
    assert (tmp_path / "hist-table.csv").exists()


def test_broken_or_foreign_preset_is_refused_and_changes_nothing(qtbot, window, tmp_path, monkeypatch):
    messages = []
    monkeypatch.setattr(QtWidgets.QMessageBox, "warning", lambda *a, **k: messages.append(a[2]))
    before = {n: window.sweep_dock.value(n) for n in window.sweep_dock.fields}
    for text in (
        "{not json",
        json.dumps({"hello": 1}),
        json.dumps({"format": "vdr-tca-preset", "kind": "order"}),
        json.dumps({"format": "vdr-tca-preset", "kind": "order", "sweep": {"base": {"cells": -1}}}),
    ):
        path = tmp_path / "bad.json"
        path.write_text(text)
        assert window.opening.load_preset(path) is False
    assert len(messages) == 4 and all(m.startswith(str(tmp_path)) for m in messages)
    assert {n: window.sweep_dock.value(n) for n in window.sweep_dock.fields} == before
    assert window.sweep_controller.job is None


def test_user_preset_round_trip(qtbot, window, tmp_path):
    spec = small_spec()
    window.sweep_dock.show_spec(spec, "order")
    window.tabs.setCurrentWidget(window.views["order"])
    path = tmp_path / "mine.json"
    assert window.opening.save_preset(path, "sweep")
    assert presets.read_preset(path.read_text())["spec"] == spec
    assert window.opening.load_preset(path)
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        pass
    assert window.views["order"].result.spec == spec


def test_clicking_a_point_opens_that_run_live(qtbot, window):
    spec = small_spec()
    window.runs.start(spec, "fundamental", "fd")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        pass
    with qtbot.waitSignal(window.controller.reset_done, timeout=20_000):
        window.open_point_live("fundamental", 1, 2)
    p = window.controller.params
    t = [t for t in spec.tasks() if (t.curve, t.point, t.replica) == (1, 2, 0)][0]
    assert p == t.params
    assert window.tabs.currentIndex() == 0


def test_paper_presets_are_in_the_menu(qtbot, window):
    names = {a.objectName() for a in window.findChildren(QtGui.QAction)}
    for e in experiments.EXPERIMENTS.values():
        if e.sweep is not None:
            assert f"preset_{e.name}" in names
        for i in range(len(e.timespace)):
            assert f"preset_{e.name}_{i}" in names


def test_figure_command_writes_all_eleven(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "vdrgui", "figure", "--all", "--scale", "0.005", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    for name in experiments.EXPERIMENTS:
        for ext in ("png", "svg", "csv", "json"):
            assert (tmp_path / f"{name}.{ext}").stat().st_size > 0, (name, ext)
        img = QtGui.QImage(str(tmp_path / f"{name}.png"))
        assert img.width() >= 800 and img.height() >= 600
        ET.parse(tmp_path / f"{name}.svg")
    proc = subprocess.run(
        [sys.executable, "-m", "vdrgui", "figure", "nope", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "unknown figure" in proc.stderr


@pytest.mark.slow
def test_figures_find_the_papers_transitions(qtbot, tmp_path):
    from vdrgui.figures import render

    # The paper's transient (1000 steps) with a shorter window: p0 = 0, p = 1 is deterministic
    # once settled, so the transitions do not need the full 10^4 / 10^5 measured steps.
    for name, expected in (("m2", "0.3333, 0.4000, 0.6667"), ("fd-p-family", "0.3300, 0.4000, 0.6700")):
        exp = experiments.get(name)
        sweep = replace(exp.sweep, curves=exp.sweep.curves[-1:], measurement=Measurement(1000, 1000))
        res = experiments.compute(replace(exp, sweep=sweep))
        render(res, tmp_path)
        derived = json.loads((tmp_path / f"{name}.json").read_text())["derived"]
        assert any(expected in line for line in derived), derived
        q = res.sweep.mean("flow")[0]
        k = res.sweep.densities
        if name == "m2":
            for kt, qt in ((1 / 3, 1 / 3), (0.4, 0.2), (2 / 3, 1 / 3)):
                assert q[np.argmin(np.abs(k - kt))] == pytest.approx(qt, abs=1e-12)


def test_progress_of_a_sweep_larger_than_2_to_the_31_updates(qtbot, window):
    # Qt's int is 32 bits: the work counts must travel as Python objects.
    spec = SweepSpec(BASE, (100,), Measurement(0, 25_000_000))
    assert spec.tasks()[0].work > 2**31
    window.runs.start(spec, "fundamental", "huge")
    job = window.sweep_controller.job
    seen = []
    job.progress.connect(lambda j, d, t: seen.append(t))
    qtbot.waitUntil(lambda: len(seen) > 0, timeout=20_000)
    assert seen[0] == spec.tasks()[0].work
    window.sweep_controller.cancel()
    qtbot.waitUntil(lambda: not job.is_running(), timeout=20_000)


def test_units_switch_converts_both_fundamental_diagrams(qtbot, window):
    window.runs.start(small_spec(), "fundamental", "units")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=60_000):
        pass
    view = window.views["fundamental"]
    view.redraw()
    r = view.result
    view.units.setChecked(True)
    flow_item, speed_item = view.panels[0]._curves[0], view.panels[1]._curves[0]
    assert np.allclose(flow_item.getData()[1], r.mean("flow")[0] * 3600)
    assert np.allclose(speed_item.getData()[1], r.mean("speed")[0] * 27)
    assert "vehicles/h" in view.panels[0].plot.getAxis("left").labelText
    assert "km/h" in view.panels[1].plot.getAxis("left").labelText
    # The tick labels are the values themselves: the flow axis switched from 0..0.8 veh/step to
    # veh/h kept pyqtgraph's x1000 rescale and read 3e+06 vehicles/h.
    tops = ((view.panels[0], r.mean("flow").max() * 3600), (view.panels[1], r.mean("speed").max() * 27))
    # Once the views have taken the new range, it holds the curves in the new units.
    qtbot.waitUntil(lambda: all(p.plot.getViewBox().viewRange()[1][1] >= top for p, top in tops))
    for panel, top in tops:
        axis = panel.plot.getAxis("left")
        assert axis.autoSIPrefixScale == 1.0
        lo, hi = panel.plot.getViewBox().viewRange()[1]
        assert hi < 2 * top
        ticks = [v for level in axis.tickValues(lo, hi, axis.height()) for v in level[1]]
        assert max(float(t) for t in axis.tickStrings(ticks, axis.autoSIPrefixScale, 1)) < 2 * top


def test_order_sweeps_skip_the_distributions_and_a_distributions_sweep_refuses_to(qtbot, window):
    dock = window.sweep_dock
    dock.inputs.set("kind", "order")
    assert dock.value("distributions") == "skip"
    spec, kind = dock.validate()
    assert kind == "order" and spec.measurement.distributions is False
    dock.inputs.set("kind", "distributions")
    assert dock.value("distributions") == "measure"
    dock.inputs.set("distributions", "skip")
    assert dock.validate() is None
    error = dock.errors["distributions"]
    assert error.isVisibleTo(window) and "needs them" in error.text()
    # A paper preset keeps its own choice (m2: skip; hist-normal: measure).
    dock.show_spec(experiments.get("m2").sweep, "order")
    assert dock.value("distributions") == "skip"
    dock.show_spec(experiments.get("hist-normal").sweep, "distributions")
    assert dock.value("distributions") == "measure"


def test_a_partial_result_is_drawn_in_every_panel(qtbot, window):
    # A cancelled sweep (or a saved partial one) is shown once, not filled in: every panel
    # must show its points, not only the one whose turn it was.
    spec = small_spec()
    stop_after = {"n": 0}

    def count(_point):
        stop_after["n"] += 1

    result = run_sweep(spec, threads=1, on_point=count, should_stop=lambda: stop_after["n"] >= 3)
    assert 0 < result.completed.sum() < result.completed.size
    view = window.views["fundamental"]
    view.set_result(result, "partial")
    drawn = [sum(len(item.xData) for item in p._curves if item.xData is not None) for p in view.panels]
    assert drawn[0] == drawn[1] == int(result.completed.any(axis=2).sum())
    view.units.setChecked(True)  # a redraw after a units switch redraws both too
    flow = view.panels[0]._curves[0].yData
    assert flow is not None and np.all(flow > 100)  # veh/h, not veh/step


def test_fundamental_view_holds_still_while_curves_fill_in(qtbot, window):
    # While a sweep runs, the (k, q) and (k, v) views stay at bounds no curve can leave (q <=
    # vmax / (vmax + 1), v <= vmax), so the axes are not laid out again at every point; the
    # finished result gets the automatic range back.
    spec = small_spec()
    seen = []
    result = run_sweep(spec, threads=1, on_point=seen.append, should_stop=lambda: len(seen) >= 6)
    assert 0 < result.completed.sum() < result.completed.size
    view = window.views["fundamental"]
    window.tabs.setCurrentWidget(view)
    view.set_result(result, "filling", filling_in=True)
    view.set_result(result, "filling", filling_in=True)  # both panels took their turn
    vmax = spec.base.vmax
    for panel, top in zip(view.panels, (vmax / (vmax + 1), vmax), strict=True):
        vb = panel.plot.getViewBox()
        (x0, x1), (y0, y1) = vb.viewRange()
        assert not any(vb.autoRangeEnabled())
        assert y0 < 0 < top < y1 < 1.1 * top and x0 < 0 and x1 > max(result.densities)
        for item in panel._curves:
            assert np.all(item.yData <= top) and np.all(item.yData >= 0)
    view.set_result(result, "cancelled")  # a sweep that stops early gets it back too
    for panel in view.panels:
        assert all(panel.plot.getViewBox().autoRangeEnabled())
    view.set_result(run_sweep(spec, threads=1), "done")
    for panel in view.panels:
        assert all(panel.plot.getViewBox().autoRangeEnabled())


def test_a_zoom_during_a_sweep_is_kept(qtbot, window):
    spec = small_spec()
    seen = []
    partial = run_sweep(spec, threads=1, on_point=seen.append, should_stop=lambda: len(seen) >= 6)
    view = window.views["fundamental"]
    window.tabs.setCurrentWidget(view)
    for _ in range(2):
        view.set_result(partial, "filling", filling_in=True)
    vb = view.panels[0].plot.getViewBox()
    vb.setRange(xRange=(0.1, 0.2), yRange=(0.05, 0.1), padding=0)  # as a mouse zoom does
    vb.sigRangeChangedManually.emit(vb.state["mouseEnabled"])
    for result, filling in ((partial, True), (partial, True), (run_sweep(spec, threads=1), False)):
        view.set_result(result, "sweep", filling_in=filling)
        (x0, x1), (y0, y1) = vb.viewRange()
        assert (x0, x1, y0, y1) == pytest.approx((0.1, 0.2, 0.05, 0.1))
    # The next sweep's view is the app's again.
    view.set_result(run_sweep(small_spec(steps=200), threads=1), "next")
    assert all(vb.autoRangeEnabled())


def test_a_hidden_view_is_drawn_when_shown(qtbot, window):
    # A sweep filling in behind another tab costs the window nothing until its tab is shown.
    spec = small_spec()
    seen = []
    partial = run_sweep(spec, threads=1, on_point=seen.append, should_stop=lambda: len(seen) >= 6)
    view = window.views["fundamental"]
    window.tabs.setCurrentIndex(0)
    assert not view.isVisible()

    def drawn():
        return [sum(len(i.xData) for i in p._curves if i.xData is not None) for p in view.panels]

    view.set_result(partial, "filling", filling_in=True)
    assert drawn() == [0, 0]
    window.tabs.setCurrentWidget(view)
    assert drawn() == [int(partial.completed.any(axis=2).sum())] * 2
    for p in view.panels:  # still filling in: the views hold still, as they will next time
        assert not any(p.plot.getViewBox().autoRangeEnabled())


def test_a_sweep_just_started_says_it_is_running_not_stopped(qtbot, window):
    """Before its first point, a started sweep's tab says its derived values come when it is
    done (it said "Stopped with 0 of N runs" while the dock said running)."""
    window.runs.start(small_spec(steps=2_000_000), "fundamental", "long")
    sweeps, view = window.sweep_controller, window.views["fundamental"]
    qtbot.waitUntil(lambda: sweeps.result is not None and view.result is sweeps.result, timeout=30_000)
    assert "appear when the sweep is done" in view.derived.text() and "Stopped" not in view.derived.text()
    with qtbot.waitSignal(sweeps.finished, timeout=60_000):
        sweeps.cancel()
