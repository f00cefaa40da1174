"""The model registry: every model the explorer runs, by id (the VDR-TCA first, then the zoo, then
the installed plugins' models: engine.models.plugins, looked for on the registry's first use, so
:data:`MODELS` is a mapping and the model field is :func:`model_field`; ``MODEL_FIELD`` and
``PARAMETER_NAMES`` are made when asked for), and what works across models: look one up (:func:`get`, :func:`of`), convert one model's
parameters to another's (:func:`convert`), the model choice as a field, every spelling of a
parameter's name. The command line (``--model``), the docks, presets, saved sweeps and sidecars
carry a model's id; files written without one are the VDR-TCA's (:data:`DEFAULT_MODEL`).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

from engine.models import zoo
from engine.models.model import Model
from engine.models.vdr import VDR_TCA, ModelParameters
from engine.models.zoo import ZOO, RuleParameters
from engine.schema import (
    CLUSTER,
    COMMAND,
    COMPUTE,
    DETECTORS,
    LIVE,
    MEASUREMENT,
    PHASE,
    ROAD,
    SWEEP,
    VIDEO,
    Field,
    ParameterError,
    Schema,
    shown,
)

_BUILT_IN: dict[str, Model] = {m.id: m for m in (VDR_TCA, *ZOO)}


class _Models(Mapping):
    """Every model by id: the built-in ones, then the installed plugins' (engine.models.plugins),
    which are looked for on the first use, not on import."""

    def _all(self) -> dict[str, Model]:
        return {**_BUILT_IN, **zoo.plugin_models()[0]}

    def __getitem__(self, model_id):
        found = _BUILT_IN.get(model_id) if isinstance(model_id, str) else None
        return found if found is not None else self._all()[model_id]

    def __iter__(self):
        return iter(self._all())

    def __len__(self):
        return len(self._all())

    def __repr__(self):
        return f"MODELS({', '.join(self)})"


#: Every model, by id (a read-only mapping; the plugins' models after the built-in ones).
MODELS: Mapping[str, Model] = _Models()


def skipped_plugins() -> tuple:
    """The plugins kept out of the registry (engine.models.plugins.Skipped: name, package, reason)."""
    return zoo.plugin_models()[1]


def missing_plugin(model_id: str, package: str | None = None) -> str:
    """Why ``model_id`` is not a model here, in a sentence naming the plugin package that adds it
    (``package``, as a file records it) and, if that plugin was kept out, why."""
    for s in skipped_plugins():
        if package and s.package == package:
            return f"model {shown(model_id)} comes from the plugin package {package}, which was skipped: {s.reason}"
    if package:
        return f"model {shown(model_id)} comes from the plugin package {package}, which is not installed here (pip install {package})"
    skipped = "".join(f"; {s.message()}" for s in skipped_plugins())
    return f"unknown model {shown(model_id)}; known: {', '.join(MODELS)}{skipped}"

#: The model of a file or a command that names none.
DEFAULT_MODEL = VDR_TCA.id


def _parameter_names() -> dict[str, str]:
    """Every spelling of a parameter -> its name: the name (``lam``, ``p_t``), the option
    (``--lambda``, ``--p-t``) with or without its dashes, and the option's words joined by ``_``
    (``p_t``), from every model's schema."""
    out: dict[str, str] = {"model": "model"}
    for m in MODELS.values():
        for f in m.fields:
            out.setdefault(f.name, f.name)
        for f in m.fields:
            if f.option:
                word = f.option.lstrip("-")
                for spelling in (f.option, word, word.replace("-", "_")):
                    out.setdefault(spelling, f.name)
    return out


def parameter_name(text: str) -> str:
    """The parameter ``text`` names in any spelling :func:`_parameter_names` knows (``lambda``,
    ``--lambda`` -> ``lam``; ``p-t`` -> ``p_t``), else ``text`` stripped: a family's, an axis's and
    a preset's names, one table from the schema."""
    text = text.strip() if isinstance(text, str) else text
    return _parameter_names_now().get(text, text) if isinstance(text, str) else text


def get(model_id: str) -> Model:
    """The model ``model_id`` (ParameterError naming ``model`` if there is none)."""
    try:
        return MODELS[model_id]
    except (KeyError, TypeError):
        raise ParameterError("model", missing_plugin(model_id)) from None


def of(params) -> Model:
    """The model whose parameters ``params`` are."""
    if not isinstance(params, ModelParameters | RuleParameters):
        raise TypeError(f"not the parameters of a registered model: {type(params).__name__}")
    return get(params.model)


def convert(params, model_id: str):
    """``params`` as ``model_id``'s: the lattice, vehicles, start and seed kept, vmax kept where
    the target's range allows (else its default), parameters of the same name (p, p0) kept, the
    others at the target's defaults."""
    target = get(model_id)
    source = of(params)
    if source is target:
        return params
    fields = target.fields
    values = params.field_values()
    kw = {name: values[name] for name in ("init", "v0", "seed", "rng") if name not in target.fixed}
    if "vmax" in fields and "vmax" not in target.fixed:
        try:
            kw["vmax"] = fields["vmax"].check(params.vmax)
        except ParameterError:
            pass
    for name in _carried(target)[1:]:
        if name in values and values[name] is not None and name in fields:
            kw[name] = values[name]
    return target.create(params.cells, vehicles=params.vehicles, **kw)


