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
from engine.schema import RING_ROAD, Field

#: The road's fields that only an open road uses (the Parameters dock hides them on a ring); a
#: ring's (engine.schema.RING_ROAD: the light, the slow zone) only a model taking bottlenecks shows.
OPEN_ROAD = ("alpha", "beta", "entry_speed", "on_ramp")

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
        ("road", "road"),
        ("road", "alpha"),
        ("road", "beta"),
        ("road", "entry_speed"),
        ("road", "on_ramp"),
        ("road", "light"),
        ("road", "slow_zone"),
    ),
    "sweep": (
        ("sweep", "kind"),
        ("registry", "model", _MODEL_TIP),
        ("model", "cells"),
        *_BOTH,
        ("sweep", "densities"),
        ("sweep", "vehicles", {"tip": "N1,N2,...; overrides the densities (open road: the start, one count, default 0)"}),
        ("road", "road", {"tip": "a ring (the points: densities) or an open road (the points: its entry or exit rates)"}),
        ("sweep", "alphas"),
        ("sweep", "betas"),
        ("road", "alpha", {"tip": "open road: the entry probability a step while the exit's is swept"}),
        ("road", "beta", {"tip": "open road: the exit probability a step while the entry's is swept"}),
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
        ("road", "road", {"tip": "a ring (each cell a density sweep) or an open road (each cell one run; axes alpha=..., beta=...)"}),
        ("phase", "x_axis"),
        ("phase", "y_axis"),
        ("road", "alpha", {"tip": "open road: the entry probability a step when it is not an axis"}),
        ("road", "beta", {"tip": "open road: the exit probability a step when it is not an axis"}),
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
        elif group == "road" and name in RING_ROAD and not models.get(model_id).bottlenecks:
            continue  # a model that takes no bottleneck shows none (every model runs on an open road)
        elif name in schema and name not in models.get(model_id).fixed:  # a field another model lacks is not shown
            out.append((group, replace(schema[name], **changes[0]) if changes else schema[name]))
    return tuple(out)
