"""The ``vdr-tca`` command line: run, sweep, histograms, experiment (docs/conventions.md). No Qt.

Exit codes: 0 done; 2 bad input (one line ``vdr-tca: error: ...`` on stderr, no output written);
1 a failure while running; 130 interrupted. Outputs are written atomically with a JSON sidecar.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from . import __version__, experiments
from . import io as vio
from .parameters import Measurement, ModelParameters, NoiseRamp, ParameterError, parse_number
from .run import run
from .sweeps import SweepSpec, default_threads, parse_densities, parse_families, parse_vehicles, run_sweep

PROG = "vdr-tca"

#: Engine parameter names -> the option that sets them.
OPTION_OF = {
    "cells": "--cells",
    "vehicles": "--vehicles",
    "density": "--density",
    "vmax": "--vmax",
    "p0": "--p0",
    "p": "--p",
    "p_by_speed": "--p-by-speed",
    "init": "--init",
    "v0": "--v0",
    "seed": "--seed",
    "rng": "--rng",
    "ramp": "--p-ramp",
    "transient": "--transient",
    "steps": "--steps",
    "segments": "--segments",
    "time_gap": "--time-gap",
    "distributions": "--no-distributions",
    "densities": "--densities",
    "replicas": "--replicas",
    "threads": "--threads",
    "curves": "--family",
    "history_rows": "--history-rows",
    "scale": "--scale",
}

#: Largest time-space diagram `run --history` writes without --history-rows (bytes).
MAX_HISTORY_BYTES = 1 << 30


class UsageError(Exception):
    """Bad input: reported as one line and exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(message)


def _add_model_options(p: argparse.ArgumentParser, measured: bool = True) -> None:
    g = p.add_argument_group("model")
    g.add_argument("--cells", type=parse_number, default=300, metavar="K", help="cells of the ring (300)")
    g.add_argument("--vmax", type=parse_number, default=5, help="maximum speed, cells/step (5)")
    g.add_argument("--p0", type=parse_number, default=0.0, help="slow-to-start probability (0.0)")
    g.add_argument("--p", type=parse_number, default=1.0, help="slowdown probability (1.0)")
    g.add_argument("--p-by-speed", metavar="P0,P1,...", help="p_0..p_vmax; overrides --p0/--p")
    g.add_argument("--init", default="random", help="random | homogeneous | jam (random)")
    g.add_argument("--v0", default="vmax", help="initial speed: vmax | zero (vmax)")
    g.add_argument("--seed", type=parse_number, default=0, help="random seed, 0 <= S < 2^64 (0)")
    g.add_argument("--rng", default="fast", help="random stream of R3: fast | reference (fast)")
    if measured:
        m = p.add_argument_group("measurement")
        m.add_argument("--transient", type=parse_number, default=1000, metavar="T0", help="(1000)")
        m.add_argument("--steps", type=parse_number, default=10_000, metavar="T", help="(10000)")
        m.add_argument("--segments", type=parse_number, default=10, metavar="L", help="M2 segments (10)")
        m.add_argument("--time-gap", default="pre", help="pairing: pre | post (pre)")
        m.add_argument(
            "--no-distributions",
            action="store_true",
            help="measure only flow, speed, stopped fraction, M1, M2 (faster; the gap columns are nan)",
        )


