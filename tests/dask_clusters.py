"""The Dask local clusters the compute tests start: quiet, no dashboard, one thread per worker.

``processes=False`` runs the workers as threads of the test (fast; ``protocol="tcp"`` gives an
address that ``--scheduler`` takes); ``processes=True`` starts them as processes with the workers'
environment (``backends.WORKER_ENV``), so that a test can kill one."""

from __future__ import annotations

import logging

from distributed import LocalCluster

from engine.compute import backends


def local_cluster(n_workers: int = 2, *, processes: bool = False, **extra) -> LocalCluster:
    options = {"env": backends.WORKER_ENV} if processes else {}
    return LocalCluster(
        processes=processes, n_workers=n_workers, threads_per_worker=1, dashboard_address=None,
        scheduler_kwargs=backends.QUIET_SCHEDULER, silence_logs=logging.ERROR, **options, **extra,
    )  # fmt: skip
