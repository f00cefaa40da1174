"""The kernel interface of a model plugin's rule, version 1 (engine.kernels.layout.PLUGIN_API), and
the driver made for each plugin's rule (docs/models.md, "Writing a model plugin").

A plugin's rule is a Numba function of one vehicle of a parallel update::

    @numba.njit(nogil=True, cache=True)
    def rule(i, v, g, v_lead, g_lead, aux, vmax, prm, noise, n):
        ...
        return new_speed

``i`` the vehicle (0 .. n - 1, ring order), ``v`` its speed and ``g`` its gap (the empty cells ahead)
at t, ``v_lead`` and ``g_lead`` its leader's (its own for a lone vehicle), ``aux`` (int32[n]) one
integer of state per vehicle, which the rule may read and write at ``aux[i]`` only (zero at the
start), ``vmax``, ``prm`` (a tuple of floats, the model's parameter vector in the order of its
slots: engine.models.plugins.PluginModel; ``(0.0,)`` for a model without parameters), ``noise`` the step's random stream (opaque: only for
:func:`uniform`) and ``n`` the number of vehicles. It returns the new speed, an integer in
0 .. min(g, vmax) for a collision-free model; every vehicle moves by its new speed once all are
known. The d-th uniform the rule draws for vehicle i is ``uniform(noise, i, d)``: draw number
``d n + i`` of the step in the run's stream, as every zoo model draws (engine.kernels.zoo), in
[0, 1), so ``uniform(noise, i, 0) < p`` fires with probability p (p = 0 never, p = 1 always). The
pure-Python twin has the same arguments but ``xi`` (a function: ``xi(i, d)`` is that uniform) in
place of ``noise`` and ``prm`` a dict by slot name, as engine.kernels.zoo_naive's rules.

The driver: :func:`advance_for` makes, once per rule, a copy of engine.kernels.zoo.advance whose step
is the plugin's (:func:`_step_template`: the hot path with the fast stream and no record compiled
apart, as the zoo's; :func:`_vehicles_template`: the vehicles' loop calling the rule), so a
plugin's model is measured as every zoo model is. Numba's cache keeps the three copies: each is
named after the rule and a hash of its code, so a changed rule compiles anew, and each
calls the next as a global function. Numba cannot cache a function that takes another as an
argument (the argument's type holds the dispatcher's identity, new in every process: numba 0.68
writes a new cache file on every run) nor one that passes a function on as a value (a "dynamic
global"), hence the copies. As for any Numba cache, a change in a helper the rule calls from
another module is not seen: delete the copies (``engine/kernels/__pycache__/*plugin_*``).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import hashlib
import re
import threading
import types as pytypes

import numpy as np
from numba import njit
from numba.core.dispatcher import Dispatcher
from numba.np.unsafe.ndarray import to_fixed_tuple

from engine.kernels import zoo
from engine.kernels.layout import PLUGIN_API
from engine.kernels.vdr import STREAM_FAST, step_keys


@njit(nogil=True, cache=True, inline="always")
def uniform(noise, i, d):
    """The d-th uniform (in [0, 1)) vehicle ``i``'s rule draws in this step: draw d n + i."""
    stream, key, k1, k2, t, n = noise
    return np.float64(zoo._bits(stream, key, k1, k2, t, d * n + i)) / zoo._scale(stream)


def _vehicles_template(x, v, aux, g, dist, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out):
    """Every vehicle's new speed from state t by the plugin's rule ``RULE`` (a global of each
    copy; ``dist`` holds them), then the moves."""
    n = x.shape[0]
    noise = (stream, key, k1, k2, t, n)
    # The parameters as a tuple of SLOTS numbers (a global of each copy): read from an array in the
    # loop they could alias the speeds written, which kept LLVM from vectorising it (40 times slower).
    p = to_fixed_tuple(prm, SLOTS)  # noqa: F821
    for i in range(n):
        lead = i + 1 if i < n - 1 else 0
        dist[i] = RULE(i, v[i], g[i], v[lead], g[lead], aux, vmax, p, noise, n)  # noqa: F821
    for i in range(n):
        zoo._record(detail, xi_out, i, g[i], dist[i], 0, False, np.uint64(0), stream)
        v[i] = dist[i]
    zoo._move_all(x, v, ncells)


