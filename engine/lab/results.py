"""The notebook API's results: :class:`Sweep`, :class:`Phase`, :class:`Run` and :class:`Experiment`,
each a frozen wrapper of the engine's result (``.result``) with what produced it (``.spec``, the
command line that gives the same numbers, the sidecar of its files), that converts to labelled
data (``to_pandas``, ``to_xarray``: engine.lab.labels), saves itself (``save``: NetCDF, Zarr, or
the command line's CSV files through engine.files.bundles), draws itself (``plot``: the app's
figures, found through the entry point ``vdr_tca.figures``) and reads back (:func:`open`).

Must not import Qt, pyqtgraph or vdrgui (``plot`` reaches the app through its entry point only).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from engine.lab import labels
from engine.schema import ParameterError, shown

#: The entry-point group (and name) through which ``plot`` finds the app's figure function.
FIGURES_GROUP = "vdr_tca.figures"
FIGURES_NAME = "app"
#: The suffixes :meth:`Result.save` writes, and :func:`open` reads (.nc, .zarr).
SUFFIXES = (".nc", ".zarr", ".csv")


@dataclass(frozen=True, eq=False)
class Result:
    """What every result of the notebook API has (see :class:`Sweep`, :class:`Phase`,
    :class:`Run`, :class:`Experiment`).

    Attributes
    ----------
    result
        The engine's result object (a ``SweepResult``, ``PhaseMaps``, ``RunResult`` or
        ``ExperimentResult``): the numbers, as the app and the command line have them.
    spec
        What was computed (a ``SweepSpec``, ``PhaseSpec``, ``engine.cli.run.RunPlan`` or
        ``engine.experiments.Experiment``).
    sidecar : dict
        The JSON sidecar of the files ``vdr-tca`` writes for it (every parameter, seed, the
        kernel, the version); ``to_xarray`` puts it in the attributes.
    command : list of str
        The ``vdr-tca`` command line that gives the same numbers (without its outputs).
    """

    result: object
    spec: object
    sidecar: dict = field(repr=False)
    command: list = field(default_factory=list, repr=False)

    #: The table ``to_pandas`` gives by default, and every table it gives (name -> method).
    default_table = ""
    kind = ""

    def _tables(self) -> dict:
        raise NotImplementedError

    def to_pandas(self, table: str | None = None):
        """A table of the result as a ``pandas.DataFrame``: the CSV file ``vdr-tca`` writes for
        it, one row per point, its columns exactly (engine.files.tables), every number as
        written.

        Parameters
        ----------
        table : str, optional
            Which table (the default: the command's main CSV); see each class for the others.

        Returns
        -------
        pandas.DataFrame
        """
        tables = self._tables()
        name = self.default_table if table is None else table
        if name not in tables:
            raise ParameterError("table", f"one of {', '.join(tables)}, got {shown(table)}")
        return labels.csv_frame(tables[name]())

    def to_xarray(self):
        """The result as labelled data: an ``xarray.Dataset`` with named dimensions and
        coordinates and the whole provenance (the sidecar, JSON-encoded where nested) in its
        attributes; see each class for its layout.

        Returns
        -------
        xarray.Dataset
        """
        raise NotImplementedError

    def save(self, path) -> Path:
        """Write the result to ``path``, by its suffix: ``.nc`` (NetCDF 4, through h5netcdf) or
        ``.zarr`` (a Zarr store) of :meth:`to_xarray`, which :func:`open` reads back without
        loss; ``.csv``: the files ``vdr-tca`` writes (the CSV, its sidecar and the tables beside
        it), through the command line's own writer. Every file is replaced atomically.

        Parameters
        ----------
        path : str or os.PathLike

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in SUFFIXES:
            raise ParameterError("path", f"a file ending in {', '.join(SUFFIXES)}, got {shown(str(path))}")
        if suffix == ".csv":
            from engine.cli.options import UsageError, check_outputs

            try:
                check_outputs([("--out", path, True), *self._beside(path)])
            except UsageError as exc:
                raise ParameterError("path", str(exc).split(": ", 1)[-1]) from None
            self._write_csv(path)
        elif not path.parent.is_dir():
            raise ParameterError("path", f"no folder {shown(str(path.parent))} to write {shown(path.name)} in")
        elif suffix == ".nc":
            labels.need("h5netcdf", "save('.nc')")
            _write_netcdf(self.to_xarray(), path)
        else:
            labels.need("zarr", "save('.zarr')")
            _write_zarr(self.to_xarray(), path)
        return path

    def _beside(self, path) -> list:
        return []

    def _write_csv(self, path: Path) -> None:
        raise NotImplementedError

    def _figure_object(self):
        return self.result

    def _figure_options(self) -> dict:
        return {}

    def plot(self, **options):
        """The app's figure of the result (the panels of ``vdrgui figure`` / ``phase-figure``),
        drawn without a window: a Figure that a notebook shows as its image.

        Parameters
        ----------
        **options
            Passed to the app's figure function (``vdrgui.notebook.figure``): ``plots``,
            ``width``, ``height``, ``real_units`` ...

        Returns
        -------
        Figure
            With ``png``, ``save(path)`` and ``_repr_png_``.
        """
        figure = _figure_function()
        return figure(self._figure_object(), **{**self._figure_options(), **options})

    def _describe(self) -> str:
        return ""

    def __repr__(self) -> str:
        return f"<lab.{type(self).__name__} {self._describe()}>"


def _figure_function():
    """The app's figure function, through the entry point (the engine never imports the app)."""
    from importlib.metadata import entry_points

    found = [ep for ep in entry_points(group=FIGURES_GROUP) if ep.name == FIGURES_NAME]
    if not found:
        raise RuntimeError(
            f"plot() needs the app's figures (entry point {FIGURES_GROUP}:{FIGURES_NAME}, vdrgui.notebook): "
            "install vdr-tca-explorer with its app (pip install vdr-tca-explorer)"
        )
    return found[0].load()


def _folder_beside(path: Path) -> Path:
    """A new empty folder beside ``path`` (a Zarr store is a folder, which engine.files.atomic does
    not publish)."""
    parent = path.parent if str(path.parent) else Path(".")
    return Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))


