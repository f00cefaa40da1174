"""Which fields each dock shows, in order, with that dock's labels and tips: the app's layout of
the engine's schema (engine.schema's groups, engine.models' fields of each model).

A dock's form is a row of :data:`FORMS`; :func:`form_fields` gives its fields for a model. The
Parameters, Sweep and Phase docks are made from them (vdrgui.docks.form_dock.FormDock, the
Parameters dock), and tests/engine_tests/test_schema.py checks every field of a form against its dock.
"""

from __future__ import annotations

from dataclasses import replace

from engine import models
from engine.models import COMMON_FIELDS, DEFAULT_MODEL
from engine.schema import Field

#: The fields each dock shows, in order, as (group, name) or (group, name, changes): the model's
#: fields are those of the model chosen, ``registry`` is the choice of model (:func:`form_fields`); ``changes`` replace the field's label or tip in that dock alone.
#: ``("model", "*")`` stands for the model's own fields that no other entry names (a zoo model's
#: p_t, headway, ...), in its schema's order.
_BOTH = tuple(("model", name) for name in ("vmax", "p0", "p", "p_by_speed", "*", "init", "v0"))  # in both docks
_MODEL_TIP = {
    "tip": "the traffic cellular automaton (docs/models.md; vdr-tca models). Another model keeps a value "
    "you typed that it takes (p, vmax, ...); a value at the old model's default becomes the new one's"
}
FORMS = {
    "live": (
        ("registry", "model", _MODEL_TIP),
        ("model", "cells"),
        ("model", "density", {"tip": "k = N / K; edits N"}),
        ("model", "vehicles", {"tip": "N <= K; edits k"}),
        *_BOTH,
        ("model", "seed"),
        ("model", "rng"),
        ("live", "transient"),
        ("live", "schedule"),
        ("live", "p_start"),
        ("live", "p_end"),
        ("live", "duration"),
        ("road", "light"),
        ("road", "slow_zone"),
    ),
    "sweep": (
        ("sweep", "kind"),
        ("registry", "model", _MODEL_TIP),
        ("model", "cells"),
        *_BOTH,
        ("sweep", "densities"),
        ("sweep", "vehicles"),
        ("sweep", "families"),
        ("measurement", "transient"),
        ("measurement", "steps"),
        ("sweep", "replicas"),
        ("sweep", "kernel"),
        ("measurement", "segments"),
        ("measurement", "time_gap"),
        ("measurement", "distributions"),
        ("model", "seed", {"label": "Root seed", "tip": "0 <= seed < 2^64; each run's seed is derived from it"}),
        ("model", "rng"),
    ),
    "phase": (
        ("registry", "model", _MODEL_TIP),
        ("model", "cells"),
        *_BOTH[:-2],  # the starts are the branches
        ("model", "v0"),
        ("phase", "x_axis"),
        ("phase", "y_axis"),
        ("phase", "branches"),
        ("sweep", "densities"),
        ("measurement", "transient"),
        ("measurement", "steps"),
        ("sweep", "replicas"),
        ("sweep", "kernel"),
        ("measurement", "segments"),
        ("measurement", "distributions"),
        ("phase", "tolerance"),
        ("model", "seed", {"label": "Root seed", "tip": "0 <= seed < 2^64; each run's seed is derived from it"}),
        ("model", "rng"),
    ),
}


def form_fields(form: str, model_id: str = DEFAULT_MODEL) -> tuple[tuple[str, Field], ...]:
    """The fields the dock ``form`` (``live`` or ``sweep``) shows for ``model_id``, in order, as
    (group, field), with that dock's labels and tips (:data:`FORMS`)."""
    by_group = models.groups(model_id)
    named = {entry[1] for entry in FORMS[form]}
    out = []
    for entry in FORMS[form]:
        group, name, *changes = entry
        schema = by_group[group]
        if name == "*":  # the model's own fields that no entry names
            out += [(group, f) for f in schema if f.name not in named and f.name not in COMMON_FIELDS]
        elif group == "road" and not models.get(model_id).bottlenecks:
            continue  # a model that takes no bottleneck shows none
        elif name in schema and name not in models.get(model_id).fixed:  # a field another model lacks is not shown
            out.append((group, replace(schema[name], **changes[0]) if changes else schema[name]))
    return tuple(out)
