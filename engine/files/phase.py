"""The files of a phase diagram: its long CSV (one row per cell and quantity), its sidecar (the
set is written together by engine.files.bundles.write_phase), its saved npz (a saved sweep with
the phase spec in its meta), and the phase spec as a dict.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import replace

from engine import models
from engine.files.codecs import (
    measurement_from_dict,
    measurement_to_dict,
    params_from_dict,
    params_to_dict,
    road_from_dict,
)
from engine.files.saved import check_saveable as check_sweep
from engine.files.saved import load_sweep, save_sweep_bytes
from engine.files.strict import (
    FileFormatError,
    checked_fields,
    checked_int,
    checked_list,
    checked_number,
    checked_text,
)
from engine.files.tables import csv_text, sweep_sidecar
from engine.schema import ParameterError
from engine.sweep.phase import MAX_AXIS_VALUES, Axis, PhaseMaps, PhaseSpec, is_int_parameter
from engine.sweep.spec import MAX_POINTS


def phase_rows(spec: PhaseSpec, maps: PhaseMaps) -> tuple[list[str], list[list]]:
    """The long-format table of a phase diagram: one row per finished cell and quantity, columns
    ``<x name>, <y name>, quantity, value, unit`` (x-major, then y, then the order of the spec's
    quantities: engine.sweep.phase.QUANTITIES, on an open road OPEN_QUANTITIES)."""
    columns = [spec.x.name, spec.y.name, "quantity", "value", "unit"]
    rows = []
    for ix, xv in enumerate(spec.x.values):
        for iy, yv in enumerate(spec.y.values):
            if not maps.done[ix, iy]:
                continue
            for q in spec.quantities:
                rows.append([xv, yv, q.name, maps.maps[q.name][ix, iy], q.unit])
    return columns, rows


def phase_csv(spec: PhaseSpec, maps: PhaseMaps) -> str:
    return csv_text(*phase_rows(spec, maps))


def phase_sidecar(spec: PhaseSpec, maps: PhaseMaps, command=None, threads=None, backend=None) -> dict:
    """The sidecar of a phase diagram: the sweep's (engine.files.tables.sweep_sidecar: every curve's
    parameters and seeds, the backend) with the phase's own spec, its quantities and which cells
    finished."""
    doc = sweep_sidecar(maps.result, command, threads, "phase", backend=backend)
    doc["phase"] = phase_spec_to_dict(spec)
    doc["curve_rule"] = (
        "curve of cell (ix, iy) and branch b = (ix * len(y.values) + iy) * len(branches) + b; "
        "its rows in NAME.points.csv have that curve"
    )
    doc["quantities"] = {q.name: {"label": q.label, "unit": q.unit, "meaning": q.meaning} for q in spec.quantities}
    if spec.open:
        from engine.sweep.derived import OPEN_PHASES

        doc["phases"] = {str(code): name for code, name in enumerate(OPEN_PHASES)}
    doc["cells_done"] = int(maps.done.sum())
    doc["cells"] = int(maps.done.size)
    return doc


def check_saveable(spec: PhaseSpec) -> None:
    """Whether :func:`save_phase_bytes` can save (and :func:`load_phase` re-open) a phase
    diagram of ``spec``: a ValueError saying why not, before any run."""
    check_sweep(spec.sweep, {"phase": phase_spec_to_dict(spec)})
    phase_spec_from_dict(phase_spec_to_dict(spec), "meta.phase")


def save_phase_bytes(spec: PhaseSpec, result, name: str = "") -> bytes:
    """A whole phase diagram (its sweep's arrays and both specs) as npz bytes: a saved sweep
    (engine.files.saved) whose meta holds ``phase``; :func:`load_phase` and the app re-open it."""
    return save_sweep_bytes(result, {"phase": phase_spec_to_dict(spec), **({"name": name} if name else {})})


def phase_of_meta(meta: dict, result) -> PhaseSpec | None:
    """The phase diagram a saved sweep holds (``engine.files.saved.load_sweep(...,
    with_meta=True)``: its meta's ``phase``), or None for a plain sweep; FileFormatError when the
    phase's cells are not the sweep's curves. ``result.spec`` becomes the phase's sweep (the same
    runs, in the phase's order)."""
    if meta.get("phase") is None:
        return None
    spec = phase_spec_from_dict(meta["phase"], "meta.phase")
    if replace(spec.sweep, group=0) != replace(result.spec, group=0):
        raise FileFormatError("meta.phase: the phase diagram's cells are not the sweep's curves")
    result.spec = spec.sweep
    return spec


def load_phase(path) -> tuple[PhaseSpec, PhaseMaps]:
    """Re-open a phase diagram saved by :func:`save_phase_bytes` (``vdr-tca phase --save``):
    FileFormatError, one line, for anything else (a plain saved sweep included)."""
    result, meta = load_sweep(path, with_meta=True)
    try:
        spec = phase_of_meta(meta, result)
    except FileFormatError as exc:
        raise FileFormatError(f"{path}: not a saved phase diagram: {exc}") from None
    if spec is None:
        raise FileFormatError(f"{path}: a saved sweep, not a phase diagram")
    return spec, PhaseMaps(spec, result)


def phase_spec_to_dict(spec: PhaseSpec) -> dict:
    return {
        "base": params_to_dict(spec.base),
        "vehicles": list(spec.vehicles),
        "x": {"name": spec.x.name, "values": list(spec.x.values)},
        "y": {"name": spec.y.name, "values": list(spec.y.values)},
        "measurement": measurement_to_dict(spec.measurement),
        "branches": list(spec.branches),
        "replicas": spec.replicas,
        "tolerance": spec.tolerance,
        **({} if spec.road is None else {"road": spec.road.to_dict()}),
        **({} if spec.kernel == "scalar" else {"kernel": spec.kernel}),  # (the scalar's files as before)
    }


def phase_spec_from_dict(d: dict, where: str = "phase") -> PhaseSpec:
    """The inverse of :func:`phase_spec_to_dict`, strict (FileFormatError naming the field)."""
    checked_fields(
        d, where, ("base", "vehicles", "x", "y", "measurement", "branches", "replicas", "tolerance"), ("road", "kernel")
    )
    try:
        base = params_from_dict(d["base"], f"{where}.base")
        vehicles = tuple(
            checked_int(n, f"{where}.vehicles") for n in checked_list(d["vehicles"], f"{where}.vehicles", MAX_POINTS)
        )
        axes = []
        for name in ("x", "y"):
            at = f"{where}.{name}"
            checked_fields(d[name], at, ("name", "values"))
            key = models.parameter_name(checked_text(d[name]["name"], f"{at}.name", 100))
            values = checked_list(d[name]["values"], f"{at}.values", MAX_AXIS_VALUES)
            conv = checked_int if key == "vmax" or is_int_parameter(key) else checked_number
            axes.append(Axis(key, tuple(conv(v, f"{at}.values") for v in values)))
        branches = tuple(
            checked_text(b, f"{where}.branches", 100) for b in checked_list(d["branches"], f"{where}.branches", 10)
        )
        road = road_from_dict(d["road"], f"{where}.road") if d.get("road") is not None else None
        return PhaseSpec(
            base, vehicles, axes[0], axes[1], measurement_from_dict(d["measurement"], f"{where}.measurement"),
            branches=branches, replicas=checked_int(d["replicas"], f"{where}.replicas"), road=road,
            tolerance=checked_number(d["tolerance"], f"{where}.tolerance"),
            kernel=checked_text(d.get("kernel", "scalar"), f"{where}.kernel", 100),
        )  # fmt: skip
    except ParameterError as exc:
        raise FileFormatError(f"{where}.{exc.name}: {exc.reason}") from None