def _step_template(rule, x, v, aux, g, dist, ncells, length, vmax, prm, stream, key, t, detail, xi_out):
    """engine.kernels.zoo._step for the plugin's rule (``_vehicles``: each copy's own)."""
    k1, k2 = step_keys(key, t)
    if detail.shape[0] > 0:
        _vehicles(x, v, aux, g, dist, ncells, vmax, prm, stream, key, k1, k2, t, detail, xi_out)  # noqa: F821
    elif stream == STREAM_FAST:  # the hot path
        _vehicles(x, v, aux, g, dist, ncells, vmax, prm, None, key, k1, k2, t, None, None)  # noqa: F821
    else:
        _vehicles(x, v, aux, g, dist, ncells, vmax, prm, stream, key, k1, k2, t, None, None)  # noqa: F821


def _copy(func, namespace: dict, qualname: str):
    """``func`` with other globals and its own name (Numba's cache files are named after it)."""
    out = pytypes.FunctionType(func.__code__, namespace, qualname.rpartition(".")[2], func.__defaults__)
    out.__qualname__ = qualname
    out.__module__ = func.__module__
    out.__doc__ = func.__doc__
    return out


def _code_text(code) -> str:
    """What a function's code does, without where its file is (an installed copy of a rule is the
    same rule): its bytecode, names and constants, nested code the same way."""
    consts = ",".join(_code_text(c) if isinstance(c, pytypes.CodeType) else repr(c) for c in code.co_consts)
    return f"{code.co_code.hex()}|{code.co_names}|{code.co_varnames}|{consts}"


def tag(rule, slots: int) -> str:
    """The copies' name for ``rule`` with ``slots`` parameters: its name as a word and a hash of its
    module, its name, its code (:func:`_code_text`), ``slots`` and this interface's version (models
    that share a rule share its driver)."""
    func = rule.py_func if isinstance(rule, Dispatcher) else rule
    text = f"{func.__module__}:{func.__qualname__}:{PLUGIN_API}:{slots}:{_code_text(func.__code__)}"
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    return f"plugin_{re.sub(r'[^0-9A-Za-z_]', '_', func.__name__)}_{digest}"


_lock = threading.Lock()
_drivers: dict[str, object] = {}


def advance_for(rule, slots: int):
    """The driver of ``rule`` (a plugin's Numba rule, or a Python function, which is compiled
    here) for a parameter vector of ``slots`` numbers (at least 1: engine.simulation.rule_vector
    gives a model without parameters one 0): engine.kernels.zoo.advance's arguments and
    measurements, made once per rule."""
    if not isinstance(rule, Dispatcher):
        rule = njit(nogil=True)(rule)
    slots = max(int(slots), 1)
    name = tag(rule, slots)
    with _lock:
        driver = _drivers.get(name)
        if driver is None:
            # Three copies, each calling the next as a global (a rule passed as an argument would
            # make its caller uncacheable: a dispatcher as a value is a dynamic global to Numba).
            # The rule inlined into the vehicles' loop (Numba's own inlining: a call into another
            # compiled library is never inlined by LLVM, and cost 25 times the STCA's speed).
            inlined = njit(nogil=True, inline="always")(rule.py_func)
            vehicles = njit(nogil=True, cache=True)(
                _copy(_vehicles_template, {**globals(), "RULE": inlined, "SLOTS": slots}, f"_vehicles_{name}")
            )
            step = njit(nogil=True, cache=True)(
                _copy(_step_template, {**globals(), "_vehicles": vehicles}, f"_step_{name}")
            )
            driver = njit(nogil=True, cache=True)(
                _copy(zoo.advance.py_func, {**vars(zoo), "_step": step}, f"advance_{name}")
            )
            _drivers[name] = driver
        return driver
