"""A phase diagram's scaling with the number of workers, and the wall time of the full one.

Run:  .venv/bin/python benchmarks/bench_phase.py [--cells-per-axis N] [--steps T] [--max-workers W]
A (p0, p) phase diagram of N x N cells (default 6 x 6), each a density sweep of the VDR-TCA on
K = 1000 (50 densities, T0 = T / 5, T steps, homogeneous start and jam, flow and M2 only), on
1 ... W local threads and on an embedded Dask cluster of 1 ... W worker processes. Prints each
wall time, the vehicle-updates per second, the speed-up and efficiency against one worker, and
whether every run gives the same maps (it must). Then, from the rate of one worker, the expected
wall time of a 21 x 21 (p0, p) diagram at the paper's fundamental-diagram parameters (K = 1000,
100 densities, T0 = 1000, T = 10^4, both starts) on 64 cores, with the Dask overhead measured
here. An estimate on paper: the per-core rate of another machine differs, and so does the
scheduler's latency on a real cluster. Numbers depend on what else runs on this machine.
Last, the same diagram on this machine's threads on each kernel (scalar, ensemble, auto: the
maps agree within the statistics, not bit for bit), and the paper-scale diagram's wall time here
from each kernel's measured rate (``--paper``: run it instead of estimating it).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine import warm_up  # noqa: E402
from engine.compute import backends  # noqa: E402
from engine.measure.measurement import Measurement  # noqa: E402
from engine.models import ModelParameters
from engine.sweep.phase import QUANTITY_NAMES, PhaseMaps, PhaseSpec, parse_axis  # noqa: E402


def spec_of(n: int, vehicles, measurement, kernel: str = "scalar") -> PhaseSpec:
    base = ModelParameters.create(1000, vehicles=0, vmax=5, p0=0.0, p=0.0)
    return PhaseSpec(
        base, vehicles, parse_axis(f"p0=0:1:{n}"), parse_axis(f"p=0:1:{n}"), measurement, kernel=kernel
    )


def work_of(spec: PhaseSpec) -> int:
    return sum(t.work for t in spec.sweep.tasks())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells-per-axis", type=int, default=6)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--max-workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--no-dask", action="store_true", help="threads only")
    ap.add_argument("--paper", action="store_true", help="run the paper-scale diagram on each kernel (minutes)")
    args = ap.parse_args()

    n = args.cells_per_axis
    measurement = Measurement(args.steps // 5, args.steps, distributions=False)
    spec = spec_of(n, tuple(range(20, 1001, 20)), measurement)
    work = work_of(spec)
    runs = len(spec.sweep.tasks())
    print(f"(p0, p) phase diagram {n} x {n}, K = 1000, 50 densities, T0 = {measurement.transient}, "
          f"T = {measurement.steps}, 2 starts: {runs} runs, {work / 1e9:.2f}e9 vehicle-updates; "
          f"{os.cpu_count()} cores")  # fmt: skip
    warm_up(zoo=False)
    kinds = ["threads"] + ([] if args.no_dask else ["dask-local"])
    reference = None
    rates = {}
    overhead = []
    for workers in range(1, args.max_workers + 1):
        times = {}
        for kind in kinds:
            t0 = time.perf_counter()
            backend = backends.ThreadBackend(workers) if kind == "threads" else backends.local_cluster(workers)
            startup = time.perf_counter() - t0
            with backend:
                t1 = time.perf_counter()
                result = backend.run(spec.sweep)
                wall = time.perf_counter() - t1
            maps = PhaseMaps(spec, result)
            if reference is None:
                reference = maps
            same = all(np.array_equal(maps.maps[q], reference.maps[q], equal_nan=True) for q in QUANTITY_NAMES)
            times[kind] = wall
            rates[kind, workers] = work / wall
            base = rates[kind, 1]
            speedup = rates[kind, workers] / base
            extra = f", start-up {startup:.2f} s" if kind != "threads" else ""
            print(f"  {kind:10s} {workers} worker(s): {wall:6.2f} s, {work / wall / 1e6:6.0f} M updates/s, "
                  f"speed-up {speedup:4.2f}, efficiency {speedup / workers:4.0%}{extra}; same maps: {same}")  # fmt: skip
        if "dask-local" in times:
            overhead.append(times["dask-local"] / times["threads"] - 1)

    paper = spec_of(21, tuple(range(10, 1001, 10)), Measurement(1000, 10_000, distributions=False))
    paper_work = work_of(paper)
    per_core = rates["threads", 1]
    dask_extra = max(overhead) if overhead else 0.15
    cores = 64
    seconds = paper_work / (per_core * cores) * (1 + dask_extra)
    print(f"21 x 21 (p0, p) at the paper's parameters: {len(paper.sweep.tasks())} runs, "
          f"{paper_work / 1e12:.2f}e12 vehicle-updates; one core here: {per_core / 1e6:.0f} M updates/s "
          f"-> {paper_work / per_core / 3600:.1f} h on one core; on {cores} cores with the Dask overhead "
          f"measured here ({dask_extra:+.0%}): about {seconds / 60:.1f} min (+ the cluster's start-up)")  # fmt: skip
    kernels(n, measurement, args.max_workers, paper_work, args.paper)


def kernels(n, measurement, workers, paper_work, paper_run) -> None:
    """The diagram on each kernel, on this machine's threads, and the paper-scale one from each rate."""
    print(f"the {n} x {n} diagram on each kernel, {workers} thread(s):")
    rates = {}
    for kernel in ("scalar", "ensemble", "auto"):
        spec = spec_of(n, tuple(range(20, 1001, 20)), measurement, kernel)
        with backends.ThreadBackend(workers) as backend:
            t = time.perf_counter()
            backend.run(spec.sweep)
            wall = time.perf_counter() - t
        rates[kernel] = work_of(spec) / wall
        print(f"  {kernel:8s} {wall:6.2f} s, {rates[kernel] / 1e6:6.0f} M vehicle-updates/s "
              f"({rates[kernel] / rates['scalar']:4.2f}x the scalar kernel)")  # fmt: skip
    for kernel, rate in rates.items():
        if paper_run:
            spec = spec_of(21, tuple(range(10, 1001, 10)), Measurement(1000, 10_000, distributions=False), kernel)
            with backends.ThreadBackend(workers) as backend:
                t = time.perf_counter()
                backend.run(spec.sweep)
                print(f"  the paper-scale diagram (88,200 runs) on {kernel}: {time.perf_counter() - t:.0f} s")
        else:
            print(f"  the paper-scale diagram (88,200 runs) on {kernel}, {workers} thread(s): about "
                  f"{paper_work / rate:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
