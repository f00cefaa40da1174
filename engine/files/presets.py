"""Presets: a user preset (a sweep with its plot kind, or a live run) as JSON text, and reading one.

:func:`read_preset` / :func:`read_preset_file` check every field's type and range and refuse
anything else with :class:`engine.files.strict.FileFormatError`, one line saying why.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from engine import __version__, models
from engine.files.codecs import (
    params_from_dict,
    params_to_dict,
    road_from_dict,
    sweep_spec_from_dict,
    sweep_spec_to_dict,
)
from engine.files.strict import (
    MAX_JSON_BYTES,
    FileFormatError,
    checked_fields,
    checked_int,
    checked_text,
    describe,
    json_text,
    parse_json,
    read_regular,
)
from engine.kinds import SWEEP_KINDS
from engine.schema import LIVE, ParameterError, shown

PRESET_FORMAT = "vdr-tca-preset"
PRESET_VERSION = 1
PRESET_KINDS = (*SWEEP_KINDS, "live")


def preset_text(kind: str, *, spec=None, params=None, transient: int = 0, name: str = "", road=None) -> str:
    """A user preset as JSON: a sweep (``spec`` with the plot kind) or a live run (``params``, on
    ``road``'s bottlenecks if any)."""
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
        if road is not None:
            doc["road"] = road.to_dict()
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
        return read_preset(read_regular(path, MAX_JSON_BYTES))
    except FileFormatError as exc:
        raise FileFormatError(f"{path}: {exc}") from None


def _read_preset(text) -> dict:
    doc = parse_json(text)
    if not isinstance(doc, dict) or doc.get("format") != PRESET_FORMAT:
        raise FileFormatError("not a VDR-TCA Explorer preset (no 'format': 'vdr-tca-preset')")
    kind = doc.get("kind")
    if not isinstance(kind, str) or kind not in PRESET_KINDS:
        raise FileFormatError(
            f"unknown preset kind {describe(kind)}; expected one of {', '.join(PRESET_KINDS)}"
        )
    body, extra = (("parameters",), ("transient", "road")) if kind == "live" else (("sweep",), ())
    checked_fields(doc, "preset", ("format", "kind", *body), ("version", "tool_version", "name", *extra))
    if "version" in doc and checked_int(doc["version"], "preset.version") != PRESET_VERSION:
        raise FileFormatError(
            f"preset.version: {doc['version']}; this program reads version {PRESET_VERSION}"
        )
    if "tool_version" in doc:
        checked_text(doc["tool_version"], "preset.tool_version", 100)
    name = checked_text(doc.get("name", ""), "preset.name", 1000)
    if kind == "live":
        t = checked_int(doc.get("transient", 0), "preset.transient")
        try:  # the live view's transient, as its field takes it
            LIVE["transient"].check(t)
        except ParameterError as exc:
            raise FileFormatError(f"preset.transient: {exc.reason}") from None
        params = params_from_dict(doc["parameters"], "preset.parameters")
        road = None
        if doc.get("road") is not None:
            road = road_from_dict(doc["road"], "preset.road")
            try:
                models.check_road(road, params)
            except ParameterError as exc:
                raise FileFormatError(f"preset.road: {exc.reason}") from None
        return {"kind": kind, "name": name, "params": params, "transient": t, "road": road}
    return {"kind": kind, "name": name, "spec": sweep_spec_from_dict(doc["sweep"], "preset.sweep")}
