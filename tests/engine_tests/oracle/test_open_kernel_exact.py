"""Every model's open-road kernel (engine.kernels.open) against the exact chain of its tiny open
road (engine.oracle.chain.exact_open): the current, the density and every cell of the density
profile within 4 standard errors of a long run's (20 batches, fixed seeds). The twin
(engine.kernels.open_naive), which the oracle runs, is the kernel bit for bit
(tests/engine_tests/kernels/test_open_kernel.py): this checks the chain's arithmetic against the
kernel's statistics, independently."""

from __future__ import annotations

import numpy as np
import pytest

from engine.models.registry import MODELS
from engine.models.road import OnRamp, OpenEnds, Road
from engine.oracle.chain import exact_open
from engine.simulation import Simulation

#: The road's cells in units of the model's vehicle length (KKW's 15-cell vehicles: 2, its chain
#: has some thousands of states).
CELLS = {"kkw": 2, "bl": 4, "hs": 4}
#: Steps a batch: the brake-light model's chain mixes slowly (a braking vehicle's light keeps its
#: follower cautious, p_b = 0.94): its batches of 5000 steps are correlated, of 50,000 not.
STEPS = {"bl": 50_000}
#: Model parameters that make every branch of the rule fire on a tiny road.
EXTRA = {"vdr-tca": {"p0": 0.5, "p": 0.2}, "tasep": {"update": "random-sequential", "p": 0.2}}


def _batches(sim, batches=20, steps=5000):
    cells = sim.params.cells
    out = []
    for _ in range(batches):
        series = np.zeros((steps, 3), np.int64)
        profile = np.zeros(cells, np.int64)
        flow = sim.advance(steps, boundary=series, profile=profile, segments=1)[:, 0].sum() / (steps * cells)
        out.append((flow, series[:, 2].mean() / cells, *(profile / steps)))
    return np.array(out)


@pytest.mark.parametrize("model_id", list(MODELS))
def test_the_kernel_on_an_open_road_has_the_exact_chain_s_current_and_profile(model_id):
    m = MODELS[model_id]
    vmax = {"vmax": 2} if m.takes("vmax") else {}  # (rule 184, TT and the TASEP: 1)
    cells = CELLS.get(model_id, 5) * m.length
    params = m.create(cells, vehicles=0, seed=21, **vmax, **EXTRA.get(model_id, {}))
    ramp = OnRamp(m.length, 3 * m.length, 0.3) if model_id in ("stca", "vdr-tca", "bjh") else None
    road = Road(ends=OpenEnds(0.6, 0.7, "gap" if model_id == "vdr-tca" else "vmax"), on_ramp=ramp)
    exact = exact_open(params, road)
    sim = Simulation(params, road=road)
    steps = STEPS.get(model_id, 5000)
    sim.advance(steps, series=False)
    got = _batches(sim, steps=steps)
    mean, se = got.mean(axis=0), got.std(axis=0, ddof=1) / np.sqrt(got.shape[0])
    want = np.array([exact.current, exact.density, *exact.profile])
    assert (se[:2] > 0).all()  # (a random road: the comparison is a statistical one)
    assert (np.abs(mean - want) <= 4 * se + 1e-12).all(), (model_id, mean - want, se)