def _add_points_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--densities", metavar="SPEC", help="START:STOP:COUNT or k1,k2,...")
    where.add_argument("--vehicles", metavar="N1,N2,...", help="vehicle counts")
    p.add_argument("--replicas", type=parse_number, default=1, metavar="R", help="runs per point (1)")
    p.add_argument(
        "--family",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="one curve per value; NAME is p, p0, vmax or init (repeatable)",
    )
    p.add_argument("--threads", type=parse_number, default=None, help="worker threads (all cores)")
    p.add_argument("--out", required=True, help="output CSV")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG, allow_abbrev=False, description="VDR-TCA traffic cellular automaton (Maerivoet & De Moor)."
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _sub = sub.add_parser
    sub.add_parser = lambda *a, **k: _sub(*a, allow_abbrev=False, **k)

    r = sub.add_parser("run", help="one run; per-step series CSV (and time-space diagram)")
    _add_model_options(r)
    where = r.add_mutually_exclusive_group(required=True)
    where.add_argument("--density", type=parse_number, metavar="k")
    where.add_argument("--vehicles", type=parse_number, metavar="N")
    r.add_argument(
        "--p-ramp", metavar="P_START:P_END", help="ramp p linearly over the measured steps (p0 fixed)"
    )
    r.add_argument("--out", required=True, help="output CSV (step, flow, speed, m1, m2, stopped_fraction)")
    r.add_argument("--history", metavar="TX.npz", help="also save the time-space diagram")
    r.add_argument(
        "--history-rows",
        type=parse_number,
        default=None,
        metavar="H",
        help="rows of the diagram to save (default: every measured step)",
    )

    s = sub.add_parser("sweep", help="density sweep; one row per density (fundamental diagram)")
    _add_model_options(s)
    _add_points_options(s)

    h = sub.add_parser("histograms", help="speed, space-gap and time-gap distributions per density")
    _add_model_options(h)
    _add_points_options(h)

    e = sub.add_parser("experiment", help="compute the data of one of the paper's figures")
    e.add_argument("name", nargs="?", help="figure name (see --list)")
    e.add_argument("--list", action="store_true", help="list the figures")
    e.add_argument("--all", action="store_true", help="every figure")
    e.add_argument("--out", metavar="DIR", help="output folder")
    e.add_argument(
        "--scale",
        type=parse_number,
        default=1.0,
        help="multiply sweep steps by this factor (quick previews; 1.0)",
    )
    e.add_argument("--threads", type=parse_number, default=None, help="worker threads (all cores)")
    return parser


# -- building engine objects from options ------------------------------------------------------
def _p_by_speed(text):
    if text is None:
        return None
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise ParameterError("p_by_speed", f"expected comma-separated numbers, got {text!r}") from None


def _model(args, **where) -> ModelParameters:
    return ModelParameters.create(
        args.cells,
        vmax=args.vmax,
        p0=args.p0,
        p=args.p,
        p_by_speed=_p_by_speed(args.p_by_speed),
        init=args.init,
        v0=args.v0,
        seed=args.seed,
        rng=args.rng,
        **where,
    )


def _measurement(args) -> Measurement:
    return Measurement(
        args.transient, args.steps, args.segments, args.time_gap, distributions=not args.no_distributions
    )


def _sweep_spec(args) -> SweepSpec:
    base = _model(args, vehicles=0)
    if args.densities is not None:
        vehicles = tuple(int(round(k * base.cells)) for k in parse_densities(args.densities))
    else:
        vehicles = parse_vehicles(args.vehicles, base.cells)
    if not isinstance(args.replicas, int):
        raise ParameterError("replicas", f"must be an integer in [1, 10000], got {args.replicas!r}")
    return SweepSpec(
        base, vehicles, _measurement(args), curves=parse_families(args.family), replicas=args.replicas
    )


def _threads(value) -> int:
    if value is None:
        return default_threads()
    if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 1024:
        raise ParameterError("threads", f"must be an integer in [1, 1024], got {value!r}")
    return value


def _check_out(path: str, option: str = "--out") -> Path:
    p = Path(path)
    if p.suffix.lower() == ".json":
        raise UsageError(f"{option}: a .json name is taken by the sidecar; choose another name than {p}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option}: folder does not exist: {parent}")
    if p.is_dir():
        raise UsageError(f"{option}: is a folder, expected a file name: {p}")
    return p


# -- progress ----------------------------------------------------------------------------------
class _Progress:
    """Progress and remaining time on stderr, only when stderr is a terminal."""

    def __init__(self, label: str):
        self.label = label
        self.enabled = sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        frac = done / total
        elapsed = time.perf_counter() - self.t0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        eta_text = f", {eta:.0f} s left" if math.isfinite(eta) else ""
        sys.stderr.write(f"\r{self.label}: {100 * frac:5.1f}%{eta_text}   ")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


