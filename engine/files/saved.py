"""Saved sweeps: a whole sweep result (its arrays and its spec) as an npz file, and reading one back.

:func:`load_sweep` checks every member's declared size before anything is decompressed, then the
parameters, then every array's dtype and shape against them, and refuses anything else with
:class:`engine.files.strict.FileFormatError`, one line saying why; nothing is unpickled.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import struct
import zipfile

import numpy as np

from engine import __version__
from engine.files.codecs import sweep_spec_from_dict, sweep_spec_to_dict
from engine.files.strict import (
    MAX_JSON_BYTES,
    FileFormatError,
    checked_fields,
    checked_int,
    checked_number,
    checked_text,
    open_regular,
    parse_json,
    refuse,
)
from engine.kernels.vdr import WORD_LANES
from engine.kinds import SWEEP_KINDS
from engine.measure import observables
from engine.measure.observables import SCALARS, SPACE_GAP_CLASSES, TIME_GAP_CLASSES
from engine.schema import BACKEND_OPTIONS, shown
from engine.sweep.result import NO_LANE, OPEN_STATISTICS, SweepResult, statistics

_SWEEP_META = ("version", "elapsed", "base", "vehicles", "measurement", "curves", "replicas")
#: The spec's parts a sweep has only when it uses them (engine.files.codecs.sweep_spec_to_dict): its
#: road, the ensemble kernel, an open road's swept rate and its values. (Local points, ``local_tiles``, are not kept: :func:`check_saveable` refuses them.)
_SWEEP_OPTIONAL = ("road", "kernel", "rate", "rates")
#: Largest uncompressed member of a saved sweep, and all members together; the parameters (meta).
MAX_SWEEP_MEMBER_BYTES = 256 << 20
MAX_SWEEP_BYTES = 1 << 30
MAX_SWEEP_META_BYTES = 4 * MAX_JSON_BYTES  # numpy keeps text as UTF-32


def _sweep_meta(meta) -> tuple:
    """Validate a saved sweep's ``meta`` dict: (spec, elapsed, backend or None)."""
    checked_fields(meta, "meta", _SWEEP_META, ("kind", "name", "phase", "backend", *_SWEEP_OPTIONAL))
    checked_text(meta["version"], "meta.version", 100)
    elapsed = checked_number(meta["elapsed"], "meta.elapsed")
    if elapsed < 0:
        refuse("meta.elapsed", "seconds >= 0", meta["elapsed"])
    if "kind" in meta and (not isinstance(meta["kind"], str) or meta["kind"] not in SWEEP_KINDS):
        refuse("meta.kind", f"one of {', '.join(SWEEP_KINDS)}", meta["kind"])
    if meta.get("name") is not None:
        checked_text(meta["name"], "meta.name", 1000)
    spec = sweep_spec_from_dict({k: meta[k] for k in (*_SWEEP_META[2:], *_SWEEP_OPTIONAL) if k in meta}, "meta")
    if meta.get("phase") is not None and not isinstance(meta["phase"], dict):
        refuse("meta.phase", "a phase diagram's spec (engine.sweep.phase.phase_of_meta reads it)", meta["phase"])
    return spec, elapsed, _backend_meta(meta["backend"]) if "backend" in meta else None


def _backend_meta(doc) -> dict:
    """Where a saved sweep ran (``SweepResult.backend``), checked."""
    checked_fields(doc, "meta.backend", ("backend", "workers"), ("threads", "address", "dashboard"))
    if doc["backend"] not in BACKEND_OPTIONS:
        refuse("meta.backend.backend", f"one of {', '.join(BACKEND_OPTIONS)}", doc["backend"])
    for key in ("workers", "threads"):
        if doc.get(key) is not None:
            checked_int(doc[key], f"meta.backend.{key}")
    for key in ("address", "dashboard"):
        if key in doc:
            checked_text(doc[key], f"meta.backend.{key}", 1000)
    return dict(doc)


