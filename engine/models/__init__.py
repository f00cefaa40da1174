"""What a model is: the registry of traffic cellular automata, their parameters and the road.

    model       Model (one entry of the registry), COMMON (the fields every model has), vehicles_for_density
    vdr         the VDR-TCA: MODEL_FIELDS, NoiseRamp, ModelParameters, its entry VDR_TCA
    zoo         every other model (docs/models.md): RuleParameters and the entries ZOO
    registry    MODELS, DEFAULT_MODEL, get, of, convert, own_defaults, check_road, the model field,
                the plugins kept out (skipped_plugins)
    plugins     models as plugins: PluginModel, Law, the entry-point group, discover
    road        the bottlenecks: TrafficLight, SlowZone, Road, parse_road (loads numpy)

This face re-exports every name of ``model``, ``vdr``, ``zoo`` and ``registry``
(``models.get("stca")``, ``from engine.models import ModelParameters``), not the road's: they
are numpy-free (the command line's parser reads them), the road is not
(``from engine.models.road import Road``).
"""

from __future__ import annotations

from engine.models.model import (
    COMMON,
    COMMON_FIELDS,
    INITIAL_CONDITION_LABELS,
    INITIAL_CONDITIONS,
    INITIAL_SPEEDS,
    MAX_SEED,
    MAX_VMAX,
    NOISE_STREAMS,
    Model,
    vehicles_for_density,
)
from engine.models.registry import (
    DEFAULT_MODEL,
    MODELS,
    check_road,
    convert,
    get,
    groups,
    missing_plugin,
    model_field,
    of,
    own_defaults,
    parameter_name,
    road_from_texts,
    road_options,
    skipped_plugins,
)
from engine.models.vdr import MODEL_FIELDS, VDR_TCA, ModelParameters, NoiseRamp
from engine.models.zoo import ZOO, RuleParameters


def __getattr__(name):  # the model field and the parameters' spellings: made on first use (the plugins')
    if name in ("MODEL_FIELD", "PARAMETER_NAMES"):
        from engine.models import registry

        return getattr(registry, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "COMMON",
    "COMMON_FIELDS",
    "DEFAULT_MODEL",
    "INITIAL_CONDITIONS",
    "INITIAL_CONDITION_LABELS",
    "INITIAL_SPEEDS",
    "MAX_SEED",
    "MAX_VMAX",
    "MODELS",
    "MODEL_FIELD",
    "MODEL_FIELDS",
    "NOISE_STREAMS",
    "PARAMETER_NAMES",
    "VDR_TCA",
    "ZOO",
    "Model",
    "ModelParameters",
    "NoiseRamp",
    "RuleParameters",
    "check_road",
    "convert",
    "get",
    "groups",
    "missing_plugin",
    "model_field",
    "of",
    "own_defaults",
    "parameter_name",
    "road_from_texts",
    "road_options",
    "skipped_plugins",
    "vehicles_for_density",
]

