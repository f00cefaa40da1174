"""The engine is importable without Qt: nothing in it pulls in PySide6, pyqtgraph or vdrgui."""

import pathlib
import re
import subprocess
import sys

ENGINE = pathlib.Path(__file__).resolve().parents[2] / "engine"


def test_engine_imports_without_qt():
    code = (
        "import sys, importlib, pkgutil, engine\n"
        "names = [m.name for m in pkgutil.walk_packages(engine.__path__, 'engine.') if not m.name.endswith('.__main__')]\n"
        "assert 'engine.compute.process' in names, names\n"
        "for name in names: importlib.import_module(name)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('PySide6', 'pyqtgraph', 'vdrgui', 'shiboken6'))\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_no_engine_source_mentions_qt_imports():
    pattern = re.compile(r"^\s*(import|from)\s+(PySide6|pyqtgraph|vdrgui|shiboken6)\b", re.M)
    sources = sorted(ENGINE.rglob("*.py"))
    assert ENGINE / "compute" / "process.py" in sources
    offenders = [str(p.relative_to(ENGINE)) for p in sources if pattern.search(p.read_text())]
    assert offenders == []


def test_the_command_line_imports_without_numpy():
    """``import engine.cli`` (every command's module, their options) loads neither numpy nor numba:
    Ctrl-C while ``vdr-tca`` loads them is handled (each command imports them in its ``run``)."""
    code = "import sys, engine.cli; print(sorted(m for m in ('numpy', 'numba') if m in sys.modules))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_reading_a_preset_loads_no_numba():
    """A preset is read and written with the codecs and strict reading alone: no kernel loads
    (engine.files.presets -> codecs -> sweep.spec, none of them over engine.kernels.vdr)."""
    code = (
        "import sys\n"
        "from engine import models\n"
        "from engine.files import presets\n"
        "from engine.measure.measurement import Measurement\n"
        "from engine.sweep.spec import SweepSpec\n"
        "spec = SweepSpec(models.get('stca').create(200, vehicles=0), (20, 40), Measurement(10, 100))\n"
        "back = presets.read_preset(presets.preset_text('fundamental', spec=spec))\n"
        "assert back['spec'] == spec, back\n"
        "print('numba' in sys.modules)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"
