"""engine.sweep.phase.cell_sweep: one cell's branches as a sweep result of their own."""

import numpy as np

from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.phase import PhaseSpec, cell_sweep, parse_axis
from engine.sweep.runner import run_sweep


def test_a_cell_sweep_is_that_cells_curves():
    base = ModelParameters.create(60, vehicles=0, seed=5)
    spec = PhaseSpec(base, (6, 20, 40), parse_axis("p0=0,0.5"), parse_axis("p=0.1,0.3,0.6"), Measurement(20, 60))
    result = run_sweep(spec.sweep)
    for ix, iy in np.ndindex(spec.shape):
        sub = cell_sweep(result, spec, ix, iy)
        assert [c.label for c in sub.spec.curves] == list(spec.branches)
        for b in range(len(spec.branches)):
            c = spec.curve(ix, iy, b)
            assert sub.spec.curve_params(b) == spec.sweep.curve_params(c)
            np.testing.assert_array_equal(sub.mean("flow")[b], result.mean("flow")[c])
            np.testing.assert_array_equal(sub.seeds[b], result.seeds[c])
            assert (sub.completed[b] == result.completed[c]).all()
