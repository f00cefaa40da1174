"""Files: CSV tables, JSON sidecars, time-space npz, saved sweeps, presets; written atomically,
read with one validator per kind of file.

Every CSV has one plain header row and loads with ``pandas.read_csv`` or
``numpy.genfromtxt(names=True)`` without options. Beside ``name.csv`` lies ``name.json`` with every
parameter, the seeds, the package version and the size and SHA-256 of every file written with it.

Writing (:class:`AtomicOutputs`, the one writer of every output): each file is written to
``.NAME.PID-HOST.RANDOM.part`` beside its target (a symlink is followed: the file it points to is
replaced, the link stays) and renamed into place at the end, sidecars first. A reader therefore
never sees a half-written file, and :func:`check_pair` tells whether a data file and its sidecar
belong together (a kill between the renames leaves a new sidecar beside an old data file, which it
reports; the next write to the same place finishes that publish). Parts left by a killed process
are removed by the next write to the same place. Devices, FIFOs, sockets and folders are never
replaced (:func:`check_output_path`, :class:`OutputPathError`).

Reading: :func:`read_preset` / :func:`read_preset_file` and :func:`load_sweep` check every field's
type, range and shape against the file's specification and refuse anything else with
:class:`FileFormatError` (a ``ValueError``), one line saying why; a saved sweep's members are
checked for their declared sizes before anything is decompressed, and never unpickled.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import datetime as _dt
import errno
import hashlib
import io as _io
import json
import math
import os
import re
import signal
import socket
import stat
import struct
import tempfile
import threading
import time
import zipfile
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import __version__, units
from .observables import SCALARS, SPACE_GAP_CLASSES, TIME_GAP_CLASSES
from .parameters import MAX_VMAX, Measurement, ModelParameters, NoiseRamp, ParameterError, shown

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


class FileFormatError(ValueError):
    """A file that is not what it claims to be (a preset, a saved sweep, a sidecar), or that cannot be
    read: the one error the loaders raise, with a one-line message saying why. A ``ValueError``, so
    callers that catch ``ValueError`` keep working."""


class OutputPathError(OSError):
    """An output path that must not or cannot be written (a device, a FIFO, a socket, a folder, a
    missing or read-only folder, a name too long). An ``OSError``, like the failures of writing."""


# -- writing: temporary parts, stale parts, publishing ------------------------------------------
#: This host, in the names of temporary parts: a part is only judged stale by its pid on its host.
_HOST = f"{zlib.crc32(socket.gethostname().encode()) & 0xFFFFFFFF:08x}"
_PART = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-(?P<host>[0-9a-f]{8})\.[a-z0-9_]{8}\.part$")
_OLD_PART = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.part$")  # written before 0.3: no pid
#: A part nobody has touched for this long is stale whoever wrote it.
STALE_PART_AGE_S = 24 * 3600


def _part_prefix(name: str) -> str:
    return f".{name}.{os.getpid()}-{_HOST}."


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except PermissionError:  # someone else's live process
        return True
    except (ProcessLookupError, OverflowError):
        return False
    return True


def stale_parts(target) -> list[Path]:
    """The temporary parts of ``target`` left by writers that are gone: named like ours and written
    by a process of this host that has ended, or untouched for :data:`STALE_PART_AGE_S`."""
    target = Path(target)
    now = time.time()
    found = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return []
    for entry in entries:
        name = entry.name
        if not (name.startswith(f".{target.name}.") and name.endswith(".part")):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        old = now - st.st_mtime > STALE_PART_AGE_S
        m = _PART.match(name)
        if m and m["name"] == target.name:
            pid = int(m["pid"])
            gone = m["host"] == _HOST and pid != os.getpid() and not _pid_alive(pid)
            if gone or old:
                found.append(Path(entry.path))
        elif _OLD_PART.match(name) and name[1:-14] == target.name and old:
            found.append(Path(entry.path))
    return found


def _clear_stale(target: Path) -> None:
    """Remove the stale parts of ``target``; one that its (already published) sidecar describes
    while ``target`` does not match it is the rest of an interrupted publish: finish it instead."""
    parts = stale_parts(target)
    if not parts:
        return
    record = _recorded(sidecar_path(target), target.name) if target.suffix.lower() != ".json" else None
    for part in parts:
        try:
            if record is not None and not _has(target, record) and _has(part, record):
                os.replace(part, target)
            else:
                os.unlink(part)
        except OSError:
            pass


def _special(path: Path) -> str | None:
    """What ``path`` is if it exists and is not a regular file (None: missing or regular)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _target(path) -> Path:
    """Where writing ``path`` lands: the path with every symlink followed (the link is kept)."""
    given = Path(path)
    if given.name in ("", ".", ".."):
        raise OutputPathError(f"expected a file name, got {shown(str(path))}")
    try:
        target = Path(os.path.realpath(given))
        kind = _special(target)
    except (OSError, ValueError) as exc:
        raise OutputPathError(f"cannot write {given}: {getattr(exc, 'strerror', None) or exc}") from None
    if kind is not None:
        link = f" (a link to {target})" if target != Path(os.path.abspath(given)) else ""
        raise OutputPathError(f"{given}{link} is {kind}; expected a regular file or a new name")
    if not target.parent.is_dir():
        raise OutputPathError(f"folder does not exist: {target.parent}")
    return target


