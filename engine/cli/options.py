"""The ``vdr-tca`` command line: run, sweep, histograms, experiment, models, cluster
(docs/conventions.md). No Qt.

Exit codes: 0 done; 2 bad input (one line ``vdr-tca: error: --option: ...`` on stderr, checked
before any work, no output written); 1 a failure while running; 130 interrupted. Every output path
is checked before the computation; outputs are written atomically with a JSON sidecar that records
their sizes and SHA-256 (``engine.files.atomic``).

The heavy modules (numpy, numba) are imported inside :func:`main`, after Ctrl-C is handled: an
interrupt while they load is one line and exit 130, like any other.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import re
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

from engine import __version__, _interrupted_early, models  # (engine/__init__ handles an early Ctrl-C)
from engine.measure.measurement import Measurement
from engine.models import NoiseRamp
from engine.schema import (
    BACKEND_OPTIONS,
    CLUSTER,
    COMMAND,
    DETECTORS,
    MEASUREMENT,
    PHASE,
    ROAD,
    SWEEP,
    VIDEO,
    Field,
    ParameterError,
    check_address,
    check_int,
    parse_number,
    shown,
)
from engine.sweep.progress import TimeLeft

PROG = "vdr-tca"


def _option_of() -> dict[str, str]:
    """Engine parameter names (and the other names each field answers for) -> the option that
    sets them, from the schema."""
    out: dict[str, str] = {}
    schemas = [*models.groups().values(), *(m.fields for m in models.MODELS.values())]
    for schema in schemas:
        for f in schema:
            if f.option:
                for name in (f.name, *f.errors):
                    out.setdefault(name, f.option)
    return out


#: Engine parameter names -> the option that sets them.
OPTION_OF = _option_of()
#: The model fields that give the count of vehicles (an option each in ``run``, a list in sweeps).
COUNTS = ("density", "vehicles")

#: The memory one ``run`` may keep: its per-step series and its time-space diagram (``--history``).
RUN_MEMORY_BUDGET = 1 << 30
#: Bytes ``run`` keeps per measured step: the kernel's int64 counts (4 columns) and their
#: concatenation, the float64 series table (5 columns) and the step number.
SERIES_BYTES_PER_STEP = 8 * (4 + 4 + 5 + 1)
#: Largest time-space diagram ``run --history`` keeps (bytes, one per cell and row): the budget.
MAX_HISTORY_BYTES = RUN_MEMORY_BUDGET

#: Positional arguments, as error messages name them.
_POSITIONAL = {"command": "COMMAND", "name": "NAME", "system": "SYSTEM"}
_OPTION_NAME = re.compile(r"^--?[A-Za-z][A-Za-z0-9_-]*$")


class UsageError(Exception):
    """Bad input: reported as one line and exit code 2."""


class RunFailure(Exception):
    """A failure while running that its message explains in one line: exit code 1, the message
    as it is (``vdr-tca: error: failed: MESSAGE``)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line ``--option: reason``, exit 2, no usage dump
        raise UsageError(_usage_message(message, self.prog))


def _usage_message(message: str, prog: str = PROG) -> str:
    """argparse's error messages in the form ``--option: reason`` (``COMMAND``, ``NAME`` for the
    positional arguments)."""
    m = re.match(r"argument (\S+?)(?:/\S+)?: (.*)$", message)
    if m:
        name, reason = _POSITIONAL.get(m[1], m[1]), m[2]
        if reason == "expected one argument":
            reason = "expected a value"
        reason = reason.replace("not allowed with argument ", "not allowed with ")
        choice = re.match(r"invalid choice: (.*) \(choose from (.*)\)$", reason)
        if choice:
            reason = f"unknown {choice[1]}; choose from {choice[2].replace(chr(39), '')}"
        explicit = re.match(r"ignored explicit argument (.*)$", reason)
        if explicit:
            reason = f"takes no value, got {explicit[1]}"
        return f"{name}: {reason}"
    m = re.match(r"the following arguments are required: ([^,\s]+)", message)
    if m:
        if m[1] == "command":
            return f"COMMAND: required: run, sweep, histograms, experiment, models or cluster (see {PROG} --help)"
        metavar = {f.option: f.metavar for f in PHASE if f.required}.get(m[1])  # (--x, --y)
        return f"{_POSITIONAL.get(m[1], m[1])}: required" + (f": {metavar} or NAME=V1,V2,..." if metavar else "")
    m = re.match(r"one of the arguments (.*) is required$", message)
    if m:
        first, *others = m[1].split()
        return f"{first}: required (or {', '.join(others)})"
    m = re.match(r"unrecognized arguments: (.*)$", message)
    if m:
        token = m[1].split()[0] if m[1].split() else m[1]
        option = token.split("=", 1)[0]
        if _OPTION_NAME.match(option):
            where = f"{PROG} COMMAND" if prog.split()[0] == PROG else prog
            hyphens = option.replace("_", "-")
            if hyphens != option and hyphens in OPTION_OF.values():
                return f"{option}: unknown option; did you mean {hyphens}?"
            return f"{option}: unknown option (see {where} --help)"
        return f"ARGUMENTS: unexpected argument {shown(token)}"
    return f"ARGUMENTS: {message}"


def _join_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--cells -1e400`` -> ``--cells=-1e400``: argparse takes a value that starts with '-' for an
    option unless it is a plain negative number; here it is the option's value (its check names
    the option and the allowed range)."""
    valued, flags = set(), set()
    stack = [parser]
    while stack:
        p = stack.pop()
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
            elif action.option_strings:
                (valued if action.nargs is None else flags).update(action.option_strings)
    out, i = [], 0
    while i < len(argv):
        token = argv[i]
        if token == "--":
            out += argv[i:]
            break
        if (
            token in valued
            and i + 1 < len(argv)
            and argv[i + 1].startswith("-")
            and argv[i + 1] != "--"
            and argv[i + 1].split("=", 1)[0] not in valued | flags
        ):
            out.append(f"{token}={argv[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


class _Once(argparse.Action):
    """An option that names one thing (a file, the traffic light, the slow zone): given twice is
    refused, never the last taken silently."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given_once", {})
        if self.dest in given:
            what = _ONCE.get(self.dest, "one output")
            raise UsageError(
                f"{option_string}: given twice ({shown(given[self.dest])}, then {shown(values)}); {what}, give it once"
            )
        given[self.dest] = values
        setattr(namespace, self.dest, values)


