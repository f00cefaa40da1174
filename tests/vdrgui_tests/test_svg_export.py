"""The SVG of every view that exports one, drawn by three renderers (QtSvg, librsvg's
rsvg-convert, headless Chromium) at the PNG's size, shows what the PNG of the same view shows:
the same dark ink (axes, ticks, text) and the same ink of each hue (curves, symbols, maps) within
3 pixels, nothing missing, nothing added (no stroke drawn hundreds of pixels wide, no axis
scaled off the data). See tests/svg_renderers.py; a missing renderer fails with its install
hint."""

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from PySide6 import QtWidgets

from engine import experiments
from engine.measure.measurement import Measurement
from tests.svg_renderers import RENDERERS, compare, mismatches, png_rgb, rasterize

#: Figures that draw every kind of panel the result tabs draw (the tabs use the same panels):
#: curves with scatter symbols and markers, the distributions' maps, an order parameter, a
#: time-space diagram, and one with a bottleneck (a traffic light's marks).
FIGURES = ("fd-normal", "hist-normal", "m1", "tx-normal", "light-tx")


def _small(name):
    exp = experiments.get(name)
    if exp.sweep is not None:
        exp = replace(exp, sweep=replace(exp.sweep, measurement=Measurement(50, 200)))
    return exp


@pytest.fixture(scope="module")
def pictures(qapp, tmp_path_factory):
    """name -> (PNG, SVG) of the figures, of a result tab and of the phase tab."""
    from vdrgui.figures import phase_main, render
    from vdrgui.plots.style import configure

    configure()
    out = tmp_path_factory.mktemp("svg")
    found = {}
    for name in FIGURES:
        res = experiments.compute(_small(name), threads=1)
        render(res, out)
        found[name] = (out / f"{name}.png", out / f"{name}.svg")
    # The phase tab: its map and a cell's diagram side by side (a widget of two plots).
    saved = out / "ph.npz"
    cli = ["--cells", "100", "--x", "p0=0,0.5", "--y", "p=0.1:0.5:2", "--densities", "0.1:1:10"]
    cli += ["--transient", "50", "--steps", "200", "--seed", "7", "--threads", "1"]
    subprocess.run(
        [sys.executable, "-m", "engine.cli", "phase", *cli, "--out", str(out / "ph.csv"), "--save", str(saved)],
        check=True, timeout=300, capture_output=True,
    )  # fmt: skip
    assert (
        phase_main([str(saved), "--out", str(out / "phase.png"), "--cell", "0.5,0.5", "--size", "1100x450"])
        == 0
    )
    found["phase"] = (out / "phase.png", out / "phase.svg")
    return found


VIEWS = (*FIGURES, "phase")


@pytest.mark.parametrize("renderer", list(RENDERERS))
@pytest.mark.parametrize("view", VIEWS)
def test_the_svg_renders_as_the_png(pictures, view, renderer):
    png_path, svg_path = pictures[view]
    png = png_rgb(png_path)
    raster = rasterize(svg_path, png.shape[1], png.shape[0], renderer)
    assert "dark" in compare(png, raster)  # the comparison saw the axes
    assert mismatches(png, raster) == {}, (view, renderer, compare(png, raster))


def _measure_400_steps(qtbot, window, tiles: str = "") -> None:
    """Ten detectors (and ``tiles``, if given) applied in the Detectors dock, then 400 live steps."""
    dock = window.detector_dock
    dock.inputs.set("detectors", "evenly:10")
    if tiles:
        dock.inputs.set("tiles", tiles)
    with qtbot.waitSignal(window.detectors.spec_changed, timeout=20_000):
        assert dock.request_apply()
    start = window.controller.buffer.time
    window.controller.step(400)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= start + 400, timeout=60_000)


def test_a_result_tab_svg_renders_as_its_png(qtbot, window, tmp_path):
    from tests.vdrgui_tests.test_gui_sweeps import finished_fd_view

    view = finished_fd_view(qtbot, window)
    view.write_png(tmp_path / "fd.png")
    view.write_svg(tmp_path / "fd.svg")
    png = png_rgb(tmp_path / "fd.png")
    for renderer in RENDERERS:
        raster = rasterize(tmp_path / "fd.svg", png.shape[1], png.shape[0], renderer)
        assert mismatches(png, raster) == {}, (renderer, compare(png, raster))


def test_a_missing_renderer_fails_with_its_install_hint(monkeypatch):
    import tests.svg_renderers as renderers

    monkeypatch.setattr(renderers.shutil, "which", lambda _name: None)
    with pytest.raises(pytest.fail.Exception, match="rsvg-convert is missing: .*librsvg2-bin"):
        rasterize(Path("x.svg"), 10, 10, "rsvg")
    with pytest.raises(pytest.fail.Exception, match="chromium is missing: .*Debian package chromium"):
        rasterize(Path("x.svg"), 10, 10, "chromium")


def test_the_local_tab_renders_as_its_png(qtbot, window, tmp_path):
    # The Local tab's maps and points (it exports CSV only) are drawn with the same pyqtgraph
    # items: their SVG (export.widget_svg_bytes) renders as their PNG too.
    from vdrgui import export

    _measure_400_steps(qtbot, window, tiles="20x40")
    window.tabs.setCurrentWidget(window.local_view)
    window.frames.refresh()
    QtWidgets.QApplication.processEvents()
    widgets = {"local": window.local_view.graphics}
    for name, widget in widgets.items():
        png_path, svg_path = tmp_path / f"{name}.png", tmp_path / f"{name}.svg"
        png_path.write_bytes(export.widget_png_bytes(widget))
        svg_path.write_bytes(export.widget_svg_bytes(widget))
        png = png_rgb(png_path)
        for renderer in RENDERERS:
            raster = rasterize(svg_path, png.shape[1], png.shape[0], renderer)
            assert mismatches(png, raster) == {}, (name, renderer, compare(png, raster))


@pytest.mark.xfail(
    strict=True, reason="Qt's SVG Tiny keeps no clipping: a curve on a plot's edge is drawn whole"
)
def test_a_curve_on_the_plots_edge_is_cut_there_in_the_svg_too(qtbot, window, tmp_path):
    # The readouts' strip charts of a run that settles: the mean speed lies on the plot's lower
    # edge, where the PNG cuts its pen in half and the SVG draws it whole, over the axis.
    from vdrgui import export

    start = window.controller.buffer.time
    window.controller.step(400)
    qtbot.waitUntil(lambda: window.controller.buffer.time >= start + 400, timeout=60_000)
    window.frames.refresh()
    QtWidgets.QApplication.processEvents()
    widget = window.readout_dock.widget()
    (tmp_path / "r.png").write_bytes(export.widget_png_bytes(widget))
    (tmp_path / "r.svg").write_bytes(export.widget_svg_bytes(widget))
    png = png_rgb(tmp_path / "r.png")
    assert mismatches(png, rasterize(tmp_path / "r.svg", png.shape[1], png.shape[0], "rsvg")) == {}


@pytest.mark.xfail(
    strict=True,
    reason="not yet matched: the live diagram (no SVG export in the app) differs in its "
    "cells' dark ink and the detectors' dashed lines",
)
def test_the_live_diagram_renders_as_its_png(qtbot, window, tmp_path):
    from vdrgui import export

    _measure_400_steps(qtbot, window)
    window.frames.refresh()
    QtWidgets.QApplication.processEvents()
    (tmp_path / "d.png").write_bytes(export.widget_png_bytes(window.canvas))
    (tmp_path / "d.svg").write_bytes(export.widget_svg_bytes(window.canvas))
    png = png_rgb(tmp_path / "d.png")
    assert mismatches(png, rasterize(tmp_path / "d.svg", png.shape[1], png.shape[0], "qtsvg")) == {}