def check_output_path(path) -> Path:
    """Check before any work that ``path`` can be written, and return where it lands.

    Refuses (:class:`OutputPathError`) devices, FIFOs, sockets and folders, a missing or unwritable
    folder, a read-only file and a name too long for its folder (a temporary part is created and
    removed to be sure). A symlink is followed: its target is what gets replaced.
    """
    target = _target(path)
    if target.exists() and not os.access(target, os.W_OK):
        raise OutputPathError(f"{path} is read-only")
    try:
        fd, tmp = tempfile.mkstemp(prefix=_part_prefix(target.name), suffix=".part", dir=target.parent)
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            room = _name_max(target.parent) - len(_part_prefix("")) - len("xxxxxxxx.part")
            raise OutputPathError(
                f"name too long: {len(target.name.encode())} bytes, at most {room} in {target.parent}"
                if len(target.name.encode()) > room
                else f"path too long: {path}"
            ) from None
        if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
            raise OutputPathError(f"folder is not writable: {target.parent}") from None
        raise OutputPathError(f"cannot write in {target.parent}: {exc.strerror}") from None
    os.close(fd)
    os.unlink(tmp)
    return target


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


@dataclass
class _Part:
    given: Path  # the name the caller gave
    target: Path  # where it lands (symlinks followed)
    tmp: Path
    mode: int
    sidecar: bool = False
    published: bool = False


class _SigintDeferred:
    """Ctrl-C waits while the files are renamed into place (main thread only); it is delivered after."""

    def __enter__(self):
        self.caught = False
        self.old = None
        if threading.current_thread() is threading.main_thread():
            old = signal.getsignal(signal.SIGINT)
            if old is not None:
                signal.signal(signal.SIGINT, self._note)
                self.old = old
        return self

    def _note(self, signum, frame):
        self.caught = True

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGINT, self.old)
        return False

    def deliver(self) -> None:
        """The Ctrl-C that came while renaming, now (the handler of before is back in place)."""
        if not self.caught:
            return
        if self.old is signal.default_int_handler:
            raise KeyboardInterrupt("interrupted after the outputs were written")
        signal.raise_signal(signal.SIGINT)


