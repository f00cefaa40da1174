"""What the plots draw themselves stays readable (pytest-qt, offscreen): the live diagram's time
axis in steps and in seconds, the empty views, the regime labels, the histogram classes, and
``clipped_labels()`` — the views' own check, which ``vdrgui --report`` lists — at two window
sizes after a sweep like the fd-p-family figure's."""

import numpy as np
import pytest
from PySide6 import QtCore, QtWidgets

from engine.measure import analysis
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.spec import Curve, SweepSpec
from vdrgui import report
from vdrgui.views.results import ResultsView
from vdrgui.views.timespace import TimeSpaceView
from vdrgui.widgets.clipping import tick_texts

SIZES = ((1366, 768), (1024, 700))
EXTREME = ModelParameters.create(100, vehicles=0, p0=0.0, p=1.0, seed=7)
DENSITIES = tuple(range(2, 100, 2))  # k = 0.02 .. 0.98 on K = 100: all four regimes


def fd_p_family_like():
    """The fd-p-family figure's sweep, small: p0 = 0, p = 0 .. 1, the last curve p = 1."""
    curves = tuple(Curve(f"p = {p:.2f}", (("p", p),)) for p in (0.0, 0.25, 0.5, 0.75, 0.9, 1.0))
    return SweepSpec(EXTREME, DENSITIES, Measurement(200, 300), curves=curves)


def hist_like():
    return SweepSpec(EXTREME.with_changes(p0=0.5, p=0.01), DENSITIES, Measurement(100, 300))


def _sweep(qtbot, window, spec, kind, name="test"):
    assert window.runs.start(spec, kind, name)
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    view = window.views[kind]
    window.tabs.setCurrentWidget(view)
    qtbot.waitUntil(lambda: view.result is not None and view.result.complete)
    return view


def _resize(qtbot, window, size):
    window.resize(*size)
    qtbot.waitUntil(lambda: (window.width(), window.height()) == size)
    QtWidgets.QApplication.processEvents()


def _no_clipped(qtbot, view):
    """Wait for the layout to settle, then there must be nothing to report."""
    try:
        qtbot.waitUntil(lambda: view.clipped_labels() == [], timeout=5000)
    except qtbot.TimeoutError:
        pytest.fail(f"{view.objectName()}: {view.clipped_labels()}")


def _overlapping(texts):
    return [
        (a, b)
        for i, (ra, a) in enumerate(texts)
        for rb, b in texts[i + 1 :]
        if ra.intersected(rb).width() > 1 and ra.intersected(rb).height() > 1
    ]


# -- the live diagram ---------------------------------------------------------------------------


def _diagram(qtbot, first_step, real_units=False, size=(520, 600)):
    view = TimeSpaceView()
    qtbot.addWidget(view)
    view.resize(*size)
    view.show()
    view.configure(300, 5, 1)
    view.set_real_units(real_units)
    rng = np.random.default_rng(1)
    rows = rng.integers(0, 7, (580, 300)).astype(np.uint8)
    with qtbot.waitSignal(view.painted, timeout=5000):
        view.show_rows(rows, first_step, first_step + 579)
        view.show_configuration(rows[-1])
    return view


def test_km_s_time_axis_has_no_si_prefix(qtbot, window):
    canvas = window.canvas
    rows = np.ones((580, 100), np.uint8)
    canvas.show_rows(rows, 10**7, 10**7 + 579)  # a long run: ten million steps
    window.acts["actionRealUnits"].setChecked(True)
    qtbot.waitUntil(lambda: "Time" in canvas.plot.getAxis("left").label.toPlainText())
    for name, want in (("left", "Time [s]"), ("bottom", "Space [km]")):
        text = canvas.plot.getAxis(name).label.toPlainText().strip()
        assert text == want, text  # plain seconds are labelled in seconds, not "Time (Ms)"
    canvas.show_rows(rows, 10**4, 10**4 + 579)
    assert canvas.plot.getAxis("left").label.toPlainText().strip() == "Time [s]"
    window.acts["actionRealUnits"].setChecked(False)
    assert canvas.plot.getAxis("left").label.toPlainText().strip() == "Time [steps]"


