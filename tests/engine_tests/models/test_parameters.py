"""The Python API refuses bad values with a ValueError that names the parameter."""

import pytest

from engine.measure.measurement import Measurement
from engine.models import ModelParameters, NoiseRamp
from engine.schema import ParameterError

BAD = [
    (dict(cells=0, density=0.1), "cells"),
    (dict(cells=10.5, density=0.1), "cells"),
    (dict(cells=True, density=0.1), "cells"),
    (dict(cells=100), "density"),  # neither density nor vehicles
    (dict(cells=100, density=0.1, vehicles=10), "density"),  # both
    (dict(cells=100, density=1.2), "density"),
    (dict(cells=100, vehicles=101), "vehicles"),
    (dict(cells=100, vehicles=5, vmax=0), "vmax"),
    (dict(cells=100, vehicles=5, p=float("inf")), "p"),
    (dict(cells=100, vehicles=5, p0="a"), "p0"),
    (dict(cells=100, vehicles=5, p_by_speed=(0.1, 0.2)), "p_by_speed"),
    (dict(cells=100, vehicles=5, init="line"), "init"),
    (dict(cells=100, vehicles=5, v0=3), "v0"),
    (dict(cells=100, vehicles=5, seed=2**64), "seed"),
]


@pytest.mark.parametrize("kwargs, name", BAD)
def test_bad_model_parameters(kwargs, name):
    with pytest.raises(ValueError) as info:
        ModelParameters.create(**kwargs)
    assert isinstance(info.value, ParameterError) and info.value.name == name
    assert name in str(info.value)


def test_bad_measurement_and_ramp():
    for kwargs, name in [
        (dict(transient=-1), "transient"),
        (dict(steps=0), "steps"),
        (dict(segments=0), "segments"),
        (dict(time_gap="x"), "time_gap"),
    ]:
        with pytest.raises(ParameterError) as info:
            Measurement(**kwargs)
        assert info.value.name == name
    with pytest.raises(ParameterError, match="divisible"):
        Measurement(segments=7).check(ModelParameters.create(300, vehicles=3))
    with pytest.raises(ParameterError):
        NoiseRamp(0.0, 1.5, duration=10)
    with pytest.raises(ParameterError):
        NoiseRamp(0.0, 1.0, duration=0)


def test_create_and_derived_values():
    p = ModelParameters.create(300, density=1 / 6, p0=0.5, p=0.01)
    assert p.vehicles == 50 and p.p0 == 0.5 and p.p == 0.01 and p.density == pytest.approx(1 / 6)
    q = p.with_changes(vmax=3)
    assert q.p_by_speed == (0.5, 0.01, 0.01, 0.01)
    r = ModelParameters.create(300, vehicles=10, p_by_speed=(0.5, 0.1, 0.2, 0.3, 0.4, 0.5))
    assert r.p is None and "p_v=" in r.label()
    with pytest.raises(ParameterError):
        r.with_changes(vmax=2)  # no common p to carry over
    assert p.with_changes(density=0.5).vehicles == 150
    assert p.with_changes(cells=600).vehicles == 100  # keeps the density