class AtomicOutputs:
    """Collect output files and publish them together, or not at all: the one writer of every output.

    Use as a context manager. Each file is written to a temporary part beside its target and renamed
    into place only if the block finishes without an exception (otherwise every part is removed).
    Sidecars (:meth:`write_sidecar`, or any staged ``name.json`` beside a staged ``name.*``) are
    renamed first: the sidecar records the size and SHA-256 of every other file of the block, so a
    data file that is not (yet) the one its sidecar describes is detected (:func:`check_pair`).
    A symlinked target is followed. Devices, FIFOs, sockets and folders raise
    :class:`OutputPathError` (an ``OSError``).
    """

    def __init__(self):
        self._parts: list[_Part] = []
        self._sidecars: list[tuple[Path, dict]] = []
        self.published = False

    def __enter__(self):
        return self

    def _open(self, path, sidecar: bool = False):
        target = _target(path)
        if any(p.target == target for p in self._parts):
            raise OutputPathError(f"{path} is written twice")
        try:
            mode = stat.S_IMODE(os.stat(target).st_mode)  # keep a replaced file's permissions
        except FileNotFoundError:
            mode = 0o666 & ~_umask()
        _clear_stale(target)
        fd, tmp = tempfile.mkstemp(prefix=_part_prefix(target.name), suffix=".part", dir=target.parent)
        self._parts.append(_Part(Path(path), target, Path(tmp), mode, sidecar))
        return os.fdopen(fd, "wb")

    def write_bytes(self, path, data: bytes) -> None:
        with self._open(path) as f:
            f.write(data)
            _sync(f)

    def write_text(self, path, text: str) -> None:
        self.write_bytes(path, text.encode("utf-8"))

    def write_lines(self, path, chunks) -> None:
        """Write text given in pieces (an iterable of str): a large CSV is never held whole."""
        with self._open(path) as f:
            for chunk in chunks:
                f.write(chunk.encode("utf-8"))
            _sync(f)

    def write_npz(self, path, **arrays) -> None:
        """``numpy.savez_compressed`` straight into the part (no copy of the compressed bytes)."""
        with self._open(path) as f:
            np.savez_compressed(f, **arrays)
            _sync(f)

    def write_sidecar(self, path, doc: dict) -> None:
        """The JSON sidecar ``doc`` plus ``files``: the size and SHA-256 of every other file of this
        block, filled in when the block ends. Published before them."""
        self._sidecars.append((Path(path), doc))

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self._cleanup()
            return False
        deferred = _SigintDeferred()
        try:
            data = [p for p in self._parts if not p.sidecar]
            for path, doc in self._sidecars:
                files = {_relative(p.given, path): _digest(p.tmp) for p in data}
                with self._open(path, sidecar=True) as f:
                    f.write(json_text({**doc, "files": files}).encode("utf-8"))
                    _sync(f)
            sidecars = {p.target.with_suffix(".json") for p in data}
            order = sorted(self._parts, key=lambda p: not (p.sidecar or p.target in sidecars))
            with deferred:
                for part in order:
                    os.chmod(part.tmp, part.mode)  # mkstemp makes 0600 files
                    os.replace(part.tmp, part.target)
                    part.published = True
                for folder in {p.target.parent for p in order}:
                    _sync_folder(folder)
            self.published = True
        except BaseException:
            self._cleanup()
            raise
        deferred.deliver()
        return False

    def _cleanup(self):
        for part in self._parts:
            if not part.published:
                try:
                    os.unlink(part.tmp)
                except OSError:
                    pass


def _sync(f) -> None:
    f.flush()
    os.fsync(f.fileno())


def _sync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _relative(data, sidecar) -> str:
    """How a sidecar names a data file: its path relative to the sidecar's folder."""
    rel = os.path.relpath(os.path.abspath(data), os.path.dirname(os.path.abspath(sidecar)))
    return rel.replace(os.sep, "/")


def _digest(path) -> dict:
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return {"bytes": size, "sha256": h.hexdigest()}


def _has(path, record: dict) -> bool:
    """Whether the file at ``path`` is the one ``record`` ({bytes, sha256}) describes."""
    try:
        return os.path.getsize(path) == record["bytes"] and _digest(path) == record
    except OSError:
        return False


