"""What local measurements cost: the kernel alone, with TCA+'s 14 point detectors, with Edie tiles
and with per-vehicle records, as vehicle-updates per second and as a fraction of the kernel's time.

Run:  .venv/bin/python benchmarks/bench_detectors.py [--quick]
Each case is Simulation.advance in chunks on the hot path (series off: the detectors' own cost
shows alone; issue 14's target: 14 detectors cost at most 20 % of the kernel's time), the cases
taking turns in every repeat so that a slow spell of this shared machine hits all alike. Rings:
TCA+'s (K = 300, N = 50), K = 10,000 and 100,000 at k = 0.15, and a multi-cell model (KKW,
K = 45,000 cells, 20 % of the road covered). The detectors' cost is per detector and step (about
15 ns), not per vehicle: it is a small part of the kernel's time on a ring of thousands of
vehicles and several times the kernel's on TCA+'s 50.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.bench_engine import median_rates  # noqa: E402
from engine import models, warm_up  # noqa: E402
from engine.measure.detectors import DetectorSpec, parse_positions  # noqa: E402
from engine.simulation import Simulation, chunk_steps  # noqa: E402

RINGS = [
    ("TCA+ ring K=300, N=50", "vdr-tca", 300, {"vehicles": 50, "p0": 0.5, "p": 0.1}),
    ("VDR K=10^4, k=0.15", "vdr-tca", 10_000, {"density": 0.15, "p0": 0.5, "p": 0.1}),
    ("VDR K=10^5, k=0.15", "vdr-tca", 100_000, {"density": 0.15, "p0": 0.5, "p": 0.1}),
    ("KKW K=45,000 (20 % covered)", "kkw", 45_000, {"density": 0.2 / 15}),
]


def cases(cells: int) -> dict:
    fourteen = parse_positions("evenly:14", cells)
    return {
        "kernel": None,
        "14 detectors": DetectorSpec(fourteen, window=60),
        "14 detectors + records": DetectorSpec(fourteen, window=60, records=True),
        "tiles K/20 x 60": DetectorSpec(tiles=(max(1, cells // 20), 60)),
    }


def runner(model_id: str, cells: int, kw: dict, spec, updates: int):
    params = models.get(model_id).create(cells, seed=1, **kw)
    sim = Simulation(params)
    sim.advance(1000, series=False)
    if spec is not None:
        sim.attach_detectors(spec)
    steps = max(1, updates // params.vehicles)
    chunk = chunk_steps(params.vehicles, steps)

    def go():
        left = steps
        while left:
            n = min(chunk, left)
            sim.advance(n, series=False)
            left -= n
        return steps * params.vehicles

    return go


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer updates and repeats")
    args = ap.parse_args()
    updates, repeats = (3_000_000, 5) if args.quick else (20_000_000, 7)
    warm_up(zoo=True)
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    for label, mid, cells, kw in RINGS:
        runners = {name: runner(mid, cells, kw, spec, updates) for name, spec in cases(cells).items()}
        for fn in runners.values():  # compile or load every path first
            fn()
        rates = median_rates(runners, repeats)
        base = rates["kernel"]
        n = models.get(mid).create(cells, seed=1, **kw).vehicles
        print(f"{label} (N = {n}):")
        for name, rate in rates.items():
            step_ns = n / rate * 1e9
            extra = ""
            if name != "kernel":
                extra = f"  +{100 * (base / rate - 1):.0f} % of the kernel's time, +{step_ns - n / base * 1e9:.0f} ns a step"
            print(f"  {name:<24} {rate / 1e6:8.1f} M updates/s, {step_ns:8.0f} ns a step{extra}")


if __name__ == "__main__":
    main()
