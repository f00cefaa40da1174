"""The vdr-tca command line: outputs, sidecars, determinism and bad input (docs/conventions.md)."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from engine import experiments
from engine.cli import main
from engine.files import atomic


def _run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_run_writes_series_history_and_sidecar(tmp_path, capsys):
    out, tx = tmp_path / "series.csv", tmp_path / "tx.npz"
    code, _, err = _run(
        [
            "run",
            "--density",
            "0.4",
            "--transient",
            "1000",
            "--steps",
            "50",
            "--out",
            str(out),
            "--history",
            str(tx),
        ],
        capsys,
    )
    assert code == 0, err
    data = np.genfromtxt(out, names=True, delimiter=",")
    assert data.dtype.names == ("step", "flow", "speed", "m1", "m2", "stopped_fraction")
    assert data["step"].tolist() == list(range(1001, 1051))
    assert np.allclose(data["flow"], 0.2, atol=1e-12)  # p0 = 0, p = 1 at k = 0.4, settled: exact
    meta = json.loads((tmp_path / "series.json").read_text())
    assert meta["parameters"]["vehicles"] == 120 and meta["version"]
    with np.load(tx) as z:
        diagram = z["diagram"]
        assert diagram.shape == (50, 300) and diagram.dtype == np.uint8
        assert int(z["first_step"]) == 1001
        assert np.all(np.count_nonzero(diagram, axis=1) == 120)
        assert diagram.max() <= 6


def test_run_with_p_ramp(tmp_path, capsys):
    out = tmp_path / "ramp.csv"
    code, _, err = _run(
        [
            "run",
            "--vehicles",
            "50",
            "--p0",
            "0",
            "--p-ramp",
            "0:1",
            "--init",
            "homogeneous",
            "--transient",
            "0",
            "--steps",
            "580",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0, err
    speed = np.genfromtxt(out, names=True, delimiter=",")["speed"]
    assert speed[:20].mean() > 4.9  # p close to 0: free flow at vmax
    meta = json.loads((tmp_path / "ramp.json").read_text())
    assert meta["parameters"]["ramp"] == {"p_start": 0.0, "p_end": 1.0, "duration": 580, "start_step": 0}


def test_sweep_columns_and_sem(tmp_path, capsys):
    out = tmp_path / "fd.csv"
    code, _, err = _run(
        [
            "sweep",
            "--densities",
            "0.1:0.9:5",
            "--replicas",
            "2",
            "--p0",
            "0.5",
            "--p",
            "0.3",
            "--steps",
            "200",
            "--transient",
            "50",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0, err
    header = out.read_text().splitlines()[0].split(",")
    assert header[:13] == [
        "density",
        "vehicles",
        "cells",
        "flow",
        "flow_vph",
        "speed",
        "speed_kmh",
        "speed_std",
        "space_gap_mean",
        "space_gap_std",
        "time_gap_median",
        "m1",
        "m2",
    ]
    assert "flow_sem" in header and "m2_sem" in header
    data = np.genfromtxt(out, names=True, delimiter=",")
    assert np.allclose(data["density"], [0.1, 0.3, 0.5, 0.7, 0.9])
    assert np.allclose(data["flow_vph"], data["flow"] * 3600)
    assert np.allclose(data["speed_kmh"], data["speed"] * 27)
    assert np.allclose(data["flow"], data["density"] * data["speed"])
    assert np.all(data["flow_sem"] > 0)
    meta = json.loads((tmp_path / "fd.json").read_text())
    assert len(meta["seeds"][0]) == 5 and len(meta["seeds"][0][0]) == 2


def test_sweep_families(tmp_path, capsys):
    out = tmp_path / "fam.csv"
    code, _, err = _run(
        [
            "sweep",
            "--vehicles",
            "30,60",
            "--family",
            "p=0.25,0.75",
            "--family",
            "vmax=2,5",
            "--steps",
            "100",
            "--transient",
            "0",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0, err
    data = np.genfromtxt(out, names=True, delimiter=",")
    assert data.size == 8
    assert sorted(set(zip(data["p"].tolist(), data["vmax"].tolist(), strict=True))) == [
        (0.25, 2),
        (0.25, 5),
        (0.75, 2),
        (0.75, 5),
    ]


def test_histograms_long_format(tmp_path, capsys):
    out = tmp_path / "hist.csv"
    code, _, err = _run(
        ["histograms", "--densities", "0.2,0.5", "--steps", "300", "--transient", "100", "--out", str(out)],
        capsys,
    )
    assert code == 0, err
    lines = out.read_text().splitlines()
    assert lines[0].startswith("density,quantity,class,probability")
    rows = [line.split(",") for line in lines[1:]]
    for k in ("0.2", "0.5"):
        for q, n in (("speed", 6), ("space_gap", 11), ("time_gap", 12)):
            sel = [r for r in rows if r[0] == k and r[1] == q]
            assert len(sel) == n
            assert sum(float(r[3]) for r in sel) == pytest.approx(1.0)
    classes = [r[2] for r in rows if r[0] == "0.5" and r[1] == "time_gap"]
    assert classes[-2:] == [">=10", "inf"]


def test_same_seed_same_bytes_any_thread_count_other_seed_differs(tmp_path, capsys):
    def sweep(name, threads, seed):
        out = tmp_path / f"{name}.csv"
        args = [
            "sweep",
            "--densities",
            "0.05:0.6:12",
            "--p0",
            "0.5",
            "--p",
            "0.1",
            "--steps",
            "500",
            "--transient",
            "100",
            "--replicas",
            "2",
            "--seed",
            str(seed),
            "--threads",
            str(threads),
            "--out",
            str(out),
        ]
        assert _run(args, capsys)[0] == 0
        return out.read_bytes()

    one, two, other = sweep("a", 1, 17), sweep("b", 2, 17), sweep("c", 2, 18)
    assert one == two
    assert one != other


BAD = [
    (["run", "--density", "1.5"], "--density", "[0, 1]"),
    (["run", "--density", "x"], "--density", "[0, 1]"),
    (["run", "--vehicles", "301"], "--vehicles", "[0, 300]"),
    (["run", "--vehicles", "-1"], "--vehicles", "[0, 300]"),
    (["run", "--density", "0.2", "--cells", "0"], "--cells", "[1, "),
    (["run", "--density", "0.2", "--cells", "abc"], "--cells", "[1, "),
    (["run", "--density", "0.2", "--cells", "305", "--segments", "10"], "--segments", "divisible"),
    (["run", "--density", "0.2", "--vmax", "0"], "--vmax", "[1, 30]"),
    (["run", "--density", "0.2", "--vmax", "2.5"], "--vmax", "[1, 30]"),
    (["run", "--density", "0.2", "--p", "1.01"], "--p", "[0, 1]"),
    (["run", "--density", "0.2", "--p0", "-0.1"], "--p0", "[0, 1]"),
    (["run", "--density", "0.2", "--p0", "nan"], "--p0", "[0, 1]"),
    (["run", "--density", "0.2", "--p-by-speed", "0,1"], "--p-by-speed", "vmax + 1"),
    (["run", "--density", "0.2", "--p-by-speed", "0,a,1,1,1,1"], "--p-by-speed", "numbers"),
    (["run", "--density", "0.2", "--init", "spiral"], "--init", "random, homogeneous, jam"),
    (["run", "--density", "0.2", "--v0", "fast"], "--v0", "vmax, zero"),
    (["run", "--density", "0.2", "--seed", "-3"], "--seed", "[0, 18446744073709551615]"),
    (["run", "--density", "0.2", "--transient", "-1"], "--transient", "[0, "),
    (["run", "--density", "0.2", "--steps", "0"], "--steps", "[1, "),
    (["run", "--density", "0.2", "--segments", "0"], "--segments", "[1, "),
    (["run", "--density", "0.2", "--segments", "7"], "--segments", "divisible"),
    (["run", "--density", "0.2", "--time-gap", "mid"], "--time-gap", "pre, post"),
    (["run", "--density", "0.2", "--p-ramp", "0:2"], "--p-ramp", "[0, 1]"),
    (["run", "--density", "0.2", "--p-ramp", "0.5"], "--p-ramp", "P_START:P_END"),
    (
        ["run", "--density", "0.2", "--history-rows", "5"],
        None,
        None,
    ),  # --history-rows without --history: ignored
    (["sweep", "--densities", "0:1"], "--densities", "START:STOP:COUNT"),
    (["sweep", "--densities", "0:1.5:3"], "--densities", "[0, 1]"),
    (["sweep", "--densities", "0:1:0"], "--densities", "[1, 1000000]"),
    (["sweep", "--vehicles", "10,400"], "--vehicles", "[0, 300]"),
    (["sweep", "--vehicles", "10,20", "--replicas", "0"], "--replicas", "[1, 10000]"),
    (["sweep", "--vehicles", "10,20", "--threads", "0"], "--threads", "[1, 1024]"),
    (["sweep", "--vehicles", "10,20", "--family", "q=1,2"], "--family", "NAME=V1,V2"),
    (["sweep", "--vehicles", "10,20", "--family", "p=0.5,7"], "--p", "[0, 1]"),
    (["histograms", "--densities", "0.1,2"], "--densities", "[0, 1]"),
    (["run", "--density", "0.2", "--detector", "5,5"], "--detector", "same position"),
    (["run", "--density", "0.2", "--detector", "300"], "--detector", "[0, 300)"),
    (["run", "--density", "0.2", "--detector", "x"], "--detector", "evenly:N"),
    (["run", "--density", "0.2", "--detector", "evenly:0"], "--detector", "1 <= N <= 300"),
    (["run", "--density", "0.2", "--detector", "1", "--detector-window", "0"], "--detector-window", "[1, "),
    (["run", "--density", "0.2", "--detector-window", "9"], "--detector-window", "needs --detector"),
    (["run", "--density", "0.2", "--vehicle-records"], "--vehicle-records", "needs --detector"),
    (["run", "--density", "0.2", "--tiles", "50"], "--tiles", "CELLSxSTEPS"),
    (["run", "--density", "0.2", "--tiles", "301x5"], "--tiles", "[1, 300]"),
    (["run", "--density", "0.2", "--edie", "sampled"], "--edie", "needs --tiles"),
    (["run", "--density", "0.2", "--tiles", "5x5", "--edie", "both"], "--edie", "exact or sampled"),
    (["run", "--density", "0.2", "--light", "300"], "--light", "[0, 300)"),
    (["run", "--density", "0.2", "--light", "3:x"], "--light", "CELL[:RED:GREEN[:OFFSET]]"),
    (["run", "--density", "0.2", "--light", "3:0:0"], "--light", "cycle"),
    (["run", "--density", "0.2", "--slow-zone", "5:5:2"], "--slow-zone", "empty"),
    (["run", "--density", "0.2", "--slow-zone", "5:9:5"], "--slow-zone", "[1, 4]"),
    (["run", "--density", "0.02", "--model", "kkw", "--light", "3"], "--light", "kkw takes no bottleneck"),
    (["run", "--density", "0.2", "--model", "tasep", "--light", "3"], "--light", "parallel update"),
    (["run", "--density", "0.2", "--video", "v.avi"], "--video", ".mp4 or .gif"),
    (["run", "--density", "0.2", "--video-fps", "10"], "--video-fps", "needs --video"),
    (["run", "--density", "0.2", "--video-kind", "ring"], "--video-kind", "needs --video"),
    (["sweep", "--vehicles", "10,20", "--light", "x"], "--light", "CELL[:RED:GREEN[:OFFSET]]"),
    (["sweep", "--vehicles", "10,20", "--local-tiles", "0x3"], "--local-tiles", "CELLSxSTEPS"),
    (["sweep", "--vehicles", "10,20", "--local-tiles", "400x3"], "--local-tiles", "[1, 300]"),
    (["sweep", "--vehicles", "10,20", "--model", "bjh", "--slow-zone", "1:9:2"], "--slow-zone", "bjh takes no"),
    (["run", "--density", "0.2", "--local-tiles", "5x5"], "--local-tiles", "unknown option"),
]


@pytest.mark.parametrize("args, option, allowed", BAD)
def test_bad_input_is_one_line_exit_2_and_leaves_no_file(tmp_path, capsys, args, option, allowed):
    out = tmp_path / "out.csv"
    code, stdout, err = _run(args + ["--out", str(out)], capsys)
    if option is None:
        assert code == 0
        return
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("vdr-tca: error: ")
    assert option in lines[0] and allowed in lines[0], lines[0]
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_missing_output_folder_and_missing_required_option(tmp_path, capsys):
    code, _, err = _run(["run", "--density", "0.2", "--out", str(tmp_path / "no" / "x.csv")], capsys)
    assert code == 2 and "--out" in err and "folder does not exist" in err
    code, _, err = _run(["sweep", "--out", str(tmp_path / "x.csv")], capsys)
    assert code == 2 and "--densities" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(["run", "--density", "0.2", "--vehicles", "3", "--out", "x.csv"], capsys)
    assert code == 2 and "not allowed with" in err


def test_console_script_bad_input_subprocess(tmp_path):
    out = tmp_path / "x.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "engine.cli", "run", "--density", "2", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr == "vdr-tca: error: --density: must be a number in [0, 1], got 2\n"
    assert not out.exists()


def test_python_dash_m_engine_is_the_same_command_line(tmp_path):
    def cli(module, *args):
        return subprocess.run(
            [sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=120, cwd=tmp_path
        )

    for args in (["--help"], ["sweep", "--help"], ["--version"]):
        a, b = cli("engine", *args), cli("engine.cli", *args)
        assert (a.returncode, a.stdout, a.stderr) == (b.returncode, b.stdout, b.stderr) == (0, a.stdout, ""), args
        assert a.stdout.startswith("usage: vdr-tca" if args[0] != "--version" else "vdr-tca "), a.stdout
    bad = cli("engine", "run", "--density", "2", "--out", "x.csv")
    assert (bad.returncode, bad.stderr) == (2, "vdr-tca: error: --density: must be a number in [0, 1], got 2\n")
    assert list(tmp_path.iterdir()) == []


def test_failure_while_writing_leaves_nothing(tmp_path):
    target = tmp_path / "a.csv"
    with pytest.raises(RuntimeError):
        with atomic.AtomicOutputs() as files:
            files.write_text(target, "x\n")
            files.write_text(tmp_path / "a.json", "{}")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_experiment_list_and_quick_compute(tmp_path, capsys):
    code, out, _ = _run(["experiment", "--list"], capsys)
    assert code == 0 and len(out.strip().splitlines()) == len(experiments.EXPERIMENTS) == 25  # 11 + 7 models + 2 bottlenecks + 5 open roads
    code, _, err = _run(["experiment", "m2", "--scale", "0.002", "--out", str(tmp_path)], capsys)
    assert code == 0, err
    data = np.genfromtxt(tmp_path / "m2.csv", names=True, delimiter=",")
    assert data.size == 6 * 150
    code, _, err = _run(["experiment", "nope", "--out", str(tmp_path)], capsys)
    assert code == 2 and "unknown figure" in err


def test_output_names_that_would_collide_are_refused(tmp_path, capsys):
    for args in (
        ["--out", str(tmp_path / "a.json")],
        ["--out", str(tmp_path / "b.csv"), "--history", str(tmp_path / "b.csv")],
        ["--out", str(tmp_path / "c.csv"), "--history", str(tmp_path / "c.json")],
    ):
        code, _, err = _run(["run", "--density", "0.2", "--steps", "10", *args], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "vdr-tca: error: " in err
    assert list(tmp_path.iterdir()) == []


def test_no_distributions_sweep_and_histograms_refused(tmp_path, capsys):
    out = tmp_path / "fd.csv"
    args = ["sweep", "--vehicles", "30,60", "--transient", "10", "--steps", "200", "--out", str(out)]
    assert main([*args, "--no-distributions"]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True)
    assert np.all(np.isfinite(rows["m2"])) and np.all(np.isnan(rows["time_gap_median"]))
    bad = ["histograms", "--vehicles", "30", "--no-distributions", "--out", str(tmp_path / "h.csv")]
    assert main(bad) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["vdr-tca: error: --no-distributions: the histograms are the distributions"]
    assert not (tmp_path / "h.csv").exists()


@pytest.mark.parametrize(
    "command, cells, segments",
    [
        ("run", 101, 101),
        ("run", 101, 1),
        ("sweep", 1001, 7),
        ("sweep", 1001, 1),
        ("histograms", 1001, 7),
    ],
)
def test_any_ring_with_a_valid_segment_count_runs_after_a_transient(tmp_path, capsys, command, cells, segments):
    # The transient was advanced with the default L = 10, which must divide K (it need not: the
    # transient records no M2).
    out = tmp_path / "out.csv"
    density = ["--density", "0.2"] if command == "run" else ["--densities", "0.1:0.5:3"]
    args = [command, "--cells", str(cells), "--segments", str(segments), *density]
    code, _, err = _run([*args, "--transient", "5", "--steps", "20", "--out", str(out)], capsys)
    assert code == 0, err
    rows = out.read_text().splitlines()[1:]
    assert len(rows) >= 3
    if command == "run":  # M2 over the run's own L segments: 0 for L = 1 by definition
        m2 = np.genfromtxt(out, names=True, delimiter=",")["m2"]
        assert np.all(m2 == 0) if segments == 1 else np.all(m2 >= 0) and np.any(m2 > 0)


# -- issue 11: bounded sizes (item 5) and the one-line contract (item 6) -------------------------
ONE_LINE_ERROR = r"^vdr-tca: error: (-{1,2}[A-Za-z][A-Za-z0-9-]*|[A-Z]+): \S[^\n]*\n$"


def _bounded(args, tmp_path):
    """Run the console script with 1.5 GB of address space at most and a time limit: refusals must
    come before any work, never as a MemoryError (or an exhausted machine) later."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 29, 3 << 29))

    proc = subprocess.run(
        [sys.executable, "-m", "engine.cli", *args],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=limit,
        cwd=tmp_path,
    )
    return proc.returncode, proc.stderr


