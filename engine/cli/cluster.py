"""``vdr-tca cluster SYSTEM``: a Dask scheduler here and its workers in batch jobs (SLURM, PBS,
SGE, LSF) for ``--scheduler``, until Ctrl-C."""

from __future__ import annotations

import argparse
import signal
import sys
import time

from engine.cli.options import PROG, RunFailure, UsageError, add_field
from engine.schema import CLUSTER


def add_arguments(c: argparse.ArgumentParser) -> None:
    c.add_argument("system", choices=CLUSTER["system"].choices, metavar="SYSTEM", help="|".join(CLUSTER["system"].choices))
    for f in CLUSTER:
        if f.option == "--job-extra":
            add_field(c, f, action="append", default=[])
        elif f.option:
            add_field(c, f)


def run(args, argv) -> None:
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