def _recorded(sidecar, name: str) -> dict | None:
    """The record of ``name`` in a sidecar's ``files``, or None (no sidecar, no such record)."""
    try:
        doc = parse_json(_read_regular(sidecar, MAX_JSON_BYTES))
        record = doc["files"][name]
        if set(record) == {"bytes", "sha256"} and isinstance(record["bytes"], int):
            return {"bytes": record["bytes"], "sha256": str(record["sha256"])}
    except (FileFormatError, KeyError, TypeError):
        pass
    return None


@dataclass(frozen=True)
class PairCheck:
    """The answer of :func:`check_pair`: true when the files belong together; ``reason`` says why not."""

    ok: bool
    reason: str

    def __bool__(self) -> bool:
        return self.ok


def check_pair(path) -> PairCheck:
    """Whether a data file and its JSON sidecar belong together.

    ``path`` is a data file (``name.csv``, checked against ``name.json``) or a sidecar (every file it
    records is checked). The sidecar records the size and SHA-256 of each file written with it, so a
    data file from another run, or one whose writing was interrupted, never passes.
    """
    path = Path(path)
    sidecar = path if path.suffix.lower() == ".json" else sidecar_path(path)
    try:
        doc = parse_json(_read_regular(sidecar, MAX_JSON_BYTES))
    except FileFormatError as exc:
        return PairCheck(False, f"{sidecar}: {exc}")
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, dict) or not files:
        return PairCheck(
            False, f"{sidecar} records no file sizes and checksums (not written by vdr-tca 0.3+)"
        )
    names = list(files) if path == sidecar else [_relative(path, sidecar)]
    for name in names:
        record = _recorded(sidecar, name)
        if record is None:
            return PairCheck(False, f"{sidecar} does not describe {name}")
        data = sidecar.parent / name
        if not data.is_file():
            return PairCheck(False, f"{data} is missing (described by {sidecar.name})")
        if not _has(data, record):
            return PairCheck(
                False,
                f"{data} is not the file {sidecar.name} describes (size or SHA-256 differ): "
                "written by another run, or its writing was interrupted",
            )
    return PairCheck(True, f"{sidecar.name} describes {', '.join(names)}")


def sidecar_path(path) -> Path:
    """``name.csv`` -> ``name.json`` (``name.npz`` -> ``name.json``)."""
    return Path(path).with_suffix(".json")


# -- reading: bounded, strict -------------------------------------------------------------------
#: The largest JSON document (a preset, a sidecar, a saved sweep's parameters) that is read.
MAX_JSON_BYTES = 64 << 20


def _open_regular(path):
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


