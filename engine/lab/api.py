"""The notebook API's functions: :func:`sweep`, :func:`histograms`, :func:`run`, :func:`phase`,
:func:`experiment` and :func:`models`. Each takes the command line's options as keywords by their
schema names (``p0=0.2``, ``densities="0.05:0.6:12"``, ``replicas=4``), builds the spec through
the command's own parser and builder (engine.lab.options, engine.cli), runs it on the command's
backend and returns a result object (engine.lab.results) with its sidecar: the same numbers as
``vdr-tca`` for the same options, by construction.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import argparse
from functools import cache

from engine.lab.options import Options, _is_list, _Naming, family_items, option_text
from engine.lab.progress import Bar
from engine.lab.results import Experiment, Phase, Run, Sweep
from engine.schema import ParameterError, shown


@cache
def _options(command: str) -> Options:
    return Options(command)


def keywords(command: str) -> tuple[str, ...]:
    """The keywords ``lab.<command>`` takes (``run``, ``sweep``, ``histograms``, ``phase``): its
    options' schema names."""
    from engine.lab.options import _NOT_KEYWORDS

    if command not in _NOT_KEYWORDS:
        raise ParameterError("command", f"one of {', '.join(_NOT_KEYWORDS)}, got {shown(command)}")
    return _options(command).keywords


def _model_keyword(options: Options, model, kw: dict) -> dict:
    """The model (an id, or for a sweep a list of ids: a family over models) among the keywords."""
    if model is None:
        return kw
    if _is_list(model):
        if "families" not in options.actions:
            raise ParameterError("model", f"one model's id, got {shown(model)}")
        return {**kw, "families": [*_families(kw.get("families")), f"model={option_text(model)}"]}
    return {"model": model, **kw}


def _families(value) -> list:
    return [] if value is None else family_items(value)


def _backend(options: Options, args):
    """The command's compute backend (threads, a local Dask cluster, a scheduler), opened."""
    from engine.cli.options import backend_options, make_backend

    with options.naming():
        return make_backend(backend_options(args))


def _run_sweep(options: Options, spec, args, label: str, progress):
    """Run a sweep spec on the backend the options ask for, with a progress bar; the result with
    where it ran (``result.backend``), as ``vdr-tca phase`` keeps it."""
    bar = Bar(label, progress)  # (a bad progress= before the backend starts)
    backend = _backend(options, args)
    with backend, bar:
        result = backend.run(spec, progress=bar)
        threads, where = backend.threads, backend.describe()
    result.backend = {**where, "threads": threads}
    return result, threads, where


def sweep(model=None, *, progress=None, **options) -> Sweep:
    """A density sweep, as ``vdr-tca sweep`` runs it: the same options as keywords, the same numbers.

    Parameters
    ----------
    model : str or list of str, optional
        The model's id (``vdr-tca models``; default the VDR-TCA), or a list of ids: one curve per
        model, each at its own defaults (as ``--family model=stca,bjh``).
    progress : bool, optional
        A progress bar (tqdm): by default when the session is interactive (a notebook, a
        terminal); True always, False never.
    **options
        Any option of ``vdr-tca sweep`` by its schema name: the points (``densities`` as
        ``"START:STOP:COUNT"``, a list or an array of densities; or ``vehicles``; on an open road
        ``alphas`` or ``betas``), ``replicas``, ``seed``, a model's parameters (``p0``, ``p``,
        ``vmax``, ``cells`` ...: a list of values makes a family, ``p=[0.1, 0.5]`` as
        ``--family p=0.1,0.5``), ``families`` (``"p=0.1,0.5"``, a list of such, or a dict),
        the measurement (``transient``, ``steps``, ``distributions=False`` ...), the road
        (``road="open"``, ``alpha``, ``beta``, ``light``, ``slow_zone`` ...), ``local_tiles``,
        ``kernel``, and where it runs (``threads``, ``local_cluster``, ``scheduler``).

    Returns
    -------
    Sweep
        Its ``result`` (a ``SweepResult``), ``to_pandas()``, ``to_xarray()``, ``save()``, ``plot()``.

    Raises
    ------
    ParameterError
        A refused value or an unknown keyword, named by its keyword (``p0``), as ``vdr-tca`` refuses it.
    """
    return _sweep("sweep", model, progress, options)


def histograms(model=None, *, progress=None, **options) -> Sweep:
    """A sweep's speed, space-gap and time-gap distributions per density, as ``vdr-tca
    histograms`` runs it: :func:`sweep`'s keywords (the distributions measured); its
    ``to_pandas()`` gives the distributions' table by default.

    Parameters
    ----------
    model : str or list of str, optional
        As for :func:`sweep`.
    progress : bool, optional
        As for :func:`sweep`.
    **options
        As for :func:`sweep` (``distributions=False`` is refused: they are what it measures).

    Returns
    -------
    Sweep
    """
    return _sweep("histograms", model, progress, options)


