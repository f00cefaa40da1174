"""The app's figures in a notebook, without a window: :func:`figure` draws an engine result with the
plot code of ``vdrgui figure`` and ``vdrgui phase-figure`` and gives a :class:`Figure` (its PNG, which
Jupyter shows, and the derived values' text).

The notebook API's results (``engine.lab``) find :func:`figure` through the entry point
``vdr_tca.figures`` (``pyproject.toml``): the engine never imports Qt.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from engine import Kind, models
from engine.experiments import Experiment, ExperimentResult, TimeSpaceResult, TimeSpaceRun
from engine.files.atomic import AtomicOutputs
from engine.runs import RunResult
from engine.sweep.phase import PhaseMaps
from engine.sweep.result import SweepResult

from .figures import Picture, draw_experiment, draw_phase, phase_quantity
from .plots.figure import figure_size, sweep_words
from .plots.style import configure

__all__ = ["Figure", "figure"]

#: The plots of a sweep's figure, by the kind of figure that draws them.
PLOTS = {
    Kind.FUNDAMENTAL: ("kq", "kv"),
    Kind.ORDER: ("m1", "m2"),
    Kind.DISTRIBUTIONS: ("speed", "space_gap", "time_gap"),
}
#: What :func:`figure` draws, in words (its TypeError for anything else).
ACCEPTED = (
    "an engine.experiments.ExperimentResult, an engine.sweep.result.SweepResult (a ring's or an open "
    "road's), an engine.experiments.TimeSpaceResult, an engine.runs.RunResult with its history, a "
    "time-space diagram (a 2-D integer array, with vmax=) or an engine.sweep.phase.PhaseMaps"
)
#: The least and the largest width and height, in pixels (those of ``vdrgui phase-figure --size``).
SIZES = (200, 8000)
#: A phase diagram's size by default (``vdrgui phase-figure``'s).
PHASE_SIZE = (1400, 620)


class Figure:
    """A figure drawn by :func:`figure`: a PNG image and the derived values it shows.

    Jupyter shows it as its image (``_repr_png_``); :meth:`save` writes it, :attr:`svg` is its SVG.

    Attributes
    ----------
    png : bytes
        The image, as ``vdrgui figure`` writes it.
    width, height : int
        The image's size in pixels.
    derived_text : str
        The derived values the figure shows (capacity, wave speed, hysteresis, regimes: the lines
        under a sweep's panels; a phase diagram's cell values), one per line; empty if none.
    """

    def __init__(self, picture: Picture, redraw):
        self.png = picture.png
        image = QtGui.QImage.fromData(picture.png, "PNG")
        self.width, self.height = image.width(), image.height()
        self.derived_text = "\n".join(picture.derived)
        self._svg = picture.svg
        self._redraw = redraw  # () -> Picture with its SVG, drawn anew when an SVG is asked for

    def _repr_png_(self) -> bytes:
        return self.png

    def __repr__(self) -> str:
        lines = len(self.derived_text.splitlines())
        return f"<Figure {self.width}x{self.height}, {lines} derived line(s)>"

    @property
    def svg(self) -> bytes:
        """The figure as SVG, as ``vdrgui figure`` writes it (drawn anew the first time)."""
        if self._svg is None:
            self._svg = self._redraw().svg
        return self._svg

    def save(self, path) -> Path:
        """Write the figure to ``path``: a ``.png`` or an ``.svg`` file (replaced atomically).

        Parameters
        ----------
        path : str or os.PathLike
            The file; its suffix says the format.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        ValueError
            A suffix other than .png and .svg.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".png", ".svg"):
            raise ValueError(f"path: a .png or an .svg file, got {str(path)!r}")
        with AtomicOutputs() as files:
            files.write_bytes(path, self.png if suffix == ".png" else self.svg)
        return path


