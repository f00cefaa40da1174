"""File formats: the text of every CSV table and JSON document the engine writes, and strict
reading of the files it reads back.

Every CSV has one plain header row and loads with ``pandas.read_csv`` or
``numpy.genfromtxt(names=True)`` without options. Beside ``name.csv`` lies the sidecar ``name.json``
with every parameter, the seeds and the package version (:mod:`engine.files.atomic` adds the size and
SHA-256 of every file written with it).

Owns: the column lists and rows of the series, sweep, histogram and time-space CSVs; the sidecar
documents (:func:`provenance`, :func:`run_sidecar`, :func:`sweep_sidecar`); the members of a
time-space npz; parameters, measurement and sweep spec to and from dicts; strict JSON
(:func:`parse_json`, :func:`json_text`), bounded reading of regular files, the field checks of
every loader and :class:`FileFormatError` (a ``ValueError``), the one error a loader raises, one
line saying why.

Writes no file (that is :mod:`engine.files.atomic`). Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import math
import os
import stat
from dataclasses import asdict

import numpy as np

from engine import __version__, models, units
from engine.measure.measurement import Measurement
from engine.measure.observables import SCALARS, SERIES
from engine.models import MAX_VMAX, ModelParameters, NoiseRamp, RuleParameters
from engine.schema import ParameterError, shown
from engine.sweep.spec import (
    FAMILY_KEYS,
    MAX_POINTS,
    MAX_RUNS,
    Curve,
    SweepSpec,
    check_family_value,
    family_type,
)

#: The columns of a sweep CSV, in order (docs/conventions.md), before the optional ``*_sem`` columns.
#: A sweep point's columns: where it is, then each statistic (observables.SCALARS), followed by
#: its value in real units where it has one (units.REAL_UNITS).
POINT_COLUMNS = ("density", "vehicles", "cells")


def _with_real_units(names):
    for name in names:
        yield name
        if name in units.REAL_UNITS:
            yield units.REAL_UNITS[name][0]


SWEEP_COLUMNS = POINT_COLUMNS + tuple(_with_real_units(SCALARS))
#: Columns after the statistics: which curve of the family a row belongs to.
CURVE_COLUMNS = ("curve", "p0", "p", "vmax", "init", "seed", "model")
#: A per-step series (``vdr-tca run``, the live view's export): the step, then each observable.
SERIES_COLUMNS = ("step", *SERIES)
HISTOGRAM_COLUMNS = ("density", "quantity", "class", "probability", "count", "vehicles", "curve")


class FileFormatError(ValueError):
    """A file that is not what it claims to be (a preset, a saved sweep, a sidecar), or that cannot be
    read: the one error the loaders raise, with a one-line message saying why. A ``ValueError``, so
    callers that catch ``ValueError`` keep working."""


# -- reading: bounded, strict -------------------------------------------------------------------
#: The largest JSON document (a preset, a sidecar, a saved sweep's parameters) that is read.
MAX_JSON_BYTES = 64 << 20


def open_regular(path):
    """``path`` opened for reading if it is a regular file (a FIFO is refused, not waited on)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except (OSError, ValueError) as exc:
        raise FileFormatError(f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a folder" if stat.S_ISDIR(mode) else "a device, FIFO or socket"
        raise FileFormatError(f"is {kind}, not a regular file")
    return os.fdopen(fd, "rb")


def read_regular(path, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes."""
    with open_regular(path) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise FileFormatError(f"over {limit >> 20} MiB")
    return data


def _json_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > 40:
        raise FileFormatError(f"a number of {digits} digits")
    return int(text)


def _json_float(text: str) -> float:
    if len(text) > 100:
        raise FileFormatError(f"a number of {len(text)} characters")
    value = float(text)
    if not math.isfinite(value):
        raise FileFormatError(f"the number {text} is not finite")
    return value


def _json_constant(name: str):
    raise FileFormatError(f"{name} is not a number")


def parse_json(text) -> object:
    """Strict JSON (``str`` or UTF-8 ``bytes``): no NaN or infinity, numbers of at most 40 digits, at
    most :data:`MAX_JSON_BYTES`; anything else is a :class:`FileFormatError`."""
    if isinstance(text, bytes | bytearray):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FileFormatError(f"not UTF-8 text (byte {exc.start})") from None
    if not isinstance(text, str):
        raise FileFormatError(f"expected JSON text, got {type(text).__name__}")
    if len(text) > MAX_JSON_BYTES:
        raise FileFormatError(f"over {MAX_JSON_BYTES >> 20} MiB of JSON")
    try:
        return json.loads(text, parse_int=_json_int, parse_float=_json_float, parse_constant=_json_constant)
    except FileFormatError:
        raise
    except RecursionError:
        raise FileFormatError("nested too deeply") from None
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"not JSON ({exc.msg}, line {exc.lineno} column {exc.colno})") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise FileFormatError(f"not JSON ({shown(str(exc))})") from None


# -- the loaders' field checks: each returns the value or raises FileFormatError naming ``where`` --
def describe(value) -> str:
    """A JSON value as a refusal names it (``the text 'x'``, ``an object``, ``null`` ...)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, str):
        return f"the text {shown(value)}"
    return shown(value)


def refuse(where: str, what: str, value):
    """Raise ``where: expected what, got <value>``."""
    raise FileFormatError(f"{where}: expected {what}, got {describe(value)}")


def checked_fields(doc, where: str, required, optional=()) -> dict:
    """``doc``, an object with every ``required`` field and no field but those and ``optional``."""
    if not isinstance(doc, dict):
        refuse(where, "an object", doc)
    for key in required:
        if key not in doc:
            raise FileFormatError(f"{where}: missing field {key!r}")
    for key in doc:
        if key not in required and key not in optional:
            raise FileFormatError(f"{where}: unknown field {shown(key)}")
    return doc


def checked_int(value, where: str) -> int:
    """A JSON integer (not a boolean)."""
    if not isinstance(value, int) or isinstance(value, bool):
        refuse(where, "an integer", value)
    return value


def checked_number(value, where: str) -> float:
    """A finite JSON number, as a float."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        refuse(where, "a number", value)
    try:
        f = float(value)
    except OverflowError:
        f = math.inf
    if not math.isfinite(f):
        refuse(where, "a finite number", value)
    return f


def checked_text(value, where: str, limit: int = 10_000) -> str:
    """A string of at most ``limit`` characters."""
    if not isinstance(value, str):
        refuse(where, "a string", value)
    if len(value) > limit:
        raise FileFormatError(f"{where}: longer than {limit} characters")
    return value


def checked_list(value, where: str, limit: int) -> list:
    """A list of at most ``limit`` items."""
    if not isinstance(value, list | tuple):
        refuse(where, "a list", value)
    if len(value) > limit:
        raise FileFormatError(f"{where}: more than {limit} items")
    return list(value)


# -- formatting ---------------------------------------------------------------------------------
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


def _json_default(obj):
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _finite_json(obj):
    """Strict JSON has no NaN or infinity: NaN becomes null, +-inf the strings "inf" / "-inf"."""
    if isinstance(obj, float | np.floating):
        f = float(obj)
        if f != f:
            return None
        if f in (float("inf"), float("-inf")):
            return "inf" if f > 0 else "-inf"
        return f
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite_json(obj.tolist())
    return obj


def json_text(doc: dict) -> str:
    """Sidecar JSON: strict (no NaN / Infinity tokens), indented."""
    return json.dumps(_finite_json(doc), indent=2, default=_json_default, allow_nan=False) + "\n"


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


# -- parameters <-> dict --------------------------------------------------------------------------
def params_to_dict(p: ModelParameters | RuleParameters) -> dict:
    """The parameters as a JSON object, led by the id of their model (engine.models); a zoo
    model's own parameters are fields of the object like the common ones."""
    if isinstance(p, RuleParameters):
        d = {k: v for k, v in asdict(p).items() if k != "values"}
        return {**d, **dict(p.values), "density": p.density}
    d = {"model": models.of(p).id, **asdict(p)}
    d["p_by_speed"] = list(p.p_by_speed)
    d["density"] = p.density
    return d


_RULE_COMMON = ("cells", "vehicles", "vmax", "init", "v0", "seed", "rng")


def _rule_params_from_dict(d: dict, where: str, model) -> RuleParameters:
    """A zoo model's parameters from their JSON object: the common fields required, the model's
    own optional (its defaults)."""
    checked_fields(d, where, ("model", *_RULE_COMMON), ("density", *model.own))
    ints = {k: checked_int(d[k], f"{where}.{k}") for k in ("cells", "vehicles", "vmax", "seed")}
    texts = {k: checked_text(d[k], f"{where}.{k}", 100) for k in ("init", "v0", "rng")}
    own = {}
    for name in model.own:
        if name in d:
            f = model.fields[name]
            at = f"{where}.{name}"
            own[name] = (
                checked_text(d[name], at, 100)
                if f.type == "choice"
                else (checked_int(d[name], at) if f.type == "int" else checked_number(d[name], at))
            )
    try:
        return RuleParameters(model.id, **ints, **texts, values=tuple(own.items()))
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None


_PARAMS_REQUIRED = ("cells", "vehicles", "vmax", "p_by_speed", "init", "v0", "seed")
_PARAMS_OPTIONAL = ("model", "ramp", "rng", "density")


def params_from_dict(d: dict, where: str = "parameters") -> ModelParameters | RuleParameters:
    """The inverse of :func:`params_to_dict`, strict: every field of its type and range, no unknown
    field (:class:`FileFormatError` naming the field). Files without ``model`` (written before
    the registry) are the VDR-TCA's; files without ``rng`` (written before the fast stream
    existed) load as ``reference``."""
    if not isinstance(d, dict):
        refuse(where, "an object", d)
    model_id = checked_text(d.get("model", models.DEFAULT_MODEL), f"{where}.model", 100)
    if model_id not in models.MODELS:
        raise FileFormatError(
            f"{where}.model: unknown model {shown(model_id)}; this version knows {', '.join(models.MODELS)}"
        )
    if models.get(model_id).parameters is RuleParameters:
        params = _rule_params_from_dict(d, where, models.get(model_id))
        _check_density(d, where, params)
        return params
    checked_fields(d, where, _PARAMS_REQUIRED, _PARAMS_OPTIONAL)
    ints = {k: checked_int(d[k], f"{where}.{k}") for k in ("cells", "vehicles", "vmax", "seed")}
    pv = tuple(
        checked_number(x, f"{where}.p_by_speed")
        for x in checked_list(d["p_by_speed"], f"{where}.p_by_speed", MAX_VMAX + 1)
    )
    texts = {k: checked_text(d[k], f"{where}.{k}", 100) for k in ("init", "v0")}
    rng = checked_text(d.get("rng", "reference"), f"{where}.rng", 100)
    ramp = d.get("ramp")
    try:
        if ramp is not None:
            at = f"{where}.ramp"
            checked_fields(ramp, at, ("p_start", "p_end", "duration"), ("start_step",))
            ramp = NoiseRamp(
                checked_number(ramp["p_start"], f"{at}.p_start"),
                checked_number(ramp["p_end"], f"{at}.p_end"),
                checked_int(ramp["duration"], f"{at}.duration"),
                checked_int(ramp.get("start_step", 0), f"{at}.start_step"),
            )
        params = models.get(model_id).parameters(p_by_speed=pv, ramp=ramp, rng=rng, **ints, **texts)
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None
    _check_density(d, where, params)
    return params


def _check_density(d: dict, where: str, params) -> None:
    if "density" in d:
        k = checked_number(d["density"], f"{where}.density")
        if abs(k - params.density) > 1e-9:
            raise FileFormatError(
                f"{where}.density: {k:g} does not match vehicles / cells = {params.density:g}"
            )


def measurement_to_dict(m: Measurement) -> dict:
    return asdict(m)


def measurement_from_dict(d: dict, where: str = "measurement") -> Measurement:
    """The inverse of :func:`measurement_to_dict`, strict (``distributions`` may be missing: true;
    ``segments`` missing: the ring's, as when not given)."""
    checked_fields(d, where, ("transient", "steps", "time_gap"), ("segments", "distributions"))
    distributions = d.get("distributions", True)
    if not isinstance(distributions, bool):
        refuse(f"{where}.distributions", "true or false", distributions)
    try:
        return Measurement(
            checked_int(d["transient"], f"{where}.transient"),
            checked_int(d["steps"], f"{where}.steps"),
            None if "segments" not in d else checked_int(d["segments"], f"{where}.segments"),
            checked_text(d["time_gap"], f"{where}.time_gap", 100),
            distributions,
        )
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None


# -- run series ---------------------------------------------------------------------------------
def series_csv_lines(steps, series: dict, rows: int = 1 << 16):
    """A per-step series as CSV text, in pieces of ``rows`` rows (the header first): ``steps``
    (ints) and ``series`` (observable name -> array, at least every one of
    :data:`SERIES_COLUMNS`) -- a :class:`engine.runs.RunResult`'s ``steps`` and ``series``, or the
    live view's."""
    yield ",".join(SERIES_COLUMNS) + "\n"
    n = len(steps)
    for a in range(0, n, rows):
        b = min(n, a + rows)
        cols = [np.asarray(steps[a:b]).tolist()] + [np.asarray(series[c][a:b]).tolist() for c in SERIES]
        yield "".join(",".join(map(_fmt, row)) + "\n" for row in zip(*cols, strict=True))


def series_csv(result) -> str:
    """The per-step series of a :class:`engine.runs.RunResult` as CSV text."""
    return "".join(series_csv_lines(result.steps, result.series))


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


# -- local measurements (their tables: engine.measure.detectors.LOCAL_TABLES) -------------------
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


def detector_spec_to_dict(spec) -> dict:
    return {
        "positions": list(spec.positions),
        "window": spec.window,
        "tiles": None if spec.tiles is None else {"cells": spec.tiles[0], "steps": spec.tiles[1]},
        "vehicle_records": spec.records,
        "edie": spec.edie,
    }


# -- sweeps -------------------------------------------------------------------------------------
def sweep_rows(result) -> tuple[list[str], list[list]]:
    """Columns and rows of the sweep CSV, one row per (curve, density point)."""
    spec = result.spec
    with_sem = spec.replicas > 1
    columns = list(SWEEP_COLUMNS)
    if with_sem:
        columns += [f"{name}_sem" for name in SCALARS]
    columns += list(CURVE_COLUMNS)
    means = {name: result.mean(name) for name in SCALARS}
    sems = {name: result.sem(name) for name in SCALARS} if with_sem else {}
    rows = []
    for c in range(len(spec.curves)):
        cp = spec.curve_params(c)
        for j, n in enumerate(spec.vehicles):
            if not result.completed[c, j].any():
                continue
            model = models.of(cp)
            row = [n / spec.base.cells, n, spec.base.cells]
            for name in SCALARS:
                value = means[name][c, j]
                row.append(value)
                if name in units.REAL_UNITS:
                    row.append(units.REAL_UNITS[name][1](value, model.cell_length_m))
            if with_sem:
                row += [sems[name][c, j] for name in SCALARS]
            p0, p = getattr(cp, "p0", ""), getattr(cp, "p", "")  # a model may have neither
            row += [c, p0, "" if p is None else p, cp.vmax, cp.init, int(result.seeds[c, j, 0]), model.id]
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
    doc["replicas"] = spec.replicas
    if spec.road is not None:
        doc["road"] = spec.road.to_dict()
    if spec.local_tiles is not None:
        doc["local_tiles"] = {"cells": spec.local_tiles[0], "steps": spec.local_tiles[1]}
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
    return doc


def sweep_spec_to_dict(spec) -> dict:
    return {
        "base": params_to_dict(spec.base),
        "vehicles": list(spec.vehicles),
        "measurement": measurement_to_dict(spec.measurement),
        "curves": [{"label": c.label, "changes": [list(kv) for kv in c.changes]} for c in spec.curves],
        "replicas": spec.replicas,
        **({} if spec.road is None else {"road": spec.road.to_dict()}),
        **({} if spec.local_tiles is None else {"local_tiles": list(spec.local_tiles)}),
    }


def road_from_dict(d, where: str = "road"):
    """The inverse of ``Road.to_dict``, strict (:class:`FileFormatError` naming the field)."""
    from engine.models.road import Road, SlowZone, TrafficLight

    checked_fields(d, where, ("light", "slow_zone"))
    light = zone = None
    if d["light"] is not None:
        at = f"{where}.light"
        checked_fields(d["light"], at, ("position", "red", "green", "offset"))
        light = _road_part(TrafficLight, d["light"], at)
    if d["slow_zone"] is not None:
        at = f"{where}.slow_zone"
        checked_fields(d["slow_zone"], at, ("start", "end", "vmax"))
        zone = _road_part(SlowZone, d["slow_zone"], at)
    return Road(light, zone)


def _road_part(cls, d: dict, where: str):
    """A light or a slow zone from its checked fields; its own range checks as FileFormatError."""
    try:
        return cls(**{k: checked_int(v, f"{where}.{k}") for k, v in d.items()})
    except ParameterError as exc:
        raise FileFormatError(f"{where}: {exc.reason}") from None


def sweep_spec_from_dict(d: dict, where: str = "sweep"):
    """The inverse of :func:`sweep_spec_to_dict`, strict: every field of its type and range, no
    unknown field, curves that change only family parameters (``engine.sweep.spec.FAMILY_KEYS``), at
    most ``engine.sweep.spec.MAX_RUNS`` runs (:class:`FileFormatError` naming the field)."""
    checked_fields(d, where, ("base", "vehicles", "measurement", "curves", "replicas"), ("road", "local_tiles"))
    base = params_from_dict(d["base"], f"{where}.base")
    vehicles = tuple(
        checked_int(n, f"{where}.vehicles")
        for n in checked_list(d["vehicles"], f"{where}.vehicles", MAX_POINTS)
    )
    measurement = measurement_from_dict(d["measurement"], f"{where}.measurement")
    curves = []
    for i, c in enumerate(checked_list(d["curves"], f"{where}.curves", MAX_RUNS)):
        at = f"{where}.curves[{i}]"
        checked_fields(c, at, ("label", "changes"))
        label = checked_text(c["label"], f"{at}.label", 1000)
        changes = {}
        for kv in checked_list(c["changes"], f"{at}.changes", len(FAMILY_KEYS)):
            if not isinstance(kv, list | tuple) or len(kv) != 2:
                refuse(f"{at}.changes", "[name, value] pairs", kv)
            key, value = kv
            key = models.parameter_name(key)  # (the option's spelling too: p-t, lambda)
            if not isinstance(key, str) or key not in FAMILY_KEYS:
                raise FileFormatError(
                    f"{at}.changes: {shown(key)} is not a family parameter ({', '.join(FAMILY_KEYS)})"
                )
            if key in changes:
                raise FileFormatError(f"{at}.changes: {key} is changed twice")
            if key == "vmax":
                checked_int(value, f"{at}.changes.vmax")
            elif family_type(key) is str:  # init, update, variant
                checked_text(value, f"{at}.changes.{key}", 100)
            else:
                checked_number(value, f"{at}.changes.{key}")
            try:
                changes[key] = check_family_value(key, value)
            except ParameterError as exc:
                raise FileFormatError(f"{at}.changes.{key}: {exc.reason}") from None
        curves.append(Curve(label, tuple(changes.items())))
    replicas = checked_int(d["replicas"], f"{where}.replicas")
    road = road_from_dict(d["road"], f"{where}.road") if d.get("road") is not None else None
    tiles = None
    if d.get("local_tiles") is not None:
        tiles = tuple(checked_int(v, f"{where}.local_tiles") for v in checked_list(d["local_tiles"], f"{where}.local_tiles", 2))
        if len(tiles) != 2:
            refuse(f"{where}.local_tiles", "[cells, steps]", d["local_tiles"])
    try:
        return SweepSpec(
            base, vehicles, measurement, curves=tuple(curves), replicas=replicas, road=road, local_tiles=tiles
        )
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None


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