def _write_netcdf(ds, path: Path) -> None:
    """A NetCDF file published as every output is (engine.files.atomic: a part renamed into place)."""
    from engine.files.atomic import AtomicOutputs

    with AtomicOutputs() as files:
        ds.to_netcdf(files.part_path(path), engine="h5netcdf")


def _write_zarr(ds, path: Path) -> None:
    if path.exists() and not (path.is_dir() and ((path / "zarr.json").exists() or (path / ".zgroup").exists())):
        raise ParameterError("path", f"{shown(str(path))} exists and is not a Zarr store; choose another name")
    tmp = _folder_beside(path)
    try:
        ds.to_zarr(tmp, mode="w", consolidated=False)
        if path.exists():
            old = _folder_beside(path)
            os.replace(path, old / "store")
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _text_of(lines) -> str:
    return "".join(lines)


# -- a sweep ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, repr=False)
class Sweep(Result):
    """A density sweep (``lab.sweep``, ``lab.histograms``): ``result`` is its
    ``engine.sweep.result.SweepResult``, ``spec`` its ``SweepSpec``.

    ``to_pandas()`` tables: ``points`` (``vdr-tca sweep``'s CSV: one row per curve and point, the
    replica means, their standard errors, the curve's parameters), ``distributions``
    (``vdr-tca histograms``'s: one row per point, quantity and class) and ``local`` (the local
    (k, q) points, when ``local_tiles`` was given). A sweep of ``lab.histograms`` gives its
    distributions by default.

    ``to_xarray()``: every statistic per run over ``curve`` x ``density`` x ``replica`` (on an
    open road the swept rate, ``alpha`` or ``beta``, is the points' dimension); the seeds, which
    runs finished, each run's ensemble word and lane; the class counts and probabilities over
    ``speed_class``, ``space_gap_class``, ``time_gap_class``; the curves' labels, models and
    family values as coordinates along ``curve``; the sidecar in the attributes.
    """

    histograms: bool = False

    @property
    def kind(self) -> str:
        return "histograms" if self.histograms else "sweep"

    @property
    def default_table(self) -> str:
        return "distributions" if self.histograms else "points"

    def _tables(self) -> dict:
        from engine.files.tables import (
            LOCAL_POINT_COLUMNS,
            histogram_csv,
            local_points_table,
            sweep_csv,
            table_csv_lines,
        )

        tables = {"points": lambda: sweep_csv(self.result), "distributions": lambda: histogram_csv(self.result)}
        if self.spec.local_tiles is not None:
            tables["local"] = lambda: _text_of(
                table_csv_lines(local_points_table(self.result), list(LOCAL_POINT_COLUMNS))
            )
        return tables

    def to_xarray(self):
        return labels.sweep_dataset(self.result, self.sidecar, self.kind)

    def _beside(self, path):
        from engine.files.bundles import local_path

        return [("--local-tiles", local_path(path, "local"), False)] if self.spec.local_tiles is not None else []

    def _write_csv(self, path: Path) -> None:
        from engine.cli.sweep import derived_sidecar
        from engine.files.atomic import AtomicOutputs
        from engine.files.bundles import write_sweep

        where = self.result.backend or {}
        with AtomicOutputs() as files:
            write_sweep(
                files, path, self.result, self.kind, self.command, where.get("threads"),
                backend={k: where[k] for k in ("backend", "workers") if k in where} or None,
                histograms=self.histograms, local_points=True,
                extra=None if self.histograms else derived_sidecar(self.result),
            )  # fmt: skip

    def _figure_options(self) -> dict:
        return {"plots": ("speed", "space_gap", "time_gap")} if self.histograms else {}

    def _describe(self) -> str:
        spec = self.spec
        c, p, r = self.result.completed.shape
        model = self.sidecar.get("parameters", {}).get("model", "")
        done = "" if self.result.complete else f", {int(self.result.completed.sum())} of {c * p * r} runs done"
        return f"{self.kind} of {model}: {c} curve(s) x {p} point(s) x {r} replica(s), K={spec.base.cells}{done}"