@pytest.mark.parametrize(
    "args, option, words",
    [
        (["run", "--density", "0.2", "--steps", "2147483648"], "--steps", "budget"),
        (["run", "--density", "0.2", "--steps", "10000000"], "--steps", "9586980"),
        (
            [
                "run",
                "--cells",
                "10000000",
                "--vehicles",
                "10",
                "--steps",
                "200",
                "--history",
                "h.npz",
                "--history-rows",
                "200",
            ],
            "--history-rows",
            "budget",
        ),
        (
            ["run", "--cells", "2000000", "--vehicles", "10", "--steps", "1000", "--history", "h.npz"],
            "--history",
            "budget",
        ),
        (["sweep", "--densities", "0:1:1000000", "--replicas", "10000"], "--replicas", "200000 runs"),
        (["sweep", "--densities", "0:1:300001"], "--densities", "runs"),
        (
            ["sweep", "--vehicles", ",".join(["5"] * 2000), "--family", "p=" + ",".join(["0.5"] * 101)],
            "--family",
            "runs",
        ),
        (["histograms", "--densities", "0:1:1000", "--replicas", "201"], "--replicas", "runs"),
        (
            [
                "sweep",
                "--vehicles",
                "5",
                "--family",
                "p=" + ",".join(["0.5"] * 1000),
                "--family",
                "p0=" + ",".join(["0"] * 1000),
            ],
            "--family",
            "curves",
        ),
    ],
)
def test_sizes_over_their_budget_are_refused_before_any_work(tmp_path, args, option, words):
    code, err = _bounded([*args, "--out", "x.csv"], tmp_path)
    assert code == 2, err
    assert re.match(ONE_LINE_ERROR, err) and err.startswith(f"vdr-tca: error: {option}: "), err
    assert words in err, err
    assert list(tmp_path.iterdir()) == []


