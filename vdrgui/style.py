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
