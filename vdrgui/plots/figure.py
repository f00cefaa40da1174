"""A whole figure of an experiment (``vdrgui figure``): :func:`build_figure` lays its panels and
legends out in a GraphicsLayout, :func:`figure_size` gives its size, :func:`sweep_words` says what
a sweep is.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg

from engine import Kind, models
from engine.render.palette import speed_colors

from .axes import SharedLegend
from .panels import DistributionPanel, FundamentalPanel, OrderPanel, Panel, SectionPanel, TimeSpacePanel


def sweep_words(spec) -> str:
    """A sweep (``SweepSpec``) in one line: its models, ring or open road and points, steps,
    replicas and kernel (the results tab's title, a bare sweep's figure)."""
    m = spec.measurement
    names = dict.fromkeys(models.of(spec.curve_params(c)).name for c in range(len(spec.curves)))
    points = (
        f"an open road of L = {spec.base.cells}, {len(spec.vehicles)} values of {spec.rate}"
        if spec.rate is not None
        else f"K = {spec.base.cells}, {len(spec.vehicles)} densities"
    )
    return (
        f"{', '.join(names)}, {points}, T0 = {m.transient}, T = {m.steps}, {spec.replicas} replica(s)"
        f"{'' if spec.kernel == 'scalar' else f', {spec.kernel} kernel'}"
    )


def default_section(result) -> float:
    """The density whose histograms a distributions view shows until another is chosen: the
    median of the sweep's densities."""
    return float(np.median(result.densities))


def section_densities(experiment, result) -> list[float]:
    return list(experiment.sections) if experiment.sections else [default_section(result)]


def legend_entries(panels) -> list[tuple[object, str]]:
    """The entries of one legend for ``panels`` that show the same curves: each name once."""
    seen, out = set(), []
    for p in panels:
        for item, name in p.legend_entries():
            if name not in seen:
                seen.add(name)
                out.append((item, name))
    return out


def _dark(rgb) -> bool:
    """Whether a colour needs white text on it (relative luminance below 0.4)."""
    r, g, b = (float(c) / 255 for c in rgb[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b < 0.4


def build_figure(
    layout: pg.GraphicsLayout, res, *, real_units: bool = True, width: float | None = None
) -> list[Panel]:
    """Fill ``layout`` with the panels of one experiment's figure (``ExperimentResult``).

    Returns the panels (their ``derived_text`` holds the derived values shown). ``width``: the
    figure's width in pixels (default :func:`figure_size`), for the legend's columns.
    """
    exp = res.experiment
    layout.clear()
    panels: list[Panel] = []
    width = width or figure_size(exp)[0]
    title = layout.addLabel(
        f"<b>{exp.name}</b> — {exp.title}", row=0, col=0, colspan=4, size="11pt", color="#202020"
    )
    del title
    if exp.kind == Kind.TIMESPACE:
        ncol = 4 if len(res.timespace) > 4 else len(res.timespace)
        for i, ts in enumerate(res.timespace):
            p = TimeSpacePanel(layout.addPlot(row=1 + i // ncol, col=i % ncol))
            p.update(ts.diagram, ts.run.params.vmax, ts.first_step, ts.run.label)
            panels.append(p)
        vmax = res.timespace[0].run.params.vmax
        colors = speed_colors(vmax)
        every = -(-(vmax + 1) // 12)  # at most a dozen swatches (KKW's vmax is 60), vmax among them
        shown = sorted({*range(0, vmax + 1, every), vmax})
        swatches = " ".join(
            f"<span style='background-color: rgb{tuple(int(c) for c in colors[v])}; color: "
            f"{'white' if _dark(colors[v]) else 'black'}'>&nbsp;{v}&nbsp;</span>"
            for v in shown
        )
        layout.addLabel(
            f"Speed [cells/s]: empty = white, {swatches}; time runs down, vehicles move right",
            row=2 + (len(res.timespace) - 1) // ncol,
            col=0,
            colspan=ncol,
            size="9pt",
            color="#303030",
        )
        return panels
    legend = SharedLegend(layout, row=1, colspan=3 if exp.kind == Kind.DISTRIBUTIONS else 2)
    if exp.kind == Kind.FUNDAMENTAL:
        for i, quantity in enumerate(q for q in ("kq", "kv") if q in exp.plots):
            p = FundamentalPanel(
                "flow" if quantity == "kq" else "speed",
                layout.addPlot(row=2, col=i),
                real_units=real_units and quantity == "kq",
            )
            p.update(res.sweep)
            panels.append(p)
        legend.set_entries(legend_entries(panels))
    elif exp.kind == Kind.ORDER:
        for i, name in enumerate(exp.plots):
            p = OrderPanel(name, layout.addPlot(row=2, col=i))
            p.update(res.sweep)
            panels.append(p)
        legend.set_entries(legend_entries(panels))
    elif exp.kind == Kind.DISTRIBUTIONS:
        legend.set_entries(DistributionPanel.map_legend_entries())
        sections = section_densities(exp, res.sweep)
        for i, quantity in enumerate(("speed", "space_gap", "time_gap")):
            p = DistributionPanel(quantity, layout.addPlot(row=2, col=i))
            p.update(res.sweep)
            panels.append(p)
            for s_i, ks in enumerate(sections):
                sp = SectionPanel(quantity, layout.addPlot(row=3 + s_i, col=i))
                actual = sp.update(res.sweep, ks, title=f"({'AB'[s_i] if s_i < 2 else s_i}) k = {ks:.4f}")
                p.show_section(actual)
                panels.append(sp)
    legend.fit(width)
    return panels


def figure_size(exp) -> tuple[int, int]:
    if exp.kind == Kind.TIMESPACE:
        return (1600, 900) if len(exp.timespace) > 1 else (900, 900)
    if exp.kind == Kind.DISTRIBUTIONS:
        return 1600, 1100
    n = max(1, len([p for p in exp.plots if p in ("kq", "kv", "m1", "m2")]))
    return 800 * n, 650