#: The options taken once, with what they name (besides the outputs: --out, --history, --save, --video).
_ONCE = {
    "light": "one traffic light per ring",
    "slow_zone": "one slow zone per ring",
    "detectors": "one list of detectors (X,X,... or evenly:N)",
    "tiles": "one tiling",
    "local_tiles": "one tiling",
}
_ONCE_FILES = ("out", "history", "save", "video")


def _add_field(group, field: Field, **changes) -> None:
    """The option of a schema field: its value lands in ``args.<field name>``; its help gives the
    default. A number is read by parse_number and checked by the engine, which names the option."""
    opts = {"dest": field.name, "help": field.help()}
    if field.metavar or field.type == "choice":
        opts["metavar"] = field.metavar or "|".join(field.choices)
    if field.type == "flag":
        opts["action"] = "store_false" if field.flag_option_off else "store_true"
    else:
        if field.type in ("int", "number", "probability"):
            opts["type"] = parse_number
        opts["default"] = None if field.required else field.default
    if field.required and not isinstance(group, argparse._MutuallyExclusiveGroup):
        opts["required"] = True  # (one of a group: the group is required)
    if field.name in _ONCE or field.name in _ONCE_FILES:
        opts["action"] = _Once
    opts.update(changes)
    group.add_argument(field.option, **opts)


#: File options whose field's default is "" (none): not given is None, so that a given '' is
#: refused as a name, never taken for "no file".
_PATH_DEFAULT = {"save": {"default": None}, "video": {"default": None}}


def _model_fields() -> dict[str, Field]:
    """Every model's fields by name (the first model's field where several share a name), with
    help that says when their default depends on the model."""
    out: dict[str, Field] = {}
    defaults: dict[str, set] = {}
    for m in models.MODELS.values():
        for f in m.fields:
            out.setdefault(f.name, f)
            defaults.setdefault(f.name, set()).add(repr(f.default))
    for name, f in out.items():
        owners = [m.id for m in models.MODELS.values() if name in m.fields]
        if len(owners) < len(models.MODELS):
            where = f"{', '.join(owners)} only" if len(owners) <= 3 else f"{len(owners)} models"
            f = replace(f, tip=f"{f.tip} ({where})")
        if len(defaults[name]) > 1:
            f = replace(
                f,
                option_help=f"{f.option_help or f.tip}; default: the model's (see {PROG} models)",
                default=None,
            )
        out[name] = f
    return out


def _add_model_options(p: argparse.ArgumentParser, measured: bool = True) -> None:
    g = p.add_argument_group("model (each model takes its own: see vdr-tca models)")
    _add_field(g, models.MODEL_FIELD)
    for f in _model_fields().values():
        if f.name not in COUNTS:
            _add_field(g, f, default=None)
    if measured:
        m = p.add_argument_group("measurement")
        for f in MEASUREMENT:
            _add_field(m, f)


def _add_points_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    _add_field(where, SWEEP["densities"])
    _add_field(where, SWEEP["vehicles"])
    _add_field(p, SWEEP["replicas"])
    _add_field(p, SWEEP["families"], action="append", default=[])
    _add_compute_options(p)
    p.add_argument("--out", required=True, action=_Once, help="output CSV")
    b = p.add_argument_group("bottlenecks and local points (beside --out NAME.csv: NAME.local.csv)")
    for f in ROAD:
        _add_field(b, f)
    _add_field(b, SWEEP["local_tiles"])


def _add_phase_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("phase diagram (docs/conventions.md, Phase diagrams)")
    for f in PHASE:
        _add_field(g, f, **_PATH_DEFAULT.get(f.name, {}))
    where = p.add_mutually_exclusive_group(required=True)
    _add_field(where, SWEEP["densities"])
    _add_field(where, SWEEP["vehicles"])
    _add_field(p, SWEEP["replicas"])
    _add_compute_options(p)
    p.add_argument("--out", required=True, action=_Once, help="output CSV (long: X, Y, quantity, value, unit; beside it "
                   "NAME.points.csv, every cell's sweep)")
    b = p.add_argument_group("bottlenecks")
    for f in ROAD:
        _add_field(b, f)


def _add_compute_options(p: argparse.ArgumentParser) -> None:
    """Where the runs go: --threads here, or Dask (--local-cluster N | --scheduler ADDR)."""
    g = p.add_argument_group("compute backend (docs/conventions.md, Compute backends)")
    _add_field(g, COMMAND["threads"])
    dask = g.add_mutually_exclusive_group()
    _add_field(dask, COMMAND["local_cluster"])
    _add_field(dask, COMMAND["scheduler"])


def _add_experiment_options(p: argparse.ArgumentParser, backends: bool = False) -> None:
    """The options of ``vdr-tca experiment``, which ``vdrgui figure`` takes too."""
    p.add_argument("name", nargs="?", help="figure name (see --list)")
    p.add_argument("--list", action="store_true", help="list the figures")
    p.add_argument("--all", action="store_true", help="every figure")
    p.add_argument("--out", metavar="DIR", action=_Once, help="output folder (created if missing)")
    _add_field(p, COMMAND["scale"])
    if backends:
        _add_compute_options(p)
    else:
        _add_field(p, COMMAND["threads"])


def experiment_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """A parser of the experiment options alone (``vdrgui figure``): bad input raises UsageError."""
    p = _Parser(prog=prog, allow_abbrev=False, description=description)
    _add_experiment_options(p)
    return p


