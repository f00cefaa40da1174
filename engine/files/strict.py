"""Strict reading, and strict JSON: :class:`FileFormatError` (a ``ValueError``, the one error every
loader raises, one line saying why), bounded reading of regular files (:func:`open_regular`,
:func:`read_regular`), strict JSON in (:func:`parse_json`: no NaN or infinity, numbers of at most
40 digits, at most :data:`MAX_JSON_BYTES`) and out (:func:`json_text`, the sidecars'), and the
loaders' field checks (:func:`checked_fields`, ``checked_*``, :func:`describe`, :func:`refuse`).

Loads no Numba (reading a preset does not load the kernels). Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import json
import math
import os
import stat

import numpy as np

from engine.schema import shown


class FileFormatError(ValueError):
    """A file that is not what it claims to be (a preset, a saved sweep, a sidecar), or that cannot be
    read: the one error the loaders raise, with a one-line message saying why. A ``ValueError``, so
    callers that catch ``ValueError`` keep working."""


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


def json_line(value) -> str:
    """``value`` as strict JSON on one line, as a sidecar holds it (NaN null, infinities as text): the
    notebook API's attributes of labelled data (engine.lab.labels)."""
    return json.dumps(_finite_json(value), separators=(",", ":"), default=_json_default, allow_nan=False)
