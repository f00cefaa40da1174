"""The paper's conclusions on the ensemble kernel: the derived values of the known sweep of
tests/engine_tests/sweep/test_derived.py (K = 300, T0 = 1000, T = 10^4; the paper's case from
both starts, the deterministic NaSch from both, the extreme case) on both kernels. Exact where the
dynamics is deterministic (the transitions at 1/3, 0.4, 2/3 where M2 drops to zero, the
capacities 5/6 and 1/3, the wave speed -27 km/h); within the statistics elsewhere (the capacity
and its drop between the starts, the backward wave speed of the paper's case)."""

import math

import numpy as np
import pytest

from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep import derived
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec

GRID = tuple(range(2, 301, 2))  # the paper figures' grid (engine.experiments)


def _curve(label, p0, p, init):
    return Curve(label, (("p0", p0), ("p", p), ("init", init)))


@pytest.fixture(scope="module")
def both():
    base = ModelParameters.create(300, vehicles=0, vmax=5, p0=0.5, p=0.01, seed=2004)
    curves = (
        _curve("paper, homogeneous", 0.5, 0.01, "homogeneous"),
        _curve("paper, jam", 0.5, 0.01, "jam"),
        _curve("deterministic, homogeneous", 0.0, 0.0, "homogeneous"),
        _curve("deterministic, jam", 0.0, 0.0, "jam"),
        _curve("extreme", 0.0, 1.0, "random"),
    )
    out = {}
    for kernel in ("scalar", "ensemble"):
        spec = SweepSpec(base, GRID, Measurement(1000, 10_000, distributions=False), curves=curves, kernel=kernel)
        out[kernel] = {(r["name"], r["curve"]): r for r in derived.records(run_sweep(spec, threads=2))}
    return out


def test_the_same_values_are_found(both):
    assert both["scalar"].keys() == both["ensemble"].keys()
    assert {name for name, _ in both["ensemble"]} >= {"capacity", "wave_speed", "hysteresis", "regimes", "transitions"}


def test_the_deterministic_conclusions_are_exact(both):
    s, e = both["scalar"], both["ensemble"]
    for key in (("transitions", 4), ("regimes", 4)):
        assert e[key]["transitions"] == s[key]["transitions"]
    assert e["transitions", 4]["transitions"] == pytest.approx([1 / 3, 0.4, 2 / 3], abs=1e-12)
    for curve, (k, q) in ((2, (1 / 6, 5 / 6)), (3, (1 / 6, 5 / 6)), (4, (1 / 3, 1 / 3))):
        assert (e["capacity", curve]["k"], e["capacity", curve]["q"]) == pytest.approx((k, q), abs=1e-12)
    assert e["wave_speed", 3]["kmh"] == pytest.approx(-27.0, abs=1e-9)


def test_the_noisy_conclusions_agree_within_the_statistics(both):
    s, e = both["scalar"], both["ensemble"]
    # The backward wave speed of the paper's case: within 4 combined standard errors of the regression.
    ws, we = s["wave_speed", 1], e["wave_speed", 1]
    assert abs(ws["kmh"] - we["kmh"]) < 4 * math.hypot(ws["stderr_kmh"], we["stderr_kmh"])
    # The capacities from both starts (at the same density of the grid) and the drop between them:
    # a 300-cell ring's flow averaged over 10^4 steps fluctuates by about 0.002 veh/step near
    # capacity (the 4-SE test of test_ensemble.py), so 0.01 is 5 of those.
    for curve in (0, 1):
        assert e["capacity", curve]["k"] == pytest.approx(s["capacity", curve]["k"], abs=2 / 300 + 1e-12)
        assert e["capacity", curve]["q"] == pytest.approx(s["capacity", curve]["q"], abs=0.01)
    drop = e["capacity", 0]["q"] - e["capacity", 1]["q"]  # the capacity drop of the paper: about 0.2
    assert drop > 0.15 and drop == pytest.approx(s["capacity", 0]["q"] - s["capacity", 1]["q"], abs=0.02)
    assert e["hysteresis", None]["drop"] == pytest.approx(s["hysteresis", None]["drop"], abs=0.02)


def test_the_median_time_gap_at_the_capacity_drop_on_the_ensemble_kernel():
    """The paper's 1.2 s (tests/engine_tests/test_paper.py's check of the scalar kernel) from the
    ensemble's joint counts: every run of the sweep in one word, its distributions measured."""
    from engine.measure import analysis
    from engine.sweep import words

    base = ModelParameters.create(300, vehicles=0, p0=0.5, p=0.01, seed=7)
    spec = SweepSpec(base, tuple(range(30, 51, 2)), Measurement(500, 50_000), kernel="ensemble")
    packed, rest = words.plan(spec)
    assert len(packed) == 1 and not rest
    res = run_sweep(spec, threads=1)
    k, q, med = res.densities, res.mean("flow")[0], res.mean("time_gap_median")[0]
    kc, _ = analysis.capacity(k, q)
    assert 0.12 < kc < 0.16
    # "Somewhat above" the CA-184 optimum of 1 s: 1.2 s (time gaps take values g / v, steps of 0.2 s at v = 5).
    assert med[k == kc][0] == pytest.approx(1.2, abs=0.1)
    assert np.nanmin(med) > 1.0
