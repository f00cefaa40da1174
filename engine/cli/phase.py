"""``vdr-tca phase``: a phase diagram, a density sweep per cell of a grid over two parameters
reduced to capacity, capacity drop, hysteresis, wave speed and transitions: its long CSV, every
cell's sweep beside it (NAME.points.csv), one sidecar, and on request the whole result (``--save``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from engine.cli.options import (
    PATH_DEFAULT,
    Once,
    Progress,
    RunFailure,
    UsageError,
    add_compute_options,
    add_field,
    add_model_options,
    announce,
    backend_options,
    check_outputs,
    make_backend,
    measurement_of,
    naming_the_points,
    or_rescue,
    parameters_of,
    stop_if_interrupted,
    vehicles_of,
)
from engine.schema import PHASE, ROAD, SWEEP, ParameterError, shown


def _add_phase_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("phase diagram (docs/conventions.md, Phase diagrams)")
    for f in PHASE:  # (the starts and the tolerance: not given, the road's defaults)
        add_field(g, f, **PATH_DEFAULT.get(f.name, {"default": None} if f.name in ("branches", "tolerance") else {}))
    where = p.add_mutually_exclusive_group()  # one of them on a ring; an open road's start: --vehicles N
    add_field(where, SWEEP["densities"])
    add_field(where, SWEEP["vehicles"])
    add_field(p, SWEEP["replicas"])
    add_field(p, SWEEP["kernel"])
    add_compute_options(p)
    p.add_argument("--out", required=True, action=Once, help="output CSV (long: X, Y, quantity, value, unit; beside it "
                   "NAME.points.csv, every cell's sweep)")
    b = p.add_argument_group("the road (a ring, or an open road: --x alpha=... --y beta=...) and bottlenecks")
    for f in ROAD:
        add_field(b, f)


def phase_spec(args):
    """The PhaseSpec the parsed options ask for (``vdr-tca phase``, and engine.lab.phase through
    the same options): ParameterError or UsageError naming the option."""
    from engine.models import road_options
    from engine.models.road import parse_road
    from engine.sweep.phase import DEFAULT_BRANCHES, PhaseSpec, parse_axis, parse_branches
    from engine.sweep.spec import parse_vehicles

    base = parameters_of(args, vehicles=0)
    x, y = parse_axis(args.x_axis, "x_axis"), parse_axis(args.y_axis, "y_axis")
    road = parse_road(args.light, args.slow_zone, **road_options(args))
    is_open = road is not None and road.open
    # an open road's cell is one run from one start (default the model's) of --vehicles N (default 0)
    branches = parse_branches(args.branches or (base.init if is_open else ",".join(DEFAULT_BRANCHES)))
    tolerance = None if args.tolerance is None else PHASE["tolerance"].check(args.tolerance)
    with naming_the_points(args):
        if is_open:
            if args.densities is not None:
                raise ParameterError("densities", "an open road's cell is one run: its start is --vehicles N (default 0)")
            vehicles = (0,) if args.vehicles is None else parse_vehicles(args.vehicles, base.cells)
        elif args.densities is None and args.vehicles is None:
            raise UsageError("--densities: required (or --vehicles)")
        else:
            vehicles = vehicles_of(args, base.cells)
        return PhaseSpec(
            base, vehicles, x, y, measurement_of(args), branches=branches,
            replicas=SWEEP["replicas"].check(args.replicas), road=road, tolerance=tolerance, kernel=args.kernel,
        )  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_model_options(p)
    _add_phase_options(p)


def run(args, argv) -> None:
    from engine.files.atomic import AtomicOutputs
    from engine.files.bundles import local_path, write_phase
    from engine.files.phase import check_saveable, phase_csv, save_phase_bytes
    from engine.sweep.phase import PhaseMaps

    spec = phase_spec(args)
    chosen = backend_options(args)
    points = local_path(args.out, "points")
    save = args.save
    if save is not None and Path(save).suffix.lower() != ".npz":
        raise UsageError(f"--save: a saved result is an .npz file, got {shown(save)}")
    check_outputs([("--out", args.out, True), ("--out", points, False), ("--save", save, False)])
    if save is not None:
        try:  # the saved file can hold everything this run has (and re-opens): before any work
            check_saveable(spec)
        except ValueError as exc:
            raise UsageError(f"--save: {shown(str(exc)).strip(chr(39))}") from None
    with make_backend(chosen) as backend:
        announce("phase", spec.sweep, backend)
        bar = Progress("phase")
        try:
            result = backend.run(spec.sweep, progress=bar)
        finally:
            bar.close()
        threads, where = backend.threads, backend.describe()
    stop_if_interrupted()
    result.backend = {**where, "threads": threads}  # (kept in --save's file, as the app keeps it)
    maps = PhaseMaps(spec, result)
    saved, lost = None, None
    if save is not None:
        try:
            saved = save_phase_bytes(spec, result, Path(args.out).stem)
        except Exception as exc:  # (checked upfront: a defect) the tables are still written
            lost = f"--save: {save} not written ({type(exc).__name__}: {shown(str(exc))})"
    with or_rescue(args.out, lambda: phase_csv(spec, maps)), AtomicOutputs() as files:
        write_phase(files, args.out, spec, maps, argv, threads, backend=where)
        if saved is not None:
            files.write_bytes(save, saved)
    if lost is not None:
        raise RunFailure(f"{lost}; the computed tables were written: {args.out}, {points}")
