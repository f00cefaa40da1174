"""The engine's objects as JSON objects and back: parameters (every model's), the measurement,
the sweep spec, the road, the detector spec. Each ``*_from_dict`` is strict: every field of its
type and range, no unknown field (:class:`~engine.files.strict.FileFormatError` naming the field).

Loads no Numba (reading a preset does not load the kernels). Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import asdict

from engine import models
from engine.files.strict import (
    FileFormatError,
    checked_fields,
    checked_int,
    checked_list,
    checked_number,
    checked_text,
    refuse,
)
from engine.measure.measurement import Measurement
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


def params_to_dict(p: ModelParameters | RuleParameters) -> dict:
    """The parameters as a JSON object, led by the id of their model (engine.models); a zoo
    model's own parameters are fields of the object like the common ones."""
    if isinstance(p, RuleParameters):
        d = {k: v for k, v in asdict(p).items() if k != "values"}
        package = p.spec.package
        return {**d, **dict(p.values), "density": p.density, **({"plugin": package} if package else {})}
    d = {"model": models.of(p).id, **asdict(p)}
    d["p_by_speed"] = list(p.p_by_speed)
    d["density"] = p.density
    return d


_RULE_COMMON = ("cells", "vehicles", "vmax", "init", "v0", "seed", "rng")


def _rule_params_from_dict(d: dict, where: str, model) -> RuleParameters:
    """A zoo model's parameters from their JSON object: the common fields required, the model's
    own optional (its defaults)."""
    checked_fields(d, where, ("model", *_RULE_COMMON), ("density", "plugin", *model.own))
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
        package = d.get("plugin")
        if isinstance(package, str) and package:  # a plugin's model (engine.models.plugins)
            raise FileFormatError(f"{where}.model: {models.missing_plugin(model_id, package[:100])}")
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


def detector_spec_to_dict(spec) -> dict:
    return {
        "positions": list(spec.positions),
        "window": spec.window,
        "tiles": None if spec.tiles is None else {"cells": spec.tiles[0], "steps": spec.tiles[1]},
        "vehicle_records": spec.records,
        "edie": spec.edie,
    }


def sweep_spec_to_dict(spec) -> dict:
    return {
        "base": params_to_dict(spec.base),
        "vehicles": list(spec.vehicles),
        "measurement": measurement_to_dict(spec.measurement),
        "curves": [{"label": c.label, "changes": [list(kv) for kv in c.changes]} for c in spec.curves],
        "replicas": spec.replicas,
        **({} if spec.road is None else {"road": spec.road.to_dict()}),
        **({} if spec.local_tiles is None else {"local_tiles": list(spec.local_tiles)}),
        **({} if spec.kernel == "scalar" else {"kernel": spec.kernel}),  # (the scalar's files as before)
        **({} if spec.rate is None else {"rate": spec.rate, "rates": list(spec.rates)}),  # (open roads: 0.10)
    }


def road_from_dict(d, where: str = "road"):
    """The inverse of ``Road.to_dict``, strict (:class:`FileFormatError` naming the field)."""
    from engine.models.road import BOUNDARIES, OnRamp, OpenEnds, Road, SlowZone, TrafficLight

    checked_fields(d, where, ("light", "slow_zone"), ("boundary", "ends", "on_ramp"))  # (open roads: 0.10)
    boundary = checked_text(d.get("boundary", "ring"), f"{where}.boundary", 10)
    if boundary not in BOUNDARIES:
        raise FileFormatError(f"{where}.boundary: must be one of {', '.join(BOUNDARIES)}, got {shown(boundary)}")
    ends = ramp = None
    if boundary == "open":
        if d.get("ends") is None:
            raise FileFormatError(f"{where}.ends: an open road needs its ends")
        at = f"{where}.ends"
        checked_fields(d["ends"], at, ("alpha", "beta", "entry_speed"))
        ends = _road_part(
            OpenEnds, {"alpha": checked_number(d["ends"]["alpha"], f"{at}.alpha"),
                       "beta": checked_number(d["ends"]["beta"], f"{at}.beta"),
                       "entry_speed": checked_text(d["ends"]["entry_speed"], f"{at}.entry_speed", 10)}, at, plain=True,
        )  # fmt: skip
        if d.get("on_ramp") is not None:
            at = f"{where}.on_ramp"
            checked_fields(d["on_ramp"], at, ("start", "end", "rate"))
            ramp = _road_part(
                OnRamp, {"start": checked_int(d["on_ramp"]["start"], f"{at}.start"),
                         "end": checked_int(d["on_ramp"]["end"], f"{at}.end"),
                         "rate": checked_number(d["on_ramp"]["rate"], f"{at}.rate")}, at, plain=True,
            )  # fmt: skip
    elif d.get("ends") is not None or d.get("on_ramp") is not None:
        raise FileFormatError(f"{where}: a ring has no ends and no on-ramp")
    light = zone = None
    if d["light"] is not None:
        at = f"{where}.light"
        checked_fields(d["light"], at, ("position", "red", "green", "offset"))
        light = _road_part(TrafficLight, d["light"], at)
    if d["slow_zone"] is not None:
        at = f"{where}.slow_zone"
        checked_fields(d["slow_zone"], at, ("start", "end", "vmax"))
        zone = _road_part(SlowZone, d["slow_zone"], at)
    return Road(light, zone, ends, ramp)


def _road_part(cls, d: dict, where: str, plain: bool = False):
    """A part of a road from its checked fields (integers unless ``plain``: checked by the
    caller); its own range checks as FileFormatError."""
    try:
        return cls(**(d if plain else {k: checked_int(v, f"{where}.{k}") for k, v in d.items()}))
    except ParameterError as exc:
        part = f".{exc.name}" if plain and exc.name in d else ""
        raise FileFormatError(f"{where}{part}: {exc.reason}") from None


def sweep_spec_from_dict(d: dict, where: str = "sweep"):
    """The inverse of :func:`sweep_spec_to_dict`, strict: every field of its type and range, no
    unknown field, curves that change only family parameters (``engine.sweep.spec.FAMILY_KEYS``), at
    most ``engine.sweep.spec.MAX_RUNS`` runs (:class:`FileFormatError` naming the field)."""
    checked_fields(
        d, where, ("base", "vehicles", "measurement", "curves", "replicas"),
        ("road", "local_tiles", "kernel", "rate", "rates"),
    )  # fmt: skip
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
    kernel = checked_text(d.get("kernel", "scalar"), f"{where}.kernel", 100)
    rate = None if d.get("rate") is None else checked_text(d["rate"], f"{where}.rate", 10)
    rates = ()
    if d.get("rates") is not None:
        rates = tuple(checked_number(v, f"{where}.rates") for v in checked_list(d["rates"], f"{where}.rates", MAX_POINTS))
    try:
        return SweepSpec(
            base, vehicles, measurement, curves=tuple(curves), replicas=replicas, road=road, local_tiles=tiles,
            kernel=kernel, rate=rate, rates=rates,
        )  # fmt: skip
    except ParameterError as exc:
        name = "rates" if exc.name in ("alphas", "betas") else exc.name
        raise FileFormatError(f"{where}.{name}: {exc.reason}") from None
