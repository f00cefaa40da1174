"""The text of every CSV table the engine writes, and the sidecar documents beside them.

Every CSV has one plain header row and loads with ``pandas.read_csv`` or
``numpy.genfromtxt(names=True)`` without options. Beside ``name.csv`` lies the sidecar ``name.json``
with every parameter, the seeds and the package version (:mod:`engine.files.atomic` adds the size and
SHA-256 of every file written with it).

Owns: the column lists and rows of the series, sweep, histogram, time-space and local CSVs
(:func:`csv_text`, :func:`table_csv_lines`; the local measurements' columns are
engine.measure.detectors.LOCAL_TABLES'); the sidecar documents (:func:`provenance`,
:func:`run_sidecar`, :func:`series_sidecar`, :func:`sweep_sidecar`); the members of a time-space npz.

Writes no file (that is :mod:`engine.files.atomic`, through :mod:`engine.files.bundles`). Must not
import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import datetime as _dt
import io
import json

import numpy as np

from engine import __version__, models
from engine.files.codecs import measurement_to_dict, params_to_dict
from engine.measure.observables import OPEN_SERIES, REAL_UNITS, SCALARS, SERIES
from engine.models import ModelParameters

#: The columns of a sweep CSV, in order (docs/conventions.md), before the optional ``*_sem`` columns.
#: A sweep point's columns: where it is, then each statistic (observables.SCALARS), followed by
#: its value in real units where it has one (observables.REAL_UNITS).
POINT_COLUMNS = ("density", "vehicles", "cells")


def _with_real_units(names):
    for name in names:
        yield name
        if name in REAL_UNITS:
            yield REAL_UNITS[name][0]


SWEEP_COLUMNS = POINT_COLUMNS + tuple(_with_real_units(SCALARS))


#: An open road's point columns (instead of POINT_COLUMNS): its entry and exit rates (the swept
#: rate first, when the points sweep one), then what it measured (engine.sweep.result.
#: OPEN_STATISTICS), the start's vehicles and the road's cells; the statistics follow as on a ring.
OPEN_POINT_COLUMNS = (
    "alpha", "beta", "density", "bulk_density", "entry_rate", "exit_rate", "upstream_rate", "vehicles", "cells",
)  # fmt: skip


def open_point_columns(spec) -> tuple[str, ...]:
    """The point columns of an open road's sweep: OPEN_POINT_COLUMNS, the swept rate first."""
    rates = ("beta", "alpha") if spec.rate == "beta" else ("alpha", "beta")
    return (*rates, *OPEN_POINT_COLUMNS[2:])


#: Columns after the statistics: which curve of the family a row belongs to.
CURVE_COLUMNS = ("curve", "p0", "p", "vmax", "init", "seed", "model")

#: The last columns of a sweep whose kernel is not the scalar one: the ensemble word (its seed)
#: and lane the point's first replica ran in, empty for a run of the scalar kernel.
LANE_COLUMNS = ("word_seed", "lane")


#: A per-step series (``vdr-tca run``, the live view's export): the step, then each observable.
SERIES_COLUMNS = ("step", *SERIES)
#: An open road's density profile (``run --road open``: NAME.profile.csv): each cell, the fraction
#: of the measured steps a vehicle occupied it.
PROFILE_COLUMNS = ("cell", "density")
#: An open road's statistics in a run's sidecar, after the ring's (engine.measure.observables.OpenSummary).
OPEN_SCALARS = ("density", "entry_rate", "exit_rate", "upstream_rate", "entered", "exited", "merged")


HISTOGRAM_COLUMNS = ("density", "quantity", "class", "probability", "count", "vehicles", "curve")