def _sweep_arrays(spec) -> dict:
    """name -> (dtype, shape) of every array member of a saved sweep of ``spec``."""
    c, p, r = len(spec.curves), len(spec.vehicles), spec.replicas
    vmax = max(spec.curve_params(i).vmax for i in range(c))
    arrays = {
        "seeds": (np.uint64, (c, p, r)),
        "speed_counts": (np.int64, (c, p, vmax + 1)),
        "space_gap_counts": (np.int64, (c, p, len(SPACE_GAP_CLASSES))),
        "time_gap_counts": (np.int64, (c, p, len(TIME_GAP_CLASSES))),
        "completed": (np.bool_, (c, p, r)),
    }
    arrays.update({f"scalar_{name}": (np.float64, (c, p, r)) for name in statistics(spec)})  # (open roads: 0.10)
    return arrays


#: The arrays of a sweep with runs in ensemble words (SweepResult.word_seeds, lanes): written only
#: then (a scalar sweep's file as before), both or neither; a file without them (0.8.0's) opens
#: with every lane unknown (NO_LANE).
_LANE_ARRAYS = ("word_seeds", "lanes")


def _lane_arrays(spec) -> dict:
    c, p, r = len(spec.curves), len(spec.vehicles), spec.replicas
    return {"word_seeds": (np.uint64, (c, p, r)), "lanes": (np.int64, (c, p, r))}


def check_saveable(spec, extra_meta: dict | None = None) -> None:
    """Whether a sweep of ``spec`` can be saved (and re-opened) with ``extra_meta``: a ValueError
    saying why not, before any run (``vdr-tca phase --save`` checks it upfront)."""
    if spec.local_tiles is not None:
        raise ValueError("a saved sweep does not keep local points (local_tiles); export them as CSV")
    meta = {"version": __version__, "elapsed": 0.0, **sweep_spec_to_dict(spec), **(extra_meta or {})}
    _sweep_meta(json.loads(json.dumps(meta)))


def save_sweep_bytes(result, extra_meta: dict | None = None) -> bytes:
    """A whole sweep result (arrays and spec) as npz bytes, to be re-opened by :func:`load_sweep`.

    ``extra_meta`` may give ``kind`` (one of :data:`SWEEP_KINDS`), ``name`` (a string) and
    ``phase`` (``engine.sweep.phase.phase_spec_to_dict`` of the phase diagram whose sweep this is); where
    the sweep ran (``result.backend``) is kept when it is known."""
    meta = {"version": __version__, "elapsed": result.elapsed, **sweep_spec_to_dict(result.spec)}
    if result.backend is not None:
        meta["backend"] = result.backend
    meta.update(extra_meta or {})
    check_saveable(result.spec)
    _sweep_meta(json.loads(json.dumps(meta)))  # what load_sweep will check (ValueError if not)
    expected = _sweep_arrays(result.spec)
    arrays = {
        "seeds": result.seeds,
        "speed_counts": result.speed_counts,
        "space_gap_counts": result.space_gap_counts,
        "time_gap_counts": result.time_gap_counts,
        "completed": result.completed,
        **{f"scalar_{k}": result.scalars[k] for k in statistics(result.spec)},
    }
    if result.in_words:
        expected.update(_lane_arrays(result.spec))
        arrays.update(word_seeds=result.word_seeds, lanes=result.lanes)
    for name, (dtype, shape) in expected.items():
        a = arrays[name]
        if a.dtype != dtype or a.shape != shape:
            raise ValueError(
                f"{name}: {a.dtype}{list(a.shape)} where {np.dtype(dtype)}{list(shape)} is expected"
            )
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(json.dumps(meta)), **arrays)
    return buf.getvalue()


def load_sweep(path, with_meta: bool = False):
    """Re-open a sweep saved with :func:`save_sweep_bytes` (and its meta dict if ``with_meta``).

    Raises :class:`FileFormatError` (a ``ValueError``), one line, for anything that is not one:
    every member's declared size is checked before anything is decompressed, then the parameters,
    then every array's dtype and shape against them. Nothing is unpickled.
    """
    try:
        result, meta = _load_sweep(path)
    except FileFormatError as exc:
        raise FileFormatError(f"{path}: not a saved VDR-TCA sweep: {exc}") from None
    except Exception as exc:  # zipfile, zlib, numpy: still one refusal, never a crash
        raise FileFormatError(
            f"{path}: not a saved VDR-TCA sweep ({type(exc).__name__}: {shown(str(exc))})"
        ) from None
    return (result, meta) if with_meta else result