# -- commands ----------------------------------------------------------------------------------
def cmd_run(args, argv) -> None:
    where = {"density": args.density} if args.density is not None else {"vehicles": args.vehicles}
    measurement = _measurement(args)
    params = _model(args, **where)
    if args.p_ramp is not None:
        start, sep, end = args.p_ramp.partition(":")
        try:
            if not sep:
                raise ValueError
            ramp = NoiseRamp(
                float(start), float(end), duration=measurement.steps, start_step=measurement.transient
            )
        except ValueError as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError(
                "ramp", f"expected P_START:P_END with numbers in [0, 1], got {args.p_ramp!r}"
            ) from None
        params = params.with_changes(ramp=ramp)
    measurement.check(params)
    out = _check_out(args.out)
    history_rows = 0
    if args.history is not None:
        hist = _check_out(args.history, "--history")
        if hist.resolve() in (out.resolve(), vio.sidecar_path(out).resolve()):
            raise UsageError(f"--history: must differ from --out and its sidecar {vio.sidecar_path(out)}")
        if args.history_rows is None:
            history_rows = measurement.steps
            if history_rows * params.cells > MAX_HISTORY_BYTES:
                raise UsageError(
                    f"--history: {history_rows} x {params.cells} cells is over "
                    f"{MAX_HISTORY_BYTES >> 20} MiB; choose fewer rows with --history-rows"
                )
        else:
            hr = args.history_rows
            if not isinstance(hr, int) or not 1 <= hr <= measurement.steps:
                raise ParameterError(
                    "history_rows", f"must be an integer in [1, {measurement.steps}], got {hr!r}"
                )
            history_rows = hr
    result = run(params, measurement, keep_series=True, history_rows=history_rows)
    with vio.AtomicOutputs() as files:
        files.write_text(out, vio.series_csv(result))
        extra = {"history": str(args.history)} if args.history else None
        files.write_text(vio.sidecar_path(out), vio.json_text(vio.run_sidecar(result, argv, extra)))
        if args.history:
            files.write_bytes(
                args.history, vio.history_npz_bytes(result.history, params, measurement.transient + 1)
            )


def _cmd_sweep_like(args, argv, kind: str) -> None:
    if kind == "histograms" and args.no_distributions:
        raise UsageError("--no-distributions: the histograms are the distributions")
    spec = _sweep_spec(args)
    threads = _threads(args.threads)
    out = _check_out(args.out)
    bar = _Progress(kind)
    try:
        result = run_sweep(spec, threads=threads, progress=bar)
    finally:
        bar.close()
    text = vio.sweep_csv(result) if kind == "sweep" else vio.histogram_csv(result)
    with vio.AtomicOutputs() as files:
        files.write_text(out, text)
        files.write_text(vio.sidecar_path(out), vio.json_text(vio.sweep_sidecar(result, argv, threads, kind)))


def cmd_experiment(args, argv) -> None:
    if args.list:
        for e in experiments.EXPERIMENTS.values():
            print(f"{e.name:16s} {e.title}")
        return
    if args.all == (args.name is not None):
        raise UsageError("give a figure name or --all (see --list)")
    if args.out is None:
        raise UsageError("--out: required (an existing or new folder)")
    scale = args.scale
    if not isinstance(scale, (int, float)) or not 0 < scale <= 1e6:
        raise ParameterError("scale", f"must be a number > 0, got {scale!r}")
    threads = _threads(args.threads)
    names = list(experiments.EXPERIMENTS) if args.all else [args.name]
    for name in names:
        if name not in experiments.EXPERIMENTS:
            raise UsageError(f"unknown figure {name!r}; known: {', '.join(experiments.EXPERIMENTS)}")
    outdir = Path(args.out)
    if outdir.exists() and not outdir.is_dir():
        raise UsageError(f"--out: not a folder: {outdir}")
    outdir.mkdir(parents=True, exist_ok=True)
    for name in names:
        exp = experiments.get(name).scaled(scale)
        bar = _Progress(name)
        try:
            res = experiments.compute(exp, threads=threads, progress=bar)
        finally:
            bar.close()
        vio.write_experiment(res, outdir, argv, threads)
        print(f"{name}: {outdir / name}.*")


COMMANDS = {
    "run": cmd_run,
    "sweep": lambda a, v: _cmd_sweep_like(a, v, "sweep"),
    "histograms": lambda a, v: _cmd_sweep_like(a, v, "histograms"),
    "experiment": cmd_experiment,
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
        COMMANDS[args.command](args, [PROG, *argv])
    except UsageError as exc:
        return _fail(str(exc), 2)
    except ParameterError as exc:
        return _fail(f"{OPTION_OF.get(exc.name, exc.name)}: {exc.reason}", 2)
    except KeyboardInterrupt:
        return _fail("interrupted; no output written", 130)
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
    except Exception as exc:  # a failure while running: one line unless debugging
        if os.environ.get("VDR_TCA_DEBUG"):
            raise
        return _fail(f"failed: {type(exc).__name__}: {exc}", 1)
    return 0


def _fail(message: str, code: int) -> int:
    sys.stderr.write(f"{PROG}: error: {message}\n")
    return code


if __name__ == "__main__":
    sys.exit(main())
