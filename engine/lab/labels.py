"""The engine's results as labelled data, and back: a sweep (:func:`sweep_dataset`), a phase
diagram (:func:`phase_dataset`), a run (:func:`run_dataset`) and a figure's experiment
(:func:`experiment_dataset`) as ``xarray.Dataset`` objects whose dimensions are named (curve x
density x replica, the class of a distribution, the step of a series, a phase map's x and y), with
the whole provenance in their attributes: the sidecar of the files the command line writes (every
parameter, seed, the kernel, the version), each nested value JSON-encoded (NetCDF and Zarr keep
text and numbers, not dictionaries), and what reading them back needs (the spec, JSON of the
engine's codecs). :func:`from_dataset` rebuilds the engine's result from such a Dataset.

The tables (``to_pandas``) are the CSV files' own text (engine.files.tables), read by pandas.
xarray and pandas are an optional extra, imported only here, only when used (:func:`need`).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import importlib
import io
import json
import math
import numbers

import numpy as np

from engine import models
from engine.files.strict import json_line

#: The attribute saying what a Dataset of this module holds (and in which layout).
FORMAT = "vdr-tca-lab/1"
#: The attribute listing the attributes held as JSON text.
JSON_ATTRS = "json_attrs"
#: The notebook extra, as the refusals name it.
EXTRA = "pip install 'vdr-tca-explorer[notebook]'"



def _statistic_attrs(name: str) -> dict:
    """What a statistic is, as its variable's attributes (its unit and words)."""
    from engine.measure.observables import STATISTICS
    from engine.sweep.result import OPEN_STATISTICS

    for s in STATISTICS:
        if s.name == name:
            return {"units": s.unit, "long_name": s.words}
    words = OPEN_STATISTICS.get(name, "")
    return {"units": words.rsplit("[", 1)[-1].rstrip("]") if "[" in words else "", "long_name": words}


#: A distribution's quantity -> its class dimension.
CLASS_DIMS = {"speed": "speed_class", "space_gap": "space_gap_class", "time_gap": "time_gap_class"}


def need(module: str, what: str):
    """Import ``module`` (an optional extra) for ``what`` (``to_xarray()``), or an ImportError
    that says how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{what} needs {module}: {EXTRA}") from None


# -- attributes ---------------------------------------------------------------------------------
def encode_attrs(doc: dict) -> dict:
    """A sidecar-like document as attributes NetCDF and Zarr keep: text and finite numbers (ints
    of 64 bits) as they are, every other value (dicts, lists, None, booleans, huge integers,
    NaN) as one line of strict JSON, named in :data:`JSON_ATTRS`."""
    out, encoded = {}, []
    for key, value in doc.items():
        if isinstance(value, str):
            out[key] = value
        elif isinstance(value, numbers.Integral) and not isinstance(value, bool) and -(2**63) <= value < 2**63:
            out[key] = int(value)
        elif isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value):
            out[key] = float(value)
        else:
            out[key] = json_line(value)
            encoded.append(key)
    out[JSON_ATTRS] = json_line(encoded)
    return out


def decode_attrs(attrs) -> dict:
    """The inverse of :func:`encode_attrs` (numpy scalars as Python numbers)."""
    encoded = set(json.loads(attrs.get(JSON_ATTRS, "[]")))
    out = {}
    for key, value in attrs.items():
        if key == JSON_ATTRS:
            continue
        if key in encoded:
            out[key] = json.loads(str(value))
        else:
            out[key] = value.item() if isinstance(value, np.generic) else value
    return out


def _text(values) -> np.ndarray:
    """Text as an object array (NetCDF and Zarr keep it as variable-length strings)."""
    return np.array([str(v) for v in values], dtype=object)


# -- a sweep ------------------------------------------------------------------------------------
def point_dim(spec) -> str:
    """The dimension of a sweep's points: ``density`` on a ring, the swept rate (``alpha`` or
    ``beta``) on an open road, else its start's ``vehicles``."""
    if not spec.open:
        return "density"
    return spec.rate if spec.rate is not None else "vehicles"


