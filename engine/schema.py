"""The parameter schema: every value a person can set, declared once.

A :class:`Field` says what a value is (its name, as the engine's classes and
:class:`ParameterError` name it; its type, range or choices, default and unit), how a person sets
it (label, tooltip, whether it applies to a running model at once or on Reset) and the
command-line option that sets it. The Parameters and Sweep docks, the ``vdr-tca`` options and
every map from a refusal to a field or an option are generated from these tables, and the
validation of :mod:`engine.models` and :mod:`engine.sweep` takes its ranges and defaults from
them: a parameter's label, range, default, tooltip and option are declared here once (the class
that takes it, its file codec and the code that uses it are the rest: docs/architecture.md, "How
to add a parameter").

Groups (:data:`GROUPS`): ``registry`` -- the choice of model (engine.models); ``model`` -- the
model's own parameters, which each model declares (the VDR-TCA's are
:data:`engine.models.MODEL_FIELDS`); ``measurement`` -- how a run is measured; ``sweep`` --
what a density sweep covers; ``live`` -- what the live view adds (the transient before display,
the p schedule); ``command`` -- what only the command line takes; ``detectors`` -- the local
measurements (engine.measure.detectors); ``road`` -- the bottlenecks; ``video`` -- what ``run --video``
records; ``cluster`` -- the batch jobs of ``vdr-tca cluster`` (engine.compute.cluster); ``compute`` -- where
the app's sweeps run (a machine setting). Which fields each dock shows is the app's (vdrgui.docks.forms).

Also owns the validation primitives every entry point shares (:class:`ParameterError`,
:func:`parse_number`, :func:`shown`).

Must not import Qt, pyqtgraph, vdrgui, numpy or numba (the command line reads this before the
heavy modules load).
"""

from __future__ import annotations

import math
import numbers
import os
import re
from dataclasses import dataclass
from typing import Any

from engine.kinds import SWEEP_KINDS, TITLES, Kind

TYPES = ("int", "probability", "number", "choice", "numbers", "text", "flag")
#: Memory one worker process of an embedded Dask cluster costs: measured 236 MiB resident (141 MiB
#: its own) once the kernels are loaded, on Linux with Python 3.11 and distributed 2026.11
#: (docs/performance.md), with room for its runs.
LOCAL_WORKER_BYTES = 300 << 20


class ParameterError(ValueError):
    """An invalid parameter value.

    Attributes
    ----------
    name : str
        The parameter's name, as its :class:`Field` has it (``cells``, ``vehicles``, ``density``,
        ``vmax``, ``p0``, ``p``, ``p_by_speed``, ``init``, ``v0``, ``seed``, ``ramp``, ``rng``,
        ``transient``, ``steps``, ``segments``, ``time_gap``, ``distributions``, ``densities``,
        ``curves``, ``replicas`` ...). A field answers for the names in its ``errors`` too.
    reason : str
        The message without the name.
    """

    def __init__(self, name: str, message: str):
        super().__init__(f"{name}: {message}")
        self.name = name
        self.reason = message


def parse_number(text: str):
    """A typed-in value as an int or float if it is one, else the text itself, so that the
    validation that follows names the parameter and its allowed range (CLI options, GUI fields)."""
    text = text.strip()
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def shown(value) -> str:
    """``repr(value)`` for a message, kept to one short line (huge numbers, long or multi-line text)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        text = (
            str(int(value))
            if abs(int(value)) < 10**30
            else f"an integer of {len(str(abs(int(value))))} digits"
        )
        return text
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_int(name: str, value, lo: int, hi: int) -> int:
    """``value`` as an int in [lo, hi] (an integral float counts), else ParameterError(name)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        ivalue = int(value)
    elif isinstance(value, float) and value.is_integer():
        ivalue = int(value)
    else:
        raise ParameterError(name, f"must be an integer in [{lo}, {hi}], got {shown(value)}")
    if not lo <= ivalue <= hi:
        raise ParameterError(name, f"must be an integer in [{lo}, {hi}], got {shown(ivalue)}")
    return ivalue


