"""Models as plugins: what an installed package declares to add a model to the registry, and how
the declarations are found (docs/models.md, "Writing a model plugin").

A package adds models through the entry-point group ``vdr_tca.models`` (:data:`GROUP`): each entry
point loads a :class:`PluginModel` (or a list of them), which names its model's id, texts and own
parameters (engine.schema ``Field``s, as the zoo's entries take them), the kernel interface it was
written for (``api``: engine.kernels.layout.PLUGIN_API), its rule as a Numba function and its
pure-Python twin. The rule and the twin are named by ``"module:attribute"`` (or given as
objects): they are imported when a run first needs them, so that the entry point's module stays
numpy- and Numba-free (the command line's parser reads every model before numpy loads).

Plugins are discovered once, on the registry's first use (:func:`discover`, thread-safe). A broken
one -- it cannot be imported, it is not a PluginModel, its API version is not this one, its schema
is bad -- is kept out with its name, package and reason (:class:`Skipped`); engine.models.zoo
refuses one whose id is taken. Nothing here raises for a plugin's fault.

Numpy-free; must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

from engine.kernels.layout import PLUGIN_API
from engine.schema import Field

#: The entry-point group through which an installed package adds models.
GROUP = "vdr_tca.models"

#: The fields every model has (engine.models.COMMON_FIELDS): a plugin's own fields take other names.
_COMMON = ("cells", "density", "vehicles", "vmax", "init", "v0", "seed", "rng", "model")


@dataclass(frozen=True)
class Law:
    """An exact law a plugin's model declares, for engine.testing.check_model.

    ``values``: the model's own parameters (and ``vmax``, ``init``) under which the law holds;
    ``flow``: (cells K, vehicles N, vmax) -> the exact stationary flow (vehicles per step, over K)
    that a long run from the model's start must measure, exactly (``exact=True``: a deterministic
    law, checked to 1e-12 once the transient is over) or within 4 standard errors of the replicas.
    """

    name: str
    values: dict
    flow: Callable[[int, int, int], float]
    exact: bool = True


@dataclass(frozen=True)
class PluginModel:
    """One model a plugin adds (what its entry point loads).

    Attributes
    ----------
    api : int
        The kernel interface the rule was written for: engine.kernels.layout.PLUGIN_API (1).
    id, name, title, citation, update
        As the registry's :class:`engine.models.Model`: the id in files and after ``--model``, a
        short name, what it stands for, where it was defined, its update in a sentence.
    own : tuple of engine.schema.Field
        Its own parameters (beyond the common fields), each with its option (``--name``).
    kernel, twin : str or callable
        Its rule as a Numba function of the kernel interface (engine.kernels.plugin) and the rule's
        pure-Python twin (engine.kernels.zoo_naive's form), or ``"module:attribute"`` naming them.
    vector : callable, optional
        Its parameters -> {slot: number}, the rule's parameter vector by slot name; by default
        its own parameters in order (a choice as the index of its value).
    vmax, vmax_hi, cells, cell_m
        The default and largest vmax, the default ring, metres per cell.
    cases : tuple of str
        The names of the rule's cases (the inspector's; API 1 records case 0 for every vehicle).
    provenance : str
        What the rule was checked against.
    laws : tuple of Law
        Exact laws engine.testing.check_model checks.
    """

    api: int
    id: str
    name: str
    title: str
    citation: str
    update: str
    own: tuple = ()
    kernel: str | Callable | None = None
    twin: str | Callable | None = None
    vector: Callable | None = None
    vmax: int = 5
    vmax_hi: int = 30
    cells: int = 300
    cell_m: float = 7.5
    cases: tuple = ("the rule",)
    provenance: str = ""
    laws: tuple = field(default=())

    def slots(self) -> tuple[str, ...]:
        """The names of the rule's parameter vector, in order: its own parameters'."""
        return tuple(f.name for f in self.own)

    def values(self, params) -> dict:
        """The rule's parameter vector of ``params``, by slot name."""
        if self.vector is not None:
            return self.vector(params)
        out = {}
        for f in self.own:
            value = getattr(params, f.name)
            out[f.name] = float(f.choices.index(value)) if f.type == "choice" else float(value)
        return out

    def kernel_rule(self):
        """The rule's Numba function (imported on first use)."""
        return _resolve(self.kernel, "kernel")

    def twin_rule(self):
        """The rule's pure-Python twin (imported on first use)."""
        return _resolve(self.twin, "twin")