def _load_sweep(path):
    with open_regular(path) as fh:
        _check_zip_directory(fh)
        with zipfile.ZipFile(fh) as zf:
            infos = {}
            for info in zf.infolist():
                if info.filename in infos:
                    raise FileFormatError(f"{info.filename} appears twice")
                infos[info.filename] = info
            names = {"meta", *(f"scalar_{n}" for n in (*SCALARS, *OPEN_STATISTICS))}
            names |= {"seeds", "speed_counts", "space_gap_counts", "time_gap_counts", "completed"}
            names |= set(_LANE_ARRAYS)
            if "meta.npy" not in infos:
                raise FileFormatError("no meta array")
            for member, info in infos.items():
                if member[:-4] not in names or not member.endswith(".npy"):
                    raise FileFormatError(f"unknown member {shown(member)}")
                cap = MAX_SWEEP_META_BYTES if member == "meta.npy" else MAX_SWEEP_MEMBER_BYTES
                if info.file_size > cap:
                    raise FileFormatError(
                        f"{member}: {info.file_size} bytes uncompressed, over {cap >> 20} MiB"
                    )
            total = sum(i.file_size for i in infos.values())
            if total > MAX_SWEEP_BYTES:
                raise FileFormatError(f"{total} bytes uncompressed, over {MAX_SWEEP_BYTES >> 20} MiB")
            text = _read_npy(zf, infos["meta.npy"], None, ())
            meta = parse_json(str(text[()]))
            try:
                spec, elapsed, backend = _sweep_meta(meta)
            except FileFormatError as exc:
                raise FileFormatError(f"parameters: {exc}") from None
            later = {f"scalar_{s.name}" for s in _added_since(meta["version"])} | set(_LANE_ARRAYS)
            expected = _sweep_arrays(spec)
            for member in infos:
                if member[:-4] not in expected and member[:-4] not in ("meta", *_LANE_ARRAYS):
                    raise FileFormatError(f"{member}: not an array of this sweep (a ring's sweep has no open road's)")
            for name in sorted(set(expected) - later):
                if f"{name}.npy" not in infos:
                    raise FileFormatError(f"no {name} array")
            arrays = {
                name: _read_npy(zf, infos[f"{name}.npy"], dtype, shape)
                if f"{name}.npy" in infos
                else np.full(shape, np.nan)  # a statistic added after the file was written
                for name, (dtype, shape) in expected.items()
            }
            lanes = _read_lanes(zf, infos, spec)
    for name in ("speed_counts", "space_gap_counts", "time_gap_counts"):
        if arrays[name].size and arrays[name].min() < 0:
            raise FileFormatError(f"{name}: negative counts")
    result = SweepResult(
        spec=spec,
        scalars={name: arrays[f"scalar_{name}"] for name in statistics(spec)},
        seeds=arrays["seeds"],
        speed_counts=arrays["speed_counts"],
        space_gap_counts=arrays["space_gap_counts"],
        time_gap_counts=arrays["time_gap_counts"],
        completed=arrays["completed"],
        elapsed=elapsed,
        backend=backend,
        **lanes,
    )
    return result, meta


def _read_lanes(zf, infos, spec) -> dict:
    """The word seeds and lanes of a saved sweep (SweepResult's), checked: {} when the file has
    none."""
    present = [name for name in _LANE_ARRAYS if f"{name}.npy" in infos]
    if not present:
        return {}
    if len(present) == 1:
        raise FileFormatError(f"{present[0]} without {({*_LANE_ARRAYS} - {*present}).pop()}")
    if spec.kernel == "scalar":
        raise FileFormatError("word seeds and lanes in a sweep of the scalar kernel")
    out = {
        name: _read_npy(zf, infos[f"{name}.npy"], dtype, shape) for name, (dtype, shape) in _lane_arrays(spec).items()
    }
    lanes, seeds = out["lanes"], out["word_seeds"]
    if lanes.size and (lanes.min() < NO_LANE or lanes.max() >= WORD_LANES):
        raise FileFormatError(f"lanes: a lane is {NO_LANE} (none) or in [0, {WORD_LANES - 1}]")
    if ((lanes == NO_LANE) & (seeds != 0)).any():
        raise FileFormatError("word_seeds: a run in no word (lane -1) has word seed 0")
    return out


