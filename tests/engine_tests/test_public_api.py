"""The engine's public API: every name it lists is there, and ``import engine`` loads nothing
heavy (the command line handles Ctrl-C before numpy and numba load)."""

import subprocess
import sys

import engine


def test_every_public_name_resolves():
    for name in engine.__all__:
        assert getattr(engine, name) is not None, name
    assert engine.models.get("vdr-tca").parameters is engine.ModelParameters
    assert issubclass(engine.ParameterError, ValueError)


def test_a_run_through_the_public_api():
    p = engine.ModelParameters.create(100, density=0.3, p0=0.5, p=0.1, seed=1)
    r = engine.run(p, engine.Measurement(transient=10, steps=50))
    assert 0 < r.summary.flow <= 0.3 * 5


def test_import_engine_is_cheap():
    code = "import sys, engine; print(sorted(m for m in ('numpy', 'numba') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
