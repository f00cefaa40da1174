"""How pyqtgraph draws for this package: its one global option, and the axis style every plot shares.

:func:`configure` is called once by each entry point (``vdrgui`` and ``vdrgui figure``; the tests'
``conftest``), never when a module is imported. Everything else is set on each item: ``antialias=``
on every curve and scatter item (smoothed in the result plots, the figures and the strip charts; not
on the live diagram's overlays, drawn every frame) and ``axisOrder=`` on every image.
"""

from __future__ import annotations

import pyqtgraph as pg


def configure() -> None:
    """pyqtgraph's global options: images in numpy's (row, column) order, as every diagram and
    map of the package is stored."""
    pg.setConfigOptions(imageAxisOrder="row-major")


def plain_axis(axis: pg.AxisItem) -> None:
    """Values as they are on ``axis``: no SI prefix and no rescaling. ``enableAutoSIPrefix(False)``
    alone does not stop pyqtgraph 0.14 from rescaling an axis whose range lies in [0, 1]: a
    flow axis switched to veh/h kept the x1000 of its earlier 0..0.8 range (3e+06 veh/h)."""
    axis.enableAutoSIPrefix(False)
    axis.setSIPrefixEnableRanges(())
    axis.updateAutoSIPrefix()


#: Curve colours, in order (colour-blind friendly, readable on white).
PALETTE = [
    (0, 114, 178),
    (213, 94, 0),
    (0, 158, 115),
    (204, 121, 167),
    (230, 159, 0),
    (86, 180, 233),
    (0, 0, 0),
    (120, 120, 120),
]


SYMBOLS = ["o", "s", "d", "x", "+", "star", "t", "p"]


REGIME_BRUSHES = [(0, 158, 115, 28), (230, 159, 0, 28), (0, 114, 178, 28), (213, 94, 0, 28)]


def curve_pen(i: int, thick: bool = False):
    return pg.mkPen(PALETTE[i % len(PALETTE)], width=3 if thick else 1.5)


def curve_item(*args, **kwargs) -> pg.PlotDataItem:
    """A curve of a plot panel (``pg.PlotDataItem`` arguments), smoothed."""
    return pg.PlotDataItem(*args, antialias=True, **kwargs)


def scatter_item(*args, **kwargs) -> pg.ScatterPlotItem:
    """Symbols of a plot panel (``pg.ScatterPlotItem`` arguments), smoothed."""
    return pg.ScatterPlotItem(*args, antialias=True, **kwargs)
