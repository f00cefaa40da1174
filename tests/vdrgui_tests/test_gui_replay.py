"""The kernel setting in the app and a point of an ensemble sweep opened live (pytest-qt,
offscreen): the Sweep and Phase docks show SWEEP["kernel"] and the specs they build carry it; a
point of an ensemble sweep (or of a phase diagram's cell) opens live as its word's lane, and the
live run's state after N steps is the lane's in the word, bit for bit."""

import numpy as np
import pytest

from engine import Kind
from engine.ensemble import words as ensemble
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.schema import SWEEP
from engine.simulation import Simulation
from engine.sweep import words
from engine.sweep.phase import PhaseSpec, parse_axis
from engine.sweep.spec import Curve, SweepSpec

BASE = ModelParameters.create(200, vehicles=0, p0=0.5, p=0.01, seed=11)
MEASUREMENT = Measurement(60, 120, distributions=False)


def ensemble_spec() -> SweepSpec:
    curves = (Curve("random"), Curve("jam", (("init", "jam"),)))
    return SweepSpec(BASE, tuple(range(10, 200, 10)), MEASUREMENT, curves=curves, kernel="ensemble")


def lane_after(spec, curve, point, steps):
    """The state of run (curve, point, 0) in its word after the transient and ``steps`` more
    steps: the word packed as the sweep packs it, run by the ensemble kernel."""
    packed, _ = words.pack(spec.tasks(), spec.base.seed)
    for word in packed:
        for r, task in enumerate(word.tasks):
            if (task.curve, task.point, task.replica) == (curve, point, 0):
                m = Measurement(spec.measurement.transient, steps, segments=1, distributions=False)
                _, planes = ensemble.run_sums([t.params for t in word.tasks], m, word.seed)
                return word.seed, r, ensemble.unpack(planes, spec.base.cells, r)
    raise AssertionError("not in a word")


def open_and_step(qtbot, window, kind, curve, point, steps):
    with qtbot.waitSignal(window.controller.reset_done, timeout=30_000):
        window.open_point_live(kind, curve, point)
    target = window.controller.buffer.time + steps
    window.controller.step(steps)
    qtbot.waitUntil(lambda: window.controller.buffer.time == target, timeout=30_000)
    t, x, v, _ = window.controller.buffer.state()
    order = np.argsort(x)
    return t, x[order], v[order]


@pytest.mark.parametrize("dock", ["sweep_dock", "phase_dock"])
def test_the_sweep_and_phase_docks_show_the_kernel_and_their_spec_carries_it(window, dock):
    d = getattr(window, dock)
    field = SWEEP["kernel"]
    widget = d.fields["kernel"]
    assert [widget.itemData(i) for i in range(widget.count())] == list(field.choices)  # whatever they are
    assert d.value("kernel") == field.default
    built = d.validate()
    spec = built[0] if dock == "sweep_dock" else built
    assert spec.kernel == field.default
    d.inputs.set("kernel", "ensemble")
    d.inputs.set("distributions", "skip")
    built = d.validate()
    spec = built[0] if dock == "sweep_dock" else built
    assert spec.kernel == "ensemble" and not spec.measurement.distributions
    assert (spec.sweep if dock == "phase_dock" else spec).kernel == "ensemble"


def test_a_spec_shown_in_the_docks_shows_its_kernel(window):
    window.sweep_dock.show_spec(ensemble_spec(), "fundamental")
    assert window.sweep_dock.value("kernel") == "ensemble"
    assert window.sweep_dock.validate()[0] == ensemble_spec()
    phase = PhaseSpec(BASE, (20, 60), parse_axis("p0=0,0.5"), parse_axis("p=0.1,0.2"), MEASUREMENT, kernel="ensemble")
    window.phase_dock.show_spec(phase)
    assert window.phase_dock.value("kernel") == "ensemble" and window.phase_dock.validate() == phase


def test_a_point_of_an_ensemble_sweep_opens_live_as_its_lane_bit_for_bit(qtbot, window):
    spec = ensemble_spec()
    assert window.runs.start(spec, Kind.FUNDAMENTAL, "ens")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    result = window.views[Kind.FUNDAMENTAL].result
    assert "ensemble kernel" in window.views[Kind.FUNDAMENTAL].title.text()
    runs, in_words = result.completed.size, int((result.lanes >= 0).sum())
    assert in_words == runs  # (every run of this sweep fits a word) and the dock says so
    assert window.sweep_dock.status.text().startswith(f"done: {runs} runs ({runs} on the ensemble kernel) in ")
    for curve, point in ((0, 4), (1, 13)):
        lane = result.lane(curve, point, 0)
        seed, r, (x_lane, v_lane) = lane_after(spec, curve, point, 37)
        assert lane is not None and (lane.word_seed, lane.lane) == (seed, r)
        t, x, v = open_and_step(qtbot, window, Kind.FUNDAMENTAL, curve, point, 37)
        assert t == spec.measurement.transient + 37
        assert list(x) == list(x_lane) and list(v) == list(v_lane), (curve, point)
        assert f"word seed {seed}, lane {r}" in window.status_model.toolTip()
        assert f"word seed {seed}, lane {r}" in window.statusBar().full_message()
        # the run without the lane (its own seed's noise) is another run: the test can fail
        plain = Simulation(window.controller.params)
        plain.advance(t, series=False)
        assert not np.array_equal(np.sort(plain.positions), x)
    # a reset from the Parameters dock is a run of its own again: no lane
    with qtbot.waitSignal(window.controller.reset_done, timeout=30_000):
        window.params_dock.request_reset()
    assert window.controller.buffer.lane is None and "lane" not in window.status_model.toolTip()


def test_a_point_of_a_phase_cell_on_the_ensemble_kernel_opens_live_as_its_lane(qtbot, window):
    spec = PhaseSpec(
        BASE, tuple(range(20, 200, 20)), parse_axis("p0=0,0.5"), parse_axis("p=0.1,0.3"), MEASUREMENT,
        kernel="ensemble",
    )  # fmt: skip
    assert window.runs.start(spec, Kind.PHASE, "ph")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    assert "ensemble kernel" in window.phase_view.title.text()
    curve = spec.curve(1, 1, 1)
    seed, r, (x_lane, v_lane) = lane_after(spec.sweep, curve, 5, 20)
    t, x, v = open_and_step(qtbot, window, Kind.PHASE, curve, 5, 20)
    assert list(x) == list(x_lane) and list(v) == list(v_lane)
    assert f"word seed {seed}, lane {r}" in window.status_model.toolTip()


def test_a_point_of_a_scalar_sweep_opens_with_its_own_seed_and_no_lane(qtbot, window):
    from dataclasses import replace

    spec = replace(ensemble_spec(), kernel="scalar", vehicles=(50, 100))
    assert window.runs.start(spec, Kind.FUNDAMENTAL, "sc")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000):
        pass
    assert window.sweep_dock.status.text().startswith(f"done: {len(spec.tasks())} runs in ")  # (no word)
    t, x, _ = open_and_step(qtbot, window, Kind.FUNDAMENTAL, 0, 1, 10)
    assert window.controller.buffer.lane is None and "lane" not in window.status_model.toolTip()
    sim = Simulation(window.controller.params)
    sim.advance(t, series=False)
    assert np.array_equal(np.sort(sim.positions), x)
