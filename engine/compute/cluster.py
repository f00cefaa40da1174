"""Dask workers in batch jobs (SLURM, PBS, SGE, LSF) through dask-jobqueue: ``vdr-tca cluster``.

A jobqueue cluster is a Dask scheduler in this process (on the login node) and ``--jobs`` batch
jobs, each running ``--processes`` Dask workers that connect back to it; sweeps run on it from
another shell with ``vdr-tca sweep ... --scheduler ADDRESS`` (engine.compute.backends.connect).

The options of :data:`engine.schema.CLUSTER` override the Dask config (``jobqueue.SYSTEM.*``: read
by dask from ~/.config/dask/jobqueue.yaml and ``$DASK_CONFIG``, and from ``--config FILE``, which
overrides those); an option not given leaves the config's value. Every worker process gets
``WORKER_ENV`` (one Numba thread) from lines added to the job script's prologue.

dask-jobqueue is the optional ``cluster`` extra, imported only by :func:`make_cluster`; the other
functions need dask (the ``dask`` extra).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import contextlib
import re
import shutil
import signal
import threading
from pathlib import Path

from engine.schema import BATCH_SYSTEMS, CLUSTER, ParameterError, shown

CLUSTER_EXTRA = "pip install 'vdr-tca-explorer[cluster]'"

#: dask-jobqueue's cluster class of each batch system, its submit command, and the keyword the
#: account is passed as (``#SBATCH -A``, ``#PBS -A``, ``#$ -P``, ``#BSUB -P``).
CLASSES = {"slurm": "SLURMCluster", "pbs": "PBSCluster", "sge": "SGECluster", "lsf": "LSFCluster"}
SUBMIT = {"slurm": "sbatch", "pbs": "qsub", "sge": "qsub", "lsf": "bsub"}
ACCOUNT_KEYWORD = {"slurm": "account", "pbs": "account", "sge": "project", "lsf": "project"}

_HMS = r"\d+:[0-5]\d:[0-5]\d"
#: The walltimes each system takes, and how a message says them.
WALLTIME = {
    "slurm": (re.compile(rf"^(\d+-)?{_HMS}$"), "HH:MM:SS or D-HH:MM:SS"),
    "pbs": (re.compile(rf"^{_HMS}$"), "HH:MM:SS"),
    "sge": (re.compile(rf"^{_HMS}$"), "HH:MM:SS"),
    "lsf": (re.compile(r"^\d+:[0-5]\d$"), "HH:MM"),
}
_NAME = re.compile(r"^[A-Za-z0-9_.@+:-]+$")
_MEMORY = re.compile(r"^\s*(\d+(\.\d+)?)\s*([kKmMgGtTpP]i?[bB]?)\s*$")
#: The smallest memory a job may ask for.
MIN_MEMORY = 1 << 20


def _conf(system: str, key: str, default=None):
    import dask

    return dask.config.get(f"jobqueue.{system}.{key}", default)


def _checked_name(name: str, value: str) -> str:
    if not isinstance(value, str) or not _NAME.match(value):
        raise ParameterError(name, f"expected letters, digits and _ . @ + : - only, got {shown(value)}")
    return value


def check_memory(value: str) -> str:
    """``value`` if it is an amount of memory with a unit of at least a MiB (16GB, 4GiB, 500MB)."""
    from dask.utils import parse_bytes

    m = _MEMORY.match(value) if isinstance(value, str) else None
    if m is None or parse_bytes(value) < MIN_MEMORY:
        raise ParameterError("memory", f"expected an amount with a unit, at least 1MiB (16GB, 4GiB, 500MB), got {shown(value)}")
    return value.strip()


def check_directive(value: str) -> str:
    """One line of the job script's header (without its ``#SBATCH``-like prefix)."""
    if not isinstance(value, str) or not value.strip() or any(ord(c) < 32 for c in value):
        raise ParameterError("job_extra", f"expected one line of text, got {shown(value)}")
    return value.strip()


