"""The command line's input side (issue 21, items 7, 8, 12, 16, 17, 18 and the P3 attack findings):
defaults that adapt to the ring, every output kind with every road option, one-line refusals of
missing axes, overflowing numbers, parameters a model lacks, repeated and malformed file options,
and Ctrl-C while ``vdr-tca`` loads."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from engine.cli import main
from engine.files import atomic, presets, strict
from engine.files.phase import load_phase
from engine.files.saved import load_sweep
from engine.sweep.spec import Curve

ONE_LINE = re.compile(r"^vdr-tca: error: (-{1,2}[A-Za-z][A-Za-z0-9-]*|[A-Z]+): \S[^\n]*\n$")
TINY = ["--transient", "2", "--steps", "5"]


def _run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _refused(argv, capsys, option: str, *words: str) -> str:
    code, _, err = _run(argv, capsys)
    assert code == 2, (argv, err)
    assert ONE_LINE.match(err) and err.startswith(f"vdr-tca: error: {option}: "), err
    for w in words:
        assert w in err, err
    return err


# -- item 7: the M2 segments follow the ring unless given ------------------------------------------
@pytest.mark.parametrize("command", ["run", "sweep", "histograms", "phase"])
@pytest.mark.parametrize("cells, segments", [(8, 8), (7, 7), (11, 1), (300, 10)])
def test_segments_not_given_fit_any_ring(tmp_path, capsys, command, cells, segments):
    out = tmp_path / "o.csv"
    points = ["--density", "0.25"] if command == "run" else ["--densities", "0.25,0.5"]
    axes = ["--x", "p=0,0.5", "--y", "vmax=2,3"] if command == "phase" else []
    code, _, err = _run([command, "--cells", cells, *points, *axes, *TINY, "--out", out], capsys)
    assert code == 0, err
    doc = json.loads(out.with_suffix(".json").read_text())
    found = re.findall(r'"(?:m2_)?segments": (\d+)', json.dumps(doc))
    assert found and set(found) == {str(segments)}, found


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_segments_given_that_do_not_divide_the_ring_are_refused(tmp_path, capsys, command):
    points = ["--density", "0.25"] if command == "run" else ["--densities", "0.25"]
    _refused([command, "--cells", 8, *points, *TINY, "--segments", 10, "--out", tmp_path / "o.csv"], capsys,
             "--segments", "divisible")  # fmt: skip
    assert not list(tmp_path.iterdir())


def test_an_empty_segments_field_is_the_rings_default():
    from engine.measure.measurement import Measurement
    from engine.models import ModelParameters
    from engine.schema import MEASUREMENT
    from engine.sweep.spec import SweepSpec

    assert MEASUREMENT["segments"].parse("") is None
    spec = SweepSpec(ModelParameters.create(8, vehicles=0), (2,), Measurement(segments=None))
    assert spec.measurement.segments == 8


# -- item 8: every output kind x every road option -------------------------------------------------
ROADS = {
    "none": [],
    "light": ["--light", "10:3:4:1"],
    "slow-zone": ["--slow-zone", "20:30:2"],
    "both": ["--light", "10:3:4", "--slow-zone", "20:30:2"],
}
OUTPUTS = {  # command -> output kind -> (options, the files they write besides o.csv and o.json)
    "run": {
        "out": ([], []),
        "history": (["--history", "@h.npz"], ["h.npz"]),
        "video": (["--video", "@v.gif", "--video-every", "2"], ["v.gif"]),
        "detectors": (["--detector", "5,25", "--detector-window", "2", "--vehicle-records"],
                      ["o.detectors.csv", "o.vehicles.csv"]),
        "tiles": (["--tiles", "10x5"], ["o.tiles.csv"]),
    },  # fmt: skip
    "sweep": {"out": ([], []), "local-tiles": (["--local-tiles", "10x5"], ["o.local.csv"])},
    "histograms": {"out": ([], []), "local-tiles": (["--local-tiles", "10x5"], ["o.local.csv"])},
    "phase": {"out": ([], ["o.points.csv"]), "save": (["--save", "@s.npz"], ["o.points.csv", "s.npz"])},
}
CASES = [(c, kind, road) for c, kinds in OUTPUTS.items() for kind in kinds for road in ROADS]


@pytest.mark.parametrize("command, kind, road", CASES)
def test_every_output_kind_holds_every_road(tmp_path, capsys, command, kind, road):
    """Every output of every command is written, whole and re-readable, whatever bottleneck the run
    has (``phase --slow-zone --save`` computed to the end and then wrote nothing)."""
    options, files = OUTPUTS[command][kind]
    points = {"run": ["--density", "0.2"], "phase": ["--densities", "0.2,0.4", "--x", "p=0,0.5", "--y", "vmax=3,4"]}
    argv = [command, "--model", "stca", "--cells", 50, *points.get(command, ["--densities", "0.2,0.4"]), *TINY,
            *ROADS[road], *(str(tmp_path / o[1:]) if o.startswith("@") else o for o in options),
            "--out", tmp_path / "o.csv"]  # fmt: skip
    code, _, err = _run(argv, capsys)
    assert code == 0, (argv, err)
    assert atomic.check_pair(tmp_path / "o.csv"), atomic.check_pair(tmp_path / "o.csv").reason
    for name in files:
        assert (tmp_path / name).stat().st_size > 0, name
    doc = json.loads((tmp_path / "o.json").read_text())
    if road != "none":
        assert "light" in json.dumps(doc) and ("slow_zone" in json.dumps(doc)), doc.keys()
    if "s.npz" in files:
        spec, _ = load_phase(tmp_path / "s.npz")
        assert (spec.road is not None) == (road != "none")
        assert (load_sweep(tmp_path / "s.npz").spec.road is not None) == (road != "none")


def test_a_save_that_fails_after_the_work_keeps_the_tables(tmp_path, capsys, monkeypatch):
    """A failure of one output after the work (here the npz, made to fail) keeps the others and
    says so: exit 1, one line naming what was lost and what was written."""
    import engine.files.phase

    def broken(*a, **k):
        raise ValueError("meta: simulated")

    monkeypatch.setattr(engine.files.phase, "save_phase_bytes", broken)
    out, save = tmp_path / "o.csv", tmp_path / "s.npz"
    code, _, err = _run(["phase", "--cells", 50, "--densities", "0.2", "--x", "p=0,1", "--y", "vmax=2,3", *TINY,
                         "--save", save, "--out", out], capsys)  # fmt: skip
    assert code == 1 and err.count("\n") == 1, err
    assert "--save" in err and str(out) in err, err
    assert atomic.check_pair(out) and not save.exists()


def test_a_save_that_cannot_hold_the_run_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    import engine.files.saved

    calls = []
    monkeypatch.setattr(engine.files.saved, "_SWEEP_OPTIONAL", ())  # as before: no road in a saved sweep
    monkeypatch.setattr("engine.sweep.runner.run_sweep", lambda *a, **k: calls.append(1))
    _refused(["phase", "--model", "stca", "--cells", 50, "--densities", "0.2", "--x", "p=0,1", "--y", "vmax=2,3",
              *TINY, "--slow-zone", "10:20:1", "--threads", 1, "--save", tmp_path / "s.npz",
              "--out", tmp_path / "o.csv"], capsys, "--save", "road")  # fmt: skip
    assert not calls and not list(tmp_path.iterdir())


# -- item 12: phase without its axes -----------------------------------------------------------------
@pytest.mark.parametrize("missing", ["--x", "--y"])
def test_phase_without_an_axis_is_refused_in_one_line(tmp_path, capsys, missing):
    axes = {"--x": "p=0,1", "--y": "vmax=2,3"}
    given = [t for k, v in axes.items() if k != missing for t in (k, v)]
    _refused(["phase", "--cells", 50, "--densities", "0.2", *given, "--out", tmp_path / "o.csv"], capsys, missing)


# -- item 16: numbers too large for a fixed-width type ------------------------------------------------
HUGE = "1" + "0" * 400


@pytest.mark.parametrize(
    "model, option", [("hs", "--lambda"), ("bl", "--cutoff"), ("kkw", "--k-sync"), ("toca", "--headway")]
)
@pytest.mark.parametrize("value", [HUGE, "-" + HUGE, "18446744073709551616"])
def test_a_400_digit_model_option_is_refused(tmp_path, capsys, model, option, value):
    _refused(["run", "--model", model, "--cells", 50, "--density", "0.01", *TINY, option, value,
              "--out", tmp_path / "o.csv"], capsys, option)  # fmt: skip


@pytest.mark.parametrize(
    "option, value",
    [("--light", "10:18446744073709551616:1"), ("--light", f"10:3:4:{HUGE}"), ("--light", f"{HUGE}"),
     ("--slow-zone", f"10:{HUGE}:1"), ("--slow-zone", "10:20:18446744073709551616")],
)  # fmt: skip
def test_an_overflowing_road_is_refused(tmp_path, capsys, option, value):
    _refused(["run", "--model", "stca", "--cells", 50, "--density", "0.1", *TINY, option, value,
              "--out", tmp_path / "o.csv"], capsys, option)  # fmt: skip


def test_a_preset_with_an_overflowing_light_is_refused():
    from engine.models import ModelParameters
    from engine.models.road import Road, TrafficLight

    text = presets.preset_text("live", params=ModelParameters.create(100, vehicles=10), road=Road(TrafficLight(10)))
    doc = json.loads(text)
    doc["road"]["light"]["red"] = 2**64
    with pytest.raises(strict.FileFormatError, match=r"preset\.road\.light: its red"):
        presets.read_preset(json.dumps(doc))


# -- item 17: families and axes of a parameter the model lacks; the option's spelling --------------
@pytest.mark.parametrize("family", ["update=parallel", "variant=published", "p_t=0.5", "headway=1", "lam=0.5"])
def test_a_family_of_a_parameter_the_model_lacks_is_refused(tmp_path, capsys, family):
    err = _refused(["sweep", "--cells", 50, "--densities", "0.2", *TINY, "--family", family,
                    "--out", tmp_path / "o.csv"], capsys, "--family", "vdr-tca", "--p0")  # fmt: skip
    assert "TypeError" not in err


@pytest.mark.parametrize(
    "model, spelling, name", [("tt-mod", "p-t", "p_t"), ("tt-mod", "--p-t", "p_t"), ("hs", "lambda", "lam"),
                              ("tasep", "update", "update"), ("bjh", "p-s", "p_s")],
)  # fmt: skip
def test_families_axes_and_presets_take_the_options_spelling(tmp_path, capsys, model, spelling, name):
    from engine.models import get
    from engine.sweep.phase import parse_axis
    from engine.sweep.spec import parse_families

    field = get(model).fields[name]
    values = ",".join(field.choices[:2]) if field.type == "choice" else "0.2,0.4"
    curves = parse_families([f"{spelling}={values}"])
    assert [c.changes[0][0] for c in curves] == [name, name]
    code, _, err = _run(["sweep", "--model", model, "--cells", 50, "--densities", "0.2", *TINY,
                         f"--family={spelling}={values}", "--out", tmp_path / "o.csv"], capsys)  # fmt: skip
    assert code == 0, err
    if field.type != "choice":
        assert parse_axis(f"{spelling}={values}", "x_axis").name == name
    # a preset naming the change in the option's spelling reads as the parameter
    doc = json.loads(presets.preset_text("fundamental", spec=_sweep(model, curves)))
    for c in doc["sweep"]["curves"]:
        c["changes"] = [[spelling, v] for _, v in c["changes"]]
    spec = presets.read_preset(json.dumps(doc))["spec"]
    assert spec.curves[0].changes[0][0] == name


def _sweep(model, curves):
    from engine.measure.measurement import Measurement
    from engine.models import get
    from engine.sweep.spec import SweepSpec

    return SweepSpec(get(model).create(50, vehicles=0), (10,), Measurement(2, 5), curves=curves)


def test_an_axis_of_a_parameter_the_model_lacks_is_refused(tmp_path, capsys):
    _refused(["phase", "--cells", 50, "--densities", "0.2", "--x", "p=0,1", "--y", "headway=1,2", *TINY,
              "--out", tmp_path / "o.csv"], capsys, "--y", "headway", "vdr-tca")  # fmt: skip


# -- P3: repeated options, empty and folder-like file names -------------------------------------------
@pytest.mark.parametrize(
    "option, a, b",
    [("--light", "10:3:4", "20:3:4"), ("--slow-zone", "10:20:2", "30:40:2"), ("--detector", "5", "10"),
     ("--tiles", "10x5", "5x5"), ("--out", "@a.csv", "@b.csv"), ("--history", "@a.npz", "@b.npz"),
     ("--video", "@a.gif", "@b.gif")],
)  # fmt: skip
def test_an_option_that_names_one_thing_is_refused_twice(tmp_path, capsys, option, a, b):
    a, b = (str(tmp_path / v[1:]) if v.startswith("@") else v for v in (a, b))
    argv = ["run", "--model", "stca", "--cells", 50, "--density", "0.2", *TINY, option, a, option, b]
    if option != "--out":
        argv += ["--out", tmp_path / "o.csv"]
    _refused(argv, capsys, option, "twice")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    "option, name", [("--video", ""), ("--video", "@v.gif/"), ("--out", "@o.csv/"), ("--out", " "),
                     ("--history", "@h.npz/"), ("--history", "")],
)  # fmt: skip
def test_an_empty_or_folder_like_file_name_is_refused(tmp_path, capsys, option, name):
    name = str(tmp_path / name[1:]) + "/" * name.endswith("/") if name.startswith("@") else name
    argv = ["run", "--model", "stca", "--cells", 50, "--density", "0.2", *TINY, option, name]
    if option != "--out":
        argv += ["--out", tmp_path / "o.csv"]
    _refused(argv, capsys, option, "file name")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["", "@s.npz/"])
def test_an_empty_or_folder_like_save_is_refused(tmp_path, capsys, name):
    name = str(tmp_path / name[1:]) + "/" if name else name
    _refused(["phase", "--cells", 50, "--densities", "0.2", "--x", "p=0,1", "--y", "vmax=2,3", *TINY,
              "--save", name, "--out", tmp_path / "o.csv"], capsys, "--save")  # fmt: skip
    assert not list(tmp_path.iterdir())


# -- item 18: vdrgui phase-figure --out ---------------------------------------------------------------
@pytest.fixture(scope="module")
def saved_phase(tmp_path_factory):
    d = tmp_path_factory.mktemp("phase")
    assert main(["phase", "--cells", "50", "--densities", "0.2,0.4", "--x", "p=0,1", "--y", "vmax=2,3", *TINY,
                 "--save", str(d / "s.npz"), "--out", str(d / "o.csv")]) == 0  # fmt: skip
    return d / "s.npz"


@pytest.mark.parametrize("out", ["@nope/x.png", "@folder.png", "/proc/x.png", "@x.png/"])
def test_phase_figure_refuses_an_unwritable_out_in_one_line(tmp_path, capsys, saved_phase, out):
    pytest.importorskip("PySide6")
    from vdrgui.figures import phase_main

    (tmp_path / "folder.png").mkdir()
    out = str(tmp_path / out[1:]) + "/" * out.endswith("/") if out.startswith("@") else out
    code = phase_main([str(saved_phase), "--out", out])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("vdrgui phase-figure: error: --out: "), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.png"]


@pytest.mark.parametrize("out", ["@file/deeper/x", "/proc", "@file", "/proc/x"])
def test_figure_refuses_an_unwritable_out_in_one_line(tmp_path, capsys, out):
    pytest.importorskip("PySide6")
    from vdrgui.figures import main as figure_main

    (tmp_path / "file").write_text("x")
    out = str(tmp_path / out[1:]) if out.startswith("@") else out
    code = figure_main(["tx-normal", "--scale", "0.01", "--out", out])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("vdrgui figure: error: --out: "), err


# -- P3: Ctrl-C while vdr-tca loads -------------------------------------------------------------------
def test_ctrl_c_as_vdr_tca_loads_is_one_line_and_130(tmp_path):
    """SIGINT at several early moments, to the program as its installed script starts it: once any
    of vdr-tca's code runs (engine/__init__, the first), the answer is one line and exit 130; a
    traceback may only come from the interpreter's own start-up before that (site, the script's
    first imports), never through vdr-tca's code or its import."""
    script = tmp_path / "vdr-tca"
    script.write_text(  # what pip's console script is
        f"#!{sys.executable}\nimport re\nimport sys\nfrom engine.cli import main\nif __name__ == '__main__':\n"
        "    sys.argv[0] = re.sub(r'(-script\\.pyw|\\.exe)?$', '', sys.argv[0])\n    sys.exit(main())\n"
    )
    script.chmod(0o755)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    # One run of 10^10 vehicle-updates: seconds of work, so it is still running at the last
    # signal, but estimated under the 10 s from which a sweep announces itself on stderr (a line
    # before the answer, which a loaded machine's later last signal used to find).
    argv = [str(script), "sweep", "--cells", "1000", "--densities", "0.5", "--steps", "20000000",
            "--out", str(tmp_path / "o.csv")]  # fmt: skip
    start = time.perf_counter()
    subprocess.run([str(script), "models"], env=env, capture_output=True, check=True)  # (compiles once)
    loaded = time.perf_counter() - start
    seen = {}
    for delay in [0.0, 0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.15, loaded * 1.5]:
        p = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        seen[delay] = (p.returncode, err)
        if p.returncode == 130:
            assert err == "vdr-tca: error: interrupted; no output written\n", err
        else:  # not yet vdr-tca's: killed before Python handles SIGINT, or Python's start-up
            assert "/engine/" not in err, err  # (no frame of vdr-tca's own files)
    assert seen[loaded * 1.5][0] == 130, seen
    assert not list(tmp_path.glob("o.*"))