@pytest.mark.parametrize("real_units", [False, True])
@pytest.mark.parametrize("first_step", [0, 10**7, 10**9])
def test_time_labels_fit_the_axis_beside_its_title(qtbot, first_step, real_units):
    view = _diagram(qtbot, first_step, real_units)
    axis = view.plot.getAxis("left")
    qtbot.waitUntil(lambda: view.clipped_labels() == [], timeout=5000)
    labels = axis.label_rects()
    assert len(labels) >= 5
    digits = len(str(first_step + 579))
    assert any(len(t) == digits for _r, t in labels)  # the step numbers, in full
    bounds = axis.boundingRect()
    title = axis.mapRectFromScene(axis.label.mapRectToScene(axis.label.boundingRect()))
    margin = axis.label.document().documentMargin()
    title_right = title.right() - margin
    for rect, text in labels:
        assert bounds.left() <= rect.left() and rect.right() <= bounds.right(), text  # not cut
        assert rect.left() >= title_right, (text, rect.left(), title_right)  # not over the title
    # Back to small numbers (a reset): the axis gives the room back.
    wide = axis.width()
    view.show_rows(np.zeros((580, 300), np.uint8), 0, 579)
    if first_step >= 10**7:
        qtbot.waitUntil(lambda: axis.width() < wide)


def test_no_auto_range_button_after_a_click(qtbot):
    view = _diagram(qtbot, 100)
    for plot in (view.plot, view.strip_plot):
        plot.getViewBox().setRange(xRange=(10, 20))  # as after a pan: auto-range is off
        plot.mouseHovering = True
        plot.updateButtons()
        assert not plot.autoBtn.isVisible()


# -- empty views --------------------------------------------------------------------------------


def test_an_empty_diagram_says_what_it_waits_for(qtbot):
    view = TimeSpaceView()
    qtbot.addWidget(view)
    view.resize(480, 500)
    view.show()
    qtbot.waitExposed(view)
    assert view.message.isVisible() and view.message.toPlainText() == TimeSpaceView.WAITING
    assert view.cover.isVisible() and view.cover.rect() == QtCore.QRectF(view.rect())  # no axes of nothing
    r = view.message.sceneBoundingRect()
    assert 0 <= r.left() and r.right() <= view.width() and 0 <= r.top() and r.bottom() <= view.height()
    assert view.clipped_labels() == []
    view.configure(100, 5, 1)
    with qtbot.waitSignal(view.painted, timeout=5000):
        view.show_rows(np.ones((50, 100), np.uint8), 0, 49)
    assert not view.message.isVisible() and not view.cover.isVisible()  # the diagram, at once
    assert view.clipped_labels() == []


@pytest.mark.parametrize("size", SIZES)
def test_empty_result_views_say_what_to_do_in_full(qtbot, window, size):
    _resize(qtbot, window, size)
    for view in window.views.values():
        window.tabs.setCurrentWidget(view)
        qtbot.waitUntil(view.isVisible)
        QtWidgets.QApplication.processEvents()
        assert view.empty.isVisible() and view.empty.text() == ResultsView.EMPTY
        assert "Sweep dock" in view.empty.text() and "Presets menu" in view.empty.text()
        assert view.empty.heightForWidth(view.empty.width()) <= view.empty.height()  # in full
        assert not view.graphics.isVisible()  # no empty axes
        assert view.clipped_labels() == []
        cut = [e for e in report.clipped_widgets(window) if e["objectName"] == view.empty.objectName()]
        assert cut == []


@pytest.mark.parametrize("distributions", [False, True])
def test_after_a_sweep_the_other_empty_tabs_say_what_they_need(qtbot, window, distributions):
    """Issue 21, item 4: after a fundamental-diagram sweep, Distributions and M1, M2 said "No
    results yet. Start a sweep…" as if nothing had run."""
    spec = SweepSpec(EXTREME, (20, 40), Measurement(20, 50, distributions=distributions))
    _sweep(qtbot, window, spec, "fundamental", "fd-check")
    dist, order = window.views["distributions"], window.views["order"]
    for view in (dist, order):
        window.tabs.setCurrentWidget(view)
        qtbot.waitUntil(view.isVisible)
        assert view.empty.isVisible() and "No results yet" not in view.empty.text()
        assert "The last sweep (fd-check) was a fundamental-diagram sweep" in view.empty.text()
        assert view.empty.heightForWidth(view.empty.width()) <= view.empty.height()  # in full
    assert ("measured no distributions" in dist.empty.text()) != distributions
    assert 'turn Distributions on' in dist.empty.text() or distributions
    assert 'Experiment "Distributions"' in dist.empty.text() and '"hist-normal"' in dist.empty.text()
    assert "M1 and M2 are drawn for an order-parameter sweep" in order.empty.text()
    assert 'Experiment "Order parameters"' in order.empty.text()


@pytest.mark.parametrize("view_kind", ["fundamental", "distributions", "order"])
@pytest.mark.parametrize("run_kind", ["fundamental", "distributions", "order", "phase"])
def test_every_empty_tab_says_what_it_needs_after_any_other_run(qtbot, window, view_kind, run_kind):
    view = window.views[view_kind]
    view.note_other_run(run_kind, "last")
    text = view.empty.text()
    if run_kind == view_kind:  # its own kind: it shows the result, the text is not touched
        assert text == ResultsView.EMPTY
        return
    assert "No results yet" not in text and "The last sweep (last) was a" in text
    assert "Sweep dock" in text and "Presets menu" in text
    assert ("phase diagram" in text) == (run_kind == "phase")