def figure(
    obj,
    *,
    plots=None,
    width: int | None = None,
    height: int | None = None,
    real_units: bool = True,
    **options,
) -> Figure:
    """Draw an engine result as the app draws it, without a window.

    The same code draws it as ``vdrgui figure`` (an experiment, a sweep, a time-space diagram)
    and ``vdrgui phase-figure`` (a phase diagram): for the same result and size the PNG is
    ``vdrgui figure``'s, pixel for pixel. No event loop is run.

    A QApplication is created if the process has none, on Qt's ``offscreen`` platform unless
    ``QT_QPA_PLATFORM`` says otherwise; Qt chooses its platform once per process, so a
    QApplication made earlier (a notebook's ``%gui qt``) is used as it is, and the figure is
    still never shown on its screen. pyqtgraph is configured as the app configures it
    (:func:`vdrgui.plots.style.configure`).

    Parameters
    ----------
    obj
        What to draw: an ``engine.experiments.ExperimentResult``; an
        ``engine.sweep.result.SweepResult`` of a ring or of an open road (J and the density
        against its rate); an ``engine.experiments.TimeSpaceResult``; an ``engine.runs.RunResult``
        run with ``history_rows``; a time-space diagram (an integer array [steps, cells] of
        ``engine.measure.diagram``'s codes, with ``vmax=``); or a phase diagram's
        ``engine.sweep.phase.PhaseMaps`` (``engine.files.phase.load_phase`` gives one).
    plots : str or sequence of str, optional
        A sweep's panels, of one figure: ``kq``, ``kv`` (the fundamental diagrams, the default;
        an open road's only), ``m1``, ``m2`` (the order parameters), or the distributions
        (``speed``, ``space_gap``, ``time_gap``: that figure always shows the three, with their
        cross-sections). For an experiment, its own by default.
    width, height : int, optional
        The figure's size in pixels, 200 ... 8000 each; by default ``vdrgui figure``'s for the
        experiment (``vdrgui.plots.figure.figure_size``). For a phase diagram the size of its tab
        (1400 x 620, as ``vdrgui phase-figure --size``), whose plots are the picture: a few
        pixels less, without the tab's title and notes.
    real_units : bool
        The flow in vehicles/h (else vehicles per step), as ``vdrgui figure`` draws it.
    **options
        For a sweep: ``name`` and ``title`` (the figure's heading; by default ``sweep`` and what
        the sweep is), ``sections`` (the densities of a distributions figure's cross-sections;
        by default the median density). For a time-space diagram: ``title`` (its heading; a bare array's
        diagram too), for a bare array ``vmax`` (required) and ``first_step`` (the step of its
        first row, 1). For a phase
        diagram: ``quantity`` (the map shown: one of its ``spec.quantity_names``; by default
        ``capacity_drop``, on an open road ``phase``), ``cell`` (``(x, y)``, two of the axes'
        values: that cell's fundamental diagram beside the map and its values in
        ``derived_text``) and ``name``.

    Returns
    -------
    Figure
        The PNG, its size and the derived values' text.

    Raises
    ------
    TypeError
        ``obj`` is none of the above, or an option is not one of its own.
    ValueError
        A value refused, named (``plots``, ``width``, ``quantity`` ...).
    """
    real_units = _flag("real_units", real_units)
    if isinstance(obj, PhaseMaps):
        if plots is not None:
            raise ValueError("plots: a phase diagram's figure is its map (choose it with quantity=)")
        draw = _phase(obj, _size(width, height, PHASE_SIZE), **options)
    else:
        res = _experiment(obj, plots, options)
        size = _size(width, height, figure_size(res.experiment))

        def draw(svg=False):
            return draw_experiment(res, real_units=real_units, size=size, svg=svg)

    _application()
    return Figure(draw(), lambda: draw(svg=True))


# -- what is drawn ---------------------------------------------------------------------------