def experiment_names(args) -> list[str]:
    """The figures the experiment options ask for (--all or a name), checked: UsageError naming
    what is wrong."""
    from engine import experiments

    if args.all and args.name is not None:
        raise UsageError(f"--all: give a figure name or --all, not both (got {shown(args.name)})")
    if not args.all and args.name is None:
        raise UsageError("NAME: give a figure name or --all (see --list)")
    names = list(experiments.EXPERIMENTS) if args.all else [args.name]
    for name in names:
        if name not in experiments.EXPERIMENTS:
            raise UsageError(
                f"NAME: unknown figure {shown(name)}; known: {', '.join(experiments.EXPERIMENTS)}"
            )
    return names


def list_experiments() -> None:
    """Print every figure's name and title (``--list``)."""
    from engine import experiments

    for e in experiments.EXPERIMENTS.values():
        print(f"{e.name:16s} {e.title}")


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
    fields = _model_fields()
    for name in COUNTS:
        _add_field(where, fields[name])
    _add_field(r, COMMAND["p_ramp"])
    r.add_argument("--out", required=True, action=_Once, help="output CSV (step, flow, speed, m1, m2, stopped_fraction)")
    r.add_argument("--history", metavar="TX.npz", action=_Once, help="also save the time-space diagram")
    _add_field(r, COMMAND["history_rows"])
    d = r.add_argument_group(
        "local measurements (beside --out NAME.csv: NAME.detectors.csv, NAME.tiles.csv, NAME.vehicles.csv)"
    )
    for f in DETECTORS:
        _add_field(d, f)
    b = r.add_argument_group("bottlenecks (models of the Nagel-Schreckenberg family: vdr-tca models)")
    for f in ROAD:
        _add_field(b, f)
    v = r.add_argument_group("video")
    for f in VIDEO:
        _add_field(v, f, **_PATH_DEFAULT.get(f.name, {}))

    s = sub.add_parser("sweep", help="density sweep; one row per density (fundamental diagram)")
    _add_model_options(s)
    _add_points_options(s)

    h = sub.add_parser("histograms", help="speed, space-gap and time-gap distributions per density")
    _add_model_options(h)
    _add_points_options(h)

    ph = sub.add_parser(
        "phase", help="phase diagram: a density sweep per cell of a grid over two parameters, reduced to "
        "capacity, capacity drop, hysteresis, wave speed and transitions (long CSV)",
    )  # fmt: skip
    _add_model_options(ph)
    _add_phase_options(ph)

    e = sub.add_parser("experiment", help="compute the data of one of the paper's figures")
    _add_experiment_options(e, backends=True)

    sub.add_parser("models", help="list the models: each one's parameters, defaults, ranges and citation")

    c = sub.add_parser(
        "cluster",
        help="a Dask scheduler here and its workers in batch jobs (SLURM, PBS, SGE, LSF) for --scheduler",
        description="Start a Dask scheduler here and --jobs batch jobs of Dask workers (dask-jobqueue, the "
        "cluster extra), print the scheduler's address and run until Ctrl-C, which cancels the jobs. Options "
        "not given come from the Dask config (~/.config/dask/jobqueue.yaml, --config; docs/conventions.md, "
        "Compute backends).",
    )
    c.add_argument("system", choices=CLUSTER["system"].choices, metavar="SYSTEM", help="|".join(CLUSTER["system"].choices))
    for f in CLUSTER:
        if f.option == "--job-extra":
            _add_field(c, f, action="append", default=[])
        elif f.option:
            _add_field(c, f)
    return parser


# -- building engine objects from options ------------------------------------------------------
def _model(args, **where):
    """The model's parameters from its options (and the count of vehicles ``where``): an option
    of another model's parameter is refused, naming the model's own."""
    model = models.get(args.model)
    given = {}
    for f in _model_fields().values():
        if f.name in COUNTS:
            continue
        value = getattr(args, f.name)
        if value is None:
            continue
        if not model.takes(f.name):
            raise model.not_a_parameter(f.name)
        if f.type == "numbers":  # given, so not empty (a dock's may be)
            if not value.strip():
                raise ParameterError(f.name, f"expected comma-separated numbers, got {shown(value)}")
            value = f.parse(value)
        given[f.name] = value
    return model.create(given.pop("cells", None), **given, **where)


def _measurement(args) -> Measurement:
    return Measurement(**{f.name: getattr(args, f.name) for f in MEASUREMENT})


def _sweep_spec(args):
    from engine.sweep.spec import SweepSpec, parse_families, with_model_defaults

    points = "densities" if args.densities is not None else "vehicles"
    base = _model(args, vehicles=0)
    try:
        vehicles = _vehicles(args, base.cells)
        replicas = SWEEP["replicas"].check(args.replicas)
        # A family over models: each model at its own defaults for the options not given.
        given = {f.name for f in _model_fields().values() if getattr(args, f.name, None) is not None}
        curves = with_model_defaults(parse_families(args.families), base, given)
    except ParameterError as exc:  # name the option that gave the points
        if exc.name in ("densities", "density", "vehicles"):
            raise ParameterError(points, exc.reason) from None
        raise
    from engine.measure.detectors import parse_tiles
    from engine.models.road import parse_road

    road = parse_road(args.light, args.slow_zone)  # checked against every curve's model by SweepSpec
    tiles = parse_tiles(args.local_tiles, "local_tiles") if args.local_tiles else None
    try:
        return SweepSpec(
            base, vehicles, _measurement(args), curves=curves, replicas=replicas, road=road, local_tiles=tiles
        )
    except ParameterError as exc:  # name the option that gave the points
        if exc.name in ("densities", "density", "vehicles"):
            raise ParameterError(points, exc.reason) from None
        raise