def check_probability(name: str, value) -> float:
    """``value`` as a float in [0, 1], else ParameterError(name)."""
    try:
        fvalue = float(value)
    except (TypeError, ValueError, OverflowError):  # (an integer too large for a float)
        raise ParameterError(name, f"must be a number in [0, 1], got {shown(value)}") from None
    if isinstance(value, bool) or not math.isfinite(fvalue) or not 0.0 <= fvalue <= 1.0:
        raise ParameterError(name, f"must be a number in [0, 1], got {shown(value)}")
    return fvalue


def check_choice(name: str, value, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``, else ParameterError(name)."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(name, f"must be one of {', '.join(choices)}, got {shown(value)}")
    return value


def machine_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def available_memory() -> int | None:
    """Bytes of memory available for new processes now (Linux's MemAvailable; else the free
    physical pages), or None where neither is known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def local_worker_limit() -> tuple[int, str]:
    """The most worker processes an embedded Dask cluster may have on this machine now, and why:
    one a core, and no more than the available memory holds at :data:`LOCAL_WORKER_BYTES` each
    (``--local-cluster``, the app's Compute setting and ``engine.compute.backends.local_cluster``)."""
    cores = machine_cores()
    memory = available_memory()
    why = f"{cores} core{'s' if cores != 1 else ''}"
    limit = cores
    if memory is not None:
        fits = max(1, memory // LOCAL_WORKER_BYTES)
        limit = min(limit, fits)
        why += f", {memory / 2**30:.1f} GiB of memory available at {LOCAL_WORKER_BYTES >> 20} MiB a worker"
    return int(limit), why


def check_local_workers(name: str, value) -> int:
    """``value`` as a worker count of an embedded Dask cluster, 1 ... :func:`local_worker_limit`,
    else ParameterError(name) saying the limit and why."""
    limit, why = local_worker_limit()
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        n = int(value)
    elif isinstance(value, float) and value.is_integer():
        n = int(value)
    else:
        raise ParameterError(name, f"must be an integer in [1, {limit}], got {shown(value)}")
    if n < 1:
        raise ParameterError(name, f"must be an integer in [1, {limit}], got {shown(n)}")
    if n > limit:
        raise ParameterError(
            name,
            f"must be an integer in [1, {limit}]: at most {limit} worker{'s' if limit != 1 else ''} on this "
            f"machine ({why}), got {shown(n)}",
        )
    return n


@dataclass(frozen=True)
class Field:
    """One value a person can set.

    Attributes
    ----------
    name : str
        The engine's name for it (the keyword of the class that takes it, and the ``name`` of
        the :class:`ParameterError` that refuses it).
    label : str
        The dock's label.
    type : {'int', 'probability', 'number', 'choice', 'numbers', 'text', 'flag'}
        ``numbers``: a comma-separated list of numbers (empty: none); ``text``: a specification
        the engine parses (a density grid, a list of families); ``flag``: on or off.
    default
        The value a new dock or an omitted option has (None: nothing, or required on the command
        line when ``required``).
    lo, hi
        The range of an ``int`` or ``number`` (inclusive; a ``number`` with ``lo`` = 0 and
        ``open_lo`` must be above it). A range that depends on other values (N <= K) is the
        widest one; the engine's class checks the rest.
    choices, choice_labels
        The values of a ``choice`` and, if different, the texts a dock shows for them.
    unit, tip
        What the value is measured in, and one line about it (the tooltip and the option's help).
    live
        Applies to the running model at once; otherwise on Reset.
    option, metavar, required
        The command-line option (None: none), its value's name, and whether it must be given
        (alone, or in a group where one of several must).
    errors
        Other :class:`ParameterError` names this field answers for (``ramp`` for the ramp's three
        fields, ``curves`` for the families).
    flag_option_off
        For a ``flag`` whose option turns it off (``--no-distributions``).
    option_help
        The option's help, where it says more or other than the tip.
    """

    name: str
    label: str
    type: str
    default: Any = None
    lo: float | None = None
    hi: float | None = None
    open_lo: bool = False
    choices: tuple = ()
    choice_labels: tuple = ()
    unit: str = ""
    tip: str = ""
    live: bool = False
    option: str | None = None
    metavar: str | None = None
    required: bool = False
    errors: tuple[str, ...] = ()
    flag_option_off: bool = False
    option_help: str = ""
    #: What an empty field means, shown greyed in it (a field whose default is None: "the ring's").
    empty_means: str = ""
    checker: Any = None

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type must be one of {TYPES}, got {self.type!r}")
        if self.type == "choice" and not self.choices:
            raise ValueError(f"{self.name}: a choice needs choices")
        if self.choice_labels and len(self.choice_labels) != len(self.choices):
            raise ValueError(f"{self.name}: one label per choice")

    # -- what it accepts -------------------------------------------------------------------------
    def range_text(self) -> str:
        """The values it takes, as a message says them: ``an integer in [1, 10000000]``."""
        if self.type == "int":
            return f"an integer in [{self.lo}, {self.hi}]"
        if self.type == "probability":
            return "a number in [0, 1]"
        if self.type == "number":
            low = "(" if self.open_lo else "["
            high = "inf)" if self.hi is None else f"{self.hi:g}]"
            return f"a number in {low}{self.lo:g}, {high}"
        if self.type == "choice":
            return "one of " + ", ".join(self.choices)
        if self.type == "numbers":
            return "comma-separated numbers"
        if self.type == "flag":
            return "on or off"
        return "text"

    def check(self, value):
        """``value`` validated against the type and range (ParameterError naming the field)."""
        if self.checker is not None:
            return self.checker(self.name, value)
        if self.type == "int":
            return check_int(self.name, value, int(self.lo), int(self.hi))
        if self.type == "probability":
            return check_probability(self.name, value)
        if self.type == "number":
            return self._check_number(value)
        if self.type == "choice":
            return check_choice(self.name, value, self.choices)
        if self.type == "flag":
            if not isinstance(value, bool):
                raise ParameterError(self.name, f"must be True or False, got {shown(value)}")
            return value
        return value

    def _check_number(self, value) -> float:
        bad = ParameterError(self.name, f"must be {self.range_text()}, got {shown(value)}")
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise bad
        try:
            fvalue = float(value)
        except OverflowError:  # an integer too large for a float (a 400-digit --lambda)
            raise bad from None
        above = fvalue > self.lo if self.open_lo else fvalue >= self.lo
        if not (math.isfinite(fvalue) and above and (self.hi is None or fvalue <= self.hi)):
            raise bad
        return fvalue

    def parse(self, text: str):
        """A typed-in text (a dock's field, an option's value) as the value the engine's class
        takes, unchecked (its validation names the field): numbers as numbers, a ``numbers`` list
        as a tuple of floats (None if empty), anything else as the text."""
        text = text.strip()
        if self.type in ("int", "probability", "number"):
            return None if not text and self.default is None else parse_number(text)  # (empty: not given)
        if self.type == "numbers":
            if not text:
                return None
            try:
                return tuple(float(x) for x in text.split(","))
            except ValueError:
                raise ParameterError(self.name, f"expected comma-separated numbers, got {shown(text)}") from None
        return text

    def text(self, value) -> str:
        """How a dock shows ``value``."""
        if value is None:
            return ""
        if isinstance(value, bool):
            return str(value)
        if isinstance(value, float):
            return f"{value:g}"
        if isinstance(value, tuple):
            return ",".join(f"{x:g}" for x in value)
        return str(value)

    def answers(self, error_name: str) -> bool:
        """Whether a refusal named ``error_name`` is about this field."""
        return error_name == self.name or error_name in self.errors

    @property
    def choice_items(self) -> tuple[tuple[str, str], ...]:
        """(value, text shown) of every choice."""
        return tuple(zip(self.choices, self.choice_labels or self.choices, strict=True))

    def help(self) -> str:
        """The option's help: what it is, the values it takes and its default."""
        if self.type == "flag":
            return self.option_help or self.tip
        text = self.option_help or self.tip
        if self.type in ("int", "number", "probability"):
            text += f"; {self.range_text()}"
        if self.text(self.default) and not self.required:
            text += f" (default {self.text(self.default)})"
        return text


class Schema:
    """Fields by name, in order."""

    def __init__(self, fields):
        self.fields: tuple[Field, ...] = tuple(fields)
        self._by_name = {f.name: f for f in self.fields}
        if len(self._by_name) != len(self.fields):
            raise ValueError("field names must be unique")

    def __getitem__(self, name: str) -> Field:
        return self._by_name[name]

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __iter__(self):
        return iter(self.fields)

    def __len__(self) -> int:
        return len(self.fields)

    def answering(self, error_name: str) -> tuple[Field, ...]:
        """The fields a refusal named ``error_name`` is about (the one of that name first)."""
        found = [f for f in self.fields if f.answers(error_name)]
        return tuple(sorted(found, key=lambda f: f.name != error_name))


# -- model-independent groups -----------------------------------------------------------------------
#: The largest ring, and the largest transient and measurement (transient + steps stay below
#: 2**32, the noise stream's step counter: engine.kernels.vdr).
MAX_CELLS = 10_000_000
MAX_STEPS = 2**31

TIME_GAP_PAIRINGS = ("pre", "post")

MEASUREMENT = Schema(
    [
        Field(
            "transient", "Transient T0", "int", 1000, 0, MAX_STEPS, unit="steps", option="--transient",
            metavar="T0", tip="steps run and discarded before measuring",
        ),
        Field(
            "steps", "Measured steps T", "int", 10_000, 1, MAX_STEPS, unit="steps", option="--steps",
            metavar="T", tip="steps measured",
        ),
        Field(
            "segments", "M2 segments L", "int", None, 1, MAX_CELLS, option="--segments", metavar="L",
            tip="equal segments of the ring for M2; must divide K (empty: 10, or the largest divisor of K "
            "below 10)",
            option_help="equal segments of the ring for M2; must divide K (default: 10, or the largest "
            "divisor of K below 10)",
            empty_means="auto: 10, or a divisor of K",
        ),
        Field(
            "time_gap", "Time-gap pairing", "choice", "pre", choices=TIME_GAP_PAIRINGS, option="--time-gap",
            tip="pre: gap before the move with the new speed; post: gap after the move",
        ),
        Field(
            "distributions", "Distributions", "flag", True, choices=("measure", "skip"),
            choice_labels=("measure", "skip (faster)"), option="--no-distributions", flag_option_off=True,
            option_help="measure only flow, speed, stopped fraction, M1 and M2 (faster; the gap and "
            "distribution columns are nan)",
            tip="speed, space-gap and time-gap distributions; skipped, a run measures flow, speed, "
            "stopped fraction, M1 and M2 only (about twice as fast on small rings)",
        ),
    ]
)

#: The experiments a sweep can be (the result tab it fills and the file kind it writes).
SWEEP = Schema(
    [
        Field(
            "kind", "Experiment", "choice", Kind.FUNDAMENTAL, choices=SWEEP_KINDS,
            choice_labels=tuple(TITLES[k].choice for k in SWEEP_KINDS),
            tip="fundamental diagram, distributions, or order parameters M1 and M2",
        ),
        Field(
            "densities", "Densities", "text", "0.01:1:100", option="--densities", metavar="SPEC",
            required=True, errors=("density",), tip="START:STOP:COUNT or k1,k2,... (N = round(k K))",
        ),
        Field(
            "vehicles", "or vehicles N", "text", "", option="--vehicles", metavar="N1,N2,...",
            required=True, tip="N1,N2,...; overrides the densities", option_help="vehicle counts",
        ),
        Field(
            "alphas", "Entry rates \u03b1", "text", "", option="--alphas", metavar="SPEC", required=True,
            tip="open road: the points are these entry probabilities, START:STOP:COUNT or a1,a2,... (the exit "
            "probability is Exit \u03b2's)",
            option_help="open road (--road open): sweep the entry probability alpha over START:STOP:COUNT or "
            "a1,a2,...; the exit's is --beta; the start --vehicles N (default 0, an empty road)",
        ),
        Field(
            "betas", "or exit rates \u03b2", "text", "", option="--betas", metavar="SPEC", required=True,
            tip="open road: the points are these exit probabilities, START:STOP:COUNT or b1,b2,... (the entry "
            "probability is Entry \u03b1's)",
            option_help="open road (--road open): sweep the exit probability beta (the entry's is --alpha)",
        ),
        Field(
            "families", "Families", "text", "", option="--family", metavar="NAME=V1,V2,...", errors=("curves",),
            tip="one curve per value: p=0,0.5,1 or model=stca,bjh; several with ';' sweep the product "
            "(NAME: model, p, p0, vmax, init or a model's own parameter); each model of a family runs "
            "at its own defaults for what was not typed",
            option_help="one curve per value; NAME is model, p, p0, vmax, init or a model's own parameter "
            "(vdr-tca models); repeated, the product is swept; each model of a family runs at its own "
            "defaults for the options not given",
        ),
        Field(
            "replicas", "Replicas", "int", 1, 1, 10_000, option="--replicas", metavar="R",
            tip="independent runs per point",
        ),
        Field(
            "kernel", "Kernel", "choice", "auto", choices=("auto", "scalar", "ensemble"), option="--kernel",
            tip="scalar: each run alone; ensemble: 64 runs of the VDR-TCA, or of a zoo model whose rule it has, "
            "in one machine word (the runs it takes: constant noise, no distributions, no road, no local "
            "points; the others run on the "
            "scalar kernel); auto: the ensemble's words where they are cheaper. The ensemble's noise "
            "differs, so its numbers agree with the scalar kernel's statistically",
        ),
        Field(
            "local_tiles", "Local points L x T", "text", "", option="--local-tiles", metavar="CELLSxSTEPS",
            tip="also measure Edie's tiles of L cells by T steps in every run of a sweep: the local (k, q) "
            "points beside the global ones (NAME.local.csv)",
        ),
    ]
)

#: The live view: the transient run before the display starts, and the p schedule.
LIVE = Schema(
    [
        Field(
            "transient", "Transient T0", "int", 0, 0, 10**9, unit="steps",
            tip="steps run before the display starts",
        ),
        Field(
            "schedule", "p schedule", "choice", "constant", choices=("constant", "ramp"),
            tip="constant p, or p ramped linearly from its start to its end value",
        ),
        Field("p_start", "ramp p start", "probability", 0.0, errors=("ramp",), tip="p at t = 0"),
        Field("p_end", "ramp p end", "probability", 1.0, errors=("ramp",), tip="p from the ramp's end on"),
        Field(
            "duration", "ramp over T steps", "int", 580, 1, 10**12, unit="steps", errors=("ramp",),
            tip="steps over which p goes from its start to its end value",
        ),
    ]
)

#: What only the command line takes: how a run is computed and saved.
COMMAND = Schema(
    [
        Field(
            "p_ramp", "p ramp", "text", None, option="--p-ramp", metavar="P_START:P_END", errors=("ramp",),
            tip="ramp p linearly over the measured steps (p0 fixed)",
        ),
        Field(
            "history_rows", "Diagram rows", "int", None, 1, MAX_STEPS, option="--history-rows", metavar="H",
            tip="rows of the diagram to save (default: every measured step)",
        ),
        Field(
            "threads", "Threads", "int", None, 1, 1024, option="--threads",
            tip="worker threads (default: all cores)",
        ),
        Field(
            "local_cluster", "Local cluster", "int", None, 1, machine_cores(), option="--local-cluster", metavar="N",
            checker=check_local_workers,
            tip="run the sweep on an embedded Dask cluster of N worker processes, one thread each "
            "(needs the dask extra; the numbers do not change)",
        ),
        Field(
            "scheduler", "Scheduler", "text", None, option="--scheduler", metavar="tcp://HOST:PORT",
            tip="run the sweep on the workers of a running Dask scheduler (needs the dask extra; the "
            "numbers do not change)",
        ),
        Field(
            "scale", "Scale", "number", 1.0, 0, None, open_lo=True, option="--scale",
            tip="multiply sweep steps by this factor (quick previews)",
        ),
    ]
)

#: The batch systems ``vdr-tca cluster`` starts Dask workers on (engine.compute.cluster, dask-jobqueue).
BATCH_SYSTEMS = ("slurm", "pbs", "sge", "lsf")

#: ``vdr-tca cluster SYSTEM``: a Dask scheduler here and its workers in batch jobs (engine.compute.cluster).
#: An option not given leaves the value to the Dask config (~/.config/dask/jobqueue.yaml, --config).
CLUSTER = Schema(
    [
        Field(
            "system", "Batch system", "choice", None, choices=BATCH_SYSTEMS,
            tip="the batch system the workers' jobs are submitted to",
        ),
        Field(
            "cores", "Cores per job", "int", None, 1, 4096, option="--cores", metavar="N",
            tip="cores each job asks for (default: jobqueue.SYSTEM.cores of the Dask config)",
        ),
        Field(
            "memory", "Memory per job", "text", None, option="--memory", metavar="SIZE",
            tip="memory each job asks for, with a unit: 16GB, 4GiB, 500MB (default: the Dask config's)",
        ),
        Field(
            "processes", "Workers per job", "int", None, 1, 4096, option="--processes", metavar="N",
            tip="Dask worker processes per job, a divisor of --cores: each runs cores / N threads "
            "(default: the Dask config's, else --cores: one thread each)",
        ),
        Field(
            "walltime", "Walltime", "text", None, option="--walltime", metavar="HH:MM:SS",
            tip="time limit of each job: HH:MM:SS (slurm also D-HH:MM:SS, lsf HH:MM; default: the Dask config's)",
        ),
        Field(
            "account", "Account", "text", None, option="--account", metavar="NAME",
            tip="the account (slurm, pbs) or project (sge, lsf) the jobs are charged to",
        ),
        Field("queue", "Queue", "text", None, option="--queue", metavar="NAME", tip="the queue or partition of the jobs"),
        Field(
            "jobs", "Jobs", "int", 1, 1, 10_000, option="--jobs", metavar="N",
            tip="jobs submitted (workers: N x --processes)",
        ),
        Field(
            "job_extra", "Job directives", "text", None, option="--job-extra", metavar="DIRECTIVE",
            tip="one more directive of the job script's header, e.g. --gres=gpu:1 (repeatable; added to "
            "the Dask config's)",
        ),
        Field(
            "interface", "Interface", "text", None, option="--interface", metavar="NAME",
            tip="the network interface the scheduler and workers use, e.g. ib0 (default: the Dask config's, "
            "else the host's address)",
        ),
        Field(
            "port", "Scheduler port", "int", 0, 0, 65535, option="--port", metavar="PORT",
            tip="the scheduler's port (0: a free one)",
        ),
        Field(
            "config", "Config file", "text", None, option="--config", metavar="FILE.yaml|FILE.toml",
            tip="a Dask config file with a jobqueue: section, read over ~/.config/dask/jobqueue.yaml",
        ),
        Field(
            "dry_run", "Dry run", "flag", False, option="--dry-run",
            tip="print the job script and exit: nothing is submitted",
        ),
    ]
)

#: Local measurements (engine.measure.detectors): point detectors, their windows, Edie's tiles.
DETECTORS = Schema(
    [
        Field(
            "detectors", "Detectors", "text", "", option="--detector", metavar="X[,X...]|evenly:N",
            tip="point detectors at cell boundaries X (between cells X-1 and X), or N spread evenly "
            "(evenly:14 is TCA+'s set)",
        ),
        Field(
            "detector_window", "Window T", "int", 60, 1, MAX_STEPS, unit="steps", option="--detector-window",
            metavar="T", tip="steps per detector reading (fixed windows of exactly T steps)",
        ),
        Field(
            "tiles", "Tiles L x T", "text", "", option="--tiles", metavar="CELLSxSTEPS",
            tip="Edie's k, q, v maps over tiles of L cells by T steps (e.g. 50x60)",
        ),
        Field(
            "vehicle_records", "Vehicle records", "flag", False, choices=("record", "off"), option="--vehicle-records",
            tip="one row per vehicle crossing a detector: time, speed, gap, headway",
        ),
        Field(
            "edie", "Edie", "choice", "exact", choices=("exact", "sampled"), option="--edie",
            choice_labels=("exact (trajectories)", "sampled (TCA+)"),
            tip="exact: the time spent and distance travelled of the trajectories in each tile; "
            "sampled: the vehicles in the tile once per step and their speeds, as TCA+ counts",
        ),
    ]
)

#: The road (engine.models.road): a ring or an open road, a traffic light, a slow zone, an on-ramp.
ROAD = Schema(
    [
        Field(
            "light", "Traffic light", "text", "", option="--light", metavar="CELL[:RED:GREEN[:OFFSET]]",
            tip="a traffic light at the cell boundary CELL, red RED steps then green GREEN steps (default "
            "30:60), the cycle shifted by OFFSET; on red its stop line is an obstacle",
        ),
        Field(
            "slow_zone", "Slow zone", "text", "", option="--slow-zone", metavar="START:END:VMAX",
            tip="cells START .. END-1 where no vehicle moves more than VMAX cells a step",
        ),
        Field(
            "road", "Road", "choice", "ring", choices=("ring", "open"), option="--road",
            choice_labels=("Ring", "Open road"),
            tip="a ring of --cells cells, or an open road of --cells cells with an entry (--alpha) and an exit (--beta)",
        ),
        Field(
            "alpha", "Entry \u03b1", "probability", 0.5, option="--alpha", metavar="A",
            tip="open road: the probability a step that a vehicle enters, when the first cells are empty",
        ),
        Field(
            "beta", "Exit \u03b2", "probability", 0.5, option="--beta", metavar="B",
            tip="open road: the probability a step that the exit is open (blocked otherwise)",
        ),
        Field(
            "entry_speed", "Entry speed", "choice", "vmax", choices=("vmax", "gap"), option="--entry-speed",
            choice_labels=("vmax", "the gap's"),
            tip="open road: an entering vehicle's speed, vmax or min(vmax, its gap)",
        ),
        Field(
            "on_ramp", "On-ramp", "text", "", option="--on-ramp", metavar="START:END:RATE",
            tip="open road: an on-ramp over cells START .. END-1 where a vehicle merges with probability RATE a step",
        ),
    ]
)

#: The ROAD fields of a ring (its bottlenecks): what sweeps and phase diagrams take so far.
RING_ROAD = ("light", "slow_zone")

#: What ``run --video`` records.
VIDEO = Schema(
    [
        Field(
            "video", "Video", "text", "", option="--video", metavar="FILE.mp4|FILE.gif",
            tip="also record the measured steps as a video (MP4 or GIF, by the suffix)",
        ),
        Field(
            "video_kind", "Video of", "choice", "timespace", choices=("timespace", "ring"), option="--video-kind",
            tip="the time-space diagram as it grows, or the ring road",
        ),
        Field(
            "video_fps", "Frames/s", "int", 25, 1, 120, option="--video-fps",
            tip="frames per second of the video (25: a rate both MP4 and GIF keep); a GIF keeps only 100/n "
            "(50, 33.3, 25, 20, 10 ...: its delays are in 1/100 s) and plays at the nearest, which the "
            "sidecar records",
        ),
        Field(
            "video_every", "Steps/frame", "int", 1, 1, MAX_STEPS, option="--video-every",
            tip="one frame every this many steps",
        ),
    ]
)

#: A phase diagram (engine.sweep.phase): its two axes, its branches (starts) and the hysteresis tolerance.
PHASE = Schema(
    [
        Field(
            "x_axis", "x axis", "text", "p0=0:1:21", option="--x", metavar="NAME=START:STOP:COUNT",
            required=True, errors=("x", "axes"),
            tip="the parameter across: NAME=START:STOP:COUNT (inclusive) or NAME=V1,V2,... (NAME: p, p0, "
            "vmax or a model's own parameter)",
        ),
        Field(
            "y_axis", "y axis", "text", "p=0:1:21", option="--y", metavar="NAME=START:STOP:COUNT",
            required=True, errors=("y",), tip="the parameter up, as the x axis",
        ),
        Field(
            "branches", "Starts", "text", "homogeneous,jam", option="--branches", metavar="INIT[,INIT...]",
            tip="one density sweep per cell from each start: the first is the free branch (its capacity), "
            "the last the congested one (its wave speed); two give the capacity drop and the hysteresis",
        ),
        Field(
            "tolerance", "Hysteresis tolerance", "number", 0.05, 0, 1, open_lo=True,
            option="--tolerance",
            tip="the branches differ (hysteresis) where their flows differ by more than this fraction of the "
            "capacity; on an open road a cell is in the maximal-current phase when its current is within this "
            "fraction of the map's largest (not given: 0.03 there)",
        ),
        Field(
            "save", "Save", "text", "", option="--save", metavar="FILE.npz",
            tip="also save the whole result (every run's statistics and class counts), which the app opens "
            "without computing (File → Open saved sweep)",
        ),
    ]
)

#: The compute backends (engine.compute.backends.open_backend makes them), and the option of
#: ``vdr-tca`` that asks for each.
BACKEND_OPTIONS = {"threads": "--threads", "dask-local": "--local-cluster", "dask-scheduler": "--scheduler"}

#: Where the app's sweeps run (the Sweep dock's Compute section; engine.compute.backends): a setting of
#: the machine, kept in the app's settings, never in a preset or a file's parameters (the numbers
#: do not depend on it). The command line's are ``--threads``, ``--local-cluster``, ``--scheduler``.
COMPUTE = Schema(
    [
        Field(
            "compute", "Compute on", "choice", "threads", choices=tuple(BACKEND_OPTIONS),
            choice_labels=("This computer (threads)", "Dask local cluster", "Dask scheduler"),
            tip="where the sweep's runs go; the numbers do not depend on it (Dask needs the dask extra)",
        ),
        Field(
            "local_workers", "Workers", "int", min(2, machine_cores()), 1, machine_cores(), unit="processes",
            checker=check_local_workers,
            tip="worker processes of the embedded Dask cluster, one thread each",
        ),
        Field(
            "scheduler_address", "Scheduler", "text", "tcp://127.0.0.1:8786",
            tip="the address of a running Dask scheduler (dask scheduler; dask worker ADDRESS on each machine)",
        ),
    ]
)

#: A Dask scheduler's address as ``--scheduler`` and the Compute section take it.
SCHEDULER_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):([0-9]{1,5})$")


def check_address(name: str, text) -> str:
    """``text`` (stripped) if it is a scheduler address ``tcp://HOST:PORT`` (or ``tls://``, port
    1 ... 65535), else ParameterError(name)."""
    address = text.strip() if isinstance(text, str) else ""
    m = SCHEDULER_ADDRESS.match(address)
    if not m or not 1 <= int(m[3]) <= 65535:
        raise ParameterError(name, f"expected tcp://HOST:PORT (port 1 ... 65535), got {shown(text)}")
    return address


GROUPS = ("registry", "model", "measurement", "sweep", "live", "command", "detectors", "road", "video", "phase", "cluster", "compute")