# -- item 7 in the app: the Sweep and Phase docks fill in no M2 segments the ring cannot take --------
@pytest.mark.parametrize("dock_name", ["sweep_dock", "phase_dock"])
def test_the_docks_segments_follow_the_ring(qtbot, window, dock_name):
    from engine import experiments

    dock = getattr(window, dock_name)
    assert dock.value("segments") == ""  # not given: the ring's
    dock.inputs.set("cells", "8")
    dock.inputs.set("densities", "0.25,0.5")
    built = dock.validate()
    assert built is not None, {n: e.text() for n, e in dock.errors.items() if e.text()}
    spec = built[0] if isinstance(built, tuple) else built
    assert spec.measurement.segments == 8
    if dock_name == "sweep_dock":  # a preset's L that the ring would get anyway stays empty
        dock.show_spec(experiments.get("m2").sweep, "order")
        assert dock.value("segments") == ""
        dock.inputs.set("segments", "7")
        assert dock.validate() is None and "divisible" in dock.errors["segments"].text()


@pytest.mark.parametrize("command", ["sweep", "histograms", "phase"])
def test_a_publish_that_fails_after_the_work_keeps_the_table_elsewhere(tmp_path, capsys, monkeypatch, command):
    """A disk that fills (or a folder removed) while the results are published: the computed table
    is kept in the temporary folder and the one line says where (exit 1), as it would have been."""
    import errno
    import tempfile

    import engine.files.atomic

    axes = ["--x", "p=0,1", "--y", "vmax=2,3"] if command == "phase" else []
    argv = [command, "--cells", 50, "--densities", "0.2,0.4", *axes, *TINY]
    assert _run([*argv, "--out", tmp_path / "good.csv"], capsys)[0] == 0
    rescue = tmp_path / "tmp"
    rescue.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(rescue))

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(engine.files.atomic.os, "replace", full)
    code, _, err = _run([*argv, "--out", tmp_path / "o.csv"], capsys)
    assert code == 1 and err.count("\n") == 1 and "No space left on device" in err, err
    (kept,) = rescue.iterdir()
    assert str(kept) in err and kept.read_text() == (tmp_path / "good.csv").read_text()
    assert not (tmp_path / "o.csv").exists() and not list(tmp_path.glob(".*.part"))