def _phase_spec(args):
    from engine.models.road import parse_road
    from engine.sweep.phase import PhaseSpec, parse_axis, parse_branches

    base = _model(args, vehicles=0)
    points = "densities" if args.densities is not None else "vehicles"
    x, y = parse_axis(args.x_axis, "x_axis"), parse_axis(args.y_axis, "y_axis")
    branches = parse_branches(args.branches)
    try:
        vehicles = _vehicles(args, base.cells)
        return PhaseSpec(
            base, vehicles, x, y, _measurement(args), branches=branches,
            replicas=SWEEP["replicas"].check(args.replicas), road=parse_road(args.light, args.slow_zone),
            tolerance=PHASE["tolerance"].check(args.tolerance),
        )  # fmt: skip
    except ParameterError as exc:  # name the option that gave the points
        if exc.name in ("densities", "density", "vehicles"):
            raise ParameterError(points, exc.reason) from None
        raise


def _vehicles(args, cells: int) -> tuple[int, ...]:
    from engine.sweep.spec import parse_vehicles, vehicles_for_densities

    if args.densities is not None:
        return vehicles_for_densities(args.densities, cells)
    return parse_vehicles(args.vehicles, cells)


def _threads(value) -> int:
    from engine.sweep.runner import default_threads

    return default_threads() if value is None else COMMAND["threads"].check(value)


def _backend_options(args) -> tuple[str, object]:
    """The compute backend the options ask for, checked (no cluster started yet): ``("threads",
    N)``, ``("dask-local", N)`` or ``("dask-scheduler", address)``; UsageError naming the option."""
    if args.local_cluster is None and args.scheduler is None:
        return "threads", _threads(args.threads)
    given = "--local-cluster" if args.local_cluster is not None else "--scheduler"
    if args.threads is not None:
        raise UsageError(f"--threads: not with {given} (a Dask worker runs one thread)")
    if args.local_cluster is not None:
        n = COMMAND["local_cluster"].check(args.local_cluster)
        chosen = ("dask-local", n)
    else:
        chosen = ("dask-scheduler", check_address("scheduler", args.scheduler))  # (--scheduler: ...)
    from engine.compute.backends import DASK_EXTRA

    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(f"{given}: needs Dask, an optional extra: {DASK_EXTRA}") from None
    return chosen


def _make_backend(chosen):
    """Start the backend :func:`_backend_options` chose: a scheduler that cannot be reached is
    a UsageError (``--scheduler: cannot reach ADDR: reason``)."""
    from engine.compute import backends

    kind, value = chosen
    try:
        return backends.open_backend(kind, value, timeout=backends.SCHEDULER_TIMEOUT)
    except backends.BackendError as exc:
        raise UsageError(f"{BACKEND_OPTIONS[kind]}: {exc}") from None


def _check_outputs(outputs) -> None:
    """Check every output before any work: ``(option, path, with_sidecar)`` items (path None: not
    asked for). Each path, and its sidecar, must be writable, not a special file, and distinct."""
    from engine.files.atomic import OutputPathError, check_output_path, sidecar_path

    seen = {}
    for option, path, with_sidecar in outputs:
        if path is None:
            continue
        if not str(path).strip():  # (Path('') is '.')
            raise UsageError(f"{option}: expected a file name, got {shown(str(path))}")
        p = Path(path)
        if with_sidecar and p.suffix.lower() == ".json":
            raise UsageError(f"{option}: a .json name is taken by the sidecar; choose another name than {p}")
        for what in ("", "its sidecar ") if with_sidecar else ("",):
            q = sidecar_path(p) if what else path  # (the name as given: Path drops a trailing '/')
            try:
                target = check_output_path(q)
            except OutputPathError as exc:
                raise UsageError(f"{option}: {what}{exc}") from None
            if target in seen:
                raise UsageError(
                    f"{option}: {what}{q} is also written by {seen[target]}; choose another name"
                )
            seen[target] = option if not what else f"the sidecar of {option}"


def check_outputs(outputs) -> None:
    """:func:`_check_outputs` for the app's headless commands (``vdrgui phase-figure --out``)."""
    _check_outputs(outputs)


def _check_run_memory(steps: int, rows: int, cells: int, rows_option: str) -> None:
    series = steps * SERIES_BYTES_PER_STEP
    diagram = rows * cells
    if series + diagram <= RUN_MEMORY_BUDGET:
        return
    mib = RUN_MEMORY_BUDGET >> 20
    if series > RUN_MEMORY_BUDGET or not rows:
        raise UsageError(
            f"--steps: run keeps the series of every measured step ({SERIES_BYTES_PER_STEP} bytes each), "
            f"at most {RUN_MEMORY_BUDGET // SERIES_BYTES_PER_STEP} steps in its {mib} MiB memory budget; "
            f"got {steps} (a sweep keeps no series)"
        )
    raise UsageError(
        f"{rows_option}: {rows} rows x {cells} cells of diagram and the series of {steps} steps are over "
        f"the {mib} MiB memory budget of a run; at most {(RUN_MEMORY_BUDGET - series) // cells} rows "
        "(--history-rows)"
    )