def _carried(target) -> tuple[str, ...]:
    """The parameters :func:`convert` carries over to ``target`` from another model's values
    (vmax first), where both have them."""
    return ("vmax", *(target.own if target.parameters is RuleParameters else ("p0", "p")))


def own_defaults(params, model_id: str, given=()) -> dict:
    """What ``model_id`` runs with instead of ``params``' values, when ``params`` (another
    model's) are converted to it and only the parameters named in ``given`` are the user's: the
    target's default for each parameter :func:`convert` would carry over that is not in
    ``given`` (a family over models, ``model=stca,bjh``, runs each model at its own p, not at
    the base model's default or a preset's). Nothing when ``model_id`` is ``params``' own model
    (its values are the ones shown)."""
    target = get(model_id)
    if of(params) is target:
        return {}
    values = params.field_values()
    return {
        name: target.fields[name].default
        for name in _carried(target)
        if name in target.fields
        and name not in target.fixed
        and name in values
        and name not in given
        and values[name] != target.fields[name].default  # (the same either way: no change)
    }


def model_field() -> Field:
    """The choice of model, a field of its own in the docks and on the command line: every
    registered model (the plugins' marked so in their labels)."""
    every = tuple(MODELS.values())
    return _model_field(tuple(m.id for m in every), every)


@lru_cache(maxsize=4)
def _model_field(ids, every) -> Field:
    return Field(
        "model",
        "Model",
        "choice",
        DEFAULT_MODEL,
        choices=ids,
        choice_labels=tuple(m.name + (" (plugin)" if m.plugin else "") for m in every),
        option="--model",
        tip="the traffic cellular automaton: " + "; ".join(f"{m.id}: {m.title}" for m in every),
    )


def __getattr__(name):  # MODEL_FIELD and PARAMETER_NAMES: made when first asked for (the plugins')
    if name == "MODEL_FIELD":
        return model_field()
    if name == "PARAMETER_NAMES":
        return _parameter_names_now()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def groups(model_id: str = DEFAULT_MODEL) -> dict[str, Schema]:
    """The schema's groups (engine.schema.GROUPS), the ``model`` group being ``model_id``'s fields."""
    return {
        "registry": Schema([model_field()]),
        "model": get(model_id).fields,
        "measurement": MEASUREMENT,
        "sweep": SWEEP,
        "live": LIVE,
        "command": COMMAND,
        "detectors": DETECTORS,
        "road": ROAD,
        "video": VIDEO,
        "phase": PHASE,
        "cluster": CLUSTER,
        "compute": COMPUTE,
    }


def _parameter_names_now() -> dict[str, str]:
    """Every spelling of a parameter -> its name (:func:`parameter_name`), for the models now registered."""
    return _parameter_names_of(tuple(MODELS))


@lru_cache(maxsize=4)
def _parameter_names_of(ids) -> dict[str, str]:
    return _parameter_names()


def check_road(road, params) -> None:
    """Raise ParameterError ('light', 'slow_zone', 'on_ramp' ...) for a road
    (engine.models.road.Road, or None) that does not fit ``params``: a bottleneck on a model that
    takes none (the light and the slow zone act on the gap), or off its road (:meth:`Road.check`).
    Every model runs on an open road (engine.kernels.open)."""
    if road is None:
        return
    model = of(params)
    if model.plugin is not None and getattr(road, "open", False):
        raise ParameterError(
            "road", f"{model.id} (a plugin's model, from {model.package}) runs on a ring only: plugins' rules have no open-road step"
        )
    if road.bottlenecks and not model.bottlenecks:
        which = "light" if road.light is not None else "slow_zone"
        takers = ", ".join(m.id for m in MODELS.values() if m.bottlenecks)
        raise ParameterError(which, f"{model.id} takes no bottleneck (the light and slow zone act on the gap: {takers})")
    road.check(params)


def road_from_texts(light: str, zone: str, params, **open_road):
    """The road the texts of ``--light`` and ``--slow-zone`` (or the dock's fields) and the open
    road's values (``road``, ``alpha``, ``beta``, ``entry_speed``, ``on_ramp``:
    engine.models.road.parse_road) give, checked against ``params`` (:func:`check_road`); None
    for a plain ring."""
    from engine.models.road import parse_road  # numpy: loaded when a road is asked for

    road = parse_road(light, zone, **open_road)
    check_road(road, params)
    return road


def road_options(args) -> dict:
    """The open road's values of parsed options (the ROAD schema's fields), for :func:`road_from_texts`."""
    return {name: getattr(args, name) for name in ("road", "alpha", "beta", "entry_speed", "on_ramp")}