def _experiment(obj, plots, options: dict) -> ExperimentResult:
    """``obj`` as the ExperimentResult :func:`~vdrgui.figures.draw_experiment` draws; the options
    used up (TypeError for one that is not ``obj``'s)."""
    if isinstance(obj, ExperimentResult):
        _no_other(options, (), "an experiment")
        if plots is None:
            return obj
        if obj.sweep is None:
            raise ValueError("plots: a time-space figure has none")
        exp = obj.experiment
        same = exp.kind == _plots(plots)[0] == Kind.DISTRIBUTIONS  # (its own cross-sections)
        return _sweep_figure(obj.sweep, plots, exp.name, exp.title, exp.sections if same else None)
    if isinstance(obj, SweepResult):
        _no_other(options, ("name", "title", "sections"), "a sweep")
        return _sweep_figure(obj, plots, options.get("name"), options.get("title"), options.get("sections"))
    if plots is not None and _timespace_like(obj):
        raise ValueError("plots: a time-space diagram has none")
    if isinstance(obj, TimeSpaceResult):
        _no_other(options, ("title",), "a time-space diagram")
        return _timespace(obj, options.get("title"))
    if isinstance(obj, RunResult):
        _no_other(options, ("title",), "a run")
        if obj.history is None:
            raise ValueError("obj: the run kept no time-space diagram (engine.run with history_rows > 0, lab.run with history=True)")
        p = obj.params
        label = f"{models.of(p).name}, K = {p.cells}, N = {p.vehicles}"
        run = TimeSpaceRun(label, p, rows=obj.history.shape[0], transient=obj.measurement.transient)
        return _timespace(TimeSpaceResult(run, obj.history, obj.measurement.transient + 1), options.get("title"))
    if isinstance(obj, np.ndarray) and obj.ndim == 2:
        _no_other(options, ("vmax", "first_step", "title"), "a time-space diagram")
        return _diagram(obj, options)
    raise TypeError(f"figure() draws {ACCEPTED}; got {type(obj).__module__}.{type(obj).__qualname__}")


def _timespace_like(obj) -> bool:
    return isinstance(obj, (TimeSpaceResult, RunResult)) or (isinstance(obj, np.ndarray) and obj.ndim == 2)


def _sweep_figure(result: SweepResult, plots, name, title, sections) -> ExperimentResult:
    """A sweep as the result of an ad-hoc experiment row (its name, title, kind, plots)."""
    kind, plots = _plots(plots)
    if result.spec.open and kind != Kind.FUNDAMENTAL:
        raise ValueError("plots: an open road's sweep is a fundamental one (kq, kv): J and the density against the rate")
    if kind == Kind.DISTRIBUTIONS and not result.spec.measurement.distributions:
        raise ValueError("plots: this sweep measured no distributions (its Measurement has distributions=False)")
    if sections is not None and kind != Kind.DISTRIBUTIONS:
        raise ValueError("sections: the cross-sections of a distributions figure (plots speed, space_gap, time_gap)")
    sections = _sections(sections) if sections is not None else ()
    exp = Experiment(
        _text("name", name, "sweep"),
        _text("title", title, sweep_words(result.spec)),
        kind,
        "",
        sweep=result.spec,
        plots=plots,
        sections=sections,
    )
    return ExperimentResult(exp, sweep=result)


def _timespace(ts: TimeSpaceResult, title) -> ExperimentResult:
    label = ts.run.label or "time-space diagram"
    exp = Experiment("timespace", _text("title", title, label), Kind.TIMESPACE, "", timespace=(ts.run,), plots=("tx",))
    return ExperimentResult(exp, timespace=[ts])


@dataclass(frozen=True)
class _Speeds:
    """What drawing a bare diagram reads of the parameters that made it: its ``vmax`` (the
    colours of the speeds)."""

    vmax: int


def _diagram(rows: np.ndarray, options: dict) -> ExperimentResult:
    """A bare time-space diagram (codes 0 empty, 1 + v a vehicle at speed v) with its ``vmax``."""
    if "vmax" not in options:
        raise TypeError("figure() of a time-space diagram array needs vmax= (the colours of its speeds)")
    vmax = _int("vmax", options["vmax"], 1, 254)
    first = _int("first_step", options.get("first_step", 1), 0, 2**62)
    if rows.size == 0 or not (np.issubdtype(rows.dtype, np.integer) or rows.dtype == bool):
        raise ValueError(f"obj: a time-space diagram is a non-empty integer array, got {rows.dtype} {rows.shape}")
    if rows.min() < 0 or rows.max() > vmax + 1:
        raise ValueError(f"obj: a diagram of vmax = {vmax} has the codes 0 ... {vmax + 1}, found {rows.min()} ... {rows.max()}")
    label = _text("title", options.get("title"), f"{rows.shape[1]} cells, {rows.shape[0]} steps")
    run = TimeSpaceRun(label, _Speeds(vmax), rows=rows.shape[0], transient=first - 1)
    return _timespace(TimeSpaceResult(run, np.ascontiguousarray(rows, np.uint8), first), None)


