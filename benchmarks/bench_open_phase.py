"""The (alpha, beta) phase diagram of the open TASEP: its wall time, and its phases against the exact ones.

Run:  .venv/bin/python benchmarks/bench_open_phase.py [--cells L] [--n N] [--transient T0] [--steps T]
          [--update random-sequential|parallel] [--p P] [--threads W] [--vehicles N0]
A 21 x 21 map (default) of the TASEP on an open road of L = 1000 cells, alpha and beta 0 ... 1,
each cell one run from an empty road (or N0 vehicles placed at random), on W local threads (default
every core), the issue's target being under a minute (issue 24). Prints the wall time and the
kernel's rate (steps and picks a second), the map's phases as letters (L low density, H high density,
M maximal current; alpha across, beta up), its plateau against the exact current (random-sequential
1/4 (1 + 3 / (2 L)) at alpha = beta = 1, DEHP; parallel (1 - sqrt(p)) / 2), and the cells whose
phase is not the exact one of the cell or of a neighbour one grid step away (the exact map:
random-sequential MC for alpha, beta >= 1/2; parallel MC for alpha >= 1 - sqrt(p) and
beta (1 - p) >= 1 - sqrt(p), the exit's own hop taking the noise; else LD where alpha < beta).
Numbers depend on what else runs on this machine.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine import models, warm_up  # noqa: E402
from engine.measure.measurement import Measurement  # noqa: E402
from engine.models.road import OpenEnds, Road  # noqa: E402
from engine.sweep import derived  # noqa: E402
from engine.sweep.phase import PhaseMaps, PhaseSpec, parse_axis  # noqa: E402
from engine.sweep.runner import run_sweep  # noqa: E402


def exact_phase(a: float, b: float, update: str, p: float) -> int:
    """The large-L phase of (alpha, beta) (docstring)."""
    if update == "parallel":
        crit = 1 - math.sqrt(p)
        a_eff, b_eff = a, b * (1 - p)
    else:
        crit, a_eff, b_eff = 0.5, a, b
    if a_eff >= crit and b_eff >= crit:
        return derived.MAXIMAL_CURRENT
    return derived.LOW_DENSITY if a_eff < b_eff else derived.HIGH_DENSITY


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--n", type=int, default=21, help="values per axis")
    ap.add_argument("--transient", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--update", default="random-sequential", choices=("random-sequential", "parallel"))
    ap.add_argument("--p", type=float, default=0.0)
    ap.add_argument("--vehicles", type=int, default=0)
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tolerance", type=float, default=None)
    args = ap.parse_args()

    base = models.get("tasep").create(args.cells, vehicles=0, update=args.update, p=args.p, seed=1)
    n = args.n
    spec = PhaseSpec(
        base, (args.vehicles,), parse_axis(f"alpha=0:1:{n}"), parse_axis(f"beta=0:1:{n}"),
        Measurement(args.transient, args.steps, distributions=False), branches=("random",),
        road=Road(ends=OpenEnds(0.5, 0.5)), tolerance=args.tolerance, kernel="scalar",
    )  # fmt: skip
    warm_up(zoo=True)
    steps = n * n * (args.transient + args.steps)
    print(f"TASEP ({args.update}, p = {args.p:g}) on an open road of L = {args.cells}: {n} x {n} (alpha, beta), "
          f"T0 = {args.transient}, T = {args.steps}, start {args.vehicles} vehicles; {n * n} runs, "
          f"{steps:.3g} steps; {args.threads} thread(s) of {os.cpu_count()} cores")  # fmt: skip
    t = time.perf_counter()
    result = run_sweep(spec.sweep, threads=args.threads)
    wall = time.perf_counter() - t
    maps = PhaseMaps(spec, result)
    picks = steps * (args.cells + 1) if args.update == "random-sequential" else None
    rate = f"{steps / wall:.3g} steps/s" + (f", {picks / wall:.3g} picks/s" if picks else "")
    print(f"wall time {wall:.1f} s ({'under' if wall < 60 else 'OVER'} a minute): {rate} on {args.threads} thread(s)")
    phase = maps.maps["phase"]
    a, b = np.array(spec.x.values), np.array(spec.y.values)
    for iy in range(n - 1, -1, -1):
        print(f"  beta {b[iy]:4.2f} " + "".join("LHM"[int(v)] if np.isfinite(v) else "?" for v in phase[:, iy]))
    print("            alpha 0 ... 1 across")
    plateau = np.nanmax(maps.maps["current"])
    exact = 0.25 * (1 + 3 / (2 * args.cells)) if args.update != "parallel" else (1 - math.sqrt(args.p)) / 2
    print(f"plateau J = {plateau:.5f} (exact {exact:.5f}); tolerance {spec.tolerance:g}")
    h = 1 / (n - 1)
    off = []
    for ix, x in enumerate(a):
        for iy, y in enumerate(b):
            near = {exact_phase(x + dx, y + dy, args.update, args.p) for dx in (-h, 0, h) for dy in (-h, 0, h)}
            if phase[ix, iy] not in near:
                off.append((x, y, int(phase[ix, iy])))
    exact_map = np.array([[exact_phase(x, y, args.update, args.p) for y in b] for x in a])
    same = int((phase == exact_map).sum())
    print(f"phases: {same} of {n * n} cells exact, {len(off)} off by more than a grid step"
          + (f": {off[:12]}" if off else ""))  # fmt: skip


if __name__ == "__main__":
    main()