CONTRACT = [
    (["run", "--density", "0.2", "--cells", "-1e400"], "--cells", "[1, 10000000]"),
    (["run", "--density", "0.2", "--p", "-0.5"], "--p", "[0, 1]"),
    (["run", "--density", "0.2", "--p-by-speed", "-0.1,1,1,1,1,1"], "--p-by-speed", "[0, 1]"),
    (["run", "--density", "0.2", "--frobnicate", "3"], "--frobnicate", "unknown option"),
    (["run", "--density", "0.2", "extra"], "ARGUMENTS", "unexpected"),
    (["run", "--density", "0.2", "--cells"], "--cells", "expected a value"),
    (["run", "--density", "0.2", "--no-distributions=1"], "--no-distributions", "takes no value"),
    (["run", "--density", "0.2"], "--out", "required"),
    (["run"], "--density", "required"),
    (["runn"], "COMMAND", "unknown"),
    ([], "COMMAND", "required"),
    (["experiment", "nope"], "NAME", "unknown figure"),
    (["experiment"], "NAME", "--all"),
    (["experiment", "m2", "--all"], "--all", "not both"),
    (["sweep", "--densities", "0:inf:3"], "--densities", "[0, 1]"),
    (["sweep", "--densities", "nan:1:3"], "--densities", "[0, 1]"),
    (["sweep", "--vehicles", "10", "--family", "p=2"], "--family", "p=2"),
    (["sweep", "--vehicles", "10", "--family", "vmax=1.5"], "--family", "vmax"),
    (["sweep", "--vehicles", "10", "--family", "init=spiral"], "--family", "random, homogeneous, jam"),
    (["sweep", "--vehicles", "10", "--family", "p=0.1", "--family", "p=0.2"], "--family", "twice"),
    (["sweep", "--vehicles", "10", "--seed", "1" + "0" * 400], "--seed", "digits"),
]