# -- a phase diagram ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, repr=False)
class Phase(Result):
    """A phase diagram (``lab.phase``): ``result`` is its ``engine.sweep.phase.PhaseMaps`` (the
    maps, and in ``result.result`` its sweep), ``spec`` its ``PhaseSpec``.

    ``to_pandas()`` tables: ``cells`` (``vdr-tca phase``'s long CSV: one row per cell and
    quantity) and ``points`` (NAME.points.csv: every cell's sweep).

    ``to_xarray()``: each quantity's map over ``y`` x ``x`` (the axes' values, their parameters
    in the coordinates' ``long_name``), ``done``, and every run of its sweep (each statistic as
    ``run_<name>`` over ``curve`` x ``density`` x ``replica``); the sidecar in the attributes.
    """

    kind = "phase"
    default_table = "cells"

    def _tables(self) -> dict:
        from engine.files.phase import phase_csv
        from engine.files.tables import sweep_csv

        return {"cells": lambda: phase_csv(self.spec, self.result), "points": lambda: sweep_csv(self.result.result)}

    def to_xarray(self):
        return labels.phase_dataset(self.spec, self.result, self.sidecar)

    def _beside(self, path):
        from engine.files.bundles import local_path

        return [("--out", local_path(path, "points"), False)]

    def _write_csv(self, path: Path) -> None:
        from engine.files.atomic import AtomicOutputs
        from engine.files.bundles import write_phase

        where = self.result.result.backend or {}
        with AtomicOutputs() as files:
            write_phase(
                files, path, self.spec, self.result, self.command, where.get("threads"),
                backend={k: where[k] for k in ("backend", "workers") if k in where} or None,
            )  # fmt: skip

    def _describe(self) -> str:
        nx, ny = self.spec.shape
        done = "" if self.result.complete else f", {int(self.result.done.sum())} of {nx * ny} cells done"
        return f"phase diagram of {self.sidecar.get('parameters', {}).get('model', '')}: {self.spec.x.name} ({nx}) x {self.spec.y.name} ({ny}){done}"


