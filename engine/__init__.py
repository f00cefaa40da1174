"""VDR-TCA engine: the velocity dependent randomization traffic cellular automaton, headless.

The public API, for scripts, notebooks and the app (``from engine import run, ModelParameters``)::

    ModelParameters, Measurement, NoiseRamp    the parameters (engine.parameters)
    ParameterError                             a refused value, naming its parameter (engine.schema)
    RuleParameters                             the parameters of every other model (engine.parameters)
    models                                     the model registry: models.get("stca").create(...), MODELS
    Kind                                       what an experiment produces (engine.kinds)
    run, RunResult, Cancelled                  one run (engine.runs)
    Simulation                                 a lattice in time, step by step (engine.simulation)
    SweepSpec, SweepResult, run_sweep          density sweeps (engine.sweep)
    experiments                                the paper's figures (engine.experiments)
    warm_up()                                  compile (or load) every kernel ahead of use

The modules behind them are public too (their docstrings say what each owns), except
``engine.kernels`` and ``engine.rules``: the Numba kernels assume validated input and are reached
through :class:`Simulation`, :func:`run` and :func:`run_sweep`; and ``engine.naive`` and
``engine.rules_naive``, the slow twins the tests check the kernels against, are for checking,
not for use (an import-linter contract keeps the app off them). Names are loaded on first use, so ``import engine`` stays cheap (the command line
handles Ctrl-C before numpy and numba load).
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
    """Whether this process is the ``vdr-tca`` program (its script, or ``python -m engine.cli``)."""
    name = _os.path.basename(_sys.argv[0]) if _sys.argv and _sys.argv[0] else ""
    argv = getattr(_sys, "orig_argv", None) or _sys.argv
    return name in ("vdr-tca", "vdr-tca.exe") or any(
        a == "-m" and b == "engine.cli" for a, b in zip(argv, argv[1:], strict=False)
    )


if _is_vdr_tca() and _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
    _signal.signal(_signal.SIGINT, _interrupted_early)

import importlib  # noqa: E402

__version__ = "0.7.1"

#: Public name -> the module that defines it.
_API = {
    "ModelParameters": "engine.parameters",
    "Measurement": "engine.parameters",
    "NoiseRamp": "engine.parameters",
    "RuleParameters": "engine.parameters",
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
_MODULES = ("models", "experiments")

__all__ = ["__version__", "warm_up", *_API, *_MODULES]


def warm_up(zoo: bool = True) -> None:
    """Compile (or load from Numba's cache) every kernel the engine runs, on tiny inputs, so that
    no later call waits for a compile: the VDR-TCA's, the time-space diagram's and (``zoo``) the
    other models' (engine.rules). Safe from any thread; the first time takes seconds for the
    VDR-TCA and about half a minute for the zoo, a cached load well under a second."""
    from . import diagram, kernels

    kernels.warm_up()
    diagram.warm_up()
    if zoo:
        from . import rules

        rules.warm_up()


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    if name in _MODULES:
        return importlib.import_module(f"engine.{name}")
    raise AttributeError(f"module 'engine' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
