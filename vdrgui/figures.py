"""Headless figures: ``vdrgui figure NAME --out DIR`` draws a paper figure with the app's own plot
code and writes PNG + SVG (the picture) and CSV + JSON (the data shown, from the result objects);
``vdrgui phase-figure`` a saved phase diagram. :func:`draw_experiment` and :func:`draw_phase` make
the pictures, for these commands and for a notebook's :func:`vdrgui.notebook.figure`.

The next figure is computed ahead in one plain thread (a future of a ThreadPoolExecutor), not in a
:class:`~vdrgui.workers.jobs.Job`: the command has no event loop to deliver a job's signals and no window
to keep responsive, and its main thread waits on the future, which Ctrl-C interrupts (a
``QThread.wait`` would hold the interrupt until the figure is computed). The future gives what the
contract would: its result, its exception, and a stop event that cancels it between chunks.
"""

from __future__ import annotations

import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pyqtgraph as pg
from PySide6 import QtCore, QtGui, QtWidgets

from engine import experiments
from engine.cli.options import (
    Parser,
    UsageError,
    check_outputs,
    error_line,
    experiment_names,
    experiment_parser,
    list_experiments,
    prepare_experiments,
)
from engine.files.atomic import AtomicOutputs
from engine.files.bundles import write_experiment
from engine.schema import COMMAND, ParameterError
from engine.sweep import derived

from . import export
from .plots.figure import build_figure, figure_size
from .plots.style import configure


@dataclass(frozen=True)
class Picture:
    """A figure drawn headless: its PNG, its SVG (when asked for) and the derived values' text
    it shows, one line each."""

    png: bytes
    svg: bytes | None
    derived: tuple[str, ...]


def _unshown(widget) -> None:
    """``widget`` laid out and painted as if shown, but never on a screen: on a platform with
    screens (a display, a notebook kernel's own QApplication) it would appear for a moment. On the
    offscreen platform (``vdrgui figure`` without a display, the tests) nothing appears anyway and
    the widget is shown as before: that attribute lays a figure wider than the offscreen screen
    out a few pixels differently."""
    if QtGui.QGuiApplication.platformName() != "offscreen":
        widget.setAttribute(QtCore.Qt.WidgetAttribute.WA_DontShowOnScreen, True)


#: What Qt's offscreen platform says whenever a dock or a tab is laid out: true and of no use to a user.
OFFSCREEN_NOTE = "This plugin does not support propagateSizeHints()"


def quiet_offscreen_notes():
    """Leave the offscreen platform's layout note (:data:`OFFSCREEN_NOTE`) out of Qt's messages;
    every other message passes to the handler there was (stderr by default). Returns a function
    that puts that handler back: the app never does, a phase diagram's drawing does when done."""
    previous = None

    def handler(mode, context, message):
        if message != OFFSCREEN_NOTE:
            if previous is not None:
                previous(mode, context, message)
            else:
                sys.stderr.write(message + "\n")

    previous = QtCore.qInstallMessageHandler(handler)
    return lambda: QtCore.qInstallMessageHandler(previous)


def _dispose(widget) -> None:
    """Close ``widget`` and delete it now: without an event loop (this command, a notebook) a
    ``deleteLater`` alone waits for one, and every figure drawn stayed in memory (12 MB each)."""
    widget.close()
    widget.deleteLater()
    QtCore.QCoreApplication.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)


def draw_experiment(res, *, real_units: bool = True, size: tuple[int, int] | None = None, svg: bool = False) -> Picture:
    """Draw one computed experiment (an ``ExperimentResult``) as ``vdrgui figure`` shows it: its
    panels (:func:`~vdrgui.plots.figure.build_figure`) and, under them, the derived values of the
    plots drawn (``engine.sweep.derived.lines``), at ``size`` (default
    :func:`~vdrgui.plots.figure.figure_size`); the SVG too with ``svg``. Needs a QApplication."""
    exp = res.experiment
    widget = pg.GraphicsLayoutWidget()
    _unshown(widget)
    widget.setBackground("w")
    w, h = size or figure_size(exp)
    widget.resize(w, h)
    build_figure(widget.ci, res, real_units=real_units, width=w)
    # The derived values of the plots drawn (engine.sweep.derived), each once, in order.
    shown = [] if res.sweep is None else derived.lines(res.sweep, exp.plots)
    if shown:
        widget.ci.addLabel(
            "<br>".join(shown),
            row=widget.ci.layout.rowCount(),
            col=0,
            colspan=4,
            size="9pt",
            color="#303030",
        )
    widget.show()
    QtWidgets.QApplication.processEvents()
    try:
        picture = export.widget_png_bytes(widget)
        vector = export.widget_svg_bytes(widget, f"{exp.name}: {exp.title}") if svg else None
    finally:
        _dispose(widget)
    return Picture(picture, vector, tuple(shown))