# -- the result views ---------------------------------------------------------------------------


@pytest.mark.parametrize("size", SIZES)
def test_regime_labels_of_p0_0_p_1_do_not_overlap(qtbot, window, size):
    spec = SweepSpec(EXTREME, DENSITIES, Measurement(200, 300))
    view = _sweep(qtbot, window, spec, "fundamental")
    _resize(qtbot, window, size)
    _no_clipped(qtbot, view)
    regimes = [name for name, *_ in analysis.REGIMES]
    roman = ("I", "II", "III", "IV")
    for panel in view.panels:
        texts = tick_texts(panel.spans)
        assert len(texts) == 4, texts  # every regime named (in full where it fits)
        for (_r, text), name, numeral in zip(texts, regimes, roman, strict=True):
            assert text in (f"({numeral}) {name}", numeral)
        assert _overlapping(texts) == []
        view_rect = panel.plot.getViewBox().sceneBoundingRect()
        assert all(r.bottom() <= view_rect.top() + 1 for r, _t in texts)  # above the data


@pytest.mark.parametrize("size", SIZES)
def test_histogram_class_labels_do_not_overlap(qtbot, window, size):
    view = _sweep(qtbot, window, hist_like(), "distributions")
    _resize(qtbot, window, size)
    _no_clipped(qtbot, view)
    for panel in view.section_panels + view.maps:
        axis = panel.plot.getAxis("bottom" if panel in view.section_panels else "left")
        texts = tick_texts(axis)
        assert _overlapping(texts) == [], (panel.quantity, texts)
        assert "0" in [t for _r, t in texts] or panel.quantity == "time_gap"
    ends = {p.quantity: [t for _r, t in tick_texts(p.plot.getAxis("bottom"))] for p in view.section_panels}
    assert "≥10" in ends["space_gap"]
    assert "≥10" in ends["time_gap"] and "+∞" in ends["time_gap"]  # the classes numbers cannot tell


