"""The ``vdr-tca`` command line (docs/conventions.md): :data:`COMMANDS`, one row per command,
each in its own module (engine.cli.<module>: its ``add_arguments`` and its ``run``) over the
options they share (engine.cli.options); :func:`main` parses, runs the command and turns every
outcome into one line and an exit code. No Qt.

Exit codes: 0 done; 2 bad input (one line ``vdr-tca: error: --option: ...`` on stderr, checked
before any work, no output written); 1 a failure while running; 130 interrupted. Every output path
is checked before the computation; outputs are written atomically with a JSON sidecar that records
their sizes and SHA-256 (``engine.files.atomic``).

The heavy modules (numpy, numba) are imported inside each command's ``run``, after Ctrl-C is
handled: an interrupt while they load is one line and exit 130, like any other. To add a command:
its module and one row of :data:`COMMANDS`.
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
from collections.abc import Callable
from typing import NamedTuple

from engine import __version__, _interrupted_early  # (engine/__init__ handles an early Ctrl-C)
from engine.cli import cluster, experiment, models, phase, run, sweep
from engine.cli.options import (
    INTERRUPTED,
    PROG,
    Parser,
    RunFailure,
    UsageError,
    error_line,
    join_values,
)
from engine.schema import ParameterError, shown


class Command(NamedTuple):
    """A command of ``vdr-tca``: its name, its line in ``--help``, the function that adds its
    options to its parser and the one that runs it (``run(args, argv)``); ``description``: its
    own ``--help``'s text, if more than the line."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, list[str]], None]
    description: str | None = None


#: The commands, in the order ``--help`` lists them.
COMMANDS = {
    c.name: c
    for c in (
        Command("run", "one run; per-step series CSV (and time-space diagram)", run.add_arguments, run.run),
        Command(
            "sweep", "density sweep; one row per density (fundamental diagram)", sweep.add_arguments, sweep.run_sweep
        ),
        Command(
            "histograms", "speed, space-gap and time-gap distributions per density", sweep.add_arguments,
            sweep.run_histograms,
        ),
        Command(
            "phase", "phase diagram: a density sweep per cell of a grid over two parameters, reduced to "
            "capacity, capacity drop, hysteresis, wave speed and transitions (long CSV)",
            phase.add_arguments, phase.run,
        ),
        Command(
            "experiment", "compute the data of one of the paper's figures", experiment.add_arguments, experiment.run
        ),
        Command(
            "models", "list the models: each one's parameters, defaults, ranges and citation", models.add_arguments,
            models.run,
        ),
        Command(
            "cluster", "a Dask scheduler here and its workers in batch jobs (SLURM, PBS, SGE, LSF) for --scheduler",
            cluster.add_arguments, cluster.run,
            description="Start a Dask scheduler here and --jobs batch jobs of Dask workers (dask-jobqueue, the "
            "cluster extra), print the scheduler's address and run until Ctrl-C, which cancels the jobs. Options "
            "not given come from the Dask config (~/.config/dask/jobqueue.yaml, --config; docs/conventions.md, "
            "Compute backends).",
        ),
    )
}  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``vdr-tca``: one subparser per row of :data:`COMMANDS`."""
    parser = Parser(
        prog=PROG, allow_abbrev=False, description="VDR-TCA traffic cellular automaton (Maerivoet & De Moor)."
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for c in COMMANDS.values():
        described = {} if c.description is None else {"description": c.description}
        c.add_arguments(sub.add_parser(c.name, help=c.help, allow_abbrev=False, **described))
    return parser


def _on_sigint(signum, frame):
    """Ctrl-C: KeyboardInterrupt, and a note of it. An interrupt that lands in a callback from
    C (Numba loading its cached kernels calls back into Python) is swallowed there; the note
    makes the command stop at its next check (engine.cli.options.stop_if_interrupted) all the same."""
    INTERRUPTED["seen"] = True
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
        args = parser.parse_args(join_values(parser, argv))
        COMMANDS[args.command].run(args, [PROG, *argv])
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