# -- a run -------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, repr=False)
class Run(Result):
    """One run (``lab.run``): ``result`` is its ``engine.runs.RunResult`` (``summary``: the time
    averages and distributions; ``series``: every measured step), ``spec`` its
    ``engine.cli.run.RunPlan`` (parameters, measurement, diagram rows, detectors, road).

    ``to_pandas()`` tables: ``series`` (``vdr-tca run``'s CSV: one row per measured step), the
    local measurements asked for (``detectors``, ``tiles``, ``vehicles``: the files beside it)
    and, on an open road, ``profile``.

    ``to_xarray()``: the series over ``step``, the time-space diagram (``history=True``) over
    ``time`` x ``cell``, the distributions' class counts, an open road's profile over ``cell``;
    the sidecar (parameters, measurement, summary) in the attributes. The local measurements
    are tables only (``to_pandas``, ``save('.csv')``).
    """

    kind = "run"
    default_table = "series"

    def _tables(self) -> dict:
        import numpy as np

        from engine.files.tables import PROFILE_COLUMNS, series_csv_lines, table_csv_lines
        from engine.measure.detectors import LOCAL_TABLES

        r = self.result
        tables = {"series": lambda: _text_of(series_csv_lines(r.steps, r.series))}
        spec = self.spec.detectors
        if spec is not None:
            for t in LOCAL_TABLES.values():
                if t.measured(spec):
                    tables[t.name] = lambda t=t: _text_of(
                        table_csv_lines(t.rows(getattr(r.detectors, t.reading)(), r.params), list(t.columns))
                    )
        if r.summary.road is not None:
            profile = r.summary.road.profile
            tables["profile"] = lambda: _text_of(
                table_csv_lines({"cell": np.arange(len(profile)), "density": profile}, list(PROFILE_COLUMNS))
            )
        return tables

    def to_xarray(self):
        return labels.run_dataset(self.result, self.sidecar)

    def _beside(self, path):
        from engine.files.bundles import local_files
        from engine.measure.detectors import LOCAL_TABLES

        return [(LOCAL_TABLES[name].option, p, False) for name, p in local_files(path, self.spec.detectors).items()]

    def _write_csv(self, path: Path) -> None:
        from engine.cli.run import write_files

        write_files(path, self.command, self.result, self.spec.detectors, self.spec.road)

    def _describe(self) -> str:
        p, s = self.result.params, self.result.summary
        return (f"run of {self.sidecar.get('parameters', {}).get('model', '')}: K={p.cells}, N={p.vehicles}, "
                f"{s.steps} steps; flow {s.flow:.4g}, speed {s.speed:.4g}")  # fmt: skip


