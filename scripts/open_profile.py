"""The density profile's approach to the bulk in the maximal-current phase of an open road.

Run:  .venv/bin/python scripts/open_profile.py [--quick] [--save FILE.npz | --load FILE.npz]
For the random-sequential TASEP (alpha = beta = 1: maximal current, bulk density 1/2, the profile
approaching it as x^(-1/2), DEHP 1993) and the NaSch model at vmax = 5 (p = 0.5, alpha = beta = 1;
Cheybani, Kertesz, Schreckenberg 2001 report an exponent near 2/3 for every vmax >= 2), long runs
of an open road (four seeds) and their mean profile rho(x). The exponent without the bulk density
(which the slow decay makes hard to fit): d(x) = rho(x) - rho(2x) = A (1 - 2^-gamma) x^-gamma, its
log-log slope over x = L/200 .. L/16 from the entry (2x far from the other end) (rho(x) the mean over [x, 1.1 x) to smooth it),
and the same from the exit (x counted back from the last cell); its error by the jackknife over
the four runs. Prints the current, and gamma from each end.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine.measure.measurement import Measurement  # noqa: E402
from engine.models.registry import MODELS  # noqa: E402
from engine.models.road import OpenEnds, Road  # noqa: E402
from engine.runs import run  # noqa: E402

CASES = {
    "tasep (random-sequential)": ("tasep", {"update": "random-sequential", "p": 0.0, "vmax": 1}),
    "nasch vmax 5, p 0.5": ("stca", {"p": 0.5}),
}


def _smoothed(profile: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.array([profile[int(a) : max(int(a) + 1, int(1.1 * a))].mean() for a in x])


def exponent(profile: np.ndarray, from_exit: bool = False) -> float:
    """gamma from the log-log slope of rho(x) - rho(2x) (x from the entry, or from the exit)."""
    cells = profile.size
    prof = profile[::-1] if from_exit else profile
    x = np.unique(np.geomspace(max(cells // 200, 5), cells // 16, 24).astype(int))
    d = np.abs(_smoothed(prof, x) - _smoothed(prof, 2 * x))
    keep = d > 0
    slope = np.polyfit(np.log(x[keep]), np.log(d[keep]), 1)[0]
    return -float(slope)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="a shorter road and runs")
    ap.add_argument("--save", help="keep the profiles (npz)")
    ap.add_argument("--load", help="fit the profiles kept by --save instead of running")
    args = ap.parse_args()
    cells, steps = (400, 100_000) if args.quick else (2000, 1_000_000)
    saved = dict(np.load(args.load)) if args.load else {}
    for name, (model_id, kw) in CASES.items():
        if args.load:
            profiles, flows = saved[f"{model_id}_profiles"], saved[f"{model_id}_flows"]
            cells = profiles.shape[1]
        else:
            profiles, flows = [], []
            for seed in range(1, 5):
                params = MODELS[model_id].create(cells, vehicles=0, seed=seed, **kw)
                # the maximal-current phase relaxes in about L^(3/2) steps: 100 L of transient
                r = run(params, Measurement(100 * cells, steps), road=Road(ends=OpenEnds(1.0, 1.0)))
                profiles.append(r.summary.road.profile)
                flows.append(r.summary.flow)
            profiles, flows = np.array(profiles), np.array(flows)
            saved[f"{model_id}_profiles"], saved[f"{model_id}_flows"] = profiles, flows
        print(f"{name}: L = {cells}, 4 runs: J = {np.mean(flows):.5f} +- {np.std(flows, ddof=1) / 2:.5f}")
        for end, from_exit in (("entry", False), ("exit", True)):
            gamma = exponent(profiles.mean(axis=0), from_exit)
            jack = [exponent(np.delete(profiles, k, axis=0).mean(axis=0), from_exit) for k in range(4)]
            err = np.sqrt(3 / 4 * ((np.array(jack) - np.mean(jack)) ** 2).sum())
            print(f"  from the {end}: gamma = {gamma:.3f} +- {err:.3f} (jackknife)")
    if args.save:
        np.savez(args.save, **saved)


if __name__ == "__main__":
    main()