def read_config(path: str) -> dict:
    """A Dask config file (YAML, or TOML by its ``.toml`` suffix) with a ``jobqueue`` section, as
    a dict; ParameterError(``config``) naming what is wrong, on one line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        raise ParameterError("config", f"cannot read {p}: {reason}") from None
    try:
        if p.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ParameterError("config", f"{p}: not {'TOML' if p.suffix.lower() == '.toml' else 'YAML'}: {first}") from None
    if not isinstance(data, dict) or not isinstance(data.get("jobqueue"), dict):
        keys = ", ".join(map(str, data)) if isinstance(data, dict) and data else "none"
        raise ParameterError("config", f"{p}: expected a Dask config with a jobqueue: section, got keys {keys}")
    return data


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(_flat(value, f"{name}."))
        else:
            out[name] = value
    return out


@contextlib.contextmanager
def config_file(path: str | None):
    """The Dask config with the file ``path`` (:func:`read_config`) over it, while in the block
    (None: unchanged). Only the values the file sets change; the rest stay the user's config's."""
    if path is None:
        yield
        return
    import dask

    with dask.config.set(_flat(read_config(path))):
        yield


def cluster_options(
    system: str, *, cores=None, memory=None, processes=None, walltime=None, account=None, queue=None,
    job_extra=(), interface=None, port=0,
) -> dict:  # fmt: skip
    """The keywords of dask-jobqueue's cluster class for ``system``, from the options (checked:
    ParameterError naming the option's field) over the Dask config; the worker environment
    ``WORKER_ENV`` is exported by lines after the config's ``job-script-prologue``."""
    from engine.compute.backends import QUIET_SCHEDULER, WORKER_ENV

    if system not in BATCH_SYSTEMS:
        raise ParameterError("system", f"must be one of {', '.join(BATCH_SYSTEMS)}, got {shown(system)}")
    where = f"jobqueue.{system}"
    if cores is not None:
        cores = CLUSTER["cores"].check(cores)
    else:
        cores = _conf(system, "cores")
        if cores is None:
            raise ParameterError("cores", f"required: the cores of each job (or {where}.cores in the Dask config)")
        cores = _from_config(system, "cores", lambda v: CLUSTER["cores"].check(v))
    if memory is not None:
        memory = check_memory(memory)
    elif _conf(system, "memory") is None:
        raise ParameterError("memory", f"required: the memory of each job, e.g. 16GB (or {where}.memory in the Dask config)")
    if processes is not None:
        processes = CLUSTER["processes"].check(processes)
    elif _conf(system, "processes") is not None:
        processes = _from_config(system, "processes", lambda v: CLUSTER["processes"].check(v))
    else:
        processes = cores  # one thread per worker process, as the engine's kernels want
    if cores % processes:
        raise ParameterError("processes", f"must divide --cores ({cores}), got {processes}")
    options = {"cores": cores, "processes": processes}
    if memory is not None:
        options["memory"] = memory
    if walltime is not None:
        pattern, form = WALLTIME[system]
        if not isinstance(walltime, str) or not pattern.match(walltime.strip()):
            raise ParameterError("walltime", f"expected {form} for {system}, got {shown(walltime)}")
        options["walltime"] = walltime.strip()
    if account is not None:
        options[ACCOUNT_KEYWORD[system]] = _checked_name("account", account)
    if queue is not None:
        options["queue"] = _checked_name("queue", queue)
    if interface is not None:
        options["interface"] = _checked_name("interface", interface)
    extra = [check_directive(d) for d in job_extra or ()]
    if extra:
        options["job_extra_directives"] = list(_conf(system, "job-extra-directives", None) or []) + extra
    prologue = list(_conf(system, "job-script-prologue", None) or [])
    options["job_script_prologue"] = prologue + [f"export {k}={v}" for k, v in WORKER_ENV.items()]
    port = CLUSTER["port"].check(port)
    scheduler = dict(_conf(system, "scheduler-options", None) or {})
    scheduler.setdefault("dashboard_address", QUIET_SCHEDULER["dashboard_address"])
    scheduler["port"] = port
    options["scheduler_options"] = scheduler
    return options


def _from_config(system: str, key: str, check):
    """A value of the Dask config, checked: ParameterError naming the option and the config key."""
    value = _conf(system, key)
    try:
        return check(value)
    except ParameterError as exc:
        raise ParameterError(key, f"jobqueue.{system}.{key} of the Dask config {exc.reason}") from None


def import_jobqueue():
    """dask_jobqueue, or BackendError naming the ``cluster`` extra. Its import replaces the
    SIGINT handler (dask_jobqueue.runner: Ctrl-C becomes ``sys.exit()``): the one before is put
    back, so that Ctrl-C stays a KeyboardInterrupt."""
    from engine.compute.backends import BackendError

    main = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGINT) if main else None
    try:
        import dask_jobqueue
    except ImportError:
        raise BackendError(f"cluster: needs dask-jobqueue, an optional extra: {CLUSTER_EXTRA}") from None
    finally:
        if handler is not None:
            signal.signal(signal.SIGINT, handler)
    return dask_jobqueue


def submit_command(system: str) -> str | None:
    """The path of ``system``'s submit command (sbatch, qsub, bsub), None if not on PATH."""
    return shutil.which(SUBMIT[system])


def make_cluster(system: str, options: dict):
    """dask-jobqueue's cluster for ``system`` with ``options`` (:func:`cluster_options`): its
    scheduler runs in this process; no job is submitted yet (``cluster.scale(jobs=N)``).
    BackendError on one line when dask-jobqueue refuses the options or the port is taken."""
    from engine.compute.backends import BackendError

    jobqueue = import_jobqueue()
    cls = getattr(jobqueue, CLASSES[system])
    try:
        return cls(silence_logs="error", **options)
    except (ValueError, TypeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BackendError(f"cluster: dask-jobqueue refuses the {system} options: {first}") from None
    except OSError as exc:
        raise BackendError(f"--port: the scheduler cannot listen: {exc.strerror or exc}") from None


def submit_jobs(cluster, jobs: int) -> None:
    """Submit ``jobs`` jobs of ``cluster`` and wait for the submit commands: a refusal (a bad
    account or queue) raises BackendError with the command's own error, on one line. (dask's
    ``cluster.scale(jobs=N)`` submits them in the background, where a refusal is only logged.)"""
    from engine.compute.backends import BackendError

    async def submit():
        while len(cluster.worker_spec) < jobs:
            cluster.worker_spec.update(cluster.new_worker_spec())
        await cluster._correct_state()

    try:
        cluster.sync(submit)
    except RuntimeError as exc:
        from distributed.core import Status

        for job in cluster._created:  # never submitted: failed (cluster.close asserts each job ended)
            if job.status == Status.created:
                job.status = Status.failed
        raise BackendError(submit_error(str(exc))) from None


def submit_error(text: str) -> str:
    """dask-jobqueue's many-line report of a submit command that failed, in one line: the
    command's own error (its first line on stderr)."""
    lines = [line.strip() for line in text.splitlines()]
    if "stderr:" in lines:
        after = [line for line in lines[lines.index("stderr:") + 1 :] if line]
        if after:
            return f"cluster: the job submission failed: {after[0]}"
    code = next((line for line in lines if line.startswith("Exit code")), "")
    return f"cluster: the job submission failed{': ' + code if code else ''}"