# -- a figure's experiment -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, repr=False)
class Experiment(Result):
    """The data of one of the paper's figures (``lab.experiment``): ``result`` is its
    ``engine.experiments.ExperimentResult``, ``spec`` its ``Experiment`` row (as scaled).

    ``to_pandas()`` tables: ``points`` and ``distributions`` for a figure with a sweep (as
    :class:`Sweep`), ``timespace`` (the diagrams in long form) for a time-space figure.

    ``to_xarray()``: the sweep's layout (:class:`Sweep`) and the time-space diagrams as
    ``timespace`` over ``diagram`` x ``time`` x ``cell``; the sidecar of ``vdr-tca
    experiment``'s files in the attributes.
    """

    kind = "experiment"

    @property
    def default_table(self) -> str:
        return "points" if self.result.sweep is not None else "timespace"

    def _tables(self) -> dict:
        from engine.files.tables import histogram_csv, sweep_csv, timespace_csv

        res = self.result
        if res.sweep is not None:
            return {"points": lambda: sweep_csv(res.sweep), "distributions": lambda: histogram_csv(res.sweep)}
        return {"timespace": lambda: timespace_csv(res.timespace)}

    def to_xarray(self):
        return labels.experiment_dataset(self.result, self.sidecar)

    def save(self, path) -> Path:
        """Write the figure's data to ``path``: ``.nc`` or ``.zarr`` (:meth:`to_xarray`, read back by
        :func:`open`), or a folder (no suffix) that gets the files of ``vdr-tca experiment
        NAME --out FOLDER``.

        Parameters
        ----------
        path : str or os.PathLike

        Returns
        -------
        pathlib.Path
        """
        path = Path(path)
        if path.suffix.lower() in (".nc", ".zarr"):
            return super().save(path)
        if path.suffix:
            raise ParameterError("path", f"a .nc file, a .zarr store or a folder, got {shown(str(path))}")
        from engine.cli.options import UsageError, prepare_experiments
        from engine.files.bundles import write_experiment

        try:
            prepare_experiments([self.spec.name], 1.0, path)  # (the folder and its files' checks)
        except UsageError as exc:
            raise ParameterError("path", str(exc).split(": ", 1)[-1]) from None
        where = (self.result.sweep.backend if self.result.sweep is not None else None) or {}
        write_experiment(
            self.result, path, self.command, where.get("threads"),
            backend={k: where[k] for k in ("backend", "workers") if k in where} or None,
        )  # fmt: skip
        return path

    def _describe(self) -> str:
        return f"{self.spec.name}: {self.spec.title}"


#: The result class of each kind a Dataset of engine.lab.labels holds.
_CLASSES = {"sweep": Sweep, "histograms": Sweep, "phase": Phase, "run": Run, "experiment": Experiment}


def from_dataset(ds):
    """The result object an ``xarray.Dataset`` of :meth:`Result.to_xarray` holds (its engine
    result rebuilt from the data and the attributes): ValueError for any other Dataset.

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    Result
    """
    kind = labels.kind_of(ds)
    try:
        return _from_dataset(ds, kind)
    except (KeyError, IndexError, TypeError, AttributeError) as exc:  # (a variable or attribute removed or changed)
        raise ValueError(f"not a whole VDR-TCA {kind} result: {type(exc).__name__}: {shown(str(exc))}") from None


def _from_dataset(ds, kind: str):
    attrs = labels.decode_attrs(ds.attrs)
    sidecar = {k: v for k, v in attrs.items() if not k.startswith("lab_")}
    command = sidecar.get("command") or []
    if kind in ("sweep", "histograms"):
        result = labels.sweep_from_dataset(ds)
        return Sweep(result, result.spec, sidecar, command, histograms=kind == "histograms")
    if kind == "phase":
        spec, maps = labels.phase_from_dataset(ds)
        return Phase(maps, spec, sidecar, command)
    if kind == "run":
        from engine.cli.run import RunPlan
        from engine.files.codecs import road_from_dict

        result = labels.run_from_dataset(ds)
        road = road_from_dict(sidecar["road"]) if sidecar.get("road") is not None else None
        rows = 0 if result.history is None else result.history.shape[0]
        return Run(result, RunPlan(result.params, result.measurement, rows, None, road), sidecar, command)
    if kind == "experiment":
        result = labels.experiment_from_dataset(ds)
        return Experiment(result, result.experiment, sidecar, command)
    raise ValueError(f"not a VDR-TCA result: unknown kind {kind!r}")


def open(path):  # noqa: A001  (lab.open, as xarray.open_dataset)
    """Read a result saved by :meth:`Result.save` as ``.nc`` or ``.zarr`` back into its result
    object (:class:`Sweep`, :class:`Phase`, :class:`Run` or :class:`Experiment`), without loss.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.nc`` file or a ``.zarr`` store.

    Returns
    -------
    Result
    """
    xr = labels.need("xarray", "lab.open()")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".nc":
        labels.need("h5netcdf", "lab.open('.nc')")
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds = ds.load()
    elif suffix == ".zarr":
        labels.need("zarr", "lab.open('.zarr')")
        ds = xr.open_zarr(path, consolidated=False).load()
    else:
        raise ParameterError("path", f"a .nc file or a .zarr store, got {shown(str(path))}")
    return from_dataset(labels.restore_text(ds))
