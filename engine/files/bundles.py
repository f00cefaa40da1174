"""The writer of each set of files with its sidecar, used by the command line and the app alike:
a run with its local measurements (:func:`write_run`), a sweep (:func:`write_sweep`), a phase
diagram (:func:`write_phase`), a paper figure's experiment (:func:`write_experiment`); and the
names of the files beside NAME.csv (:func:`local_path`, :func:`local_files`).

Each writer puts its files into one ``engine.files.atomic.AtomicOutputs`` (an open one it is
given, or its own), so a set is published together or not at all. The text of every table and
sidecar is engine.files.tables' (and engine.files.phase's); the objects in them engine.files.codecs'.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from engine.files.atomic import AtomicOutputs, sidecar_path
from engine.files.codecs import detector_spec_to_dict, params_to_dict
from engine.files.phase import phase_csv, phase_sidecar
from engine.files.tables import (
    LOCAL_POINT_COLUMNS,
    PROFILE_COLUMNS,
    histogram_csv,
    history_npz_arrays,
    local_points_table,
    provenance,
    series_csv_lines,
    sweep_csv,
    sweep_sidecar,
    table_csv_lines,
    timespace_csv,
)
from engine.kinds import Kind
from engine.measure.detectors import LOCAL_TABLES


def local_path(out, kind: str) -> Path:
    """The file of a table beside ``out``: NAME.csv -> NAME.<kind>.csv (a run's NAME.detectors.csv,
    NAME.tiles.csv, NAME.vehicles.csv; a sweep's NAME.local.csv; a phase diagram's
    NAME.points.csv). (An ``out`` with no file name -- '', '.' -- gives itself: the check of
    ``out``, which comes first, refuses it.)"""
    base = Path(out)
    return base.with_name(f"{base.stem}.{kind}.csv") if base.name not in ("", ".", "..") else base


# -- a run -----------------------------------------------------------------------------------------
def local_files(out, spec) -> dict[str, Path]:
    """The files of the local measurements of ``spec`` (a DetectorSpec; None: none) beside
    ``out``, by kind (engine.measure.detectors.LOCAL_TABLES): NAME.detectors.csv, NAME.tiles.csv,
    NAME.vehicles.csv."""
    return {t.name: local_path(out, t.name) for t in LOCAL_TABLES.values() if t.measured(spec)}


class LocalReadings(NamedTuple):
    """The local measurements of a run, as :func:`write_run` writes them: what was measured (a
    DetectorSpec), the run's parameters (the units of the real-unit columns), the readings of
    each kind (a LOCAL_TABLES name -> its reading, None: nothing), and, for the live view, the
    span the readings cover (the sidecar's ``local_window``)."""

    spec: object
    params: object
    readings: dict
    window: dict | None = None


def write_run(
    files, out, steps, series, doc: dict, *, history=None, local=None, extra=None, profile=None
) -> dict[str, Path]:
    """Write one run's files into ``files`` (an open AtomicOutputs): its per-step series at
    ``out`` (``steps`` and ``series``: engine.files.tables.series_csv_lines), its time-space
    diagram (``history``: ``(path, diagram, params, first_step)``), its local measurements
    beside it (``local``, a :class:`LocalReadings`: one file per kind measured,
    :func:`local_files`), and the sidecar NAME.json: ``doc`` (tables.run_sidecar, or the live
    view's series_sidecar) followed by ``history``, ``detectors``, ``local_window``,
    ``local_files`` and ``extra``; an open road's density ``profile`` (float64[L]) as
    NAME.profile.csv. What ``vdr-tca run`` writes, and the app's export of the live view with its
    detectors. Returns the local files written, by kind."""
    files.write_lines(out, series_csv_lines(steps, series))
    if profile is not None:
        path = local_path(out, "profile")
        files.write_lines(path, table_csv_lines({"cell": np.arange(len(profile)), "density": profile}, list(PROFILE_COLUMNS)))
        doc["profile"] = {"file": str(path), "columns": PROFILE_COLUMNS}
    if history is not None:
        path, diagram, params, first_step = history
        files.write_npz(path, **history_npz_arrays(diagram, params, first_step))
        doc["history"] = str(path)
    written = {} if local is None else local_files(out, local.spec)
    if local is not None:
        doc["detectors"] = detector_spec_to_dict(local.spec)
        if local.window is not None:
            doc["local_window"] = local.window
        doc["local_files"] = {}
        for name, path in written.items():
            t = LOCAL_TABLES[name]
            files.write_lines(path, table_csv_lines(t.rows(local.readings.get(name), local.params), list(t.columns)))
            doc["local_files"][name] = {"file": str(path), "columns": t.columns}
    doc.update(extra or {})
    files.write_sidecar(sidecar_path(out), doc)
    return written


# -- a sweep -------------------------------------------------------------------------------------
def write_sweep(
    files, out, result, kind: str, command=None, threads=None, backend=None, *,
    histograms: bool = False, table_beside: bool = False, local_points: bool = False,
    extra: dict | None = None, derived=None,
) -> list[Path]:  # fmt: skip
    """Write a sweep's files into ``files`` (an open AtomicOutputs): at ``out`` its table
    (tables.sweep_csv), or with ``histograms`` its distributions (tables.histogram_csv) and,
    with ``table_beside``, the table beside them as NAME-table.csv (the app's export of the
    distributions); with ``local_points``, its local (k, q) points as NAME.local.csv when the
    sweep measured them (``SweepSpec.local_tiles``); and the sidecar NAME.json:
    tables.sweep_sidecar (``kind``, ``command``, ``threads``, ``backend``: where it ran), then
    ``local_files``, ``extra`` and ``derived`` (its derived values, as given). What ``vdr-tca
    sweep`` / ``histograms`` write, and the app's export of a result tab. Returns the paths
    written, the sidecar last."""
    out = Path(out)
    written = [out]
    files.write_text(out, histogram_csv(result) if histograms else sweep_csv(result))
    if histograms and table_beside:
        written.append(out.with_name(out.stem + "-table.csv"))
        files.write_text(written[-1], sweep_csv(result))
    doc = sweep_sidecar(result, command, threads, kind, backend=backend)
    if local_points and result.spec.local_tiles is not None:
        written.append(local_path(out, "local"))
        files.write_lines(written[-1], table_csv_lines(local_points_table(result), list(LOCAL_POINT_COLUMNS)))
        doc["local_files"] = {"local": {"file": str(written[-1]), "columns": LOCAL_POINT_COLUMNS}}
    doc.update(extra or {})
    if derived is not None:
        doc["derived"] = derived
    files.write_sidecar(sidecar_path(out), doc)
    return [*written, sidecar_path(out)]


# -- a phase diagram -----------------------------------------------------------------------------
def write_phase(files, path, spec, maps, command=None, threads=None, backend=None) -> Path:
    """Write a phase diagram's files into ``files`` (an open AtomicOutputs): the long table at
    ``path`` (engine.files.phase.phase_csv), every cell's sweep beside it as ``NAME.points.csv``
    (tables.sweep_csv) and the sidecar (engine.files.phase.phase_sidecar): what ``vdr-tca
    phase --out PATH`` writes and the app exports. Returns the points' path."""
    points = local_path(path, "points")
    files.write_text(path, phase_csv(spec, maps))
    files.write_text(points, sweep_csv(maps.result))
    files.write_sidecar(sidecar_path(path), phase_sidecar(spec, maps, command, threads, backend=backend))
    return points


# -- a paper figure ------------------------------------------------------------------------------


def experiment_files(exp, outdir) -> list[Path]:
    """The files :func:`write_experiment` writes for ``exp`` (an ``engine.experiments.Experiment``)
    into ``outdir``: ``NAME.csv``, ``NAME-<i>.npz`` per time-space diagram, ``NAME-hist.csv`` for
    distributions, and the sidecar ``NAME.json`` last."""
    outdir = Path(outdir)
    files = [outdir / f"{exp.name}.csv"]
    files += [outdir / f"{exp.name}-{i}.npz" for i in range(1, len(exp.timespace) + 1)]
    if exp.sweep is not None and exp.kind == Kind.DISTRIBUTIONS:
        files.append(outdir / f"{exp.name}-hist.csv")
    return [*files, sidecar_path(files[0])]


def write_experiment(
    res, outdir, argv=None, threads=None, extra: dict | None = None, backend: dict | None = None
) -> list[Path]:
    """Write the data of a computed experiment (``engine.experiments.ExperimentResult``).

    ``NAME.csv`` (the sweep table, or the time-space diagrams in long format) with ``NAME.json``
    (every parameter and seed, plus ``extra``, e.g. the derived values a figure shows; ``backend``:
    where the sweep ran, as ``Backend.describe()`` gives it);
    distributions add ``NAME-hist.csv``; time-space figures add ``NAME-<i>.npz`` per diagram.
    Returns the paths written (:func:`experiment_files`).
    """
    exp = res.experiment
    outdir = Path(outdir)
    doc = experiment_sidecar(res, argv, threads, extra, backend)
    with AtomicOutputs() as files:
        main_csv = outdir / f"{exp.name}.csv"
        files.write_text(main_csv, sweep_csv(res.sweep) if res.sweep is not None else timespace_csv(res.timespace))
        for i, ts in enumerate(res.timespace, start=1):
            files.write_npz(outdir / f"{exp.name}-{i}.npz", **history_npz_arrays(ts.diagram, ts.run.params, ts.first_step))
        if res.sweep is not None and exp.kind == Kind.DISTRIBUTIONS:
            files.write_text(outdir / f"{exp.name}-hist.csv", histogram_csv(res.sweep))
        files.write_sidecar(sidecar_path(main_csv), doc)
    return experiment_files(exp, outdir)


def experiment_sidecar(res, argv=None, threads=None, extra: dict | None = None, backend: dict | None = None) -> dict:
    """The sidecar of a computed experiment's files (:func:`write_experiment`): the sweep's
    (tables.sweep_sidecar) or the provenance, the figure's name, title and source, each time-space
    diagram's file (``NAME-<i>.npz``), label and parameters, then ``extra``."""
    exp = res.experiment
    if res.sweep is not None:
        doc = sweep_sidecar(res.sweep, argv, threads, "experiment", backend=backend)
    else:
        doc = provenance("experiment", argv)
        doc["diagrams"] = []
    doc.update(figure=exp.name, title=exp.title, paper=exp.paper)
    for i, ts in enumerate(res.timespace, start=1):
        doc.setdefault("diagrams", []).append(
            {
                "index": i,
                "file": f"{exp.name}-{i}.npz",
                "label": ts.run.label,
                "transient": ts.run.transient,
                "rows": ts.run.rows,
                "first_step": ts.first_step,
                "parameters": params_to_dict(ts.run.params),
                **({} if ts.run.road is None else {"road": ts.run.road.to_dict()}),
            }
        )
    if extra:
        doc.update(extra)
    return doc
