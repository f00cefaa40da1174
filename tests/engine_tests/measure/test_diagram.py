"""Reading time-space diagrams: trajectories, vehicle indices, coarse views."""

import numpy as np

from engine.measure.diagram import coarse_rows, trajectory, vehicle_index
from engine.models import ModelParameters
from engine.simulation import Simulation


def test_trajectory_follows_the_engines_vehicle_both_ways():
    params = ModelParameters.create(120, density=0.3, p0=0.5, p=0.3, seed=4)
    sim = Simulation(params, history_rows=200)
    cells_of = []
    for _ in range(150):
        sim.advance(1)
        cells_of.append(sim.positions)
    rows, first = sim.history()
    assert first == 0
    truth = np.array([sim_x for sim_x in [Simulation(params).positions] + cells_of])  # [151, N]
    for vehicle in (0, 7, 35):
        path = trajectory(rows, 80, int(truth[80, vehicle]), params.vmax)
        assert np.array_equal(path, truth[:, vehicle])
        assert vehicle_index(truth[-1], int(path[-1])) == vehicle


def test_coarse_rows_shows_the_mean_speed_of_each_bin():
    rng = np.random.default_rng(0)
    rows = rng.integers(1, 7, (40, 1003)).astype(np.uint8)
    rows[rng.random(rows.shape) < 0.6] = 0
    for f in (1, 2, 3, 7, 16, 17, 40):  # looked up up to 16, divided out above
        out = coarse_rows(rows, f)
        assert out.shape == (40, -(-1003 // f))
        for r in range(0, 40, 7):
            for c in range(out.shape[1]):
                seg = rows[r, c * f : (c + 1) * f]
                veh = seg[seg > 0].astype(int) - 1
                assert out[r, c] == (1 + int(np.floor(veh.mean() + 0.5)) if veh.size else 0)