def _sweep(command: str, model, progress, kw: dict) -> Sweep:
    from engine.cli.sweep import derived_sidecar, sweep_spec
    from engine.files.tables import sweep_sidecar

    options = _options(command)
    args, argv = options.parse(_model_keyword(options, model, kw))
    with options.naming():
        if command == "histograms" and not args.distributions:
            raise ParameterError("distributions", "the histograms are the distributions")
        spec = sweep_spec(args)
        if command == "histograms" and spec.open:
            raise ParameterError("road", "histograms are a ring's so far (an open road's sweep: lab.sweep)")
    result, threads, where = _run_sweep(options, spec, args, command, progress)
    line = options.command_line(argv)
    sidecar = sweep_sidecar(result, line, threads, command, backend=where)
    if command == "sweep":
        sidecar.update(derived_sidecar(result))
    return Sweep(result, spec, sidecar, line, histograms=command == "histograms")


def phase(model=None, *, x, y, progress=None, **options) -> Phase:
    """A phase diagram, as ``vdr-tca phase`` computes it: a density sweep per cell of a grid over
    two parameters, reduced to capacity, capacity drop, hysteresis, wave speed and transitions
    (on an open road: the current, densities and phases).

    Parameters
    ----------
    model : str, optional
        The model's id (default the VDR-TCA).
    x, y : str or tuple
        The axes: ``"p0=0:1:11"``, ``"p0=0.1,0.2,0.5"``, or a tuple ``("p0", 0, 1, 11)`` (start,
        stop, count, inclusive) or ``("p0", [0.1, 0.2, 0.5])``.
    progress : bool, optional
        As for :func:`sweep`.
    **options
        Any option of ``vdr-tca phase`` by its schema name: ``densities`` (or ``vehicles``),
        ``branches``, ``tolerance``, ``replicas``, a model's parameters, the measurement, the
        road, ``kernel``, ``threads`` ...

    Returns
    -------
    Phase
    """
    from engine.cli.phase import phase_spec
    from engine.files.phase import phase_sidecar
    from engine.sweep.phase import PhaseMaps

    opts = _options("phase")
    kw = {**_model_keyword(opts, model, options), "x": _axis_text(x, "x"), "y": _axis_text(y, "y")}
    args, argv = opts.parse(kw)
    with opts.naming():
        spec = phase_spec(args)
    result, threads, where = _run_sweep(opts, spec.sweep, args, "phase", progress)
    maps = PhaseMaps(spec, result)
    line = opts.command_line(argv)
    return Phase(maps, spec, phase_sidecar(spec, maps, line, threads, backend=where), line)


def _axis_text(axis, name: str) -> str:
    """An axis keyword as ``--x`` / ``--y`` text: ``"p0=0:1:11"`` as it is; ``("p0", 0, 1, 11)``
    as ``p0=0:1:11``; ``("p0", [values])`` as ``p0=V1,V2,...``."""
    if isinstance(axis, str):
        return axis
    if isinstance(axis, tuple | list) and axis and isinstance(axis[0], str):
        rest = list(axis[1:])
        if len(rest) == 1 and _is_list(rest[0]):
            return f"{axis[0]}={option_text(rest[0])}"
        if len(rest) == 3:
            return f"{axis[0]}=" + ":".join(option_text(v) for v in rest)
    raise ParameterError(
        name, f"expected 'NAME=START:STOP:COUNT', (NAME, START, STOP, COUNT) or (NAME, [V1, V2, ...]); got {shown(axis)}"
    )


def run(model=None, *, history=False, progress=None, **options) -> Run:
    """One run, as ``vdr-tca run`` runs it: its per-step series, summary and distributions.

    Parameters
    ----------
    model : str, optional
        The model's id (default the VDR-TCA).
    history : bool
        Keep the time-space diagram of the measured steps (``--history``; ``history_rows`` keeps
        its first rows only).
    progress : bool, optional
        As for :func:`sweep` (a bar over the run's steps).
    **options
        Any option of ``vdr-tca run`` by its schema name but its outputs: ``density`` or
        ``vehicles``, a model's parameters, the measurement, ``p_ramp``, the local measurements
        (``detectors``, ``tiles`` ...), the road.

    Returns
    -------
    Run
    """
    from engine.cli.run import measure, run_plan
    from engine.files.tables import run_sidecar

    if not isinstance(history, bool):
        raise ParameterError("history", f"must be True or False, got {shown(history)}")
    command = "run"
    options_ = _options(command)
    args, argv = options_.parse(_model_keyword(options_, model, options))
    args.history = "(kept)" if history else None  # (--history without a file: the rows are kept)
    with options_.naming():
        plan = run_plan(args)
    work = (plan.measurement.transient + plan.measurement.steps) * max(plan.params.vehicles, 1)  # (runs.run's unit)
    with Bar(command, progress) as bar:
        done = [0]

        def on_chunk(n: int) -> None:
            done[0] += n
            bar(done[0], work)

        result = measure(plan, on_chunk=on_chunk)
    line = options_.command_line([*argv, *(["--history=TX.npz"] if history else [])])
    sidecar = run_sidecar(result, line)
    if plan.detectors is not None:
        from engine.files.codecs import detector_spec_to_dict

        sidecar["detectors"] = detector_spec_to_dict(plan.detectors)
    if plan.road is not None:
        sidecar["road"] = plan.road.to_dict()
    return Run(result, plan, sidecar, line)