def _fmt(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if value is None:
        return ""
    text = str(value)
    if any(c in text for c in ',"\n'):
        raise ValueError(f"CSV field would need quoting: {text!r}")
    return text


def csv_text(columns, rows) -> str:
    """A CSV document: header row, then one line per row (no quoting, shortest float repr)."""
    out = io.StringIO()
    out.write(",".join(columns) + "\n")
    for row in rows:
        out.write(",".join(_fmt(v) for v in row) + "\n")
    return out.getvalue()


def provenance(kind: str, command: list[str] | None = None, params=None) -> dict:
    """Who wrote a file, when and how; the units are those of ``params``' model (the VDR-TCA's
    when None)."""
    model = models.of(params) if params is not None else models.get(models.DEFAULT_MODEL)
    return {
        "tool": "vdr-tca",
        "version": __version__,
        "kind": kind,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "command": command,
        "units": {"cell_length_m": model.cell_length_m, "time_step_s": model.time_step_s},
    }


def series_csv_lines(steps, series: dict, rows: int = 1 << 16):
    """A per-step series as CSV text, in pieces of ``rows`` rows (the header first): ``steps``
    (ints) and ``series`` (observable name -> array, at least every one of
    :data:`SERIES_COLUMNS`) -- a :class:`engine.runs.RunResult`'s ``steps`` and ``series``, or the
    live view's."""
    names = (*SERIES, *(OPEN_SERIES if "vehicles" in series else ()))
    yield ",".join(("step", *names)) + "\n"
    n = len(steps)
    for a in range(0, n, rows):
        b = min(n, a + rows)
        cols = [_column_texts(steps[a:b])] + [
            _column_texts(series[c][a:b].astype(np.int64) if c in OPEN_SERIES else series[c][a:b]) for c in names
        ]
        yield "\n".join(map(",".join, zip(*cols, strict=True))) + "\n"


def _column_texts(values) -> list[str]:
    """Each value of a column as :func:`_fmt` writes it, formatted by the column's dtype at once
    (a third of the time of a call per value on a long series)."""
    array = np.asarray(values)
    column = array.tolist()
    if array.dtype.kind == "b":
        return ["1" if v else "0" for v in column]
    if array.dtype.kind in "iu":
        return list(map(str, column))
    if array.dtype.kind == "f":
        return list(map(repr, column))
    return list(map(_fmt, column))


def series_sidecar(kind: str, params: ModelParameters, command=None, **fields) -> dict:
    """The sidecar of a series CSV: provenance, the parameters, what each column holds, and
    ``fields`` (the measurement and summary of a run; the M2 segments of a live series)."""
    doc = provenance(kind, command, params)
    doc["parameters"] = params_to_dict(params)
    doc.update(fields)
    doc["columns"] = {"step": "step number t (1-based; the transient is steps 1..T0)", **SERIES}
    return doc


def run_sidecar(result, command=None, extra: dict | None = None) -> dict:
    doc = series_sidecar(
        "run",
        result.params,
        command,
        measurement=measurement_to_dict(result.measurement),
        summary={name: getattr(result.summary, name) for name in SCALARS},
    )
    if result.summary.road is not None:
        doc["summary"].update({name: getattr(result.summary.road, name) for name in OPEN_SCALARS})
    if extra:
        doc.update(extra)
    return doc


def history_npz_arrays(history: np.ndarray, params: ModelParameters, first_step: int) -> dict:
    """The members of a time-space npz: ``diagram`` (uint8[steps, cells]: 0 empty, 1 + v vehicle),
    ``first_step`` and ``parameters`` (JSON)."""
    return {
        "diagram": np.ascontiguousarray(history, np.uint8),
        "first_step": np.int64(first_step),
        "parameters": np.array(json.dumps(params_to_dict(params))),
    }


def table_csv_lines(table: dict, columns, rows: int = 1 << 16):
    """A table of equal-length columns (name -> array) as CSV text in pieces (the header first)."""
    yield ",".join(columns) + "\n"
    n = len(table[columns[0]]) if columns else 0
    for a in range(0, n, rows):
        b = min(n, a + rows)
        cols = [np.asarray(table[c][a:b]).ravel().tolist() for c in columns]
        yield "".join(",".join(map(_fmt, row)) + "\n" for row in zip(*cols, strict=True))


LOCAL_POINT_COLUMNS = {
    "curve": "the curve (as in the sweep CSV)",
    "density": "the run's global density N / K",
    "replica": "the replica",
    "window_start": "the tile holds steps window_start + 1 .. window_start + T",
    "cell_start": "its first cell",
    "local_density": "Edie's density of the tile [veh/cell]",
    "local_flow": "Edie's flow of the tile [veh/step]",
}


def local_points_table(result) -> dict:
    """A sweep's local (k, q) points (SweepSpec.local_tiles): one row per finished run and tile."""
    spec = result.spec
    width, period = spec.local_tiles
    cols = {name: [] for name in LOCAL_POINT_COLUMNS}
    for (c, j, r), (k, q) in sorted(result.local.items()):
        rows, columns = k.shape
        cols["curve"].append(np.full(k.size, c))
        cols["density"].append(np.full(k.size, spec.densities[j]))
        cols["replica"].append(np.full(k.size, r))
        cols["window_start"].append(np.repeat(spec.measurement.transient + period * np.arange(rows), columns))
        cols["cell_start"].append(np.tile(width * np.arange(columns), rows))
        cols["local_density"].append(k.ravel())
        cols["local_flow"].append(q.ravel())
    return {name: np.concatenate(v) if v else np.zeros(0) for name, v in cols.items()}


def sweep_rows(result) -> tuple[list[str], list[list]]:
    """Columns and rows of the sweep CSV, one row per (curve, density point)."""
    spec = result.spec
    with_sem = spec.replicas > 1
    columns = list(SWEEP_COLUMNS)
    from engine.sweep.result import OPEN_STATISTICS

    measured = tuple(OPEN_STATISTICS) if spec.open else ()  # (an open road's density ... upstream_rate)
    if spec.open:
        columns = [*open_point_columns(spec), *SWEEP_COLUMNS[len(POINT_COLUMNS) :]]
    if with_sem:
        columns += [f"{name}_sem" for name in (*SCALARS, *measured)]
    columns += list(CURVE_COLUMNS)
    with_lanes = spec.kernel != "scalar"  # (the scalar kernel's CSV as before)
    if with_lanes:
        columns += list(LANE_COLUMNS)
    means = {name: result.mean(name) for name in (*SCALARS, *measured)}
    sems = {name: result.sem(name) for name in (*SCALARS, *measured)} if with_sem else {}
    rows = []
    for c in range(len(spec.curves)):
        cp = spec.curve_params(c)
        for j, n in enumerate(spec.vehicles):
            if not result.completed[c, j].any():
                continue
            model = models.of(cp)
            if spec.open:
                ends = spec.point_road(c, j).ends
                rates = (ends.beta, ends.alpha) if spec.rate == "beta" else (ends.alpha, ends.beta)
                row = [*rates, *(means[name][c, j] for name in measured), n, spec.base.cells]
            else:
                row = [n / spec.base.cells, n, spec.base.cells]
            for name in SCALARS:
                value = means[name][c, j]
                row.append(value)
                if name in REAL_UNITS:
                    row.append(REAL_UNITS[name][1](value, model.cell_length_m))
            if with_sem:
                row += [sems[name][c, j] for name in (*SCALARS, *measured)]
            p0, p = getattr(cp, "p0", ""), getattr(cp, "p", "")  # a model may have neither
            row += [c, p0, "" if p is None else p, cp.vmax, cp.init, int(result.seeds[c, j, 0]), model.id]
            if with_lanes:
                lane = result.lane(c, j, 0)
                row += ["", ""] if lane is None else [lane.word_seed, lane.lane]
            rows.append(row)
    return columns, rows


def sweep_csv(result) -> str:
    return csv_text(*sweep_rows(result))


def histogram_rows(result) -> list[list]:
    rows = []
    spec = result.spec
    for quantity in ("speed", "space_gap", "time_gap"):
        probs = result.probabilities(quantity)
        counts = {
            "speed": result.speed_counts,
            "space_gap": result.space_gap_counts,
            "time_gap": result.time_gap_counts,
        }[quantity]
        classes = result.classes(quantity)
        for c in range(len(spec.curves)):
            vmax_c = spec.curve_params(c).vmax
            for j, n in enumerate(spec.vehicles):
                if not result.completed[c, j].any():
                    continue
                for i, cls in enumerate(classes):
                    if quantity == "speed" and i > vmax_c:
                        break
                    rows.append([n / spec.base.cells, quantity, cls, probs[c, j, i], counts[c, j, i], n, c])
    return rows


def histogram_csv(result) -> str:
    return csv_text(HISTOGRAM_COLUMNS, histogram_rows(result))


def sweep_sidecar(
    result, command=None, threads: int | None = None, kind: str = "sweep", backend: dict | None = None
) -> dict:
    """The sidecar of a sweep. ``backend``: where it ran (``{"backend": "threads" | "dask-local" |
    "dask-scheduler", "workers": N}``, ``Backend.describe()``); default the local threads."""
    spec = result.spec
    doc = provenance(kind, command, spec.base)
    doc["parameters"] = params_to_dict(spec.base)
    doc["measurement"] = measurement_to_dict(spec.measurement)
    doc["vehicles"] = list(spec.vehicles)
    doc["densities"] = [n / spec.base.cells for n in spec.vehicles]
    if spec.rate is not None:  # (an open road's sweep over a rate: its points)
        doc["rate"] = spec.rate
        doc["rates"] = list(spec.rates)
    doc["replicas"] = spec.replicas
    if spec.road is not None:
        doc["road"] = spec.road.to_dict()
    if spec.local_tiles is not None:
        doc["local_tiles"] = {"cells": spec.local_tiles[0], "steps": spec.local_tiles[1]}
    if spec.kernel != "scalar":  # (the scalar kernel's sidecars as before)
        from engine.sweep.words import plan

        doc["kernel"] = spec.kernel
        doc["ensemble_runs"] = sum(len(w.tasks) for w in plan(spec)[0])  # the others ran on the scalar kernel
        doc["word_rule"] = (
            "the runs the ensemble kernel takes, in (curve, point, replica) order and grouped by cells, vmax, "
            "the kernel's rule and measurement, 64 to a word, run r of word w in lane r (auto: the words the "
            "cost model of engine.sweep.words.pays finds cheaper; the others' runs on the scalar kernel); word "
            "w's noise key from the seed "
            "numpy.random.SeedSequence(root_seed, spawn_key=(2**32 - 1, w)).generate_state(1, uint64)[0] "
            "(docs/conventions.md, 'The ensemble kernel')"
        )
    doc["root_seed"] = spec.base.seed
    doc["seed_rule"] = (
        "seed of (curve c, point j, replica r) = "
        "numpy.random.SeedSequence(root_seed, spawn_key=(c, j, r)).generate_state(1, uint64)[0]"
    )
    doc["curves"] = [
        {
            "index": i,
            "label": cv.label,
            "changes": dict(cv.changes),
            "parameters": params_to_dict(spec.curve_params(i)),
        }
        for i, cv in enumerate(spec.curves)
    ]
    doc["seeds"] = result.seeds.tolist()
    doc["completed"] = result.complete
    doc["threads"] = threads
    where = backend or {"backend": "threads", "workers": threads}
    doc["backend"] = where["backend"]
    doc["workers"] = where["workers"]
    doc["elapsed_s"] = round(result.elapsed, 3)
    doc["conventions"] = {
        "space_gap": "empty cells ahead before the move (the gap R2 used)",
        "time_gap": f"g_s / v with the '{spec.measurement.time_gap}' pairing; +inf when v = 0",
        "time_gap_median": "pooled over all vehicle-steps, numpy.median semantics",
        "speed_std": "standard deviation of all vehicles' speeds over the window (pooled)",
        "m2_segments": spec.measurement.segments,
    }
    if spec.open:
        from engine.sweep.result import OPEN_STATISTICS

        doc["conventions"]["open_road"] = {
            **OPEN_STATISTICS,
            "flow": "the current J: the distance travelled inside the road per step over its cells "
            "(the mean current through its cell boundaries)",
            "vehicles": "the vehicles on the road at the start",
            "alpha, beta": "the point's entry and exit probabilities a step",
        }
    return doc


TIMESPACE_COLUMNS = ("diagram", "step", "cell", "speed")


def timespace_csv(timespace) -> str:
    """Long format: one row per vehicle and step of every diagram (``diagram`` numbers from 1)."""
    out = io.StringIO()
    out.write(",".join(TIMESPACE_COLUMNS) + "\n")
    for i, ts in enumerate(timespace, start=1):
        steps, cells = np.nonzero(ts.diagram)
        speeds = ts.diagram[steps, cells].astype(np.int64) - 1
        columns = (np.full(steps.size, i), steps + ts.first_step, cells, speeds)
        # Python ints through str.format: about 4x faster than numpy.savetxt, the same text.
        out.write("".join(map("{},{},{},{}\n".format, *(c.tolist() for c in columns))))
    return out.getvalue()
