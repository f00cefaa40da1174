"""VDR-TCA engine: the velocity dependent randomization traffic cellular automaton and its zoo,
headless. Never imports Qt, pyqtgraph or vdrgui.

The public API, for scripts, notebooks and the app (``from engine import run, ModelParameters``)::

    ModelParameters, RuleParameters, NoiseRamp   a model's parameters (engine.models)
    models                                       the model registry: models.get("stca").create(...)
    Measurement                                  how a run is measured (engine.measure.measurement)
    ParameterError                               a refused value, naming its parameter (engine.schema)
    Kind                                         what an experiment produces (engine.kinds)
    run, RunResult, Cancelled                    one run (engine.runs)
    Simulation                                   a lattice in time, step by step (engine.simulation)
    SweepSpec, SweepResult, run_sweep            density sweeps (engine.sweep)
    experiments                                  the paper's figures (engine.experiments)
    lab                                          the notebook API: lab.sweep(...), lab.run(...), labelled results
    warm_up()                                    compile (or load) every kernel ahead of use

The rooms, one concern each (each room's ``__init__`` lists its modules)::

    schema        Field, Schema, ParameterError: every value a person sets, its range and option
    kinds, units  what an experiment produces; lattice <-> real units
    models/       what a model is: the registry, the VDR-TCA, the zoo, plugins' models, the road
                  (numpy-free but the road)
    kernels/      the Numba kernels and their pure-Python twins (private: validated input only)
    measure/      what a run measures: Measurement, observables, detectors, curve analysis, diagrams
    render/       pictures without Qt (the colour table, the ring road as a circle)
    simulation    Simulation: a lattice in time, chunked stepping, history, rewind
    runs          run(): a transient, then a measured window, cancellable
    ensemble/     64 runs in the bits of one machine word: the bit-sliced kernel, its twin, a word of runs
    oracle/       exact answers for tiny rings: a model's Markov chain enumerated from its twin's rules
    sweep/        many runs: density sweeps (spec, result, runner, progress) and phase diagrams
    experiments   the paper's figures and the zoo's, as named tables
    testing       check_model: the shipped checker a model plugin's tests run (docs/models.md)
    compute/      where runs happen: threads, Dask, the app's worker process, batch clusters
    files/        every file in and out: strict reading, tables, sidecars, atomic writing, saved
                  sweeps, presets, videos, bundles
    cli/          the ``vdr-tca`` command
    lab/          the notebook face: the command's options as keywords, results as labelled data

The kernels (``engine.kernels.vdr``) assume validated input and are reached through
:class:`Simulation`, :func:`run` and :func:`run_sweep`; their twins are for checking, not for use
(an import-linter contract keeps the app off both). Names are loaded on first use, so ``import
engine`` stays cheap (the command line handles Ctrl-C before numpy and numba load).
"""

from __future__ import annotations

import _signal  # the C module: ``signal`` itself takes a millisecond (its enums), a window for a Ctrl-C
import os as _os
import sys as _sys


def _interrupted_early(signum, frame):
    """Ctrl-C while ``vdr-tca`` loads, before its ``main()`` runs: one line and exit 130 (nothing
    to clean up yet). Installed here, the first of the program's code that runs."""
    _os.write(2, b"vdr-tca: error: interrupted; no output written\n")
    _os._exit(130)


def _is_vdr_tca() -> bool:
    """Whether this process is the ``vdr-tca`` program (its script, ``python -m engine`` or
    ``python -m engine.cli``)."""
    name = _os.path.basename(_sys.argv[0]) if _sys.argv and _sys.argv[0] else ""
    argv = getattr(_sys, "orig_argv", None) or _sys.argv
    return name in ("vdr-tca", "vdr-tca.exe") or any(
        a == "-m" and b in ("engine", "engine.cli") for a, b in zip(argv, argv[1:], strict=False)
    )


if _is_vdr_tca() and _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
    _signal.signal(_signal.SIGINT, _interrupted_early)

import importlib  # noqa: E402

__version__ = "0.11.0"

#: Public name -> the module that defines it.
_API = {
    "ModelParameters": "engine.models",
    "Measurement": "engine.measure.measurement",
    "NoiseRamp": "engine.models",
    "RuleParameters": "engine.models",
    "ParameterError": "engine.schema",
    "Kind": "engine.kinds",
    "run": "engine.runs",
    "RunResult": "engine.runs",
    "Cancelled": "engine.runs",
    "Simulation": "engine.simulation",
    "SweepSpec": "engine.sweep.spec",
    "SweepResult": "engine.sweep.result",
    "run_sweep": "engine.sweep.runner",
}
_MODULES = ("models", "experiments", "lab")

__all__ = ["__version__", "warm_up", *_API, *_MODULES]


def warm_up(zoo: bool = True) -> None:
    """Compile (or load from Numba's cache) every kernel the engine runs, on tiny inputs, so that
    no later call waits for a compile: the VDR-TCA's, the time-space diagram's and (``zoo``) the
    other models' (engine.kernels.zoo). Safe from any thread; the first time takes seconds for the
    VDR-TCA and about half a minute for the zoo, a cached load well under a second."""
    from engine.kernels import vdr
    from engine.measure import diagram

    vdr.warm_up()
    diagram.warm_up()
    if zoo:
        from engine.kernels import zoo as zoo_kernels

        zoo_kernels.warm_up()


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    if name in _MODULES:
        return importlib.import_module(f"engine.{name}")
    raise AttributeError(f"module 'engine' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