def _version(text: str) -> tuple[int, ...] | None:
    """The release ``X.Y.Z`` that ``text`` (a file's ``version``) begins with, None if none."""
    m = re.match(r"(\d+)\.(\d+)\.(\d+)", text)
    return tuple(int(g) for g in m.groups()) if m else None


def _added_since(version: str) -> list:
    """The statistics (engine.measure.observables.STATISTICS) added after the release that wrote a
    file of ``version``: it has no array of them (none for a version that names no release)."""
    written = _version(version)
    return [s for s in observables.STATISTICS if written is not None and _version(s.since) > written]


def _check_zip_directory(fh) -> None:
    """A zip's end record must announce a small central directory (a saved sweep has 15 members, 17 with its lanes)
    before ``zipfile`` reads it: a directory of millions of entries would cost gigabytes."""
    size = fh.seek(0, os.SEEK_END)
    tail_len = min(size, 22 + 0xFFFF)
    fh.seek(size - tail_len)
    tail = fh.read(tail_len)
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or at + 22 > len(tail):
        raise FileFormatError("not a zip file (an npz)" if size else "an empty file")
    entries, cd_size = struct.unpack_from("<HI", tail, at + 10)
    if entries > 64 or cd_size > 1 << 20:
        raise FileFormatError(f"a zip of {entries} members ({cd_size} bytes of directory)")
    fh.seek(0)


def _read_npy(zf: zipfile.ZipFile, info: zipfile.ZipInfo, dtype, shape: tuple) -> np.ndarray:
    """One ``.npy`` member, read only if its header gives exactly ``dtype`` and ``shape`` (``dtype``
    None: a text scalar) and its declared size matches; never unpickled."""
    name = info.filename[:-4]
    fmt = np.lib.format
    with zf.open(info) as f:
        try:
            version = fmt.read_magic(f)
            if version == (1, 0):
                got_shape, fortran, got = fmt.read_array_header_1_0(f, max_header_size=10_000)
            elif version == (2, 0):
                got_shape, fortran, got = fmt.read_array_header_2_0(f, max_header_size=10_000)
            else:
                raise ValueError(f"unsupported .npy version {version}")
        except (ValueError, TypeError, SyntaxError) as exc:
            raise FileFormatError(f"{name}: not a numpy array ({shown(str(exc))})") from None
        if dtype is None:
            if got.kind != "U" or got_shape != ():
                raise FileFormatError(f"{name}: {got}{list(got_shape)} where a text is expected")
        elif got != np.dtype(dtype) or tuple(got_shape) != shape:
            raise FileFormatError(
                f"{name}: {got}{list(got_shape)} where {np.dtype(dtype)}{list(shape)} is expected "
                "(from the sweep's parameters)"
            )
        if fortran and len(got_shape) > 1:
            raise FileFormatError(f"{name}: Fortran order")
        nbytes = math.prod(got_shape) * got.itemsize
        if info.file_size != f.tell() + nbytes:
            raise FileFormatError(
                f"{name}: {info.file_size - f.tell()} bytes of data where {nbytes} are expected"
            )
        buf = bytearray(nbytes)
        view = memoryview(buf)
        done = 0
        while done < nbytes:
            chunk = f.read(min(1 << 20, nbytes - done))
            if not chunk:
                raise FileFormatError(f"{name}: truncated")
            view[done : done + len(chunk)] = chunk
            done += len(chunk)
        f.read(1)  # reach the end: zipfile checks the CRC there
    if not nbytes:
        return np.zeros(got_shape, got)
    return np.frombuffer(buf, got).reshape(got_shape)