def _check_local_memory(spec, params, steps: int, rows: int) -> None:
    """The local measurements in what the run's memory budget leaves (its series, its diagram),
    from the options, before the run (ParameterError naming the option that asks for most)."""
    from engine.measure.detectors import check_local_memory, expected_records

    left = RUN_MEMORY_BUDGET - steps * SERIES_BYTES_PER_STEP - rows * params.cells
    tiles = spec.tiles[1] if spec.tiles else 1
    check_local_memory(
        spec, params.cells, left, windows=-(-steps // spec.window), tile_rows=-(-steps // tiles),
        records=expected_records(len(spec.positions), steps, params.vehicles / params.cells, params.vmax, params.length),
    )  # fmt: skip


def _announce(label: str, spec, backend) -> None:
    """A sweep estimated to take long says its runs, vehicle-updates and time on stderr first."""
    from engine.sweep.runner import ANNOUNCE_SECONDS, estimate, estimate_text

    est = estimate(spec, backend.threads)
    if est["seconds"] >= ANNOUNCE_SECONDS:
        sys.stderr.write(f"{label}: {estimate_text(est)}\n")
        sys.stderr.flush()


# -- progress ----------------------------------------------------------------------------------
class _Progress:
    """Progress and remaining time on stderr, only when stderr is a terminal."""

    def __init__(self, label: str):
        self.label = label
        self.enabled = sys.stderr.isatty()
        self.time_left = TimeLeft()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        _stop_if_interrupted()
        if not self.enabled or total <= 0:
            return
        frac = done / total
        eta = self.time_left(time.perf_counter(), done, total)
        eta_text = f", {eta:.0f} s left" if eta is not None else ""
        sys.stderr.write(f"\r{self.label}: {100 * frac:5.1f}%{eta_text}   ")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


# -- commands ----------------------------------------------------------------------------------
def cmd_run(args, argv) -> None:
    from engine.files.atomic import AtomicOutputs, sidecar_path
    from engine.files.formats import history_npz_arrays, run_sidecar, series_csv_lines
    from engine.runs import run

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
                "ramp", f"expected P_START:P_END with numbers in [0, 1], got {shown(args.p_ramp)}"
            ) from None
        params = params.with_changes(ramp=ramp)
    measurement.check(params)
    history_rows = 0
    if args.history is not None:
        hr = args.history_rows
        if hr is None:
            history_rows = measurement.steps
        elif not isinstance(hr, int) or not 1 <= hr <= measurement.steps:
            raise ParameterError(
                "history_rows", f"must be an integer in [1, {measurement.steps}], got {shown(hr)}"
            )
        else:
            history_rows = hr
    rows_option = "--history-rows" if args.history_rows is not None else "--history"
    _check_run_memory(measurement.steps, history_rows, params.cells, rows_option)
    spec = _detector_spec(args, params)
    if spec is not None:
        _check_local_memory(spec, params, measurement.steps, history_rows)
    local = _local_outputs(args.out, spec)
    from engine.models import road_from_texts

    road = road_from_texts(args.light, args.slow_zone, params)
    _check_outputs(
        [("--out", args.out, True), ("--history", args.history, False), ("--video", args.video, False)]
        + [(option, path, False) for option, (path, _) in local.items()]
    )
    video = _video_options(args)
    if video is not None:
        from engine.files.video import check_video_budget

        try:  # from the options, before the run (a GIF over its budget, refused after it, lost it)
            check_video_budget(args.video, params.cells, measurement.steps, kind=video["kind"], every=video["every"])
        except ValueError as exc:
            raise UsageError(f"--video: {exc}") from None
    result = run(
        params, measurement, keep_series=True, history_rows=history_rows, detectors=spec, road=road
    )
    _stop_if_interrupted()
    video_failure = None
    if video is not None:
        try:
            recording = _record_video(args, params, measurement, road, spec)
        except OSError as exc:  # a full disk: the run's own outputs are still written, without it
            video_failure, video = exc, None
        else:
            if recording.fps != video["fps"]:  # a GIF's 100/n frames/s
                video = {**video, "fps": recording.fps, "fps_asked": video["fps"]}
    with AtomicOutputs() as files:
        files.write_lines(args.out, series_csv_lines(result.steps, result.series))
        extra = {}
        if args.history:
            first = measurement.transient + 1
            files.write_npz(args.history, **history_npz_arrays(result.history, params, first))
            extra["history"] = str(args.history)
        if spec is not None:
            extra.update(_write_local(files, local, result.detectors, params))
        if road is not None:
            extra["road"] = road.to_dict()
        if video is not None:
            extra["video"] = {"file": str(args.video), **video}
        files.write_sidecar(sidecar_path(args.out), run_sidecar(result, argv, extra or None))
    if video_failure is not None:
        raise RunFailure(
            f"--video: {args.video}: {video_failure.strerror}; no video written, the run's outputs "
            f"were: {args.out} and its sidecar (which names no video)"
        )


def _detector_spec(args, params):
    """The local measurements the options ask for (None: none); ParameterError names the option."""
    from engine.measure.detectors import DetectorSpec, parse_positions, parse_tiles

    window = check_int("detector_window", args.detector_window, 1, DETECTORS["detector_window"].hi)
    positions = parse_positions(args.detectors, params.cells) if args.detectors else ()
    tiles = parse_tiles(args.tiles) if args.tiles else None
    if not positions:
        for name, given in (("detector_window", window != DETECTORS["detector_window"].default),
                            ("vehicle_records", args.vehicle_records)):  # fmt: skip
            if given:
                raise UsageError(f"{OPTION_OF[name]}: needs --detector (where to measure)")
    if tiles is None and args.edie != DETECTORS["edie"].default:
        raise UsageError("--edie: needs --tiles (what to integrate over)")
    if not positions and tiles is None:
        return None
    spec = DetectorSpec(positions, window, tiles, args.vehicle_records, args.edie)
    spec.check(params.cells)
    return spec


def _video_options(args) -> dict | None:
    from engine.files.video import check_video_path

    fps = check_int("video_fps", args.video_fps, 1, VIDEO["video_fps"].hi)
    every = check_int("video_every", args.video_every, 1, VIDEO["video_every"].hi)
    if args.video_kind not in VIDEO["video_kind"].choices:
        raise ParameterError("video_kind", f"must be timespace or ring, got {shown(args.video_kind)}")
    given = [f.option for f in VIDEO if f.name != "video" and getattr(args, f.name) != f.default]
    if args.video is None:
        if given:
            raise UsageError(f"{given[0]}: needs --video (the file to record)")
        return None
    try:
        check_video_path(args.video)
    except ValueError as exc:
        raise UsageError(f"--video: {exc}") from None
    return {"kind": args.video_kind, "fps": fps, "every": every}


