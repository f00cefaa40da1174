"""The files of a paper figure's experiment: which they are, and writing them together.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from pathlib import Path

from engine.files.atomic import AtomicOutputs, sidecar_path
from engine.files.formats import (
    histogram_csv,
    history_npz_arrays,
    params_to_dict,
    provenance,
    sweep_csv,
    sweep_sidecar,
    timespace_csv,
)
from engine.kinds import Kind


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
    with AtomicOutputs() as files:
        main_csv = outdir / f"{exp.name}.csv"
        if res.sweep is not None:
            files.write_text(main_csv, sweep_csv(res.sweep))
            doc = sweep_sidecar(res.sweep, argv, threads, "experiment", backend=backend)
        else:
            files.write_text(main_csv, timespace_csv(res.timespace))
            doc = provenance("experiment", argv)
            doc["diagrams"] = []
        doc.update(figure=exp.name, title=exp.title, paper=exp.paper)
        for i, ts in enumerate(res.timespace, start=1):
            path = outdir / f"{exp.name}-{i}.npz"
            files.write_npz(path, **history_npz_arrays(ts.diagram, ts.run.params, ts.first_step))
            doc.setdefault("diagrams", []).append(
                {
                    "index": i,
                    "file": path.name,
                    "label": ts.run.label,
                    "transient": ts.run.transient,
                    "rows": ts.run.rows,
                    "first_step": ts.first_step,
                    "parameters": params_to_dict(ts.run.params),
                    **({} if ts.run.road is None else {"road": ts.run.road.to_dict()}),
                }
            )
        if res.sweep is not None and exp.kind == Kind.DISTRIBUTIONS:
            files.write_text(outdir / f"{exp.name}-hist.csv", histogram_csv(res.sweep))
        if extra:
            doc.update(extra)
        files.write_sidecar(sidecar_path(main_csv), doc)
    return experiment_files(exp, outdir)