def _phase(maps: PhaseMaps, size, quantity=None, cell=None, name="", **other):
    """The drawing of a phase diagram (``draw(svg=False) -> Picture``), its options checked."""
    _no_other(other, (), "a phase diagram", ("quantity", "cell", "name"))
    spec = maps.spec
    quantity = phase_quantity(spec, quantity)
    if quantity not in spec.quantity_names:
        road = "an open road's" if spec.open else "a ring's"
        raise ValueError(f"quantity: {quantity!r} is not {road}; known: {', '.join(spec.quantity_names)}")
    at = None
    if cell is not None:
        try:
            x, y = (float(v) for v in cell)
            at = (spec.x.values.index(x), spec.y.values.index(y))
        except (TypeError, ValueError):
            raise ValueError(
                f"cell: expected (x, y) with x one of the {spec.x.name} values {list(spec.x.values)} and y one "
                f"of the {spec.y.name} values {list(spec.y.values)}, got {cell!r}"
            ) from None
    name = _text("name", name, "")
    return lambda svg=False: draw_phase(maps, name=name, quantity=quantity, cell=at, size=size, svg=svg)


# -- checks ----------------------------------------------------------------------------------


def _no_other(options: dict, known: Sequence[str], what: str, also: Sequence[str] = ()) -> None:
    unknown = [k for k in options if k not in known]
    if unknown:
        allowed = [*known, *also]
        takes = f"takes {', '.join(allowed)}" if allowed else "takes no options"
        raise TypeError(f"figure() of {what} {takes} besides plots, width, height, real_units; got {', '.join(unknown)}")


def _plots(plots) -> tuple[str, tuple[str, ...]]:
    """The kind of figure and its plots (in the figure's order) for ``plots``; kq and kv by default."""
    if plots is None:
        return Kind.FUNDAMENTAL, PLOTS[Kind.FUNDAMENTAL]
    names = (plots,) if isinstance(plots, str) else plots
    try:
        names = tuple(names)
    except TypeError:
        raise ValueError(f"plots: a name or a sequence of names, got {plots!r}") from None
    known = [p for group in PLOTS.values() for p in group]
    for p in names:
        if p not in known:
            raise ValueError(f"plots: unknown {p!r}; known: {', '.join(known)}")
    kinds = {kind for kind, group in PLOTS.items() for p in names if p in group}
    if len(kinds) != 1:
        groups = "; ".join(", ".join(g) for g in PLOTS.values())
        raise ValueError(f"plots: one figure's, of {groups}; got {', '.join(names) or 'none'}")
    (kind,) = kinds
    if kind == Kind.DISTRIBUTIONS:
        return kind, PLOTS[kind]  # (the figure shows the three)
    return kind, tuple(p for p in PLOTS[kind] if p in names)


def _sections(sections) -> tuple[float, ...]:
    try:
        out = tuple(float(k) for k in ((sections,) if isinstance(sections, (int, float)) else sections))
    except (TypeError, ValueError):
        raise ValueError(f"sections: densities 0 < k <= 1, got {sections!r}") from None
    if not all(0 < k <= 1 for k in out) or len(out) > 4:
        raise ValueError(f"sections: at most 4 densities 0 < k <= 1, got {sections!r}")
    return out


def _size(width, height, default: tuple[int, int]) -> tuple[int, int]:
    """The size asked for, each side not given ``default``'s."""
    return (
        default[0] if width is None else _int("width", width, *SIZES),
        default[1] if height is None else _int("height", height, *SIZES),
    )


def _int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ValueError(f"{name}: an integer from {lo} to {hi}, got {value!r}")
    return int(value)


def _flag(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: True or False, got {value!r}")
    return bool(value)


def _text(name: str, value, default: str) -> str:
    if value is None:
        return default
    if not isinstance(value, str):
        raise ValueError(f"{name}: a string, got {value!r}")
    return value


def _application() -> QtWidgets.QApplication:
    """The process's QApplication, made on the offscreen platform if there is none and
    ``QT_QPA_PLATFORM`` is unset; pyqtgraph configured as the app configures it."""
    app = QtCore.QCoreApplication.instance()
    if app is None:
        argv = ["vdrgui"] if os.environ.get("QT_QPA_PLATFORM") else ["vdrgui", "-platform", "offscreen"]
        app = QtWidgets.QApplication(argv)
    elif not isinstance(app, QtWidgets.QApplication):
        raise RuntimeError("figure() draws with Qt widgets: this process has a QCoreApplication, not a QApplication")
    configure()
    return app