def _resolve(target, what: str):
    if callable(target):
        return target
    module, _, attribute = target.partition(":")
    obj = importlib.import_module(module)
    for part in attribute.split("."):
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(f"the plugin's {what} {target!r} is not a function")
    return obj


class Skipped(NamedTuple):
    """A plugin kept out: its entry point's name, its package and why."""

    name: str
    package: str
    reason: str

    def message(self) -> str:
        return f"model plugin {self.name!r} (package {self.package}) skipped: {self.reason}"


class Found(NamedTuple):
    """A plugin's model that passed :func:`problem`: the model and the package that adds it."""

    model: PluginModel
    package: str
    name: str


def problem(model) -> str | None:
    """Why ``model`` (what an entry point loaded) cannot be a model, in a sentence, or None."""
    if not isinstance(model, PluginModel):
        return f"its entry point gives an object of type {type(model).__name__}, not an engine.models.plugins.PluginModel"
    if model.api != PLUGIN_API:
        return (
            f"written for the plugin interface {model.api!r}, this version's is {PLUGIN_API} "
            "(engine.kernels.layout.PLUGIN_API; docs/models.md, 'Writing a model plugin')"
        )
    if not isinstance(model.id, str) or not model.id or any(c.isspace() or c in ",=" for c in model.id):
        return f"its id {model.id!r} is not a word (no spaces, commas or '=')"
    for name in ("name", "title", "citation", "update"):
        if not isinstance(getattr(model, name), str) or not getattr(model, name):
            return f"{name} is not a text"
    if model.kernel is None or model.twin is None:
        return "it names no kernel rule or no twin"
    for target, what in ((model.kernel, "kernel"), (model.twin, "twin")):
        if not callable(target) and not (isinstance(target, str) and ":" in target):
            return f"its {what} {target!r} is neither a function nor 'module:attribute'"
    seen = set()
    for f in model.own:
        if not isinstance(f, Field):
            return f"its own parameter {f!r} is not an engine.schema.Field"
        if f.name in _COMMON or f.name in seen:
            return f"its parameter {f.name!r} is a common one or given twice"
        if not f.option or not f.option.startswith("--"):
            return f"its parameter {f.name!r} has no option (--{f.name.replace('_', '-')})"
        if f.type not in ("int", "probability", "number", "choice"):
            return f"its parameter {f.name!r} is of type {f.type!r}: a plugin's are int, probability, number or choice"
        seen.add(f.name)
    if not isinstance(model.vmax, int) or not 1 <= model.vmax <= model.vmax_hi:
        return f"its vmax {model.vmax!r} is not within 1 .. vmax_hi = {model.vmax_hi!r}"
    return None


_lock = threading.RLock()
_found: tuple | None = None
_busy = False


def discover() -> tuple[tuple[Found, ...], tuple[Skipped, ...]]:
    """The installed plugins' models and the plugins kept out, found once (the entry points of
    :data:`GROUP`, in the order of their names). A plugin that asks for the registry while it is
    loaded sees no plugin."""
    global _found, _busy
    with _lock:
        if _found is None:
            if _busy:
                return (), ()
            _busy = True
            try:
                _found = _discover()
            finally:
                _busy = False
        return _found


def _discover():
    from importlib.metadata import entry_points

    found, skipped = [], []
    try:
        points = sorted(entry_points(group=GROUP), key=lambda ep: ep.name)
    except Exception as exc:  # (a broken distribution's metadata)
        return (), (Skipped("*", "?", f"the entry points could not be read: {exc}"),)
    for ep in points:
        package = getattr(ep.dist, "name", None) or ep.value.partition(":")[0].partition(".")[0]
        try:
            loaded = ep.load()
        except BaseException as exc:  # an import error, or one that exits: the plugin's fault
            if isinstance(exc, KeyboardInterrupt):
                raise
            skipped.append(Skipped(ep.name, package, f"it cannot be loaded ({type(exc).__name__}: {exc})"))
            continue
        for model in loaded if isinstance(loaded, list | tuple) else (loaded,):
            why = problem(model)
            if why:
                skipped.append(Skipped(ep.name, package, why))
            else:
                found.append(Found(model, package, ep.name))
    return tuple(found), tuple(skipped)