def _record_video(args, params, measurement, road, spec):
    """The measured steps again (the same seed: the same run) as a video; its Recording. A GIF
    that cannot play at --video-fps says at what rate it plays."""
    from engine.files.video import fps_note, record_run, video_suffix
    from engine.simulation import Simulation

    if video_suffix(args.video) == ".gif" and fps_note(args.video_fps):
        sys.stderr.write(f"vdr-tca: note: --video-fps: {fps_note(args.video_fps)}\n")

    sim = Simulation(params, road=road)
    left = measurement.transient
    while left:
        n = min(left, 1 << 16)
        sim.advance(n, series=False)
        left -= n
    progress = _Progress("video")
    try:
        return record_run(
            sim, measurement.steps, args.video, kind=args.video_kind, fps=args.video_fps,
            every=args.video_every, detectors=spec.positions if spec is not None else (),
            progress=progress,
        )  # fmt: skip
    finally:
        progress.close()


def _local_outputs(out: str, spec) -> dict[str, tuple[Path, str]]:
    """The files of the local measurements, beside ``out`` (NAME.csv -> NAME.detectors.csv ...),
    by the option that asks for each, with the kind of table."""
    if spec is None:
        return {}
    from engine.files.formats import local_path

    files = {}
    if spec.positions:
        files["--detector"] = (local_path(out, "detectors"), "detectors")
    if spec.tiles is not None:
        files["--tiles"] = (local_path(out, "tiles"), "tiles")
    if spec.records:
        files["--vehicle-records"] = (local_path(out, "vehicles"), "vehicles")
    return files


def _write_local(files, local, detectors, params) -> dict:
    """Write the local measurements; the sidecar's entries about them."""
    from engine.files.formats import detector_spec_to_dict, local_table, table_csv_lines

    doc = {"detectors": detector_spec_to_dict(detectors.spec), "local_files": {}}
    for path, kind in local.values():
        table, columns = local_table(kind, params, detectors.points(), detectors.tiles(), detectors.records())
        files.write_lines(path, table_csv_lines(table, list(columns)))
        doc["local_files"][kind] = {"file": str(path), "columns": columns}
    return doc


def _cmd_sweep_like(args, argv, kind: str) -> None:
    from engine.files.atomic import AtomicOutputs, sidecar_path
    from engine.files.formats import histogram_csv, sweep_csv, sweep_sidecar

    if kind == "histograms" and not args.distributions:
        raise UsageError("--no-distributions: the histograms are the distributions")
    spec = _sweep_spec(args)
    chosen = _backend_options(args)
    local = None
    if spec.local_tiles is not None:
        from engine.files.formats import local_path

        local = local_path(args.out, "local")
    _check_outputs([("--out", args.out, True), ("--local-tiles", local, False)])
    with _make_backend(chosen) as backend:
        _announce(kind, spec, backend)
        bar = _Progress(kind)
        try:
            result = backend.run(spec, progress=bar)
        finally:
            bar.close()
        threads, where = backend.threads, backend.describe()
    _stop_if_interrupted()
    table = sweep_csv(result) if kind == "sweep" else histogram_csv(result)
    with _or_rescue(args.out, table), AtomicOutputs() as files:
        files.write_text(args.out, table)
        doc = sweep_sidecar(result, argv, threads, kind, backend=where)
        if local is not None:
            from engine.files.formats import LOCAL_POINT_COLUMNS, local_points_table, table_csv_lines

            files.write_lines(local, table_csv_lines(local_points_table(result), list(LOCAL_POINT_COLUMNS)))
            doc["local_files"] = {"local": {"file": str(local), "columns": LOCAL_POINT_COLUMNS}}
        files.write_sidecar(sidecar_path(args.out), doc)


def cmd_phase(args, argv) -> None:
    from engine.files.atomic import AtomicOutputs
    from engine.files.formats import local_path
    from engine.files.phase import check_saveable, save_phase_bytes, write_phase
    from engine.sweep.phase import PhaseMaps

    spec = _phase_spec(args)
    chosen = _backend_options(args)
    points = local_path(args.out, "points")
    save = args.save
    if save is not None and Path(save).suffix.lower() != ".npz":
        raise UsageError(f"--save: a saved result is an .npz file, got {shown(save)}")
    _check_outputs([("--out", args.out, True), ("--out", points, False), ("--save", save, False)])
    if save is not None:
        try:  # the saved file can hold everything this run has (and re-opens): before any work
            check_saveable(spec)
        except ValueError as exc:
            raise UsageError(f"--save: {shown(str(exc)).strip(chr(39))}") from None
    with _make_backend(chosen) as backend:
        _announce("phase", spec.sweep, backend)
        bar = _Progress("phase")
        try:
            result = backend.run(spec.sweep, progress=bar)
        finally:
            bar.close()
        threads, where = backend.threads, backend.describe()
    _stop_if_interrupted()
    result.backend = {**where, "threads": threads}  # (kept in --save's file, as the app keeps it)
    maps = PhaseMaps(spec, result)
    saved, lost = None, None
    if save is not None:
        try:
            saved = save_phase_bytes(spec, result, Path(args.out).stem)
        except Exception as exc:  # (checked upfront: a defect) the tables are still written
            lost = f"--save: {save} not written ({type(exc).__name__}: {shown(str(exc))})"
    from engine.files.phase import phase_csv

    with _or_rescue(args.out, phase_csv(spec, maps)), AtomicOutputs() as files:
        write_phase(files, args.out, spec, maps, argv, threads, backend=where)
        if saved is not None:
            files.write_bytes(save, saved)
    if lost is not None:
        raise RunFailure(f"{lost}; the computed tables were written: {args.out}, {points}")


