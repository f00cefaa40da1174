"""The Dask backend's overhead against the local threads, on a paper-scale sweep.

Run:  .venv/bin/python benchmarks/bench_dask.py [--scale F] [--workers N] [--repeats R]
The sweep is ``engine.experiments.get("fd-normal").sweep`` (K = 1000, 100 densities, two curves,
T0 = 1000, T = 10^4; ``--scale`` multiplies its steps). Prints the wall time of the sweep on N
threads (run_sweep) and on an embedded LocalCluster of N worker processes, one thread each
(engine.compute.backends.local_cluster), their median over repeats (the backends taking turns, so a
slow spell of a shared machine hits both), the overhead in per cent (target: at most 15 %), the
cluster's start-up (processes, imports, kernels loaded) separately, and whether the results are
identical (they must be). Numbers depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine import experiments, warm_up  # noqa: E402
from engine.compute import backends  # noqa: E402
from engine.measure.observables import SCALARS  # noqa: E402


def same(a, b) -> bool:
    return all(np.array_equal(a.scalars[n], b.scalars[n], equal_nan=True) for n in SCALARS) and all(
        np.array_equal(getattr(a, n), getattr(b, n))
        for n in ("seeds", "speed_counts", "space_gap_counts", "time_gap_counts", "completed")
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the sweep's steps (default 1)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="threads / workers (default: cores)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    exp = experiments.get("fd-normal")
    if args.scale != 1.0:
        exp = exp.scaled(args.scale)
    spec = exp.sweep
    tasks = spec.tasks()
    work = sum(t.work for t in tasks)
    print(f"fd-normal sweep, scale {args.scale:g}: {len(tasks)} runs, {work / 1e9:.2f}e9 vehicle-updates, "
          f"{args.workers} threads / workers, {os.cpu_count()} cores")  # fmt: skip
    warm_up(zoo=False)
    threads = backends.ThreadBackend(args.workers)
    t0 = time.perf_counter()
    dask = backends.local_cluster(args.workers)
    startup = time.perf_counter() - t0
    groups = backends.bundles(tasks, backends.bundle_target(tasks, dask.workers))
    print(f"LocalCluster start-up (processes, imports, kernels loaded): {startup:.2f} s; "
          f"{len(groups)} Dask tasks (bundles), {len(tasks) / len(groups):.1f} runs each")  # fmt: skip
    times = {"threads": [], "dask-local": []}
    results = {}
    try:
        for _ in range(args.repeats):
            for name, b in (("threads", threads), ("dask-local", dask)):
                t = time.perf_counter()
                results[name] = b.run(spec)
                times[name].append(time.perf_counter() - t)
    finally:
        dask.close()
    for name, ts in times.items():
        rate = work / statistics.median(ts) / 1e6
        print(f"{name:11s} median {statistics.median(ts):7.2f} s  (runs: {', '.join(f'{t:.2f}' for t in ts)})"
              f"  {rate:6.0f} M updates/s")  # fmt: skip
    med_t, med_d = statistics.median(times["threads"]), statistics.median(times["dask-local"])
    print(f"overhead of dask-local over threads: {100 * (med_d / med_t - 1):+.1f} % (target <= 15 %); "
          f"with start-up: {100 * ((med_d + startup) / med_t - 1):+.1f} %")  # fmt: skip
    print(f"results identical: {same(results['threads'], results['dask-local'])}")


if __name__ == "__main__":
    main()