def _read_regular(path, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes."""
    with _open_regular(path) as f:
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


def _what(value) -> str:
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


def _expected(where: str, what: str, value):
    raise FileFormatError(f"{where}: expected {what}, got {_what(value)}")


def _fields(doc, where: str, required, optional=()) -> dict:
    if not isinstance(doc, dict):
        _expected(where, "an object", doc)
    for key in required:
        if key not in doc:
            raise FileFormatError(f"{where}: missing field {key!r}")
    for key in doc:
        if key not in required and key not in optional:
            raise FileFormatError(f"{where}: unknown field {shown(key)}")
    return doc


def _integer(value, where: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        _expected(where, "an integer", value)
    return value


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        _expected(where, "a number", value)
    try:
        f = float(value)
    except OverflowError:
        f = math.inf
    if not math.isfinite(f):
        _expected(where, "a finite number", value)
    return f


def _text(value, where: str, limit: int = 10_000) -> str:
    if not isinstance(value, str):
        _expected(where, "a string", value)
    if len(value) > limit:
        raise FileFormatError(f"{where}: longer than {limit} characters")
    return value


def _items(value, where: str, limit: int) -> list:
    if not isinstance(value, list | tuple):
        _expected(where, "a list", value)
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


_PARAMS_REQUIRED = ("cells", "vehicles", "vmax", "p_by_speed", "init", "v0", "seed")
_PARAMS_OPTIONAL = ("ramp", "rng", "density")


def params_from_dict(d: dict, where: str = "parameters") -> ModelParameters:
    """The inverse of :func:`params_to_dict`, strict: every field of its type and range, no unknown
    field (:class:`FileFormatError` naming the field). Files without ``rng`` (written before the fast
    stream existed) load as ``reference``."""
    _fields(d, where, _PARAMS_REQUIRED, _PARAMS_OPTIONAL)
    ints = {k: _integer(d[k], f"{where}.{k}") for k in ("cells", "vehicles", "vmax", "seed")}
    pv = tuple(
        _number(x, f"{where}.p_by_speed")
        for x in _items(d["p_by_speed"], f"{where}.p_by_speed", MAX_VMAX + 1)
    )
    texts = {k: _text(d[k], f"{where}.{k}", 100) for k in ("init", "v0")}
    rng = _text(d.get("rng", "reference"), f"{where}.rng", 100)
    ramp = d.get("ramp")
    try:
        if ramp is not None:
            at = f"{where}.ramp"
            _fields(ramp, at, ("p_start", "p_end", "duration"), ("start_step",))
            ramp = NoiseRamp(
                _number(ramp["p_start"], f"{at}.p_start"),
                _number(ramp["p_end"], f"{at}.p_end"),
                _integer(ramp["duration"], f"{at}.duration"),
                _integer(ramp.get("start_step", 0), f"{at}.start_step"),
            )
        params = ModelParameters(p_by_speed=pv, ramp=ramp, rng=rng, **ints, **texts)
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None
    if "density" in d:
        k = _number(d["density"], f"{where}.density")
        if abs(k - params.density) > 1e-9:
            raise FileFormatError(
                f"{where}.density: {k:g} does not match vehicles / cells = {params.density:g}"
            )
    return params


def measurement_to_dict(m: Measurement) -> dict:
    return asdict(m)


def measurement_from_dict(d: dict, where: str = "measurement") -> Measurement:
    """The inverse of :func:`measurement_to_dict`, strict (``distributions`` may be missing: true)."""
    _fields(d, where, ("transient", "steps", "segments", "time_gap"), ("distributions",))
    distributions = d.get("distributions", True)
    if not isinstance(distributions, bool):
        _expected(f"{where}.distributions", "true or false", distributions)
    try:
        return Measurement(
            _integer(d["transient"], f"{where}.transient"),
            _integer(d["steps"], f"{where}.steps"),
            _integer(d["segments"], f"{where}.segments"),
            _text(d["time_gap"], f"{where}.time_gap", 100),
            distributions,
        )
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None


# -- run series ---------------------------------------------------------------------------------
def series_csv_lines(result, rows: int = 1 << 16):
    """The per-step series of a :class:`engine.run.RunResult` as CSV text, in pieces of ``rows``
    rows (the header first)."""
    s = result.series
    yield ",".join(SERIES_COLUMNS) + "\n"
    n = len(result.steps)
    for a in range(0, n, rows):
        b = min(n, a + rows)
        cols = [result.steps[a:b].tolist()] + [s[c][a:b].tolist() for c in SERIES_COLUMNS[1:]]
        yield "".join(",".join(map(_fmt, row)) + "\n" for row in zip(*cols, strict=True))


def series_csv(result) -> str:
    """The per-step series of a :class:`engine.run.RunResult` as CSV text."""
    return "".join(series_csv_lines(result))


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


def history_npz_arrays(history: np.ndarray, params: ModelParameters, first_step: int) -> dict:
    """The members of a time-space npz: ``diagram`` (uint8[steps, cells]: 0 empty, 1 + v vehicle),
    ``first_step`` and ``parameters`` (JSON)."""
    return {
        "diagram": np.ascontiguousarray(history, np.uint8),
        "first_step": np.int64(first_step),
        "parameters": np.array(json.dumps(params_to_dict(params))),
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


def sweep_spec_from_dict(d: dict, where: str = "sweep"):
    """The inverse of :func:`sweep_spec_to_dict`, strict: every field of its type and range, no
    unknown field, curves that change only family parameters (``engine.sweeps.FAMILY_KEYS``), at
    most ``engine.sweeps.MAX_RUNS`` runs (:class:`FileFormatError` naming the field)."""
    from .sweeps import FAMILY_KEYS, MAX_POINTS, MAX_RUNS, Curve, SweepSpec, check_family_value

    _fields(d, where, ("base", "vehicles", "measurement", "curves", "replicas"))
    base = params_from_dict(d["base"], f"{where}.base")
    vehicles = tuple(
        _integer(n, f"{where}.vehicles") for n in _items(d["vehicles"], f"{where}.vehicles", MAX_POINTS)
    )
    measurement = measurement_from_dict(d["measurement"], f"{where}.measurement")
    curves = []
    for i, c in enumerate(_items(d["curves"], f"{where}.curves", MAX_RUNS)):
        at = f"{where}.curves[{i}]"
        _fields(c, at, ("label", "changes"))
        label = _text(c["label"], f"{at}.label", 1000)
        changes = {}
        for kv in _items(c["changes"], f"{at}.changes", len(FAMILY_KEYS)):
            if not isinstance(kv, list | tuple) or len(kv) != 2:
                _expected(f"{at}.changes", "[name, value] pairs", kv)
            key, value = kv
            if not isinstance(key, str) or key not in FAMILY_KEYS:
                raise FileFormatError(
                    f"{at}.changes: {shown(key)} is not a family parameter ({', '.join(FAMILY_KEYS)})"
                )
            if key in changes:
                raise FileFormatError(f"{at}.changes: {key} is changed twice")
            if key == "vmax":
                _integer(value, f"{at}.changes.vmax")
            elif key == "init":
                _text(value, f"{at}.changes.init", 100)
            else:
                _number(value, f"{at}.changes.{key}")
            try:
                changes[key] = check_family_value(key, value)
            except ParameterError as exc:
                raise FileFormatError(f"{at}.changes.{key}: {exc.reason}") from None
        curves.append(Curve(label, tuple(changes.items())))
    replicas = _integer(d["replicas"], f"{where}.replicas")
    try:
        return SweepSpec(base, vehicles, measurement, curves=tuple(curves), replicas=replicas)
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None


#: The plot kinds a saved sweep may name (the app's result views).
SWEEP_KINDS = ("fundamental", "distributions", "order")
_SWEEP_META = ("version", "elapsed", "base", "vehicles", "measurement", "curves", "replicas")
#: Largest uncompressed member of a saved sweep, and all members together; the parameters (meta).
MAX_SWEEP_MEMBER_BYTES = 256 << 20
MAX_SWEEP_BYTES = 1 << 30
MAX_SWEEP_META_BYTES = 4 * MAX_JSON_BYTES  # numpy keeps text as UTF-32


def _sweep_meta(meta) -> tuple:
    """Validate a saved sweep's ``meta`` dict: (spec, elapsed)."""
    _fields(meta, "meta", _SWEEP_META, ("kind", "name"))
    _text(meta["version"], "meta.version", 100)
    elapsed = _number(meta["elapsed"], "meta.elapsed")
    if elapsed < 0:
        _expected("meta.elapsed", "seconds >= 0", meta["elapsed"])
    if "kind" in meta and (not isinstance(meta["kind"], str) or meta["kind"] not in SWEEP_KINDS):
        _expected("meta.kind", f"one of {', '.join(SWEEP_KINDS)}", meta["kind"])
    if meta.get("name") is not None:
        _text(meta["name"], "meta.name", 1000)
    spec = sweep_spec_from_dict({k: meta[k] for k in _SWEEP_META[2:]}, "meta")
    return spec, elapsed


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
    arrays.update({f"scalar_{name}": (np.float64, (c, p, r)) for name in SCALARS})
    return arrays


def save_sweep_bytes(result, extra_meta: dict | None = None) -> bytes:
    """A whole sweep result (arrays and spec) as npz bytes, to be re-opened by :func:`load_sweep`.

    ``extra_meta`` may give ``kind`` (one of :data:`SWEEP_KINDS`) and ``name`` (a string)."""
    meta = {"version": __version__, "elapsed": result.elapsed, **sweep_spec_to_dict(result.spec)}
    meta.update(extra_meta or {})
    _sweep_meta(json.loads(json.dumps(meta)))  # what load_sweep will check (ValueError if not)
    expected = _sweep_arrays(result.spec)
    arrays = {
        "seeds": result.seeds,
        "speed_counts": result.speed_counts,
        "space_gap_counts": result.space_gap_counts,
        "time_gap_counts": result.time_gap_counts,
        "completed": result.completed,
        **{f"scalar_{k}": result.scalars[k] for k in SCALARS},
    }
    for name, (dtype, shape) in expected.items():
        a = arrays[name]
        if a.dtype != dtype or a.shape != shape:
            raise ValueError(
                f"{name}: {a.dtype}{list(a.shape)} where {np.dtype(dtype)}{list(shape)} is expected"
            )
    buf = _io.BytesIO()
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
    from .sweeps import SweepResult

    with _open_regular(path) as fh:
        _check_zip_directory(fh)
        with zipfile.ZipFile(fh) as zf:
            infos = {}
            for info in zf.infolist():
                if info.filename in infos:
                    raise FileFormatError(f"{info.filename} appears twice")
                infos[info.filename] = info
            names = {"meta", *(f"scalar_{n}" for n in SCALARS)}
            names |= {"seeds", "speed_counts", "space_gap_counts", "time_gap_counts", "completed"}
            for name in sorted(names):
                if f"{name}.npy" not in infos:
                    raise FileFormatError(f"no {name} array")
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
                spec, elapsed = _sweep_meta(meta)
            except FileFormatError as exc:
                raise FileFormatError(f"parameters: {exc}") from None
            arrays = {
                name: _read_npy(zf, infos[f"{name}.npy"], dtype, shape)
                for name, (dtype, shape) in _sweep_arrays(spec).items()
            }
    for name in ("speed_counts", "space_gap_counts", "time_gap_counts"):
        if arrays[name].size and arrays[name].min() < 0:
            raise FileFormatError(f"{name}: negative counts")
    result = SweepResult(
        spec=spec,
        scalars={name: arrays[f"scalar_{name}"] for name in SCALARS},
        seeds=arrays["seeds"],
        speed_counts=arrays["speed_counts"],
        space_gap_counts=arrays["space_gap_counts"],
        time_gap_counts=arrays["time_gap_counts"],
        completed=arrays["completed"],
        elapsed=elapsed,
    )
    return result, meta


def _check_zip_directory(fh) -> None:
    """A zip's end record must announce a small central directory (a saved sweep has 15 members)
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


# -- presets ------------------------------------------------------------------------------------
PRESET_FORMAT = "vdr-tca-preset"
PRESET_VERSION = 1
PRESET_KINDS = ("fundamental", "distributions", "order", "live")


def preset_text(kind: str, *, spec=None, params=None, transient: int = 0, name: str = "") -> str:
    """A user preset as JSON: a sweep (``spec`` with the plot kind) or a live run (``params``)."""
    if kind not in PRESET_KINDS:
        raise ValueError(f"unknown preset kind {kind!r}")
    doc = {
        "format": PRESET_FORMAT,
        "version": PRESET_VERSION,
        "tool_version": __version__,
        "name": name,
        "kind": kind,
    }
    if kind == "live":
        doc.update(parameters=params_to_dict(params), transient=int(transient))
    else:
        doc["sweep"] = sweep_spec_to_dict(spec)
    return json_text(doc)


def read_preset(text) -> dict:
    """Parse and validate a preset (JSON text or UTF-8 bytes); returns {'kind', 'name', 'spec' or
    'params' + 'transient'}.

    Raises :class:`FileFormatError` (a ``ValueError``) with a one-line reason for anything that is
    not a valid preset: every field is checked for its type and range, unknown fields are refused.
    """
    try:
        return _read_preset(text)
    except FileFormatError:
        raise
    except Exception as exc:  # a case the checks above miss: still one refusal, never a crash
        raise FileFormatError(f"not a valid preset ({type(exc).__name__}: {shown(str(exc))})") from None


def read_preset_file(path) -> dict:
    """:func:`read_preset` of a file (a regular file of at most :data:`MAX_JSON_BYTES`); the message
    of the :class:`FileFormatError` starts with the path."""
    try:
        return read_preset(_read_regular(path, MAX_JSON_BYTES))
    except FileFormatError as exc:
        raise FileFormatError(f"{path}: {exc}") from None


def _read_preset(text) -> dict:
    doc = parse_json(text)
    if not isinstance(doc, dict) or doc.get("format") != PRESET_FORMAT:
        raise FileFormatError("not a VDR-TCA Explorer preset (no 'format': 'vdr-tca-preset')")
    kind = doc.get("kind")
    if not isinstance(kind, str) or kind not in PRESET_KINDS:
        raise FileFormatError(f"unknown preset kind {_what(kind)}; expected one of {', '.join(PRESET_KINDS)}")
    body, extra = (("parameters",), ("transient",)) if kind == "live" else (("sweep",), ())
    _fields(doc, "preset", ("format", "kind", *body), ("version", "tool_version", "name", *extra))
    if "version" in doc and _integer(doc["version"], "preset.version") != PRESET_VERSION:
        raise FileFormatError(
            f"preset.version: {doc['version']}; this program reads version {PRESET_VERSION}"
        )
    if "tool_version" in doc:
        _text(doc["tool_version"], "preset.tool_version", 100)
    name = _text(doc.get("name", ""), "preset.name", 1000)
    if kind == "live":
        t = _integer(doc.get("transient", 0), "preset.transient")
        if not 0 <= t <= 2**31:
            raise FileFormatError(f"preset.transient: must be an integer in [0, {2**31}], got {shown(t)}")
        return {
            "kind": kind,
            "name": name,
            "params": params_from_dict(doc["parameters"], "preset.parameters"),
            "transient": t,
        }
    return {"kind": kind, "name": name, "spec": sweep_spec_from_dict(doc["sweep"], "preset.sweep")}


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


def experiment_files(exp, outdir) -> list[Path]:
    """The files :func:`write_experiment` writes for ``exp`` (an ``engine.experiments.Experiment``)
    into ``outdir``: ``NAME.csv``, ``NAME-<i>.npz`` per time-space diagram, ``NAME-hist.csv`` for
    distributions, and the sidecar ``NAME.json`` last."""
    outdir = Path(outdir)
    files = [outdir / f"{exp.name}.csv"]
    files += [outdir / f"{exp.name}-{i}.npz" for i in range(1, len(exp.timespace) + 1)]
    if exp.sweep is not None and exp.kind == "distributions":
        files.append(outdir / f"{exp.name}-hist.csv")
    return [*files, sidecar_path(files[0])]


def write_experiment(res, outdir, argv=None, threads=None, extra: dict | None = None) -> list[Path]:
    """Write the data of a computed experiment (``engine.experiments.ExperimentResult``).

    ``NAME.csv`` (the sweep table, or the time-space diagrams in long format) with ``NAME.json``
    (every parameter and seed, plus ``extra``, e.g. the derived values a figure shows);
    distributions add ``NAME-hist.csv``; time-space figures add ``NAME-<i>.npz`` per diagram.
    Returns the paths written (:func:`experiment_files`).
    """
    exp = res.experiment
    outdir = Path(outdir)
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
                }
            )
        if res.sweep is not None and exp.kind == "distributions":
            files.write_text(outdir / f"{exp.name}-hist.csv", histogram_csv(res.sweep))
        if extra:
            doc.update(extra)
        files.write_sidecar(sidecar_path(main_csv), doc)
    return experiment_files(exp, outdir)