def _curve_coords(spec) -> dict:
    """Each curve's label, model and the values its changes set (a family's parameter: one
    coordinate along ``curve`` each; a curve that does not set it: NaN or '')."""
    coords = {
        "label": ("curve", _text(c.label for c in spec.curves)),
        "model": ("curve", _text(models.of(spec.curve_params(i)).id for i in range(len(spec.curves)))),
    }
    keys = list(dict.fromkeys(k for c in spec.curves for k, _ in c.changes if k != "model"))
    for key in keys:
        values = [dict(c.changes).get(key) for c in spec.curves]
        if all(v is None or (isinstance(v, numbers.Real) and not isinstance(v, bool)) for v in values):
            if all(isinstance(v, numbers.Integral) for v in values):
                coords[key] = ("curve", np.array(values, np.int64))
            else:
                coords[key] = ("curve", np.array([math.nan if v is None else float(v) for v in values]))
        else:
            coords[key] = ("curve", _text("" if v is None else v for v in values))
    return coords


def sweep_dataset(result, sidecar: dict, kind: str, prefix: str = "", extra_attrs=None):
    """A sweep's runs as a Dataset: every statistic per run over ``curve`` x the points
    (:func:`point_dim`) x ``replica`` (with the seeds, which runs finished, each run's ensemble
    word and lane), the class counts and probabilities of the distributions over their class
    (``speed_class``, ``space_gap_class``, ``time_gap_class``), the local (k, q) points when
    measured, and ``sidecar`` (the CSV's sidecar: engine.files.tables.sweep_sidecar) in the
    attributes. ``prefix``: before each statistic's name (a phase diagram's ``run_``)."""
    xr = need("xarray", "to_xarray()")
    from engine.files.codecs import sweep_spec_to_dict
    from engine.measure.observables import SPACE_GAP_CLASSES, TIME_GAP_CLASSES

    spec = result.spec
    point = point_dim(spec)
    runs = ("curve", point, "replica")
    coords = {"curve": np.arange(len(spec.curves)), "replica": np.arange(spec.replicas)}
    vehicles = np.array(spec.vehicles, np.int64)
    if point == "density":
        coords["density"] = (point, vehicles / spec.base.cells, {"units": "veh/cell", "long_name": "N / K"})
        coords["vehicles"] = (point, vehicles)
    elif point == "vehicles":
        coords["vehicles"] = (point, vehicles, {"long_name": "vehicles on the road at the start"})
    else:
        coords[point] = (point, np.array(spec.rates), {"long_name": f"the point's {point} (a probability a step)"})
        coords["vehicles"] = (point, vehicles, {"long_name": "vehicles on the road at the start"})
    coords.update(_curve_coords(spec))
    vmax = result.speed_counts.shape[2] - 1
    coords["speed_class"] = ("speed_class", np.arange(vmax + 1), {"units": "cells/step"})
    coords["space_gap_class"] = ("space_gap_class", _text(SPACE_GAP_CLASSES), {"units": "cells"})
    coords["time_gap_class"] = ("time_gap_class", _text(TIME_GAP_CLASSES), {"units": "s"})
    data = {}
    for name in result.statistics:
        data[prefix + name] = (runs, result.scalars[name], _statistic_attrs(name))
    data["seed"] = (runs, result.seeds, {"long_name": "the run's seed (the sidecar's seed_rule)"})
    data["completed"] = (runs, result.completed, {"long_name": "whether the run finished"})
    data["word_seed"] = (runs, result.word_seeds, {"long_name": "the ensemble word's seed (0: the scalar kernel)"})
    data["lane"] = (runs, result.lanes, {"long_name": "the run's lane in its ensemble word (-1: none)"})
    for q, dim in CLASS_DIMS.items():
        counts = getattr(result, f"{q}_counts")
        data[f"{q}_count"] = (("curve", point, dim), counts, {"long_name": f"vehicle-steps per {q} class"})
        data[f"{q}_probability"] = (("curve", point, dim), result.probabilities(q), {"long_name": f"the {q} distribution"})
    if spec.local_tiles is not None:
        data.update(_local_variables(result, runs, coords))
    attrs = {
        "lab_format": FORMAT,
        "lab_kind": kind,
        "lab_spec": sweep_spec_to_dict(spec),
        "lab_elapsed": float(result.elapsed),
        "lab_backend": result.backend,
        **(extra_attrs or {}),
    }
    return xr.Dataset(data, coords=coords, attrs=encode_attrs({**sidecar, **attrs}))


