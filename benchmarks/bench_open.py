"""An open road against a ring of the same length: the cost of a vehicle-update.

Run:  .venv/bin/python benchmarks/bench_open.py [--quick]
For each model (its defaults, the VDR-TCA with TCA+'s noise), an open road of L = 100,000 cells
(100,000 / length for the multi-cell models' cover) at alpha = 0.3, beta = 1 is filled to its
stationary state, and a ring of the same length carries the open road's mean number of vehicles.
Both are stepped in chunks, without observables and with the series and the joint counts, the two
taking turns in every repeat (this machine is shared); the figure is nanoseconds per
vehicle-update (the open road's vehicle-updates counted from its own per-step vehicles) and the
open road's cost as a fraction of the ring's. The issue's target: at most 1.10.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine import models, warm_up  # noqa: E402
from engine.models.road import OpenEnds, Road  # noqa: E402
from engine.simulation import Simulation  # noqa: E402

NOISY = {"vdr-tca": {"p0": 0.5, "p": 0.1}}
MODELS = ("vdr-tca", "stca", "bjh", "ve", "kkw")
ALPHA, BETA = 0.3, 1.0


def _stepper(sim, steps, measured, open_road):
    p = sim.params
    shape = (p.vmax + 1, p.cells)
    pre, post = (np.zeros(shape, np.int64), np.zeros(shape, np.int64)) if measured else (None, None)

    def go():
        left, updates = steps, 0
        while left:
            n = sim.chunk_steps(left)
            if open_road:
                counts = np.zeros((n, 3), np.int64)
                before = sim.vehicles
                sim.advance(n, series=measured, joint_pre=pre, joint_post=post, boundary=counts)
                updates += before + int(counts[:-1, 2].sum())  # the vehicles each step started with
            else:
                sim.advance(n, series=measured, joint_pre=pre, joint_post=post)
                updates += n * p.vehicles
            left -= n
        return updates

    return go


def pair(model_id: str, cells: int, steps: int, measured: bool):
    m = models.get(model_id)
    k_cells = cells * m.length
    extra = NOISY.get(model_id, {})
    road = Simulation(m.create(k_cells, vehicles=0, seed=1, **extra), road=Road(ends=OpenEnds(ALPHA, BETA)))
    road.advance(4 * k_cells // max(m.create(k_cells, vehicles=0, **extra).vmax, 1) + 2000, series=False)
    mean_n = []
    probe = np.zeros((500, 3), np.int64)
    road.advance(500, series=False, boundary=probe)
    mean_n = int(probe[:, 2].mean())
    ring = Simulation(m.create(k_cells, vehicles=max(mean_n, 1), seed=1, **extra))
    return mean_n, _stepper(road, steps, measured, True), _stepper(ring, steps, measured, False)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    args = ap.parse_args()
    cells, steps, repeats = (20_000, 200, 3) if args.quick else (100_000, 400, 5)
    warm_up()
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, Python {platform.python_version()}")
    print(f"open road alpha = {ALPHA}, beta = {BETA}, L = {cells} (x length), {steps} steps, median of {repeats}")
    print(f"{'model':10s} {'observables':12s} {'N':>7s} {'ring ns':>8s} {'open ns':>8s} {'open/ring':>9s}")
    for model_id in MODELS:
        for measured in (False, True):
            mean_n, go_open, go_ring = pair(model_id, cells, steps, measured)
            go_open(), go_ring()  # compiled, warm
            times = {"open": [], "ring": []}
            for _ in range(repeats):
                for name, go in (("open", go_open), ("ring", go_ring)):
                    t0 = time.perf_counter()
                    updates = go()
                    times[name].append((time.perf_counter() - t0) / max(updates, 1) * 1e9)
            ring_ns, open_ns = (float(np.median(times[k])) for k in ("ring", "open"))
            label = "all" if measured else "none"
            print(f"{model_id:10s} {label:12s} {mean_n:7d} {ring_ns:8.2f} {open_ns:8.2f} {open_ns / ring_ns:9.2f}")


if __name__ == "__main__":
    main()
