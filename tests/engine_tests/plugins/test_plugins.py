"""Models as plugins (engine.models.plugins, engine.kernels.plugin) and the shipped checker
(engine.testing): the example plugin (examples/plugin) and a broken one (broken_plugin/) are
installed into a temporary folder (pip --target, offline), which subprocesses put on their path;
there the example's model must appear in ``vdr-tca models``, run in sweeps, be named in files and
in the app's Model list, and pass its own tests, while every broken entry point is named with its
reason and skipped. In this process the checker must catch a wrong twin and a colliding rule.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from numba import njit
from PySide6 import QtCore

from engine import models
from engine.files.strict import FileFormatError
from engine.kernels.plugin import uniform
from engine.models import plugins, zoo
from engine.schema import ParameterError

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "examples" / "plugin"
BROKEN = Path(__file__).resolve().parent / "broken_plugin"
PACKAGE = "vdr-tca-example-plugin"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The environment of a subprocess that has both plugins installed (their copies built in a
    temporary folder, so that the repository gets no build files)."""
    tmp = tmp_path_factory.mktemp("plugins")
    sources = []
    for src in (EXAMPLE, BROKEN):
        dst = tmp / "src" / src.name
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
        sources.append(str(dst))
    target = tmp / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index",
         "--target", str(target), *sources],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(target), str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env["QT_QPA_PLATFORM"] = "offscreen"
    return {"env": env, "site": target, "tests": Path(sources[0]) / "tests", "tmp": tmp}


def _csv(path):
    return list(csv.DictReader(path.read_text().splitlines()))