def _local_variables(result, runs, coords) -> dict:
    """A sweep's local (k, q) points (SweepSpec.local_tiles) over the runs and each tile's window
    and first cell (NaN for a run not finished)."""
    spec = result.spec
    width, period = spec.local_tiles
    shape = next(iter(result.local.values()))[0].shape if result.local else (0, 0)
    k = np.full((*result.completed.shape, *shape), np.nan)
    q = np.full_like(k, np.nan)
    for (c, j, r), (kk, qq) in result.local.items():
        k[c, j, r], q[c, j, r] = kk, qq
    coords["window_start"] = ("window", spec.measurement.transient + period * np.arange(shape[0]))
    coords["cell_start"] = ("tile", width * np.arange(shape[1]))
    dims = (*runs, "window", "tile")
    return {
        "local_density": (dims, k, {"units": "veh/cell", "long_name": "Edie's density of the tile"}),
        "local_flow": (dims, q, {"units": "veh/step", "long_name": "Edie's flow of the tile"}),
    }


def sweep_from_dataset(ds, prefix: str = ""):
    """The SweepResult a :func:`sweep_dataset` holds (its spec from the attributes)."""
    from engine.files.codecs import sweep_spec_from_dict
    from engine.sweep.result import SweepResult, statistics

    attrs = decode_attrs(ds.attrs)
    spec = sweep_spec_from_dict(attrs["lab_spec"], "lab_spec")
    result = SweepResult(
        spec=spec,
        scalars={name: np.array(ds[prefix + name].values, np.float64) for name in statistics(spec)},
        seeds=np.array(ds["seed"].values, np.uint64),
        speed_counts=np.array(ds["speed_count"].values, np.int64),
        space_gap_counts=np.array(ds["space_gap_count"].values, np.int64),
        time_gap_counts=np.array(ds["time_gap_count"].values, np.int64),
        completed=np.array(ds["completed"].values, bool),
        elapsed=float(attrs["lab_elapsed"]),
        backend=attrs["lab_backend"],
        word_seeds=np.array(ds["word_seed"].values, np.uint64),
        lanes=np.array(ds["lane"].values, np.int64),
    )
    if "local_density" in ds:
        k, q = ds["local_density"].values, ds["local_flow"].values
        for c, j, r in zip(*np.nonzero(result.completed), strict=True):
            result.local[int(c), int(j), int(r)] = (np.array(k[c, j, r]), np.array(q[c, j, r]))
    return result


# -- a phase diagram ------------------------------------------------------------------------------
def phase_dataset(spec, maps, sidecar: dict):
    """A phase diagram as a Dataset: each quantity's map over ``y`` x ``x`` (the axes' values; their
    parameters in the coordinates' ``long_name``), which cells finished (``done``), and every run
    of its sweep (:func:`sweep_dataset`, each statistic's name led by ``run_``), with the phase's
    sidecar (engine.files.phase.phase_sidecar) in the attributes."""
    from engine.files.phase import phase_spec_to_dict

    ds = sweep_dataset(maps.result, sidecar, "phase", prefix="run_",
                       extra_attrs={"lab_phase": phase_spec_to_dict(spec)})  # fmt: skip
    ds = ds.assign_coords(
        x=("x", np.array(spec.x.values), {"long_name": spec.x.name}),
        y=("y", np.array(spec.y.values), {"long_name": spec.y.name}),
    )
    for q in spec.quantities:
        ds[q.name] = (("y", "x"), maps.maps[q.name].T, {"units": q.unit, "long_name": q.label})
    ds["done"] = (("y", "x"), maps.done.T, {"long_name": "whether every run of the cell finished"})
    return ds


def phase_from_dataset(ds):
    """The (PhaseSpec, PhaseMaps) a :func:`phase_dataset` holds; the maps reduced anew from its runs."""
    from engine.files.phase import phase_spec_from_dict
    from engine.sweep.phase import PhaseMaps

    spec = phase_spec_from_dict(decode_attrs(ds.attrs)["lab_phase"], "lab_phase")
    result = sweep_from_dataset(ds, prefix="run_")
    result.spec = spec.sweep
    return spec, PhaseMaps(spec, result)


