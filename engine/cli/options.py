"""What every command of ``vdr-tca`` shares: the options made from the schema's fields
(:func:`add_field`, :data:`OPTION_OF`, the model's, the compute backend's and the experiment
options that ``vdrgui figure`` takes too), the parser that reports one line, building engine
objects from options, the checks of outputs before any work, progress on stderr, and the two
refusals with their exit codes: :class:`UsageError` (2) and :class:`RunFailure` (1).

numpy-free at import (the Ctrl-C promise of engine.cli): the engine's heavy modules are imported
inside the functions that need them. No Qt.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import math
import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from engine import models
from engine.measure.measurement import Measurement
from engine.schema import (
    BACKEND_OPTIONS,
    COMMAND,
    MEASUREMENT,
    PHASE,
    SWEEP,
    Field,
    ParameterError,
    check_address,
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


#: Positional arguments, as error messages name them.
_POSITIONAL = {"command": "COMMAND", "name": "NAME", "system": "SYSTEM"}


_OPTION_NAME = re.compile(r"^--?[A-Za-z][A-Za-z0-9_-]*$")


class UsageError(Exception):
    """Bad input: reported as one line and exit code 2."""


class RunFailure(Exception):
    """A failure while running that its message explains in one line: exit code 1, the message
    as it is (``vdr-tca: error: failed: MESSAGE``)."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line ``--option: reason``, exit 2, no usage dump
        commands = [c for a in self._actions if isinstance(a, argparse._SubParsersAction) for c in a.choices]
        raise UsageError(_usage_message(message, self.prog, commands))


def _usage_message(message: str, prog: str = PROG, commands=()) -> str:
    """argparse's error messages in the form ``--option: reason`` (``COMMAND``, ``NAME`` for the
    positional arguments; ``commands``: the commands a missing COMMAND lists)."""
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
            listed = ", ".join(commands[:-1]) + f" or {commands[-1]}" if commands else "a command"
            return f"COMMAND: required: {listed} (see {PROG} --help)"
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


def join_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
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


class Once(argparse.Action):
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


def add_field(group, field: Field, **changes) -> None:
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
        opts["action"] = Once
    opts.update(changes)
    group.add_argument(field.option, **opts)


#: File options whose field's default is "" (none): not given is None, so that a given '' is
#: refused as a name, never taken for "no file".
PATH_DEFAULT = {"save": {"default": None}, "video": {"default": None}}


def model_fields() -> dict[str, Field]:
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


def add_model_options(p: argparse.ArgumentParser, measured: bool = True) -> None:
    g = p.add_argument_group("model (each model takes its own: see vdr-tca models)")
    add_field(g, models.MODEL_FIELD)
    for f in model_fields().values():
        if f.name not in COUNTS:
            add_field(g, f, default=None)
    if measured:
        m = p.add_argument_group("measurement")
        for f in MEASUREMENT:
            add_field(m, f)


def add_compute_options(p: argparse.ArgumentParser) -> None:
    """Where the runs go: --threads here, or Dask (--local-cluster N | --scheduler ADDR)."""
    g = p.add_argument_group("compute backend (docs/conventions.md, Compute backends)")
    add_field(g, COMMAND["threads"])
    dask = g.add_mutually_exclusive_group()
    add_field(dask, COMMAND["local_cluster"])
    add_field(dask, COMMAND["scheduler"])


def add_experiment_options(p: argparse.ArgumentParser, backends: bool = False) -> None:
    """The options of ``vdr-tca experiment``, which ``vdrgui figure`` takes too."""
    p.add_argument("name", nargs="?", help="figure name (see --list)")
    p.add_argument("--list", action="store_true", help="list the figures")
    p.add_argument("--all", action="store_true", help="every figure")
    p.add_argument("--out", metavar="DIR", action=Once, help="output folder (created if missing)")
    add_field(p, COMMAND["scale"])
    add_field(p, SWEEP["kernel"])
    if backends:
        add_compute_options(p)
    else:
        add_field(p, COMMAND["threads"])


def experiment_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """A parser of the experiment options alone (``vdrgui figure``): bad input raises UsageError."""
    p = Parser(prog=prog, allow_abbrev=False, description=description)
    add_experiment_options(p)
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


# -- building engine objects from options ------------------------------------------------------
def parameters_of(args, **where):
    """The model's parameters from its options (and the count of vehicles ``where``): an option
    of another model's parameter is refused, naming the model's own."""
    model = models.get(args.model)
    given = {}
    for f in model_fields().values():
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


def measurement_of(args) -> Measurement:
    return Measurement(**{f.name: getattr(args, f.name) for f in MEASUREMENT})


@contextlib.contextmanager
def naming_the_points(args):
    """A refusal of the densities or vehicle counts, inside, named as the option that gave the
    points (``--densities`` or ``--vehicles``)."""
    try:
        yield
    except ParameterError as exc:
        if exc.name in ("densities", "density", "vehicles"):
            raise ParameterError("densities" if args.densities is not None else "vehicles", exc.reason) from None
        raise