def test_clipped_labels_finds_text_on_the_data(qtbot, window):
    # The check is real: a label put on a curve, one cut by the plot's edge and two on top of
    # each other are reported.
    import pyqtgraph as pg

    view = _sweep(qtbot, window, fd_p_family_like(), "fundamental")
    _no_clipped(qtbot, view)
    plot = view.panels[0].plot
    curve, _name = view.panels[0].legend_entries()[0]
    x, y = curve.getData()
    on_curve = pg.TextItem("on the curve", anchor=(0.5, 0.5))
    on_curve.setPos(x[len(x) // 2], y[len(y) // 2])
    (x0, _x1), (_y0, y1) = plot.getViewBox().viewRange()
    cut = pg.TextItem("cut at the left edge of the plot", anchor=(0.5, 0))
    cut.setPos(x0, y1)
    for item in (on_curve, cut):
        plot.addItem(item, ignoreBounds=True)
    QtWidgets.QApplication.processEvents()
    found = {(e["text"], e["what"]) for e in view.clipped_labels()}
    assert ("on the curve", "lies on the data") in found
    assert ("cut at the left edge of the plot", "cut by its plot area") in found
    for item in (on_curve, cut):
        plot.removeItem(item)
    assert view.clipped_labels() == []


@pytest.mark.parametrize("size", SIZES)
def test_nothing_clipped_after_an_fd_p_family_like_sweep(qtbot, window, size):
    view = _sweep(qtbot, window, fd_p_family_like(), "fundamental", "fd-p-family")
    _resize(qtbot, window, size)
    _no_clipped(qtbot, view)
    legend = [label.text for _s, label in view.legend.item.items]
    assert legend[:6] == [f"p = {p:.2f}" for p in (0.0, 0.25, 0.5, 0.75, 0.9, 1.0)]
    assert "capacity" in legend
    for panel in view.panels:  # every curve drawn, the legend outside the plots
        curves = [item for item, name in panel.legend_entries() if name.startswith("p = ")]
        assert len(curves) == 6 and all(len(c.getData()[0]) == len(DENSITIES) for c in curves)
        assert view.legend.item.parentItem() is not panel.plot.getViewBox()
    # The view's own widgets (title, units box, buttons) are not cut either.
    own = ("resultsTitle_", "units_", "export_", "derived_", "graphics_", "resultsEmpty_")
    assert [e for e in report.clipped_widgets(window) if str(e["objectName"]).startswith(own)] == []
    assert view.title.text().startswith("<b>fd-p-family</b>")
    # Every view of the window is checked by vdrgui --report through clipped_labels().
    assert not [e for e in report.clipped_widgets(window) if str(e["objectName"]).startswith("results_")]


def test_the_configuration_strip_shows_the_cells_the_diagram_shows(qtbot, window):
    canvas = window.canvas
    window.controller.step(20)
    qtbot.waitUntil(lambda: window.controller.buffer.time == 20, timeout=20_000)
    window.frames.refresh()

    def aligned():  # once both are laid out
        (x0, x1), _ = canvas.plot.getViewBox().viewRange()
        (s0, s1), _ = canvas.strip_plot.getViewBox().viewRange()
        same_axis = canvas.strip_plot.getAxis("left").width() == canvas.plot.getAxis("left").width()
        return abs(s0 - x0) <= 0.5 and abs(s1 - x1) <= 0.5 and same_axis

    qtbot.waitUntil(aligned)  # it showed cells left of 0 (-50 ...)


#: The result tabs' sidecars (``derived``) as 0.7.1 wrote them, from the QLabel under the plots,
#: for the sweeps of :func:`test_result_sidecars_say_what_they_always_said`: now written from
#: engine.sweep.derived, the same words byte for byte.
CLICK = "Click a point to open that run live; double-click to show the whole plot again."
SIDECAR_DERIVED = {
    ("normal", "fundamental"): [
        "capacity homogeneous: q = 0.746 veh/step (2687 veh/h) at k = 0.150",
        "capacity jam: q = 0.499 veh/step (1796 veh/h) at k = 0.100",
        "backward wave speed (regression on 'jam', k in [0.20, 0.95]): -13.29 ± 0.25 km/h",
        CLICK,
    ],
    ("normal", "order"): ["", CLICK],  # no derived value: an empty line, as the label had
    ("normal", "distributions"): [
        "Click a map to choose the density of the histograms below (the dashed green line); double-click to "
        "open that run live."
    ],
    ("extreme", "fundamental"): [
        "capacity p=1.0: q = 0.330 veh/step (1188 veh/h) at k = 0.660",
        "capacity p=0.5: q = 0.391 veh/step (1408 veh/h) at k = 0.127",
        "regime transitions (M2 minima of p0 = 0, p = 1): k = 0.3400, 0.4067, 0.6600 (I FFT, II DCT, III DAT, "
        "IV HCT between them)",
        CLICK,
    ],
    ("extreme", "order"): ["transitions where M2 drops to zero (p0 = 0, p = 1): k = 0.3400, 0.4067, 0.6600", CLICK],
    ("stopped", "fundamental"): [
        "Stopped with 24 of 38 runs: derived values (capacity, wave speed, regimes) need every point; start the "
        "sweep again to see them.",
        CLICK,
    ],
    ("filling in", "fundamental"): ["Derived values (capacity, wave speed, regimes) appear when the sweep is done.", CLICK],
}


def test_result_sidecars_say_what_they_always_said(qtbot, tmp_path):
    import json

    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import parse_families_text

    base = ModelParameters.create(300, vehicles=0, p0=0.5, p=0.01, seed=42)
    starts = (Curve("homogeneous", (("init", "homogeneous"),)), Curve("jam", (("init", "jam"),)))
    scalar = {"kernel": "scalar"}  # what they always said: the scalar kernel's numbers
    normal = run_sweep(
        SweepSpec(base, tuple(range(15, 300, 15)), Measurement(300, 1000), curves=starts, **scalar), threads=2
    )
    ext = ModelParameters.create(300, vehicles=0, p0=0.0, p=1.0, seed=3)
    extreme = run_sweep(
        SweepSpec(ext, tuple(range(2, 301, 4)), Measurement(500, 500), curves=parse_families_text("p=1,0.5"), **scalar),
        threads=2,
    )
    stopped = run_sweep(
        SweepSpec(base, tuple(range(15, 300, 15)), Measurement(300, 500), curves=starts, **scalar), threads=2
    )
    stopped.completed[1, 5:] = False
    results = {"normal": normal, "extreme": extreme, "stopped": stopped, "filling in": stopped}
    for (name, kind), expected in SIDECAR_DERIVED.items():
        view = ResultsView(kind)
        qtbot.addWidget(view)
        view.resize(1200, 800)
        view.show()
        view.set_result(results[name], name, filling_in=name == "filling in")
        path = tmp_path / f"{name}-{kind}.csv"
        view.write_csv(path)
        doc = json.loads(path.with_suffix(".json").read_text())
        assert doc["derived"] == expected, (name, kind)
        assert view.derived.text().splitlines() == expected  # and the text under the plots says it
        assert (doc["figure"], doc["view"]) == (name, kind)