# -- a run ----------------------------------------------------------------------------------------
def run_dataset(result, sidecar: dict):
    """A run as a Dataset: its per-step series over ``step``, its time-space diagram (``diagram``
    over ``time`` x ``cell``: 0 empty, 1 + v a vehicle of speed v) when kept, its distributions'
    class counts, an open road's density profile over ``cell``, and ``sidecar``
    (engine.files.tables.run_sidecar: the parameters, measurement and summary) in the attributes."""
    xr = need("xarray", "to_xarray()")
    from engine.files.codecs import measurement_to_dict, params_to_dict
    from engine.measure.observables import OPEN_SERIES, SERIES, SPACE_GAP_CLASSES, TIME_GAP_CLASSES

    s = result.summary
    coords = {"step": ("step", np.asarray(result.steps, np.int64), {"long_name": "step number t (1-based)"})}
    data = {}
    names = (*SERIES, *(OPEN_SERIES if "vehicles" in result.series else ()))
    for name in names:
        words = SERIES.get(name) or OPEN_SERIES[name]
        data[name] = (("step",), np.asarray(result.series[name]), {"long_name": words})
    if result.history is not None and result.history.size:
        first = result.measurement.transient + 1
        coords["time"] = ("time", first + np.arange(result.history.shape[0]), {"long_name": "step number t"})
        data["diagram"] = (("time", "cell"), np.ascontiguousarray(result.history, np.uint8),
                           {"long_name": "0 empty, 1 + v a vehicle of speed v"})  # fmt: skip
    vmax = s.speed_counts.size - 1
    coords["speed_class"] = ("speed_class", np.arange(vmax + 1), {"units": "cells/step"})
    coords["space_gap_class"] = ("space_gap_class", _text(SPACE_GAP_CLASSES), {"units": "cells"})
    coords["time_gap_class"] = ("time_gap_class", _text(TIME_GAP_CLASSES), {"units": "s"})
    for q, dim in CLASS_DIMS.items():
        data[f"{q}_count"] = ((dim,), np.asarray(getattr(s, f"{q}_counts"), np.int64),
                              {"long_name": f"vehicle-steps per {q} class"})  # fmt: skip
    if s.road is not None:
        data["profile"] = (("cell",), np.asarray(s.road.profile, np.float64),
                           {"long_name": "the fraction of the measured steps a vehicle occupied the cell"})  # fmt: skip
    attrs = {
        "lab_format": FORMAT,
        "lab_kind": "run",
        "lab_parameters": params_to_dict(result.params),
        "lab_measurement": measurement_to_dict(result.measurement),
        "lab_summary": {**{k: getattr(s, k) for k in ("cells", "vehicles", "steps")}, **_summary_scalars(s)},
        "lab_road": None if s.road is None else _open_summary(s.road),
    }
    return xr.Dataset(data, coords=coords, attrs=encode_attrs({**sidecar, **attrs}))


def _summary_scalars(s) -> dict:
    from engine.measure.observables import SCALARS

    return {k: float(getattr(s, k)) for k in SCALARS}


def _open_summary(o) -> dict:
    return {k: getattr(o, k) for k in ("density", "entry_rate", "exit_rate", "entered", "exited", "merged",
                                       "upstream_rate")}  # fmt: skip


def _exact_float(value):
    """A float of a strict-JSON document back (null: NaN; "inf", "-inf")."""
    return math.nan if value is None else float(value)


def run_from_dataset(ds):
    """The RunResult a :func:`run_dataset` holds (without local measurements: they are tables)."""
    from engine.files.codecs import measurement_from_dict, params_from_dict
    from engine.measure.observables import OPEN_SERIES, SCALARS, SERIES, OpenSummary, Summary
    from engine.runs import RunResult

    attrs = decode_attrs(ds.attrs)
    params = params_from_dict(attrs["lab_parameters"], "lab_parameters")
    measurement = measurement_from_dict(attrs["lab_measurement"], "lab_measurement")
    summ = attrs["lab_summary"]
    road = None
    if attrs["lab_road"] is not None:
        o = attrs["lab_road"]
        road = OpenSummary(
            density=_exact_float(o["density"]), entry_rate=_exact_float(o["entry_rate"]),
            exit_rate=_exact_float(o["exit_rate"]), entered=int(o["entered"]), exited=int(o["exited"]),
            merged=int(o["merged"]), upstream_rate=_exact_float(o["upstream_rate"]),
            profile=np.array(ds["profile"].values, np.float64),
        )  # fmt: skip
    summary = Summary(
        cells=int(summ["cells"]), vehicles=int(summ["vehicles"]), steps=int(summ["steps"]),
        **{k: _exact_float(summ[k]) for k in SCALARS},
        speed_counts=np.array(ds["speed_count"].values, np.int64),
        space_gap_counts=np.array(ds["space_gap_count"].values, np.int64),
        time_gap_counts=np.array(ds["time_gap_count"].values, np.int64), road=road,
    )  # fmt: skip
    names = (*SERIES, *(OPEN_SERIES if "vehicles" in ds else ()))
    series = {name: np.array(ds[name].values) for name in names}
    history = np.array(ds["diagram"].values, np.uint8) if "diagram" in ds else None
    return RunResult(
        params, measurement, summary, series=series, steps=np.array(ds["step"].values, np.int64), history=history
    )