def vehicles_of(args, cells: int) -> tuple[int, ...]:
    from engine.sweep.spec import parse_vehicles, vehicles_for_densities

    if args.densities is not None:
        return vehicles_for_densities(args.densities, cells)
    return parse_vehicles(args.vehicles, cells)


def _threads(value) -> int:
    from engine.sweep.runner import default_threads

    return default_threads() if value is None else COMMAND["threads"].check(value)


def backend_options(args) -> tuple[str, object]:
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


def make_backend(chosen):
    """Start the backend :func:`backend_options` chose: a scheduler that cannot be reached is
    a UsageError (``--scheduler: cannot reach ADDR: reason``)."""
    from engine.compute import backends

    kind, value = chosen
    try:
        return backends.open_backend(kind, value, timeout=backends.SCHEDULER_TIMEOUT)
    except backends.BackendError as exc:
        raise UsageError(f"{BACKEND_OPTIONS[kind]}: {exc}") from None


def check_outputs(outputs) -> None:
    """Check every output before any work (and the app's headless commands': ``vdrgui
    phase-figure --out``): ``(option, path, with_sidecar)`` items (path None: not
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


def announce(label: str, spec, backend) -> None:
    """A sweep estimated to take long says its runs, vehicle-updates and time on stderr first."""
    from engine.sweep.runner import ANNOUNCE_SECONDS, estimate, estimate_text

    est = estimate(spec, backend.threads)
    if est["seconds"] >= ANNOUNCE_SECONDS:
        sys.stderr.write(f"{label}: {estimate_text(est)}\n")
        sys.stderr.flush()


# -- progress ----------------------------------------------------------------------------------
class Progress:
    """Progress and remaining time on stderr, only when stderr is a terminal."""

    def __init__(self, label: str):
        self.label = label
        self.enabled = sys.stderr.isatty()
        self.time_left = TimeLeft()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        stop_if_interrupted()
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


class or_rescue:
    """Around the publishing of a computed result: an OSError there (a disk that filled, a folder
    removed during the run) keeps the main table of ``out`` (``text()`` gives it, made only then)
    in a file of the temporary folder and says where (RunFailure, exit 1): computed work is never
    lost silently."""

    def __init__(self, out, text: Callable[[], str]):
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
                f.write(self.text())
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


def experiments_of(names, scale, kernel=None) -> list:
    """The experiments ``names`` (checked names: :func:`experiment_names`) scaled by ``scale``, their
    sweeps on ``kernel`` if given: ParameterError naming ``scale`` or ``kernel`` (``vdr-tca experiment``,
    ``vdrgui figure``, engine.lab.experiment)."""
    from engine import experiments

    scale = COMMAND["scale"].check(scale)
    if kernel is not None:
        kernel = SWEEP["kernel"].check(kernel)
    exps = [_scaled(experiments.get(name), scale) for name in names]
    if kernel is not None:
        exps = [exp.on_kernel(kernel) for exp in exps]
    return exps


def prepare_experiments(names, scale, out, extra_suffixes=(), kernel=None) -> tuple[list, Path]:
    """The experiments ``names`` scaled by ``scale`` (their sweeps on ``kernel``, if given), and the folder ``out`` made ready: every
    refusal (a bad scale for one figure, an output that cannot be written) comes before any work
    and before the folder exists (``vdr-tca experiment``, ``vdrgui figure``). ``extra_suffixes``:
    more files per figure, ``NAME<suffix>`` (the figure's ``.png`` and ``.svg``). Raises
    :class:`UsageError` or ``ParameterError`` naming the option."""
    from engine.files.bundles import experiment_files

    if out is None or not str(out).strip():
        raise UsageError("--out: required: a folder name (an existing or new folder; '.' for this one)")
    exps = experiments_of(names, scale, kernel)
    outdir = Path(out)
    created = _make_folder(outdir)
    files = [f for exp in exps for f in experiment_files(exp, outdir)]
    files += [outdir / f"{exp.name}{suffix}" for exp in exps for suffix in extra_suffixes]
    try:
        check_outputs([("--out", f, False) for f in files])
    except UsageError:
        _remove_folders(created)
        raise
    return exps, outdir


def error_line(exc: Exception) -> str:
    """The one-line message of a refusal (:class:`UsageError` or ``ParameterError``), naming the option."""
    if isinstance(exc, ParameterError):
        return f"{OPTION_OF.get(exc.name, exc.name)}: {exc.reason}"
    return str(exc)


#: A Ctrl-C came: engine.cli.main's handler notes it, :func:`stop_if_interrupted` acts on it.
INTERRUPTED = {"seen": False}


def stop_if_interrupted() -> None:
    """Before outputs are published, and between chunks: a Ctrl-C seen but swallowed stops here."""
    if INTERRUPTED["seen"]:
        raise KeyboardInterrupt
