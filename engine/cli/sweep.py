"""``vdr-tca sweep`` and ``vdr-tca histograms``: a density sweep (one row per density and curve:
the fundamental diagram), or its speed, space-gap and time-gap distributions per density; beside
NAME.csv its local (k, q) points (NAME.local.csv, ``--local-tiles``) and one sidecar."""

from __future__ import annotations

import argparse

from engine.cli.options import (
    Once,
    Progress,
    UsageError,
    add_compute_options,
    add_field,
    add_model_options,
    announce,
    backend_options,
    check_outputs,
    make_backend,
    measurement_of,
    model_fields,
    naming_the_points,
    or_rescue,
    parameters_of,
    stop_if_interrupted,
    vehicles_of,
)
from engine.schema import ROAD, SWEEP, ParameterError


def _add_points_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()  # one of them on a ring (_points); an open road's start: --vehicles
    add_field(where, SWEEP["densities"])
    add_field(where, SWEEP["vehicles"])
    rates = p.add_mutually_exclusive_group()  # one of them on an open road (_points)
    add_field(rates, SWEEP["alphas"])
    add_field(rates, SWEEP["betas"])
    add_field(p, SWEEP["replicas"])
    add_field(p, SWEEP["families"], action="append", default=[])
    add_field(p, SWEEP["kernel"])
    add_compute_options(p)
    p.add_argument("--out", required=True, action=Once, help="output CSV")
    b = p.add_argument_group(
        "the road (a ring, or an open road whose points are --alphas or --betas), bottlenecks and local points "
        "(beside --out NAME.csv: NAME.local.csv)"
    )
    for f in ROAD:
        add_field(b, f)
    add_field(b, SWEEP["local_tiles"])


def open_points(args, cells: int) -> tuple[tuple[int, ...], str | None, tuple]:
    """The points the options ask for: (vehicle counts, the swept rate or None, its values). On a
    ring --densities or --vehicles; on an open road --alphas or --betas, from --vehicles N (one
    count, or one per rate; default 0: an empty road)."""
    from engine.sweep.spec import parse_rates, parse_vehicles

    if ROAD["road"].check(args.road) != "open":
        for name in ("alphas", "betas"):
            if getattr(args, name) is not None:
                raise ParameterError(name, "sweeps the rate of an open road: give --road open")
        if args.densities is None and args.vehicles is None:
            raise UsageError("--densities: required (or --vehicles)")
        return vehicles_of(args, cells), None, ()
    if args.densities is not None:
        raise ParameterError("densities", "an open road's points are --alphas or --betas (its start: --vehicles N)")
    rate = "alpha" if args.alphas is not None else "beta" if args.betas is not None else None
    if rate is None:
        raise UsageError("--alphas: required on an open road (or --betas): the rates the points sweep")
    rates = parse_rates(getattr(args, rate + "s"), rate + "s")
    vehicles = (0,) if args.vehicles is None else parse_vehicles(args.vehicles, cells)
    return vehicles, rate, rates


def sweep_spec(args):
    """The SweepSpec the parsed options ask for (``vdr-tca sweep`` / ``histograms``, and
    engine.lab.sweep through the same options): ParameterError or UsageError naming the option."""
    from engine.sweep.spec import SweepSpec, parse_families, with_model_defaults

    base = parameters_of(args, vehicles=0)
    with naming_the_points(args):
        vehicles, rate, rates = open_points(args, base.cells)
        replicas = SWEEP["replicas"].check(args.replicas)
        # A family over models: each model at its own defaults for the options not given.
        given = {f.name for f in model_fields().values() if getattr(args, f.name, None) is not None}
        curves = with_model_defaults(parse_families(args.families), base, given)
    from engine.measure.detectors import parse_tiles
    from engine.models import road_options
    from engine.models.road import parse_road

    road = parse_road(args.light, args.slow_zone, **road_options(args))  # checked against every curve's model by SweepSpec
    tiles = parse_tiles(args.local_tiles, "local_tiles") if args.local_tiles else None
    with naming_the_points(args):
        return SweepSpec(
            base, vehicles, measurement_of(args), curves=curves, replicas=replicas, road=road, local_tiles=tiles,
            kernel=args.kernel, rate=rate, rates=rates,
        )  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_model_options(p)
    _add_points_options(p)


def run_sweep(args, argv) -> None:
    _run(args, argv, "sweep")


def run_histograms(args, argv) -> None:
    _run(args, argv, "histograms")


def _run(args, argv, kind: str) -> None:
    from engine.files.atomic import AtomicOutputs
    from engine.files.bundles import local_path, write_sweep
    from engine.files.tables import histogram_csv, sweep_csv

    if kind == "histograms" and not args.distributions:
        raise UsageError("--no-distributions: the histograms are the distributions")
    spec = sweep_spec(args)
    if kind == "histograms" and spec.open:
        raise UsageError("--road: histograms are a ring's so far (an open road's sweep: vdr-tca sweep)")
    chosen = backend_options(args)
    local = local_path(args.out, "local") if spec.local_tiles is not None else None
    check_outputs([("--out", args.out, True), ("--local-tiles", local, False)])
    with make_backend(chosen) as backend:
        announce(kind, spec, backend)
        bar = Progress(kind)
        try:
            result = backend.run(spec, progress=bar)
        finally:
            bar.close()
        threads, where = backend.threads, backend.describe()
    stop_if_interrupted()
    table = (lambda: sweep_csv(result)) if kind == "sweep" else (lambda: histogram_csv(result))
    with or_rescue(args.out, table), AtomicOutputs() as files:
        write_sweep(
            files, args.out, result, kind, argv, threads, backend=where, histograms=kind == "histograms",
            local_points=True, extra=derived_sidecar(result) if kind == "sweep" else None,
        )  # fmt: skip


def derived_sidecar(result) -> dict:
    """The derived values of a sweep, as the app's result views show them (engine.sweep.derived):
    their lines and their records."""
    from engine.sweep import derived

    return {"derived": derived.lines(result), "derived_values": derived.records(result)}