# -- a figure's experiment ------------------------------------------------------------------------
def experiment_dataset(res, sidecar: dict):
    """A figure's data (engine.experiments.ExperimentResult) as a Dataset: its sweep's
    (:func:`sweep_dataset`) and its time-space diagrams (``timespace`` over ``diagram`` x ``time``
    x ``cell``, a ``step`` coordinate per diagram and row, each diagram's label), with the
    sidecar of ``vdr-tca experiment``'s files in the attributes."""
    xr = need("xarray", "to_xarray()")
    exp = res.experiment
    extra = {"lab_figure": exp.name}
    if res.sweep is not None:
        ds = sweep_dataset(res.sweep, sidecar, "experiment", extra_attrs=extra)
    else:
        ds = xr.Dataset(attrs=encode_attrs({**sidecar, "lab_format": FORMAT, "lab_kind": "experiment", **extra}))
    if res.timespace:
        shapes = {ts.diagram.shape for ts in res.timespace}
        if len(shapes) != 1:
            raise ValueError(f"{exp.name}: its time-space diagrams differ in shape ({sorted(shapes)})")
        rows = res.timespace[0].diagram.shape[0]
        steps = np.array([ts.first_step + np.arange(rows) for ts in res.timespace], np.int64)
        ds = ds.assign_coords(
            diagram=("diagram", np.arange(1, len(res.timespace) + 1)),
            diagram_label=("diagram", _text(ts.run.label for ts in res.timespace)),
            step=(("diagram", "time"), steps, {"long_name": "step number t of each diagram's row"}),
        )
        ds["timespace"] = (("diagram", "time", "cell"), np.stack([ts.diagram for ts in res.timespace]),
                           {"long_name": "0 empty, 1 + v a vehicle of speed v"})  # fmt: skip
    return ds


def experiment_from_dataset(ds):
    """The ExperimentResult an :func:`experiment_dataset` holds: its figure's row of
    engine.experiments.EXPERIMENTS with the sweep's spec as computed (scaled, on its kernel)."""
    from dataclasses import replace

    from engine import experiments
    from engine.experiments import ExperimentResult, TimeSpaceResult

    attrs = decode_attrs(ds.attrs)
    exp = experiments.get(attrs["lab_figure"])
    sweep = None
    if "lab_spec" in attrs:
        sweep = sweep_from_dataset(ds)
        exp = replace(exp, sweep=sweep.spec)
    timespace = []
    if "timespace" in ds:
        for i, ts in enumerate(exp.timespace):
            diagram = np.array(ds["timespace"].values[i], np.uint8)
            timespace.append(TimeSpaceResult(ts, diagram, int(ds["step"].values[i, 0])))
    return ExperimentResult(exp, sweep, timespace)


# -- reading back -----------------------------------------------------------------------------------
def kind_of(ds) -> str:
    """What a Dataset of this module holds (``sweep``, ``histograms``, ``phase``, ``run``,
    ``experiment``); ValueError for any other Dataset."""
    if ds.attrs.get("lab_format") != FORMAT:
        raise ValueError(f"not a VDR-TCA result (its attribute lab_format is not {FORMAT!r})")
    return str(ds.attrs["lab_kind"])


def csv_frame(text: str):
    """A CSV table of engine.files.tables as a pandas DataFrame: its columns, every number exactly
    as written (pandas 3 parses floats exactly; pandas 2 with ``float_precision='round_trip'``)."""
    pd = need("pandas", "to_pandas()")
    return pd.read_csv(io.StringIO(text), **exact_floats(pd))


def exact_floats(pd) -> dict:
    """The ``read_csv`` keywords that parse every float exactly in this pandas."""
    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def restore_text(ds):
    """A Dataset read back from NetCDF or Zarr with its text variables as object arrays again (as
    :func:`sweep_dataset` and the others make them), so that it is identical to the one written."""
    for name, var in ds.variables.items():
        if var.dtype.kind in "USTO" or type(var.dtype).__name__ == "StringDType":
            if var.dtype != object:
                ds[name] = var.astype(object)
    return ds
