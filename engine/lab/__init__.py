"""The notebook face of the engine: short calls that take the command line's options as keywords
and give labelled results (``from engine import lab``)::

    fd = lab.sweep("stca", densities="0.05:0.6:12", p=[0.1, 0.5], replicas=8, seed=1)
    fd.to_xarray()          # an xarray.Dataset: curve x density x replica, the provenance in attrs
    fd.to_pandas()          # vdr-tca sweep's CSV as a DataFrame
    fd.plot()               # the app's figure
    fd.save("fd.nc"); lab.open("fd.nc")

Functions: :func:`sweep`, :func:`histograms`, :func:`run`, :func:`phase`, :func:`experiment`
(a figure of the paper), :func:`models`, :func:`open`. Results: :class:`Sweep`, :class:`Phase`,
:class:`Run`, :class:`Experiment`. The same keywords as ``vdr-tca``'s options give the same
numbers: the specs are built by the command line's own parser and builders.

Modules: ``api`` (the functions), ``results`` (the result objects, saving, reading back, plotting
through the entry point ``vdr_tca.figures``), ``options`` (keywords -> the command's options;
refusals named by keyword), ``progress`` (tqdm when interactive), ``labels`` (engine results <->
xarray Datasets and pandas tables). pandas, xarray, h5netcdf, zarr and tqdm are the optional extra
``notebook``, imported only when used. Never imports Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from engine.lab.api import experiment, histograms, keywords, models, phase, run, sweep
from engine.lab.results import Experiment, Phase, Result, Run, Sweep, from_dataset, open

__all__ = [
    "sweep",
    "histograms",
    "run",
    "phase",
    "experiment",
    "models",
    "open",
    "keywords",
    "from_dataset",
    "Result",
    "Sweep",
    "Phase",
    "Run",
    "Experiment",
]
