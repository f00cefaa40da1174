"""Engine benchmarks: kernel vehicle-updates per second and a paper-scale sweep's wall time.

Run:  .venv/bin/python benchmarks/bench_engine.py [--quick]
Prints one line per figure with the median over repeats: the engine's kernel on its default (fast)
random stream and on the reference (SplitMix64) stream, next to the same figure for the first,
straightforward kernel kept in tests/straightforward.py (reference stream only), measured in the
same run, and the ratio fast / straightforward. Numbers depend on the machine; docs/performance.md's
performance table says which machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine.kernels import vdr, vdr_naive  # noqa: E402
from engine.measure.measurement import Measurement  # noqa: E402
from engine.models import ModelParameters
from engine.simulation import chunk_steps, derive_streams, initial_state  # noqa: E402
from engine.sweep.runner import run_point, run_sweep  # noqa: E402
from engine.sweep.spec import SweepSpec  # noqa: E402
from tests import straightforward  # noqa: E402


def median_rates(runners: dict, repeats: int) -> dict:
    """Median rate of each runner (a callable returning the updates it did), the runners taking
    turns in every repeat, so that a slow spell of this shared machine hits all of them alike."""
    rates = {name: [] for name in runners}
    for _ in range(repeats):
        for name, fn in runners.items():
            t0 = time.perf_counter()
            updates = fn()
            rates[name].append(updates / (time.perf_counter() - t0))
    return {name: statistics.median(r) for name, r in rates.items()}


def kernel_runner(kernel, cells, density, p0, p, measured: bool, steps: int):
    """A warmed-up callable running ``steps`` steps of ``kernel`` ("fast", "reference" or
    "straightforward") and returning the vehicle-updates done."""
    params = ModelParameters.create(cells, density=density, p0=p0, p=p, seed=1)
    x, v = initial_state(params)
    _, key = derive_streams(params.seed)
    n = params.vehicles
    ptable = np.array(params.p_by_speed, np.float64)[None, :]
    chunk = chunk_steps(n, steps)
    series = np.zeros((chunk, vdr.SERIES_COLUMNS), np.int64) if measured else vdr.empty_series()
    joint = np.zeros((params.vmax + 1, cells), np.int64) if measured else vdr.empty_joint()
    none = vdr.empty_joint()
    det = vdr.empty_detail()
    state = {"t": 0}
    if kernel == "straightforward":
        advance = straightforward.advance
    else:
        stream = vdr.STREAM_FAST if kernel == "fast" else vdr.STREAM_REFERENCE

        def advance(x, v, cells, vmax, ptable, *rest):
            vdr.advance(x, v, cells, vmax, ptable, stream, *rest, vdr.empty_local())

    def go():
        done = 0
        while done < steps:
            m = min(chunk, steps - done)
            out = series[:m] if measured else series
            advance(
                x,
                v,
                cells,
                params.vmax,
                ptable,
                key,
                state["t"],
                m,
                out,
                joint,
                none,
                10,
                vdr.empty_history(),
                *det,
            )
            state["t"] += m
            done += m
        return n * steps

    go()  # compile / warm up
    return go


def python_rate(cells, density, p0, p, steps: int) -> float:
    params = ModelParameters.create(cells, density=density, p0=p0, p=p, seed=1)
    x, v = (list(map(int, a)) for a in initial_state(params))
    key = int(derive_streams(1)[1])
    t0 = time.perf_counter()
    for t in range(1, steps + 1):
        x, v, _ = vdr_naive.step(x, v, cells, params.vmax, params.p_by_speed, key, t)
    return len(x) * steps / (time.perf_counter() - t0)


def _warm(_):
    vdr.warm_up()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    args = ap.parse_args()
    repeats = 3 if args.quick else 5
    scale = 0.2 if args.quick else 1.0
    vdr.warm_up()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )
    print(
        "kernel, one thread, M vehicle-updates/s (median of repeats): "
        "engine fast | engine reference | straightforward | fast / straightforward"
    )
    for cells in (1000, 100_000):
        for density in (0.2, 0.5):
            steps = int((20_000 if cells == 1000 else 200) * scale) or 1
            for label, p0, p, measured in (
                ("noise on, p0 = p = 0.5", 0.5, 0.5, False),
                ("p0 = 0, p = 1", 0.0, 1.0, False),
                ("noise on + every observable", 0.5, 0.5, True),
            ):
                rates = median_rates(
                    {
                        kernel: kernel_runner(kernel, cells, density, p0, p, measured, steps)
                        for kernel in ("fast", "reference", "straightforward")
                    },
                    repeats,
                )
                fast, ref, base = rates["fast"], rates["reference"], rates["straightforward"]
                print(
                    f"  K={cells:>6} k={density}  {label:28s} {fast / 1e6:7.1f} | {ref / 1e6:7.1f} | "
                    f"{base / 1e6:7.1f} | x{fast / base:4.2f}"
                )
    py = python_rate(1000, 0.2, 0.5, 0.5, 20)
    print(f"  pure-Python reference step (engine/kernels/vdr_naive.py), K=1000 k=0.2: {py / 1e6:.2f} M/s")

    print("paper-scale sweep: K=1000, 100 densities, T0=1000 + T=1e4, p0=0.5 p=0.01, random start")
    base = ModelParameters.create(1000, vehicles=0, p0=0.5, p=0.01)
    m = Measurement(int(1000 * scale), int(10_000 * scale))
    spec = SweepSpec(base, tuple(range(10, 1001, 10)), m)
    work = sum(t.work for t in spec.tasks())
    note = "  (quick: 1/5 of the steps)" if args.quick else ""
    walls = {}
    for threads in (1, 2):
        t0 = time.perf_counter()
        run_sweep(spec, threads=threads)
        walls[threads] = wall = time.perf_counter() - t0
        print(f"  {threads} thread(s):   {wall:6.2f} s wall, {work / wall / 1e6:6.1f} M updates/s{note}")
    # The same tasks on two worker processes (each compiles or loads the kernels once).
    tasks = spec.tasks()
    with ProcessPoolExecutor(max_workers=2) as pool:
        list(pool.map(_warm, range(2)))
        t0 = time.perf_counter()
        list(pool.map(run_point, sorted(tasks, key=lambda t: -t.work), chunksize=4))
        wall = time.perf_counter() - t0
    print(f"  2 processes:   {wall:6.2f} s wall, {work / wall / 1e6:6.1f} M updates/s{note}")
    print(
        f"  scaling: 2 threads x{walls[1] / walls[2]:.2f}, 2 processes x{walls[1] / wall:.2f} over one thread"
    )


if __name__ == "__main__":
    main()