class _or_rescue:
    """Around the publishing of a computed result: an OSError there (a disk that filled, a folder
    removed during the run) keeps the main table ``text`` of ``out`` in a file of the temporary
    folder and says where (RunFailure, exit 1): computed work is never lost silently."""

    def __init__(self, out, text: str):
        self.out, self.text = out, text

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None or not issubclass(exc_type, OSError):
            return False
        import tempfile

        reason = exc.strerror or str(exc)
        try:
            fd, kept = tempfile.mkstemp(prefix=f"vdr-tca-{Path(self.out).stem[:40]}-", suffix=".csv")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(self.text)
        except OSError as again:
            raise RunFailure(f"--out: cannot write {self.out}: {reason}; the result could not be kept "
                             f"elsewhere either ({again.strerror or again})") from None  # fmt: skip
        raise RunFailure(f"--out: cannot write {self.out}: {reason}; the computed table is kept in {kept}") from None


def _scaled(exp, scale: float):
    """``exp`` with its sweep's steps multiplied by ``scale``, refused naming ``--scale``."""
    if exp.sweep is not None:
        m = exp.sweep.measurement
        limit = min(2**31 / m.steps, 2**31 / m.transient if m.transient else math.inf)
        if scale > limit:
            raise ParameterError(
                "scale",
                f"must be a number in (0, {limit:.6g}] for {exp.name} (its {m.steps} measured steps "
                f"may grow to at most 2^31), got {shown(scale)}",
            )
    try:
        return exp.scaled(scale)
    except ParameterError as exc:
        raise ParameterError("scale", f"{exp.name}: {exc}") from None


def _make_folder(outdir: Path) -> list[Path]:
    """Create ``outdir`` (and missing parents) once everything else is valid; the folders created."""
    if outdir.exists():
        if not outdir.is_dir():
            raise UsageError(f"--out: not a folder: {outdir}")
        return []
    missing, p = [], outdir
    while not p.exists():
        if p.is_symlink():
            raise UsageError(f"--out: {p} is a link to nothing")
        missing.append(p)
        p = p.parent
    if not p.is_dir():
        raise UsageError(f"--out: not a folder: {p}")
    created = []
    for d in reversed(missing):
        try:
            d.mkdir()
        except OSError as exc:
            _remove_folders(created)
            reason = "name too long" if exc.errno == errno.ENAMETOOLONG else exc.strerror
            raise UsageError(f"--out: cannot create {d}: {reason}") from None
        created.append(d)
    return created


def _remove_folders(created: list[Path]) -> None:
    for d in reversed(created):
        try:
            d.rmdir()
        except OSError:
            pass


def prepare_experiments(names, scale, out, extra_suffixes=()) -> tuple[list, Path]:
    """The experiments ``names`` scaled by ``scale``, and the folder ``out`` made ready: every
    refusal (a bad scale for one figure, an output that cannot be written) comes before any work
    and before the folder exists (``vdr-tca experiment``, ``vdrgui figure``). ``extra_suffixes``:
    more files per figure, ``NAME<suffix>`` (the figure's ``.png`` and ``.svg``). Raises
    :class:`UsageError` or ``ParameterError`` naming the option."""
    from engine import experiments
    from engine.files.bundles import experiment_files

    if out is None or not str(out).strip():
        raise UsageError("--out: required: a folder name (an existing or new folder; '.' for this one)")
    scale = COMMAND["scale"].check(scale)
    exps = [_scaled(experiments.get(name), scale) for name in names]
    outdir = Path(out)
    created = _make_folder(outdir)
    files = [f for exp in exps for f in experiment_files(exp, outdir)]
    files += [outdir / f"{exp.name}{suffix}" for exp in exps for suffix in extra_suffixes]
    try:
        _check_outputs([("--out", f, False) for f in files])
    except UsageError:
        _remove_folders(created)
        raise
    return exps, outdir


def error_line(exc: Exception) -> str:
    """The one-line message of a refusal (:class:`UsageError` or ``ParameterError``), naming the option."""
    if isinstance(exc, ParameterError):
        return f"{OPTION_OF.get(exc.name, exc.name)}: {exc.reason}"
    return str(exc)


def cmd_experiment(args, argv) -> None:
    from engine import experiments
    from engine.files.bundles import write_experiment

    if args.list:
        list_experiments()
        return
    names = experiment_names(args)
    chosen = _backend_options(args)
    exps, outdir = prepare_experiments(names, args.scale, args.out)
    with _make_backend(chosen) as backend:
        for exp in exps:
            bar = _Progress(exp.name)
            try:
                res = experiments.compute(exp, backend=backend, progress=bar)
            finally:
                bar.close()
            _stop_if_interrupted()
            write_experiment(res, outdir, argv, backend.threads, backend=backend.describe())
            print(f"{exp.name}: {outdir / exp.name}.*")


def cmd_models(args, argv) -> None:
    """Every model of the registry: what it is, where it comes from, and its parameters as
    ``--model ID`` takes them (each option with its range and default)."""
    import textwrap

    def para(text: str, indent: str) -> None:
        print(textwrap.fill(text, 100, initial_indent=indent, subsequent_indent=indent, break_on_hyphens=False))

    for m in models.MODELS.values():
        print(f"{m.id}: {m.name}, the {m.title}")
        para(m.citation, "  ")
        para(f"update: {m.update}", "  ")
        vehicle = f", a vehicle {m.length} cells" if m.length > 1 else ""
        print(f"  a cell is {m.cell_length_m:g} m{vehicle}, a step {m.time_step_s:g} s")
        if m.provenance:
            para(f"checked against: {m.provenance}", "  ")
        print("  parameters:" + "".join(f" ({name} = {value}, fixed)" for name, value in m.fixed.items()))
        for f in m.fields:
            print(f"    {f.option} {f.metavar or '|'.join(f.choices) or f.name.upper()}")
            count = "; run takes this or the other count, sweeps a list of counts" if f.required else ""
            para(f.help() + count, "        ")