def experiment(
    name: str, *, scale=1.0, kernel=None, threads=None, local_cluster=None, scheduler=None, progress=None
) -> Experiment:
    """The data of one of the paper's figures (a row of ``engine.experiments.EXPERIMENTS``), as
    ``vdr-tca experiment NAME`` computes it.

    Parameters
    ----------
    name : str
        The figure (``vdr-tca experiment --list``), e.g. ``"fd-normal"`` (the paper's Fig. 3).
    scale : float
        Multiply the sweep's steps by this factor (``--scale``: quick previews).
    kernel : {'auto', 'scalar', 'ensemble'}, optional
        The kernel of its sweep (``--kernel``); by default the figure's own.
    threads : int, optional
        Worker threads (default: all cores).
    local_cluster : int, optional
        Run the sweep on an embedded Dask cluster of this many worker processes instead
        (``--local-cluster``; the dask extra).
    scheduler : str, optional
        Run the sweep on the workers of a running Dask scheduler, ``tcp://HOST:PORT``
        (``--scheduler``).
    progress : bool, optional
        As for :func:`sweep`.

    Returns
    -------
    Experiment
    """
    from engine import experiments
    from engine.cli.options import backend_options, experiments_of, make_backend
    from engine.files.bundles import experiment_sidecar

    if not isinstance(name, str) or name not in experiments.EXPERIMENTS:
        raise unknown_figure(name)
    given = {"scale": scale, "kernel": kernel, "threads": threads, "local-cluster": local_cluster, "scheduler": scheduler}
    argv = [f"--{k}={option_text(v)}" for k, v in given.items() if v is not None and not (k == "scale" and v == 1.0)]
    with _Naming(_options("sweep")):
        exp = experiments_of([name], scale, kernel)[0]
        chosen = backend_options(argparse.Namespace(threads=threads, local_cluster=local_cluster, scheduler=scheduler))
        bar = Bar(name, progress)
        backend = make_backend(chosen)
    with backend, bar:
        res = experiments.compute(exp, backend=backend, progress=bar)
        used, where = backend.threads, backend.describe()
    if res.sweep is not None:
        res.sweep.backend = {**where, "threads": used}
    line = ["vdr-tca", "experiment", name, *argv]
    return Experiment(res, exp, experiment_sidecar(res, line, used, backend=where), line)


def unknown_figure(name) -> ParameterError:
    """The refusal of a figure's name that is not one, naming the close matches."""
    import difflib

    from engine import experiments

    known = list(experiments.EXPERIMENTS)
    close = difflib.get_close_matches(str(name), known, n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(close)}?" if close else f"known: {', '.join(known)}"
    return ParameterError("name", f"unknown figure {shown(name)}; {hint}")


def models():
    """The models of the registry (``vdr-tca models``) as a table: one row per model, its name,
    title, source, cell and step, its parameters (with their defaults) and what it was checked
    against.

    Returns
    -------
    pandas.DataFrame
        Indexed by the model's id.
    """
    from engine import models as registry
    from engine.lab.labels import need

    pd = need("pandas", "lab.models()")
    rows = []
    for m in registry.MODELS.values():
        params = {f.name: f.default for f in m.fields if f.name not in ("density", "vehicles") and f.name not in m.fixed}
        rows.append({
            "id": m.id, "name": m.name, "title": m.title, "citation": m.citation, "update": m.update,
            "cell_length_m": m.cell_length_m, "time_step_s": m.time_step_s, "vehicle_cells": m.length,
            "parameters": ", ".join(f"{k}={v}" for k, v in params.items()),
            "fixed": ", ".join(f"{k}={v}" for k, v in m.fixed.items()), "bottlenecks": m.bottlenecks,
            "checked_against": m.provenance,
        })  # fmt: skip
    return pd.DataFrame(rows).set_index("id")