def _run(args, env, cwd=None, timeout=600):
    return subprocess.run([sys.executable, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_vdr_tca_models_lists_the_plugin_and_names_every_broken_one(installed):
    proc = _run(["-m", "engine.cli", "models"], installed["env"])
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert f"nasch-a: NaSch-a, the Nagel-Schreckenberg with an acceleration of up to a cells per step [plugin, from the package {PACKAGE}]" in out
    assert "--accel" in out and "stca: STCA" in out and "vdr-tca: " in out  # the built-in ones still there
    broken = "vdr-tca-broken-plugin"
    for name, reason in (
        ("missing-module", "it cannot be loaded (ModuleNotFoundError"),
        ("old-api", "written for the plugin interface 0, this version's is 1"),
        ("clash", "its id 'stca' is a built-in model's"),
        ("not-a-model", "its entry point gives an object of type dict, not an engine.models.plugins.PluginModel"),
        ("bad-schema", "its schema is bad: q"),
    ):
        assert f"skipped: model plugin {name!r} (package {broken}) skipped: {reason}" in out, name
    assert "broken-old-api:" not in out and "broken-schema:" not in out
    # The command line's parser reads every model, the plugins' included, before numpy loads.
    probe = (
        "import sys, engine.cli.options as o; from engine import models; "
        "print('nasch-a' in models.MODELS, '--accel' in o.OPTION_OF.values(), 'numpy' in sys.modules)"
    )
    proc = _run(["-c", probe], installed["env"])
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "True", "False"]


def test_a_sweep_of_the_plugin_writes_its_csv_and_its_saved_phase_diagram_reopens(installed):
    tmp, env = installed["tmp"], installed["env"]
    common = ["sweep", "--cells", "100", "--densities", "0.1,0.3,0.6", "--replicas", "2", "--transient", "200",
              "--steps", "400", "--p", "0.3", "--seed", "5"]
    proc = _run(["-m", "engine.cli", *common, "--model", "nasch-a", "--accel", "1", "--out", str(tmp / "a1.csv")], env)
    assert proc.returncode == 0, proc.stderr
    proc = _run(["-m", "engine.cli", *common, "--model", "stca", "--out", str(tmp / "stca.csv")], env)
    assert proc.returncode == 0, proc.stderr
    rows = {name: _csv(tmp / f"{name}.csv") for name in ("a1", "stca")}
    assert len(rows["a1"]) == 3
    # a = 1 is the Nagel-Schreckenberg rule with the same draws: the zoo's STCA, bit for bit.
    assert [r["flow"] for r in rows["a1"]] == [r["flow"] for r in rows["stca"]]
    sidecar = json.dumps(json.loads((tmp / "a1.json").read_text()))
    assert '"model": "nasch-a"' in sidecar and f'"plugin": "{PACKAGE}"' in sidecar
    # The notebook API (engine.lab) gives the command line's numbers for the plugin's model too.
    lab = (
        "from engine import lab; s = lab.sweep('nasch-a', cells=100, densities='0.1,0.3,0.6', replicas=2, "
        "transient=200, steps=400, p=0.3, seed=5, accel=1, progress=False); print(*s.to_pandas()['flow'])"
    )
    proc = _run(["-c", lab], env)
    assert proc.returncode == 0, proc.stderr
    assert [float(q) for q in proc.stdout.split()] == [float(r["flow"]) for r in rows["a1"]]
    proc = _run(["-m", "engine.cli", *common, "--model", "nasch-a", "--out", str(tmp / "a2.csv")], env)
    assert proc.returncode == 0, proc.stderr
    flows = [float(r["flow"]) for r in _csv(tmp / "a2.csv")]
    assert flows != [float(r["flow"]) for r in rows["a1"]] and all(0 < q < 1 for q in flows)
    proc = _run(["-m", "engine.cli", "phase", "--model", "nasch-a", "--cells", "60", "--x", "p=0.1,0.5",
                 "--y", "accel=1,3", "--densities", "0.1,0.5", "--transient", "100", "--steps", "200",
                 "--out", str(tmp / "phase.csv"), "--save", str(tmp / "phase.npz")], env)
    assert proc.returncode == 0, proc.stderr
    load = (
        "import sys; from engine.files.phase import load_phase; spec, maps = load_phase(sys.argv[1]); "
        "print(spec.base.model, spec.y.name, *spec.y.values)"
    )
    proc = _run(["-c", load, str(tmp / "phase.npz")], env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["nasch-a", "accel", "1", "3"]
    # Without the plugin: one line naming the model and the package.
    bare = {**env, "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = _run(["-m", "engine.cli", "run", "--model", "nasch-a", "--density", "0.2", "--out", str(tmp / "x.csv")], bare)
    assert proc.returncode == 2 and "unknown model 'nasch-a'" in proc.stderr
    proc = _run(["-c", load, str(tmp / "phase.npz")], bare)
    assert proc.returncode != 0
    assert f"model 'nasch-a' comes from the plugin package {PACKAGE}, which is not installed here" in proc.stderr


def test_the_apps_model_list_has_the_plugin_and_the_status_bar_names_the_broken_ones(installed):
    script = (
        "from PySide6 import QtWidgets\n"
        "app = QtWidgets.QApplication([])\n"
        "from vdrgui.window.mainwindow import MainWindow\n"
        "from vdrgui.window.menus import plugin_lines\n"
        "w = MainWindow(autorun=False)\n"
        "combo = w.findChild(QtWidgets.QComboBox, 'field_model')\n"
        "print('ITEMS', '|'.join(combo.itemText(i) for i in range(combo.count())))\n"
        "print('STATUS', w.statusBar().full_message())\n"
        "print('ABOUT', plugin_lines())\n"
        "w.close()\n"
    )
    proc = _run(["-c", script], {**installed["env"], "VDRGUI_SETTINGS": str(installed["tmp"] / "gui.ini")})
    assert proc.returncode == 0, proc.stderr
    lines = dict(line.split(" ", 1) for line in proc.stdout.splitlines() if line.split(" ", 1)[0] in ("ITEMS", "STATUS", "ABOUT"))
    assert "NaSch-a (plugin)" in lines["ITEMS"].split("|") and "STCA" in lines["ITEMS"].split("|")
    assert "model plugin 'old-api' (package vdr-tca-broken-plugin) skipped" in lines["STATUS"]
    assert f"NaSch-a (nasch-a) from {PACKAGE}" in lines["ABOUT"]


def test_the_example_plugins_own_tests_pass_through_the_checker(installed):
    proc = _run(["-m", "pytest", "-q", "-p", "no:cacheprovider", "-W", "error", str(installed["tests"])],
                installed["env"], cwd=installed["tmp"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 passed" in proc.stdout


# -- in this process: the checker can fail, the refusals ------------------------------------------


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The example's model, imported from a copy of its package alone: not installed (no
    entry point), whatever an install in place left beside it (its egg-info would register it)."""
    where = tmp_path_factory.mktemp("example")
    shutil.copytree(EXAMPLE / "vdr_tca_example_plugin", where / "vdr_tca_example_plugin",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    sys.path.insert(0, str(where))
    try:
        import vdr_tca_example_plugin

        yield vdr_tca_example_plugin.MODEL
    finally:
        sys.path.remove(str(where))


def _wrong_twin(i, v, g, v_lead, g_lead, aux, vmax, prm, xi, n):
    """The example's twin with its noise tested on the vehicle's second draw, not its first."""
    speed = min(v + prm["accel"], g, vmax)
    if speed > 0 and xi(i, 1) < prm["p"]:
        speed -= 1
    return int(speed)


@njit(nogil=True, cache=True)
def _through(i, v, g, v_lead, g_lead, aux, vmax, prm, noise, n):
    """A rule that ignores the gap (its vehicles drive through their leaders)."""
    speed = min(v + 1, vmax)
    if speed > 0 and uniform(noise, i, 0) < prm[0]:
        speed -= 1
    return speed


def _through_twin(i, v, g, v_lead, g_lead, aux, vmax, prm, xi, n):
    speed = min(v + 1, vmax)
    if speed > 0 and xi(i) < prm["p"]:
        speed -= 1
    return speed


def test_the_checker_catches_a_wrong_twin(example):
    from dataclasses import replace

    from engine.testing import check_model

    wrong = replace(example, id="nasch-a-wrong-twin", twin=_wrong_twin)
    with pytest.raises(AssertionError, match=r"^nasch-a-wrong-twin: twin: the kernel.s (positions|speeds) differ from the twin.s \(k = 0.1, fast stream, step 1\)"):
        check_model(wrong)


def test_the_checker_catches_a_collision(example):
    from dataclasses import replace

    from engine.testing import check_model

    through = replace(
        example, id="through", kernel=_through, twin=_through_twin, own=example.own[:1], laws=()
    )
    with pytest.raises(AssertionError, match=r"^through: invariants: a collision or an overtaking"):
        check_model(through)  # (its twin agrees: what fails is the invariant)


def test_a_wrong_law_fails(example):
    from dataclasses import replace

    from engine.testing import check_model

    wrong = replace(example, id="nasch-a-wrong-law", laws=(plugins.Law("q = k", {"p": 0.0}, lambda k, n, vmax: n / k),))
    with pytest.raises(AssertionError, match=r"^nasch-a-wrong-law: law: q = k: k = "):
        check_model(wrong, oracle=False)


def test_a_plugins_model_is_refused_on_open_roads_and_by_the_ensemble_kernel(example):
    from engine.ensemble.words import refusal
    from engine.measure.measurement import Measurement

    entry = zoo.plugin_entry(example, "vdr-tca-example-plugin")
    with zoo.plugged(entry):
        params = models.get("nasch-a").create(100, density=0.2)
        assert models.get("nasch-a").plugin is example
        with pytest.raises(ParameterError, match="runs on a ring only") as err:
            models.road_from_texts("", "", params, road="open", alpha=0.5, beta=0.5, entry_speed="vmax", on_ramp="")
        assert err.value.name == "road"
        assert "nasch-a" in models.MODELS and "nasch-a" in models.model_field().choices
        why = refusal(params, Measurement(transient=10, steps=10))
        assert "plugin's model (from vdr-tca-example-plugin)" in why
    assert "nasch-a" not in models.MODELS


def test_a_plugins_step_record_says_it_holds_no_draws_and_the_inspector_shows_none(example, qtbot):
    import numpy as np

    from engine.simulation import Simulation
    from vdrgui.docks.inspector import InspectorDock

    entry = zoo.plugged(zoo.plugin_entry(example, "vdr-tca-example-plugin"))
    with entry:
        sim = Simulation(models.get("nasch-a").create(60, density=0.2, p=0.5, seed=3))
        record, _ = sim.step_detailed()
        # interface 1 records the new speed only: no draw, no speed before the random part
        assert not record.draws and np.isnan(record.xi).all() and not record.r3_fired.any()
        assert np.array_equal(record.speed_after_r2, record.speed_after)
        dock = InspectorDock()
        qtbot.addWidget(dock)
        dock.set_model(models.get("nasch-a"))
        dock.show_state(60, sim.positions, sim.speeds, sim.params.vmax, record, record.step, 0)
        shown = {key: label.text() for key, label in dock.values.items()}
        assert shown["xi"] == "–" and shown["r3"] == "–" and shown["r2"].startswith("–"), shown
        table = dock.table.model()
        texts = {table.headerData(c, QtCore.Qt.Orientation.Horizontal): table.index(0, c).data()
                 for c in range(table.columnCount())}  # fmt: skip
        assert texts["ξ"] == "–" and texts["v before noise"] == "–" and texts["noise"] == "–", texts


def test_a_file_of_a_missing_plugin_names_the_model_and_the_package():
    from engine.files.codecs import params_from_dict

    d = {"model": "nasch-a", "plugin": PACKAGE, "cells": 100, "vehicles": 10, "vmax": 5, "init": "random",
         "v0": "vmax", "seed": 0, "rng": "fast", "p": 0.1, "accel": 2}
    with pytest.raises(FileFormatError, match=f"parameters.model: model 'nasch-a' comes from the plugin package {PACKAGE}"):
        params_from_dict(d)


def test_no_plugin_takes_a_built_in_id():
    assert models.VDR_TCA.id in zoo.BUILT_IN_IDS and set(models.MODELS) <= zoo.BUILT_IN_IDS | set(zoo.plugin_models()[0])
    assert plugins.problem(object()) == "its entry point gives an object of type object, not an engine.models.plugins.PluginModel"
