"""The ensemble kernel (engine.ensemble) beside the scalar one, in one run on this machine.

Run:  .venv/bin/python benchmarks/bench_ensemble.py [--quick]

1. The kernel: one word of 64 VDR-TCA rings of K = 1000 cells, vmax = 5, k = 0.2, noise on
   (p0 = 0.5, p = 0.01: the paper's normal case; p0 = 0, p = 0.5; p0 = p = 0, no random word at
   all), as cell-lane updates per second and vehicle-updates per second, without observables (the
   transient), with flow, speed, stopped fraction, M1 and M2, and with every observable (the
   distributions too: each lane's joint speed and gap counts, its Summary made); the same 64
   runs on the scalar kernel with the same observables (``distributions=False``) and with every
   one, side by side. Medians over repeats, the kernels taking turns.
2. The zoo's models the ensemble kernel runs (engine.ensemble.words.lane_rule), each at its
   defaults (the parallel TASEP at p = 0.25): the same word of 64 rings beside the model's
   scalar zoo kernel, with the observables the ensemble measures, as vehicle-updates per second.
3. A sweep: the paper's normal case over 100 densities (K = 1000, T0 = 1000, T = 2000 in quick
   mode, else the paper's 10^4) with 1 and with 64 replicas per point, on both kernels and on
   ``auto``, 2 threads.
4. Memory: the peak of a word's allocations (tracemalloc) on a ring of 10^6 cells, 64 lanes.
5. ``--crossover``: where a word pays, the table behind ``auto``'s cost model
   (engine.sweep.words.pays): a word of 64 runs against the same runs on the scalar kernel, over
   K, k and the noise, in ns per step, beside what the model predicts.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine.ensemble import words  # noqa: E402
from engine.measure.measurement import Measurement  # noqa: E402
from engine.models import ModelParameters, get  # noqa: E402
from engine.runs import run  # noqa: E402
from engine.sweep.runner import run_sweep  # noqa: E402
from engine.sweep.spec import SweepSpec  # noqa: E402

CELLS, VMAX, DENSITY = 1000, 5, 0.2


def _lanes(p0, p):
    return [ModelParameters.create(CELLS, density=DENSITY, vmax=VMAX, p0=p0, p=p, seed=r) for r in range(64)]


def kernel_rates(p0, p, steps, repeats):
    lanes = _lanes(p0, p)
    vehicles = sum(x.vehicles for x in lanes)
    cases = {
        "ensemble, no observables": lambda: words.run_sums(
            lanes, Measurement(steps, 1, distributions=False), 1
        ),
        "ensemble, its observables": lambda: words.run_sums(
            lanes, Measurement(0, steps, distributions=False), 1
        ),
        "scalar, the same observables": lambda: [
            run(x, Measurement(0, steps, distributions=False)) for x in lanes
        ],
        "scalar, every observable": lambda: [run(x, Measurement(0, steps)) for x in lanes],
        "ensemble, every observable": lambda: words.run_word(lanes, Measurement(0, steps), 1),
    }
    for f in cases.values():  # compiled or loaded
        f()
    times = {name: [] for name in cases}
    for _ in range(repeats):
        for name, f in cases.items():
            t = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - t)
    out = {}
    for name, ts in times.items():
        dt = statistics.median(ts)
        out[name] = (CELLS * 64 * steps / dt, vehicles * steps / dt)
    return out


#: The zoo's models on the ensemble kernel, with the options that make them run on it.
ZOO_MODELS = {
    "ca184": {},
    "nasch-det": {},
    "stca": {},
    "tasep": {"update": "parallel", "p": 0.25},
    "stca-cc": {},
    "vdr-cc": {},
    "fi": {},
    "tt": {},
    "tt-mod": {},
    "bjh": {},
    "ve": {},
    "toca": {},
}


def zoo_rates(steps, repeats):
    """{model: (ensemble, scalar zoo kernel) vehicle-updates/s}, the same observables."""
    measurement = Measurement(0, steps, distributions=False)
    out = {}
    for model_id, own in ZOO_MODELS.items():
        model = get(model_id)
        lanes = [model.create(CELLS, density=DENSITY, seed=r, **own) for r in range(64)]
        vehicles = sum(x.vehicles for x in lanes)
        cases = (
            lambda lanes=lanes: words.run_sums(lanes, measurement, 1),
            lambda lanes=lanes: [run(x, measurement) for x in lanes],
        )
        for f in cases:  # compiled or loaded
            f()
        times = ([], [])
        for _ in range(repeats):
            for f, ts in zip(cases, times, strict=True):
                t = time.perf_counter()
                f()
                ts.append(time.perf_counter() - t)
        out[model_id] = tuple(vehicles * steps / statistics.median(ts) for ts in times)
    return out


def sweep_times(steps):
    base = ModelParameters.create(CELLS, vehicles=0, vmax=VMAX, p0=0.5, p=0.01, seed=7)
    vehicles = tuple(round(CELLS * k / 100) for k in range(1, 101))
    out = {}
    for replicas in (1, 64):
        for kernel in ("scalar", "ensemble", "auto"):
            spec = SweepSpec(base, vehicles, Measurement(1000, steps, distributions=False), replicas=replicas, kernel=kernel)
            t = time.perf_counter()
            run_sweep(spec, threads=2)
            out[(replicas, kernel)] = time.perf_counter() - t
    return out


def _median_time(f, repeats):
    f()  # compiled or loaded
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def crossover(repeats, distributions=False):
    """A word of 64 runs against the same 64 scalar runs, per step, and the cost model's guess
    (with ``distributions``: every observable, each side making its summaries)."""
    from engine.sweep import words as sweep_words
    from engine.sweep.spec import PointTask

    with_what = "with distributions" if distributions else "flow, speed, stopped, M1, M2"
    print(f"where a word pays, {with_what} (ns per step: the word, the 64 scalar runs; measured / the cost model's)")
    for cells in (100, 300, 1000, 3000):
        steps = max(500, 2_000_000 // cells)
        m = Measurement(0, steps, distributions=distributions)
        word_of = words.run_word if distributions else words.run_sums
        for p0, p in ((0.5, 0.01), (0.0, 0.0)):
            for k in (0.02, 0.1, 0.2, 0.5) + ((0.8,) if distributions else ()):
                lanes = [ModelParameters.create(cells, density=k, vmax=VMAX, p0=p0, p=p, seed=r) for r in range(64)]
                word = _median_time(lambda: word_of(lanes, m, 1), repeats) / steps * 1e9  # noqa: B023
                scalar = _median_time(lambda: [run(x, m) for x in lanes], repeats) / steps * 1e9  # noqa: B023
                task = sweep_words.WordTask(0, 1, tuple(PointTask(0, 0, r, x, m) for r, x in enumerate(lanes)))
                guess = "pays" if sweep_words.pays(task) else "does not pay"
                print(
                    f"  K = {cells:4d}, p0 = {p0}, p = {p}, k = {k:4.2f}: word {word:8.0f}, scalar {scalar:8.0f}"
                    f"  -> {scalar / word:4.2f}x ({'pays' if scalar > word else 'does not pay'}; model: {guess})"
                )


def memory() -> None:
    import tracemalloc

    lanes = [ModelParameters.create(1_000_000, density=DENSITY, vmax=VMAX, p0=0.5, p=0.01, seed=r) for r in range(64)]
    tracemalloc.start()
    words.run_sums(lanes, Measurement(5, 20, distributions=False), 1)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    planes = (VMAX + 1) * (1_000_000 + VMAX) * 8
    print(f"memory: a word of 64 rings of 10^6 cells, vmax = {VMAX}: its allocations peak at {peak / 1e6:.1f} MB "
          f"(its planes {planes / 1e6:.1f} MB)")  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps and repeats (about a minute)")
    ap.add_argument("--crossover", action="store_true", help="only the table behind auto's cost model")
    ap.add_argument("--distributions", action="store_true", help="with --crossover: measured with distributions")
    args = ap.parse_args(argv)
    if args.crossover:
        crossover(3 if args.quick else 5, args.distributions)
        return
    steps, repeats = (3000, 3) if args.quick else (10_000, 5)
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(f"one word of 64 rings, K = {CELLS}, vmax = {VMAX}, k = {DENSITY}, {steps} steps; one core")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for p0, p in ((0.5, 0.01), (0.0, 0.5), (0.0, 0.0)):
        rates = kernel_rates(p0, p, steps, repeats)
        print(f"  p0 = {p0}, p = {p}:")
        scalar = rates["scalar, the same observables"][1]
        for name, (cells, updates) in rates.items():
            print(
                f"    {name:30s} {cells / 1e9:6.2f}e9 cell-lanes/s  {updates / 1e9:5.2f}e9 vehicle-updates/s  {updates / scalar:5.2f}x"
            )
        every = rates["ensemble, every observable"][1] / rates["scalar, every observable"][1]
        print(f"    with distributions, the ensemble / the scalar kernel: {every:5.2f}x")
    print(f"the zoo's models, one word of 64 rings (K = {CELLS}, k = {DENSITY}, vmax = 5 or the model's), "
          f"{steps} steps, flow/speed/stopped/M1/M2; vehicle-updates/s:")  # fmt: skip
    for model_id, (ens, scalar) in zoo_rates(steps, repeats).items():
        print(f"    {model_id:10s} ensemble {ens / 1e9:5.2f}e9   scalar zoo kernel {scalar / 1e9:5.2f}e9   {ens / scalar:5.2f}x")
    print("the normal case's fundamental diagram, 100 densities, 2 threads, flow/speed/stopped/M1/M2:")
    sweep_steps = 2000 if args.quick else 10_000
    times = sweep_times(sweep_steps)
    for (replicas, kernel), dt in times.items():
        print(f"  {replicas:2d} replica(s), {kernel:8s} kernel, T = {sweep_steps}: {dt:6.2f} s")
    print(
        f"  64 replicas on the ensemble kernel / 1 replica on the scalar: {times[(64, 'ensemble')] / times[(1, 'scalar')]:.2f}x"
    )
    memory()
    crossover(repeats)
    crossover(repeats, distributions=True)


if __name__ == "__main__":
    main()
