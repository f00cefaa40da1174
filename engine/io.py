"""Files: CSV tables, JSON sidecars, time-space npz, saved sweeps; always written atomically.

Every CSV has one plain header row and loads with ``pandas.read_csv`` or
``numpy.genfromtxt(names=True)`` without options. Beside ``name.csv`` lies ``name.json`` with every
parameter, the seeds and the package version. Nothing is ever left half-written: files are written
to temporary names in the target folder and renamed together at the end.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import datetime as _dt
import io as _io
import json
import os
import tempfile
import zipfile
from dataclasses import asdict
from pathlib import Path

import numpy as np

from . import __version__, units
from .observables import SCALARS
from .parameters import Measurement, ModelParameters, NoiseRamp

#: The columns of a sweep CSV, in order (docs/conventions.md), before the optional ``*_sem`` columns.
SWEEP_COLUMNS = (
    "density",
    "vehicles",
    "cells",
    "flow",
    "flow_vph",
    "speed",
    "speed_kmh",
    "speed_std",
    "space_gap_mean",
    "space_gap_std",
    "time_gap_median",
    "m1",
    "m2",
    "stopped_fraction",
)
#: Columns after the statistics: which curve of the family a row belongs to.
CURVE_COLUMNS = ("curve", "p0", "p", "vmax", "init", "seed")
SERIES_COLUMNS = ("step", "flow", "speed", "m1", "m2", "stopped_fraction")
HISTOGRAM_COLUMNS = ("density", "quantity", "class", "probability", "count", "vehicles", "curve")


class AtomicOutputs:
    """Collect output files and publish them together, or not at all.

    Use as a context manager; files are renamed into place only if the block finishes without an
    exception, otherwise every temporary file is removed.
    """

    def __init__(self):
        self._staged: list[tuple[str, Path]] = []

    def __enter__(self):
        return self

    def _stage(self, path) -> tuple[int, str]:
        path = Path(path)
        directory = path.parent if str(path.parent) else Path(".")
        if not directory.is_dir():
            raise FileNotFoundError(f"folder does not exist: {directory}")
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=directory)
        self._staged.append((tmp, path))
        return fd, tmp

    def write_text(self, path, text: str) -> None:
        fd, _ = self._stage(path)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)

    def write_bytes(self, path, data: bytes) -> None:
        fd, _ = self._stage(path)
        with os.fdopen(fd, "wb") as f:
            f.write(data)

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                mode = 0o666 & ~_umask()
                for tmp, final in self._staged:
                    os.chmod(tmp, mode)  # mkstemp makes 0600 files; give them the usual mode
                    os.replace(tmp, final)
            except BaseException:
                self._cleanup()
                raise
        else:
            self._cleanup()
        return False

    def _cleanup(self):
        for tmp, _ in self._staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def sidecar_path(path) -> Path:
    """``name.csv`` -> ``name.json`` (``name.npz`` -> ``name.json``)."""
    return Path(path).with_suffix(".json")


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
    out = _io.StringIO()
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


def provenance(kind: str, command: list[str] | None = None) -> dict:
    return {
        "tool": "vdr-tca",
        "version": __version__,
        "kind": kind,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "command": command,
        "units": {"cell_length_m": units.CELL_LENGTH_M, "time_step_s": units.TIME_STEP_S},
    }


# -- parameters <-> dict --------------------------------------------------------------------------
def params_to_dict(p: ModelParameters) -> dict:
    d = asdict(p)
    d["p_by_speed"] = list(p.p_by_speed)
    d["density"] = p.density
    return d


def params_from_dict(d: dict) -> ModelParameters:
    ramp = d.get("ramp")
    return ModelParameters(
        cells=d["cells"],
        vehicles=d["vehicles"],
        vmax=d["vmax"],
        p_by_speed=tuple(d["p_by_speed"]),
        init=d["init"],
        v0=d["v0"],
        seed=d["seed"],
        ramp=NoiseRamp(**ramp) if ramp else None,
        rng=d.get("rng", "reference"),  # files written before the fast stream existed
    )


def measurement_to_dict(m: Measurement) -> dict:
    return asdict(m)


# -- run series ---------------------------------------------------------------------------------
def series_csv(result) -> str:
    """The per-step series of a :class:`engine.run.RunResult` as CSV text."""
    s = result.series
    cols = [result.steps] + [s[c] for c in SERIES_COLUMNS[1:]]
    return csv_text(SERIES_COLUMNS, zip(*cols, strict=True))


def run_sidecar(result, command=None, extra: dict | None = None) -> dict:
    doc = provenance("run", command)
    doc["parameters"] = params_to_dict(result.params)
    doc["measurement"] = measurement_to_dict(result.measurement)
    doc["summary"] = {name: getattr(result.summary, name) for name in SCALARS}
    doc["columns"] = {
        "step": "step number t (1-based; the transient is steps 1..T0)",
        "flow": "q(t) = k * mean speed [vehicles/step]",
        "speed": "space-mean speed [cells/step]",
        "m1": "(1/K) sum_i eta_i eta_(i+1) after the move",
        "m2": "(1/L) sum_l (k_l - k)^2 after the move",
        "stopped_fraction": "fraction of vehicles with v = 0",
    }
    if extra:
        doc.update(extra)
    return doc


def history_npz_bytes(history: np.ndarray, params: ModelParameters, first_step: int) -> bytes:
    """An npz with ``diagram`` (uint8[steps, cells]: 0 empty, 1 + v vehicle) and its parameters."""
    buf = _io.BytesIO()
    np.savez_compressed(
        buf,
        diagram=np.ascontiguousarray(history, np.uint8),
        first_step=np.int64(first_step),
        parameters=np.array(json.dumps(params_to_dict(params))),
    )
    return buf.getvalue()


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
            m = {name: means[name][c, j] for name in SCALARS}
            row = [
                n / spec.base.cells,
                n,
                spec.base.cells,
                m["flow"],
                units.flow_vph(m["flow"]),
                m["speed"],
                units.speed_kmh(m["speed"]),
                m["speed_std"],
                m["space_gap_mean"],
                m["space_gap_std"],
                m["time_gap_median"],
                m["m1"],
                m["m2"],
                m["stopped_fraction"],
            ]
            if with_sem:
                row += [sems[name][c, j] for name in SCALARS]
            row += [c, cp.p0, cp.p, cp.vmax, cp.init, int(result.seeds[c, j, 0])]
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


def sweep_sidecar(result, command=None, threads: int | None = None, kind: str = "sweep") -> dict:
    spec = result.spec
    doc = provenance(kind, command)
    doc["parameters"] = params_to_dict(spec.base)
    doc["measurement"] = measurement_to_dict(spec.measurement)
    doc["vehicles"] = list(spec.vehicles)
    doc["densities"] = [n / spec.base.cells for n in spec.vehicles]
    doc["replicas"] = spec.replicas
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
    }


def sweep_spec_from_dict(d: dict):
    """The inverse of :func:`sweep_spec_to_dict`; validates everything (ParameterError)."""
    from .sweeps import Curve, SweepSpec

    return SweepSpec(
        base=params_from_dict(d["base"]),
        vehicles=tuple(d["vehicles"]),
        measurement=Measurement(**d["measurement"]),
        curves=tuple(Curve(c["label"], tuple(tuple(kv) for kv in c["changes"])) for c in d["curves"]),
        replicas=d["replicas"],
    )


def save_sweep_bytes(result, extra_meta: dict | None = None) -> bytes:
    """A whole sweep result (arrays and spec) as npz bytes, to be re-opened by :func:`load_sweep`."""
    meta = {"version": __version__, "elapsed": result.elapsed, **sweep_spec_to_dict(result.spec)}
    meta.update(extra_meta or {})
    buf = _io.BytesIO()
    arrays = {f"scalar_{k}": v for k, v in result.scalars.items()}
    np.savez_compressed(
        buf,
        meta=np.array(json.dumps(meta)),
        seeds=result.seeds,
        speed_counts=result.speed_counts,
        space_gap_counts=result.space_gap_counts,
        time_gap_counts=result.time_gap_counts,
        completed=result.completed,
        **arrays,
    )
    return buf.getvalue()


def load_sweep(path, with_meta: bool = False):
    """Re-open a sweep saved with :func:`save_sweep_bytes` (and its meta dict if ``with_meta``).

    Raises ``ValueError`` if the file is not one.
    """
    from .sweeps import SweepResult

    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            spec = sweep_spec_from_dict(meta)
            result = SweepResult(
                spec=spec,
                scalars={name: z[f"scalar_{name}"] for name in SCALARS},
                seeds=z["seeds"],
                speed_counts=z["speed_counts"],
                space_gap_counts=z["space_gap_counts"],
                time_gap_counts=z["time_gap_counts"],
                completed=z["completed"],
                elapsed=float(meta.get("elapsed", 0.0)),
            )
    except (KeyError, ValueError, TypeError, OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not a saved VDR-TCA sweep ({exc})") from None
    shapes_ok = result.completed.shape == (len(spec.curves), len(spec.vehicles), spec.replicas)
    if not shapes_ok:
        raise ValueError(f"{path}: not a saved VDR-TCA sweep (array shapes do not match its parameters)")
    return (result, meta) if with_meta else result


# -- presets ------------------------------------------------------------------------------------
PRESET_FORMAT = "vdr-tca-preset"
PRESET_KINDS = ("fundamental", "distributions", "order", "live")


def preset_text(kind: str, *, spec=None, params=None, transient: int = 0, name: str = "") -> str:
    """A user preset as JSON: a sweep (``spec`` with the plot kind) or a live run (``params``)."""
    if kind not in PRESET_KINDS:
        raise ValueError(f"unknown preset kind {kind!r}")
    doc = {"format": PRESET_FORMAT, "version": 1, "tool_version": __version__, "name": name, "kind": kind}
    if kind == "live":
        doc.update(parameters=params_to_dict(params), transient=int(transient))
    else:
        doc["sweep"] = sweep_spec_to_dict(spec)
    return json_text(doc)


def read_preset(text: str) -> dict:
    """Parse and validate a preset; returns {'kind', 'name', 'spec' or 'params' + 'transient'}.

    Raises ``ValueError`` with a one-line reason for anything that is not a valid preset.
    """
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"not JSON ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != PRESET_FORMAT:
        raise ValueError("not a VDR-TCA Explorer preset (no 'format': 'vdr-tca-preset')")
    kind = doc.get("kind")
    if kind not in PRESET_KINDS:
        raise ValueError(f"unknown preset kind {kind!r}; expected one of {', '.join(PRESET_KINDS)}")
    try:
        if kind == "live":
            t = doc.get("transient", 0)
            if not isinstance(t, int) or t < 0:
                raise ValueError(f"transient must be an integer >= 0, got {t!r}")
            return {
                "kind": kind,
                "name": doc.get("name", ""),
                "params": params_from_dict(doc["parameters"]),
                "transient": t,
            }
        return {"kind": kind, "name": doc.get("name", ""), "spec": sweep_spec_from_dict(doc["sweep"])}
    except KeyError as exc:
        raise ValueError(f"missing field {exc}") from None
    except (TypeError, AttributeError) as exc:
        raise ValueError(f"malformed preset ({exc})") from None


# -- experiments (the paper's figures) ----------------------------------------------------------
TIMESPACE_COLUMNS = ("diagram", "step", "cell", "speed")


def timespace_csv(timespace) -> str:
    """Long format: one row per vehicle and step of every diagram (``diagram`` numbers from 1)."""
    out = _io.StringIO()
    out.write(",".join(TIMESPACE_COLUMNS) + "\n")
    for i, ts in enumerate(timespace, start=1):
        steps, cells = np.nonzero(ts.diagram)
        speeds = ts.diagram[steps, cells].astype(np.int64) - 1
        columns = (np.full(steps.size, i), steps + ts.first_step, cells, speeds)
        # Python ints through str.format: about 4x faster than numpy.savetxt, the same text.
        out.write("".join(map("{},{},{},{}\n".format, *(c.tolist() for c in columns))))
    return out.getvalue()


def write_experiment(res, outdir, argv=None, threads=None, extra: dict | None = None) -> list[Path]:
    """Write the data of a computed experiment (``engine.experiments.ExperimentResult``).

    ``NAME.csv`` (the sweep table, or the time-space diagrams in long format) with ``NAME.json``
    (every parameter and seed, plus ``extra``, e.g. the derived values a figure shows);
    distributions add ``NAME-hist.csv``; time-space figures add ``NAME-<i>.npz`` per diagram.
    Returns the paths written.
    """
    exp = res.experiment
    outdir = Path(outdir)
    written = []
    with AtomicOutputs() as files:
        main_csv = outdir / f"{exp.name}.csv"
        if res.sweep is not None:
            files.write_text(main_csv, sweep_csv(res.sweep))
            doc = sweep_sidecar(res.sweep, argv, threads, "experiment")
        else:
            files.write_text(main_csv, timespace_csv(res.timespace))
            doc = provenance("experiment", argv)
            doc["diagrams"] = []
        doc.update(figure=exp.name, title=exp.title, paper=exp.paper)
        written.append(main_csv)
        for i, ts in enumerate(res.timespace, start=1):
            path = outdir / f"{exp.name}-{i}.npz"
            files.write_bytes(path, history_npz_bytes(ts.diagram, ts.run.params, ts.first_step))
            doc.setdefault("diagrams", []).append(
                {
                    "index": i,
                    "file": path.name,
                    "label": ts.run.label,
                    "transient": ts.run.transient,
                    "rows": ts.run.rows,
                    "first_step": ts.first_step,
                    "parameters": params_to_dict(ts.run.params),
                }
            )
            written.append(path)
        if res.sweep is not None and exp.kind == "distributions":
            hpath = outdir / f"{exp.name}-hist.csv"
            files.write_text(hpath, histogram_csv(res.sweep))
            written.append(hpath)
        if extra:
            doc.update(extra)
        files.write_text(sidecar_path(main_csv), json_text(doc))
        written.append(sidecar_path(main_csv))
    return written