def test_a_missing_command_lists_every_command(capsys):
    from engine.cli import COMMANDS

    assert main([]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith("vdr-tca: error: COMMAND: required: ")
    assert all(name in line for name in COMMANDS)  # phase among them (it was left out of a fixed list)


@pytest.mark.parametrize("args, option, words", CONTRACT)
def test_every_bad_input_is_one_line_naming_its_option(tmp_path, capsys, args, option, words):
    # every case is refused with an --out that could be written (except where --out is the point)
    needs_out = args[:1] in (["run"], ["sweep"], ["histograms"]) and option != "--out"
    out = ["--out", str(tmp_path / "x.csv")] if needs_out else []
    code, stdout, err = _run([*args, *out], capsys)
    assert code == 2, err
    assert re.match(ONE_LINE_ERROR, err), err
    assert err.startswith(f"vdr-tca: error: {option}: ") and words in err, err
    assert "Traceback" not in err and "usage:" not in err
    assert list(tmp_path.iterdir()) == []


def test_densities_with_infinity_print_no_numpy_warning(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-W",
            "default",
            "-m",
            "engine.cli",
            "sweep",
            "--densities",
            "0:inf:3",
            "--out",
            "x.csv",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert proc.stderr == "vdr-tca: error: --densities: densities must be in [0, 1], got inf\n"


def test_experiment_scale_is_checked_before_the_folder_is_created(tmp_path, capsys):
    out = tmp_path / "new" / "deeper"
    code, _, err = _run(["experiment", "m2", "--scale", "1e6", "--out", str(out)], capsys)
    assert code == 2
    assert err.startswith("vdr-tca: error: --scale: ") and "21474.8" in err, err
    assert list(tmp_path.iterdir()) == []
    for scale in ("0", "-1", "nan", "inf", "x"):
        code, _, err = _run(["experiment", "--all", "--scale", scale, "--out", str(out)], capsys)
        assert code == 2 and err.startswith("vdr-tca: error: --scale: "), err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("delay", [0.2, 0.25, 0.3, 0.4, 0.5])
def test_ctrl_c_in_the_first_moments_is_one_line_and_exit_130(tmp_path, delay):
    # While numpy and numba load (until about 0.6 s and more). Python's own start-up comes first
    # and a Ctrl-C then gets Python's handling: on this project's VM `python -c pass` takes
    # 60-110 ms and reaching engine.cli's handler 30 ms more (the editable install's finder is
    # imported by site), so a Ctrl-C at 0.1 s could land before it (a failure in one of three
    # fresh-clone CI runs); the first delay is 0.2 s.
    import os
    import signal
    import time

    script = os.path.join(os.path.dirname(sys.executable), "vdr-tca")
    proc = subprocess.Popen(  # a run of a few seconds: it cannot finish before the signal
        [script, "run", "--cells", "100000", "--density", "0.2", "--steps", "200000", "--out", "x.csv"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, err)
    assert err == "vdr-tca: error: interrupted; no output written\n", err
    assert list(tmp_path.iterdir()) == []


def test_run_with_detectors_tiles_and_records(tmp_path, capsys):
    out = tmp_path / "local.csv"
    args = ["run", "--model", "stca", "--p", "0.2", "--density", "0.15", "--transient", "200", "--steps", "130"]
    args += ["--out", str(out), "--detector", "evenly:14", "--detector-window", "60"]
    args += ["--tiles", "300x130", "--vehicle-records"]
    code, _, err = _run(args, capsys)
    assert code == 0, err
    series = np.genfromtxt(out, names=True, delimiter=",")
    det = np.genfromtxt(tmp_path / "local.detectors.csv", names=True, delimiter=",")
    assert det.dtype.names[:9] == (
        "detector", "position", "window_start", "window_steps", "count", "flow",
        "time_mean_speed", "space_mean_speed", "speed_variance",
    )  # fmt: skip
    assert "occupancy" in det.dtype.names and "flow_vph" in det.dtype.names
    assert det.size == 14 * 3  # windows of 60, 60 and 10 steps
    assert sorted(set(det["window_steps"].tolist())) == [10, 60]
    assert det["window_start"].tolist() == [200] * 14 + [260] * 14 + [320] * 14
    assert det["position"][:14].tolist() == [d * 300 // 14 + 10 for d in range(14)]
    veh = np.genfromtxt(tmp_path / "local.vehicles.csv", names=True, delimiter=",")
    assert veh.size == det["count"].sum()
    tiles = np.genfromtxt(tmp_path / "local.tiles.csv", names=True, delimiter=",")
    # one tile over the whole ring and window: the run's own k and mean flow
    assert float(tiles["density"]) == pytest.approx(45 / 300, rel=1e-12)
    assert float(tiles["flow"]) == pytest.approx(series["flow"].mean(), rel=1e-12)
    meta = json.loads((tmp_path / "local.json").read_text())
    assert meta["detectors"]["window"] == 60 and meta["detectors"]["tiles"] == {"cells": 300, "steps": 130}
    assert set(meta["files"]) == {"local.csv", "local.detectors.csv", "local.tiles.csv", "local.vehicles.csv"}
    assert set(meta["local_files"]["detectors"]["columns"]) >= {"count", "occupancy", "space_mean_speed"}


def test_run_behind_a_light_with_a_video(tmp_path, capsys):
    import imageio.v3 as iio

    out, video = tmp_path / "light.csv", tmp_path / "light.gif"
    args = ["run", "--model", "nasch-det", "--density", "0.25", "--cells", "200", "--transient", "0"]
    args += ["--steps", "80", "--out", str(out), "--light", "100:40:40", "--detector", "100"]
    args += ["--detector-window", "40", "--video", str(video), "--video-kind", "ring", "--video-every", "4"]
    args += ["--video-fps", "30"]
    code, _, err = _run(args, capsys)
    assert code == 0, err
    det = np.genfromtxt(tmp_path / "light.detectors.csv", names=True, delimiter=",")
    assert det["count"].tolist()[0] == 0 and det["count"].tolist()[1] > 10  # red, then green
    meta = json.loads((tmp_path / "light.json").read_text())
    assert meta["road"] == {"light": {"position": 100, "red": 40, "green": 40, "offset": 0}, "slow_zone": None}
    # --video-fps 30: a GIF's delays are in 1/100 s, it plays at 33.3, and says so
    assert meta["video"] == {"file": str(video), "kind": "ring", "fps": 100 / 3, "fps_asked": 30, "every": 4}
    assert "vdr-tca: note: --video-fps: a GIF plays at 100/n frames/s" in err and "plays at 33.3" in err
    frames = iio.imread(video)
    assert 10 < frames.shape[0] <= 80 // 4 + 1 and frames.shape[-1] == 3  # identical frames merge


def test_sweep_with_a_slow_zone_and_local_points(tmp_path, capsys):
    out = tmp_path / "zone.csv"
    args = ["sweep", "--model", "stca", "--p", "0.1", "--vehicles", "30,60", "--transient", "100", "--steps", "300"]
    args += ["--slow-zone", "100:160:2", "--local-tiles", "100x100", "--out", str(out)]
    code, _, err = _run(args, capsys)
    assert code == 0, err
    table = np.genfromtxt(tmp_path / "zone.local.csv", names=True, delimiter=",")
    assert table.dtype.names == (
        "curve", "density", "replica", "window_start", "cell_start", "local_density", "local_flow"
    )  # fmt: skip
    assert table.size == 2 * 3 * 3  # 2 densities x 3 time tiles x 3 cell tiles
    assert sorted(set(table["window_start"].tolist())) == [100, 200, 300]
    sweep = np.genfromtxt(out, names=True, delimiter=",")
    for density, flow in zip(sweep["density"], sweep["flow"], strict=True):
        mine = table[table["density"] == density]
        assert mine["local_density"].mean() == pytest.approx(density, rel=1e-12)
        assert mine["local_flow"].mean() == pytest.approx(flow, rel=1e-9)
    meta = json.loads((tmp_path / "zone.json").read_text())
    assert meta["road"]["slow_zone"] == {"start": 100, "end": 160, "vmax": 2}
    assert set(meta["files"]) == {"zone.csv", "zone.local.csv"}
