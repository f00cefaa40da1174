"""A point of a zoo model's ensemble sweep opened live (pytest-qt, offscreen): the scalar zoo
kernel has no word stream, so the point opens as the run of its own seed, and the status bar
says where its ensemble run is (engine.simulation.replays_a_lane)."""

import numpy as np

from engine import Kind
from engine.measure.measurement import Measurement
from engine.models import get
from engine.simulation import Simulation
from engine.sweep.spec import SweepSpec


def test_a_point_of_a_zoo_models_ensemble_sweep_opens_with_its_own_seed(qtbot, window):
    base = get("stca-cc").create(200, vehicles=0, p=0.2, seed=5)
    spec = SweepSpec(base, (40, 80), Measurement(30, 60, distributions=False), kernel="ensemble")
    assert window.runs.start(spec, Kind.FUNDAMENTAL, "zoo")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    lane = window.views[Kind.FUNDAMENTAL].result.lane(0, 1, 0)
    assert lane is not None  # it ran in a word
    with qtbot.waitSignal(window.controller.reset_done, timeout=30_000):
        window.open_point_live(Kind.FUNDAMENTAL, 0, 1)
    assert window.controller.buffer.lane is None
    assert f"its run in {lane} replays on the ensemble kernel only" in window.statusBar().full_message()
    t, x, _, _ = window.controller.buffer.state()
    sim = Simulation(window.controller.params)
    sim.advance(t, series=False)
    assert window.controller.params.model == "stca-cc" and np.array_equal(np.sort(sim.positions), np.sort(x))