def cmd_cluster(args, argv) -> None:
    """``vdr-tca cluster SYSTEM``: a jobqueue cluster (engine.compute.cluster). ``--dry-run`` prints the
    job script; otherwise the jobs are submitted, the scheduler's address printed on stdout, and
    the command runs until Ctrl-C (or SIGTERM), which cancels the jobs (exit 0)."""
    from engine.compute import cluster as jq
    from engine.compute.backends import BackendError

    try:
        jq.import_jobqueue()
    except BackendError as exc:
        raise UsageError(str(exc)) from None
    with jq.config_file(args.config):
        options = jq.cluster_options(
            args.system, cores=args.cores, memory=args.memory, processes=args.processes, walltime=args.walltime,
            account=args.account, queue=args.queue, job_extra=args.job_extra, interface=args.interface,
            port=args.port,
        )  # fmt: skip
        jobs = CLUSTER["jobs"].check(args.jobs)
        if not args.dry_run and jq.submit_command(args.system) is None:
            raise UsageError(
                f"SYSTEM: {jq.SUBMIT[args.system]} is not on PATH: run {PROG} cluster {args.system} on a login "
                f"node of the {args.system} cluster (--dry-run prints the job script)"
            )
        try:
            cluster = jq.make_cluster(args.system, options)
        except BackendError as exc:
            raise UsageError(str(exc)) from None
        try:
            if args.dry_run:
                sys.stdout.write(cluster.job_script())
                sys.stdout.flush()
                sys.stderr.write(
                    f"{PROG}: cluster: dry run: the script of each of {jobs} job(s), with this run's scheduler "
                    "address; nothing submitted\n"
                )
                return
            _serve_cluster(cluster, args.system, jobs, options["processes"])
        finally:
            cluster.close()
    sys.stderr.write(f"{PROG}: cluster: stopped; its jobs are cancelled\n")


#: How often ``vdr-tca cluster`` looks at its workers (seconds).
CLUSTER_POLL = 1.0


def _serve_cluster(cluster, system: str, jobs: int, processes: int) -> None:
    """Submit the jobs, print the scheduler's address, report the workers as they come and go,
    until Ctrl-C or SIGTERM (then return; the caller closes the cluster, which cancels the jobs)."""
    from distributed import Client

    from engine.compute.backends import BackendError
    from engine.compute.cluster import submit_jobs
    from engine.compute.dask_plugins import register_warm_up

    previous = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    client = Client(cluster, set_as_default=False)
    try:
        register_warm_up(client, zoo=False)  # every worker loads the kernels as it joins
        try:
            submit_jobs(cluster, jobs)
        except BackendError as exc:
            raise RunFailure(str(exc)) from None
        address = cluster.scheduler_address
        print(address, flush=True)
        sys.stderr.write(
            f"{PROG}: cluster: {jobs} {system} job(s) of {processes} worker(s) submitted; sweeps run on them with "
            f"--scheduler {address}; Ctrl-C cancels the jobs\n"
        )
        sys.stderr.flush()
        workers = None
        try:
            while True:
                n = len(client.nthreads())
                if n != workers:
                    sys.stderr.write(f"{PROG}: cluster: {n} worker(s) connected\n")
                    sys.stderr.flush()
                    workers = n
                time.sleep(CLUSTER_POLL)
        except KeyboardInterrupt:
            pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        client.close()


COMMANDS = {
    "run": cmd_run,
    "sweep": lambda a, v: _cmd_sweep_like(a, v, "sweep"),
    "histograms": lambda a, v: _cmd_sweep_like(a, v, "histograms"),
    "phase": cmd_phase,
    "experiment": cmd_experiment,
    "models": cmd_models,
    "cluster": cmd_cluster,
}


_SIGINT = {"seen": False}


def _on_sigint(signum, frame):
    """Ctrl-C: KeyboardInterrupt, and a note of it. An interrupt that lands in a callback from
    C (Numba loading its cached kernels calls back into Python) is swallowed there; the note
    makes the command stop at its next check (:func:`_stop_if_interrupted`) all the same."""
    _SIGINT["seen"] = True
    raise KeyboardInterrupt


def _stop_if_interrupted() -> None:
    """Before outputs are published, and between chunks: a Ctrl-C seen but swallowed stops here."""
    if _SIGINT["seen"]:
        raise KeyboardInterrupt


def _quiet_swallowed_interrupt(unraisable, previous=sys.unraisablehook) -> None:
    """A KeyboardInterrupt swallowed in a callback from C is noted by :func:`_on_sigint` and acted
    on: no traceback for it ("Exception ignored on calling ctypes callback function")."""
    if not isinstance(unraisable.exc_value, KeyboardInterrupt):
        previous(unraisable)


def main(argv: list[str] | None = None) -> int:
    if signal.getsignal(signal.SIGINT) is _interrupted_early:  # from now on Ctrl-C cleans up
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = _quiet_swallowed_interrupt
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser()
        args = parser.parse_args(_join_values(parser, argv))
        COMMANDS[args.command](args, [PROG, *argv])
    except (UsageError, ParameterError) as exc:
        return _fail(error_line(exc), 2)
    except KeyboardInterrupt as exc:
        return _fail(str(exc) or "interrupted; no output written", 130)
    except RunFailure as exc:
        return _fail(f"failed: {exc}", 1)
    except BrokenPipeError:  # the reader of a listing left (``vdr-tca models | head``): no more to say
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # (Python's flush at exit would fail again)
        return 0
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
            return _unexpected(exc)
        where = f" writing {exc.filename}" if exc.filename else ""
        return _fail(f"failed: the disk is full (no space left{where}); none of this group of outputs was written", 1)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
    except Exception as exc:  # a failure while running: one line unless debugging
        return _unexpected(exc)
    return 0


def _unexpected(exc: BaseException) -> int:
    if os.environ.get("VDR_TCA_DEBUG"):
        raise exc
    return _fail(f"failed: {type(exc).__name__}: {shown(str(exc))}", 1)


def _fail(message: str, code: int) -> int:
    sys.stderr.write(f"{PROG}: error: {message}\n")
    return code

