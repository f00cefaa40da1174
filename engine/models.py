"""The model registry: the traffic cellular automata the explorer runs, by id.

A :class:`Model` is its parameter schema (:mod:`engine.schema` fields), the class that validates
and holds its parameters, the module of its rules kernels, the module of its pure-Python twin
(the slow, obviously correct step the kernels are checked against bit for bit), and what a
person needs to know of it: name, citation, update scheme, cell length and time step. The
command line (``--model``), the docks, presets, saved sweeps and sidecars carry a model's id;
files written without one are the VDR-TCA's (:data:`DEFAULT_MODEL`).

The VDR-TCA is the first entry; the model zoo adds its entries here.

Must not import Qt, pyqtgraph or vdrgui; the kernels (numba) are imported only when asked for
(:meth:`Model.kernel_module`), so that reading the registry is cheap.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, replace
from types import ModuleType

from . import units
from .parameters import MODEL_FIELDS, ModelParameters
from .schema import COMMAND, FORMS, LIVE, MEASUREMENT, SWEEP, Field, ParameterError, Schema, shown


@dataclass(frozen=True)
class Model:
    """One traffic cellular automaton.

    Attributes
    ----------
    id : str
        Its id in files and on the command line (``vdr-tca``).
    name, title : str
        Its short name (``VDR-TCA``) and what the name stands for.
    citation : str
        Where it was defined.
    update : str
        Its update scheme, in a sentence.
    cell_length_m, time_step_s : float
        ΔX and ΔT: metres per cell, seconds per step.
    fields : Schema
        Its parameters (the ``model`` group of :mod:`engine.schema`).
    parameters : type
        The frozen class that validates and holds them (``create(...)`` builds it the way a
        person states them).
    kernels, naive : str
        The modules of its rules kernels and of its pure-Python twin.
    """

    id: str
    name: str
    title: str
    citation: str
    update: str
    cell_length_m: float
    time_step_s: float
    fields: Schema
    parameters: type
    kernels: str
    naive: str

    def kernel_module(self) -> ModuleType:
        """The module of its rules kernels (imports numba)."""
        return importlib.import_module(self.kernels)

    def naive_module(self) -> ModuleType:
        """The module of its pure-Python twin."""
        return importlib.import_module(self.naive)


VDR_TCA = Model(
    id="vdr-tca",
    name="VDR-TCA",
    title="velocity dependent randomization traffic cellular automaton",
    citation=(
        "S. Maerivoet and B. De Moor, Advancing density waves and phase transitions in a velocity "
        "dependent randomization traffic cellular automaton, Phys. Rev. E 70, 016101 (2004), "
        "arXiv:cond-mat/0304126"
    ),
    update=(
        "synchronous (parallel) update of every vehicle: R1 picks the noise p' from the previous "
        "speed (p0 when stopped, p otherwise), R2 accelerates by one and brakes to the gap, R3 "
        "slows by one with probability p', R4 moves"
    ),
    cell_length_m=units.CELL_LENGTH_M,
    time_step_s=units.TIME_STEP_S,
    fields=MODEL_FIELDS,
    parameters=ModelParameters,
    kernels="engine.kernels",
    naive="engine.naive",
)

#: Every model, by id.
MODELS: dict[str, Model] = {m.id: m for m in (VDR_TCA,)}

#: The model of a file or a command that names none.
DEFAULT_MODEL = VDR_TCA.id


def get(model_id: str) -> Model:
    """The model ``model_id`` (ParameterError naming ``model`` if there is none)."""
    try:
        return MODELS[model_id]
    except (KeyError, TypeError):
        raise ParameterError(
            "model", f"unknown model {shown(model_id)}; known: {', '.join(MODELS)}"
        ) from None


def of(params) -> Model:
    """The model whose parameters ``params`` are."""
    for m in MODELS.values():
        if isinstance(params, m.parameters):
            return m
    raise TypeError(f"not the parameters of a registered model: {type(params).__name__}")


#: The choice of model: a field of its own in the docks and on the command line.
MODEL_FIELD = Field(
    "model",
    "Model",
    "choice",
    DEFAULT_MODEL,
    choices=tuple(MODELS),
    choice_labels=tuple(m.name for m in MODELS.values()),
    option="--model",
    tip="the traffic cellular automaton: " + "; ".join(f"{m.id}: {m.title}" for m in MODELS.values()),
)


def groups(model_id: str = DEFAULT_MODEL) -> dict[str, Schema]:
    """The schema's groups (engine.schema.GROUPS), the ``model`` group being ``model_id``'s fields."""
    return {
        "registry": Schema([MODEL_FIELD]),
        "model": get(model_id).fields,
        "measurement": MEASUREMENT,
        "sweep": SWEEP,
        "live": LIVE,
        "command": COMMAND,
    }


def form_fields(form: str, model_id: str = DEFAULT_MODEL) -> tuple[tuple[str, Field], ...]:
    """The fields the dock ``form`` (``live`` or ``sweep``) shows for ``model_id``, in order, as
    (group, field), with that dock's labels and tips (engine.schema.FORMS)."""
    by_group = groups(model_id)
    out = []
    for entry in FORMS[form]:
        group, name, *changes = entry
        schema = by_group[group]
        if name in schema:  # a field another model lacks is not shown for this one
            out.append((group, replace(schema[name], **changes[0]) if changes else schema[name]))
    return tuple(out)