@pytest.mark.parametrize("option", ["--screenshot", "--report"])
@pytest.mark.parametrize("name", ["", "@x.png/", "@nope/x.png", "@folder.png", "/proc/x.png"])
def test_the_apps_unattended_outputs_are_checked_first(tmp_path, option, name):
    (tmp_path / "folder.png").mkdir()
    name = str(tmp_path / name[1:]) + "/" * name.endswith("/") if name.startswith("@") else name
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    proc = subprocess.run([sys.executable, "-m", "vdrgui", option, name, "--run-seconds", "0.1"], env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.startswith(f"vdrgui: error: {option}: "), proc.stderr
    assert proc.stderr.count("\n") == 1 and sorted(p.name for p in tmp_path.iterdir()) == ["folder.png"]


def test_a_preset_without_segments_takes_the_rings():
    from engine.measure.measurement import Measurement

    doc = json.loads(presets.preset_text("fundamental", spec=_sweep("stca", (Curve(""),))))
    del doc["sweep"]["measurement"]["segments"]
    doc["sweep"]["base"]["cells"] = 8
    doc["sweep"]["vehicles"] = [2]
    spec = presets.read_preset(json.dumps(doc))["spec"]
    assert spec.measurement == Measurement(2, 5, segments=8)


@pytest.mark.parametrize("tiles", ["10x1000000000000000000000000000000", "10x2147483649"])
def test_a_tile_longer_than_any_run_is_refused_with_the_range(tmp_path, capsys, tiles):
    """A tile of 10^30 steps was refused as 'must be >= 1': the message names the range."""
    code, _, err = _run(
        ["run", "--cells", "100", "--density", "0.2", "--steps", "10", "--tiles", tiles, "--out", str(tmp_path / "o.csv")],
        capsys,
    )
    assert code == 2 and err.startswith("vdr-tca: error: --tiles: a tile's steps must be in [1, ") and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []
