"""The app's figures in a notebook (vdrgui.notebook.figure, offscreen): in a fresh process without a
QApplication the PNG of ``vdrgui figure`` pixel for pixel; every kind of result drawn; the phase
figure as ``vdrgui phase-figure`` draws it; refusals named; the files it saves."""

import json
import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PySide6 import QtGui, QtWidgets

from engine import experiments, models, run
from engine.experiments import TimeSpaceRun, time_space
from engine.files.phase import save_phase_bytes
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.models.road import OpenEnds, Road
from engine.sweep import derived
from engine.sweep.phase import PhaseMaps, PhaseSpec, parse_axis
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec
from vdrgui.notebook import Figure, figure
from vdrgui.plots.figure import figure_size

#: The paper's Fig. 3 (both hysteresis branches), its steps scaled down: 100 densities x 2 starts
#: of K = 1000 for 10 + 100 steps.
NAME, SCALE = "fd-normal", "0.01"

FRESH = textwrap.dedent(
    """
    import json, sys
    from PySide6 import QtGui, QtWidgets
    from engine import experiments
    from vdrgui.notebook import figure

    assert QtWidgets.QApplication.instance() is None
    exp = experiments.get(sys.argv[1]).scaled(float(sys.argv[2]))
    res = experiments.compute(exp, threads=1)
    whole = figure(res)
    bare = figure(res.sweep, name=exp.name, title=exp.title, plots=exp.plots)
    whole.save(sys.argv[3] + "/whole.png")
    bare.save(sys.argv[3] + "/bare.png")
    print(json.dumps({"platform": QtGui.QGuiApplication.platformName(), "size": [whole.width, whole.height],
                      "derived": [whole.derived_text, bare.derived_text]}))
    """
)


def pixels(png) -> QtGui.QImage:
    image = QtGui.QImage()
    assert image.loadFromData(png if isinstance(png, bytes) else png.read_bytes(), "PNG")
    return image.convertToFormat(QtGui.QImage.Format.Format_RGB32)


def colours(image: QtGui.QImage) -> int:
    """How many distinct colours the image has (a blank figure has one)."""
    ptr = image.constBits()
    a = np.frombuffer(ptr, np.uint32, count=image.width() * image.height())
    return len(np.unique(a))


def test_in_a_fresh_process_a_sweep_s_figure_is_vdrgui_figure_s_png(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("QT_QPA_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([sys.executable, "-c", FRESH, NAME, SCALE, str(tmp_path)], capture_output=True,
                          text=True, timeout=600, env=env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    assert out["platform"] == "offscreen"  # no display and QT_QPA_PLATFORM unset: offscreen, no window
    cli = tmp_path / "cli"
    proc = subprocess.run([sys.executable, "-m", "vdrgui", "figure", NAME, "--scale", SCALE, "--out", str(cli)],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    exp = experiments.get(NAME)
    shown = json.loads((cli / f"{NAME}.json").read_text())["derived"]
    assert shown and out["derived"] == ["\n".join(shown)] * 2  # capacity, hysteresis ...: the sidecar's
    reference = pixels(cli / f"{NAME}.png")
    assert (reference.width(), reference.height()) == figure_size(exp) == tuple(out["size"])
    assert colours(reference) > 20  # curves in colours, symbols smoothed, text: not a blank picture
    for made in ("whole", "bare"):  # the experiment, and its bare sweep as an ad-hoc row of the same name
        assert pixels(tmp_path / f"{made}.png") == reference, made


@pytest.fixture(scope="module")
def sweep():
    """A small two-branch sweep (K = 100, free and jammed starts) with its distributions."""
    base = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.1, seed=7)
    curves = (Curve("homogeneous", (("init", "homogeneous"),)), Curve("jam", (("init", "jam"),)))
    return run_sweep(SweepSpec(base, tuple(range(5, 101, 5)), Measurement(50, 300), curves=curves), threads=1)


def test_a_sweep_s_plots_and_units(qtbot, sweep):
    widgets = len(QtWidgets.QApplication.topLevelWidgets())
    fd = figure(sweep)
    assert isinstance(fd, Figure) and (fd.width, fd.height) == (1600, 650)  # kq and kv side by side
    assert fd.derived_text == "\n".join(derived.lines(sweep, ("kq", "kv"))) and "apacity" in fd.derived_text
    assert colours(pixels(fd.png)) > 20 and fd._repr_png_() == fd.png
    kq = figure(sweep, plots="kq", width=700, height=500)
    assert (kq.width, kq.height) == (700, 500)
    assert pixels(figure(sweep, plots="kq", width=700, height=500, real_units=False).png) != pixels(kq.png)
    order = figure(sweep, plots=("m2", "m1"))
    assert (order.width, order.height) == (1600, 650)
    assert order.derived_text == "\n".join(derived.lines(sweep, ("m1", "m2")))
    dist = figure(sweep, plots="speed", sections=(0.2, 0.6))
    assert (dist.width, dist.height) == (1600, 1100) and colours(pixels(dist.png)) > 20
    # each figure's widgets deleted at once, not left for an event loop that a notebook never runs
    assert len(QtWidgets.QApplication.topLevelWidgets()) == widgets


def test_a_time_space_diagram_as_a_result_a_run_and_an_array(qtbot):
    params = ModelParameters.create(120, vehicles=40, p0=0.5, p=0.1, seed=3)
    ts = time_space(TimeSpaceRun("k = 1/3", params, rows=80, transient=20))
    by_result = figure(ts)
    assert (by_result.width, by_result.height) == (900, 900) and by_result.derived_text == ""
    assert colours(pixels(by_result.png)) > 6  # white, the speeds' colours, text
    res = run(params, Measurement(20, 80, segments=1), history_rows=80)
    np.testing.assert_array_equal(res.history, ts.diagram)  # (the same run)
    by_array = figure(ts.diagram, vmax=5, first_step=21, title="k = 1/3")  # (its title: the run's label)
    assert pixels(by_array.png) == pixels(by_result.png)
    by_run = figure(res, title="k = 1/3")  # the run's words in the panel's title
    assert (by_run.width, by_run.height) == (900, 900) and pixels(by_run.png) != pixels(by_result.png)
    zoo = models.get("kkw").create(600, vehicles=20, seed=1)  # vmax 60: the colours of its speeds
    res = run(zoo, Measurement(0, 30, segments=1), history_rows=30)
    assert colours(pixels(figure(res).png)) > 6


def _phase():
    base = ModelParameters.create(60, vehicles=0, seed=7)
    return PhaseSpec(base, tuple(range(6, 61, 6)), parse_axis("p0=0,0.5"), parse_axis("p=0.1,0.5"), Measurement(30, 150))


def test_a_phase_diagram_as_vdrgui_phase_figure_draws_it(qtbot, qtlog, tmp_path, capsys):
    from vdrgui.figures import phase_main

    spec = _phase()
    maps = PhaseMaps(spec, run_sweep(spec.sweep, threads=1))
    saved = tmp_path / "ph.npz"
    saved.write_bytes(save_phase_bytes(spec, maps.result, "ph"))
    png = tmp_path / "cli.png"
    assert phase_main([str(saved), "--out", str(png), "--cell", "0.5,0.1", "--size", "900x420"]) == 0
    said = capsys.readouterr().out
    fig = figure(maps, cell=(0.5, 0.1), width=900, height=420, name="ph")
    assert pixels(fig.png) == pixels(png)
    assert fig.derived_text.startswith("p0 = 0.5, p = 0.1: capacity ") and fig.derived_text in said
    whole = figure(maps, quantity="capacity")
    # 1400 x 620 is the tab's size, as phase-figure's --size: the picture is its plots (no title, notes)
    assert 1300 < whole.width <= 1400 and 400 < whole.height <= 620 and whole.derived_text == ""
    assert colours(pixels(whole.png)) > 6
    # the offscreen platform's layout note, which a notebook would print under every phase figure
    assert not [r.message for r in qtlog.records if "propagateSizeHints" in r.message]


def test_an_open_road_s_sweep_and_phase_diagram(qtbot):
    road = Road(ends=OpenEnds(0.5, 0.8))
    tasep = models.get("tasep").create(40, vehicles=0, seed=2)
    spec = SweepSpec(tasep, (0,), Measurement(50, 200), road=road, rate="alpha", rates=(0.1, 0.5, 0.9), kernel="scalar")
    fig = figure(run_sweep(spec, threads=1))
    assert (fig.width, fig.height) == (1600, 650) and colours(pixels(fig.png)) > 6
    with pytest.raises(ValueError, match="^plots: an open road's sweep is a fundamental one"):
        figure(run_sweep(spec, threads=1), plots="m1")
    ph = PhaseSpec(tasep, (0,), parse_axis("alpha=0.1:1:2"), parse_axis("beta=0.1:1:2"),
                   Measurement(50, 200, distributions=False), branches=("random",), road=road, kernel="scalar")  # fmt: skip
    maps = PhaseMaps(ph, run_sweep(ph.sweep, threads=1))
    fig = figure(maps, cell=(1, 1), width=700, height=400)  # by default the map of its phases
    assert fig.width <= 700 and fig.height <= 400 and colours(pixels(fig.png)) > 6
    assert fig.derived_text.startswith("alpha = 1, beta = 1: phase ")
    with pytest.raises(ValueError, match="^quantity: 'capacity' is not an open road's"):
        figure(maps, quantity="capacity")


def test_an_experiment_of_time_space_diagrams(qtbot):
    exp = experiments.get("tx-p-ramp")
    fig = figure(experiments.compute(exp))
    assert (fig.width, fig.height) == figure_size(exp) and colours(pixels(fig.png)) > 6


def test_refusals_name_what_they_refuse(qtbot, sweep):
    with pytest.raises(TypeError, match="figure\\(\\) draws an engine.experiments.ExperimentResult, .*PhaseMaps; got builtins.int"):
        figure(42)
    with pytest.raises(TypeError, match="got builtins.list"):
        figure([sweep])
    with pytest.raises(TypeError, match="of a sweep takes name, title, sections .*; got quantity"):
        figure(sweep, quantity="capacity")
    with pytest.raises(TypeError, match="needs vmax="):
        figure(np.zeros((4, 10), np.uint8))
    for kwargs, says in (
        ({"plots": "zz"}, "plots: unknown 'zz'; known: kq, kv, m1, m2, speed"),
        ({"plots": ("kq", "m1")}, "plots: one figure's"),
        ({"plots": ()}, "plots: one figure's, .* got none"),
        ({"width": 10}, "width: an integer from 200 to 8000, got 10"),
        ({"height": 2.5}, "height: an integer"),
        ({"real_units": "yes"}, "real_units: True or False"),
        ({"plots": "speed", "sections": (0.2, 2)}, "sections: at most 4 densities"),
        ({"title": 3}, "title: a string"),
        ({"sections": (0.2,)}, "sections: the cross-sections of a distributions figure"),
    ):
        with pytest.raises(ValueError, match=f"^{says}"):
            figure(sweep, **kwargs)
    with pytest.raises(ValueError, match="^obj: a diagram of vmax = 2 has the codes 0 ... 3, found 7 ... 7"):
        figure(np.full((4, 10), 7, np.uint8), vmax=2)
    with pytest.raises(ValueError, match="^vmax: an integer from 1 to 254"):
        figure(np.zeros((4, 10), np.uint8), vmax=0)
    with pytest.raises(ValueError, match="^obj: the run kept no time-space diagram"):
        figure(run(ModelParameters.create(50, vehicles=5), Measurement(0, 5)))
    spec = _phase()
    maps = PhaseMaps(spec)  # (nothing computed: drawn grey)
    with pytest.raises(ValueError, match="^cell: expected \\(x, y\\) with x one of the p0 values"):
        figure(maps, cell=(0.3, 0.1))
    with pytest.raises(ValueError, match="^plots: a phase diagram's figure is its map"):
        figure(maps, plots="kq")
    with pytest.raises(TypeError, match="of a phase diagram takes quantity, cell, name"):
        figure(maps, sections=(0.1,))


def test_a_figure_saves_its_png_and_svg(qtbot, sweep, tmp_path):
    fig = figure(sweep, plots="kq")
    assert fig.save(tmp_path / "f.png").read_bytes() == fig.png
    svg = fig.save(tmp_path / "f.svg")
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg") and "sweep: " in root.findtext("{http://www.w3.org/2000/svg}title")
    with pytest.raises(ValueError, match="^path: a .png or an .svg file"):
        fig.save(tmp_path / "f.jpg")
    assert not (tmp_path / "f.jpg").exists()
    assert repr(fig).startswith("<Figure 800x650, ")


ON_A_DISPLAY = textwrap.dedent(
    """
    from PySide6 import QtCore, QtGui, QtWidgets
    app = QtWidgets.QApplication(["notebook"])  # the kernel's own (%gui qt), on the display
    exposed = []

    class Watch(QtCore.QObject):
        def eventFilter(self, obj, ev):
            if isinstance(obj, QtGui.QWindow) and ev.type() == QtCore.QEvent.Type.Expose and obj.isExposed():
                exposed.append(obj)
            return False

    watch = Watch()
    app.installEventFilter(watch)
    from engine import run
    from engine.measure.measurement import Measurement
    from engine.models import ModelParameters
    from vdrgui.notebook import figure

    res = run(ModelParameters.create(120, vehicles=40, seed=3), Measurement(20, 80, segments=1), history_rows=80)
    fig = figure(res)
    drawn = len(exposed)
    shown = QtWidgets.QLabel("a window")  # (the watch sees a window that appears)
    shown.show()
    for _ in range(50):
        app.processEvents()
    print(QtGui.QGuiApplication.platformName(), drawn, len(exposed) > drawn, fig.width, fig.height)
    """
)


@pytest.mark.display
def test_on_a_display_with_the_kernel_s_own_application_no_window_appears(tmp_path):
    from tests.vdrgui_tests.test_display import _xvfb

    for screen in _xvfb("1366x768"):
        env = dict(os.environ, DISPLAY=screen["display"], QT_QPA_PLATFORM="xcb")
        env.pop("WAYLAND_DISPLAY", None)
        proc = subprocess.run([sys.executable, "-c", ON_A_DISPLAY], capture_output=True, text=True, timeout=300, env=env)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.split() == ["xcb", "0", "True", "900", "900"]


def test_the_notebook_api_finds_this_figure_through_its_entry_point():
    from importlib.metadata import entry_points

    (found,) = [e for e in entry_points(group="vdr_tca.figures") if e.name == "app"]
    assert found.load() is figure  # (pyproject.toml: engine.lab's results draw through it)