def phase_quantity(spec, quantity: str | None) -> str:
    """The map a phase diagram's figure shows: ``quantity``, by default an open road's phase or
    a ring's capacity drop."""
    if quantity is None:
        return "phase" if spec.open else "capacity_drop"
    return quantity


def draw_phase(
    maps, *, name: str = "", quantity: str | None = None, cell: tuple[int, int] | None = None,
    size: tuple[int, int] = (1400, 620), svg: bool = False,
) -> Picture:  # fmt: skip
    """Draw a phase diagram (``engine.sweep.phase.PhaseMaps``) as its tab shows it
    (``vdrgui phase-figure``): the map of ``quantity`` (:func:`phase_quantity`) and, with
    ``cell`` (its indices ix, iy), that cell's fundamental diagram beside it; its derived text is
    the cell's values. Needs a QApplication."""
    from .views.phase import PhaseView

    app = QtWidgets.QApplication.instance()
    # (its layout makes the offscreen platform say OFFSCREEN_NOTE: in a notebook, lines under the figure)
    restore = quiet_offscreen_notes() if QtGui.QGuiApplication.platformName() == "offscreen" else None
    view = PhaseView()
    try:
        _unshown(view)
        view.resize(*size)
        view.show_maps(maps, name)
        view.quantity.setCurrentIndex(view.quantity.findData(phase_quantity(maps.spec, quantity)))
        view.show()
        app.processEvents()
        if cell is not None:
            view.select_cell(cell)
        app.processEvents()
        picture = export.widget_png_bytes(view.plots)
        vector = export.widget_svg_bytes(view.plots, name or "phase diagram") if svg else None
        shown = tuple(view.derived_lines())
    finally:
        _dispose(view)
        if restore is not None:
            restore()
    return Picture(picture, vector, shown)


def render(res, outdir: Path, argv=None, threads=None) -> list[Path]:
    """Draw one computed experiment and write its files into ``outdir``; returns the paths."""
    exp = res.experiment
    drawn = draw_experiment(res, svg=True)
    png, svg = outdir / f"{exp.name}.png", outdir / f"{exp.name}.svg"
    extra = {"derived": list(drawn.derived), "picture": [png.name, svg.name]}
    with AtomicOutputs() as files:
        files.write_bytes(png, drawn.png)
        files.write_bytes(svg, drawn.svg)
    written = write_experiment(res, outdir, argv, threads, extra)
    return [png, svg, *written]


def main(argv: list[str], prog: str = "vdrgui figure") -> int:
    # The options of ``vdr-tca experiment``, read and checked as it does: every refusal before
    # any work (a scale too large for a figure, an unwritable output).
    try:
        args = experiment_parser(prog, "Draw the paper's figures headless.").parse_args(argv)
        if args.list:
            list_experiments()
            return 0
        names = experiment_names(args)
        if args.threads is not None:
            args.threads = COMMAND["threads"].check(args.threads)  # (2.0 is 2)
        exps, outdir = prepare_experiments(names, args.scale, args.out, (".png", ".svg"), args.kernel)
    except (UsageError, ParameterError) as exc:
        return _fail(prog, error_line(exc))
    scaled = {exp.name: exp for exp in exps}
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(["vdrgui"])
    del app
    configure()
    total = time.perf_counter()

    stop = threading.Event()

    def compute(name):
        t0 = time.perf_counter()
        exp = scaled[name]
        res = experiments.compute(exp, threads=args.threads, should_stop=stop.is_set)
        return res, time.perf_counter() - t0

    # The next figure computes (in the engine's threads, GIL released) while this one is drawn
    # (Qt, on this thread): the drawing no longer adds to the wall time. Ctrl-C or a failure
    # stops the computing one within a chunk.
    ahead = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vdr-figure")
    try:
        pending = ahead.submit(compute, names[0])
        for i, name in enumerate(names):
            res, computed = pending.result()
            if i + 1 < len(names):
                pending = ahead.submit(compute, names[i + 1])
            t1 = time.perf_counter()
            render(res, outdir, ["vdrgui", "figure", *argv], args.threads)
            print(
                f"{name:16s} computed in {computed:6.2f} s, drawn in {time.perf_counter() - t1:5.2f} s -> "
                f"{outdir / name}.png/.svg/.csv/.json",
                flush=True,
            )
    except KeyboardInterrupt:
        stop.set()
        sys.stderr.write(f"{prog}: interrupted; the figures reported above are complete\n")
        return 130
    except BaseException:
        stop.set()
        raise
    finally:
        ahead.shutdown(wait=True, cancel_futures=True)
    if len(names) > 1:
        print(f"all {len(names)} figures in {time.perf_counter() - total:.1f} s")
    return 0


def phase_main(argv: list[str], prog: str = "vdrgui phase-figure") -> int:
    """Draw a saved phase diagram (``vdr-tca phase --save``) headless, as its tab shows it: the
    map of one quantity and, with ``--cell X,Y``, that cell's fundamental diagram; PNG and SVG."""
    from engine.files.phase import load_phase
    from engine.files.strict import FileFormatError
    from engine.sweep.phase import OPEN_QUANTITY_NAMES, QUANTITY_NAMES

    p = Parser(prog=prog, description=phase_main.__doc__.splitlines()[0], allow_abbrev=False)
    p.add_argument("saved", metavar="SAVED.npz", help="a phase diagram saved by vdr-tca phase --save")
    p.add_argument("--out", required=True, metavar="FILE.png", help="the PNG (the SVG beside it)")
    p.add_argument(
        "--quantity",
        help=f"one of {', '.join(QUANTITY_NAMES)} (default capacity_drop); on an open road one of "
        f"{', '.join(OPEN_QUANTITY_NAMES)} (default phase)",
    )
    p.add_argument("--cell", metavar="X,Y", help="the cell whose fundamental diagram is drawn beside the map")
    p.add_argument("--size", default="1400x620", metavar="WxH", help="pixels (default 1400x620)")
    try:
        args = p.parse_args(argv)
        if args.quantity is not None and args.quantity not in (*QUANTITY_NAMES, *OPEN_QUANTITY_NAMES):
            known = ", ".join(dict.fromkeys((*QUANTITY_NAMES, *OPEN_QUANTITY_NAMES)))
            raise UsageError(f"--quantity: unknown {args.quantity!r}; known: {known}")
        try:
            width, height = (int(v) for v in args.size.lower().split("x"))
            if not (200 <= width <= 8000 and 200 <= height <= 8000):
                raise ValueError
        except ValueError:
            raise UsageError(f"--size: expected WxH, 200 ... 8000 pixels each, got {args.size!r}") from None
        out = Path(args.out)
        if out.suffix.lower() != ".png":
            raise UsageError(f"--out: a .png name (the .svg goes beside it), got {args.out!r}")
        check_outputs([("--out", args.out, False), ("--out", out.with_suffix(".svg"), False)])  # before any work
        try:
            spec, maps = load_phase(args.saved)
        except FileFormatError as exc:
            raise UsageError(f"SAVED.npz: {exc}") from None
        args.quantity = phase_quantity(spec, args.quantity)
        if args.quantity not in spec.quantity_names:
            road = "an open road's" if spec.open else "a ring's"
            raise UsageError(f"--quantity: {args.quantity!r} is not {road}; known: {', '.join(spec.quantity_names)}")
        cell = None
        if args.cell is not None:
            try:
                x, y = (float(v) for v in args.cell.split(","))
                cell = (spec.x.values.index(x), spec.y.values.index(y))
            except ValueError:
                raise UsageError(
                    f"--cell: expected X,Y with X one of the {spec.x.name} values and Y one of the "
                    f"{spec.y.name} values, got {args.cell!r}"
                ) from None
    except UsageError as exc:
        return _fail(prog, str(exc))
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(["vdrgui"])
    del app
    configure()
    drawn = draw_phase(maps, name=Path(args.saved).stem, quantity=args.quantity, cell=cell, size=(width, height), svg=True)
    try:
        with AtomicOutputs() as files:
            files.write_bytes(out, drawn.png)
            files.write_bytes(out.with_suffix(".svg"), drawn.svg)
    except OSError as exc:  # (checked upfront; a disk that fills or a folder removed meanwhile)
        sys.stderr.write(f"{prog}: error: failed: --out: {exc.strerror or exc}\n")
        return 1
    print(f"{out} and {out.with_suffix('.svg')}: {drawn.derived[0] if cell else args.quantity}")
    return 0


def _fail(prog: str, message: str) -> int:
    sys.stderr.write(f"{prog}: error: {message}\n")
    return 2
