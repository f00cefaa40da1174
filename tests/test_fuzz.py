"""Fuzz (issue 11, item 7): generated argument sets for every ``vdr-tca`` command, and mutated preset
and saved-sweep files.

The command line runs in-process (``engine.cli.main``), a few cases as a real subprocess. Every
case must exit 0 or 2 (1 is a failure while running, never an answer to input), say 2 in one line
``vdr-tca: error: --option: ...`` without a traceback, change no file when it exits non-zero, and
leave no ``.part`` file. Every mutated file must load as a valid object or be refused with
``engine.files.strict.FileFormatError`` -- no other exception. Hypothesis runs a fixed, derandomized profile
sized for about 30 s on a shared 2-core machine; the counts are printed (``pytest -s``).

Issue 21 added the new surfaces, generated from the schema and the model registry (not listed):
every model x its own options x the values its field's type and range give (valid ones, and
below, above, fractional, NaN, infinite, overflowing, 400-digit and junk ones), the local
measurements, bottlenecks and video options, the phase command, saved phase diagrams and presets
of the new kinds (a road, a model's own parameters in the curves, local points). The whole file
takes about 45 s of CPU (a minute or two of wall time when the machine is shared).
"""

import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import socket
import stat
import subprocess
import sys
import tempfile
import warnings
import zipfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.cli import main
from engine.files import atomic, presets, saved, strict, tables
from engine.files.phase import load_phase
from engine.measure.measurement import Measurement
from engine.models import ModelParameters, NoiseRamp
from engine.sweep.result import SweepResult
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec


def _profile(examples: int) -> settings:
    """The fixed profile: derandomized (the same cases every run), no database, no deadline."""
    return settings(
        max_examples=examples,
        derandomize=True,
        database=None,
        deadline=None,
        print_blob=False,
        suppress_health_check=list(HealthCheck),
    )


ONE_LINE = re.compile(r"^vdr-tca: error: (-{1,2}[A-Za-z][A-Za-z0-9-]*|[A-Z]+): \S[^\n]*\n$")
ROOT = os.geteuid() == 0
COUNTS: dict[str, Counter] = {}


def _count(suite: str, key: str) -> None:
    COUNTS.setdefault(suite, Counter())[key] += 1


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    for suite, c in COUNTS.items():
        tracebacks = c.pop("tracebacks", 0)
        print(f"\nfuzz {suite}: {sum(c.values())} cases: {dict(sorted(c.items()))}, tracebacks: {tracebacks}")


# -- the command line ---------------------------------------------------------------------------
BAD_NUMBERS = ["", "x", "nan", "inf", "-inf", "1e400", "-1e400", "1" + "0" * 400, "2.5", "-1", "0x10", " "]
BAD_PROB = ["1.01", "-0.1", *BAD_NUMBERS]
# option: (valid values, invalid values). Valid ones are cheap to run: the suite must stay fast.
COMMON = {
    "--cells": (["10", "100", "101", "20"], ["1", "0", "10000001", *BAD_NUMBERS]),
    "--vmax": (["1", "5", "30"], ["0", "31", *BAD_NUMBERS]),
    "--p0": (["0", "0.5", "1"], BAD_PROB),
    "--p": (["0", "0.5", "1"], BAD_PROB),
    "--p-by-speed": (
        ["0,1,1,1,1,1", "0.5,0,0,0,0,0.1"],
        ["0,1", "0,a,1,1,1,1", "-0.1,1,1,1,1,1", "0,1,1,1,1,2", ""],
    ),
    "--init": (["random", "homogeneous", "jam"], ["spiral", ""]),
    "--v0": (["vmax", "zero"], ["fast"]),
    "--seed": (["0", "7", "18446744073709551615"], ["18446744073709551616", *BAD_NUMBERS]),
    "--rng": (["fast", "reference"], ["slow"]),
    "--transient": (["0", "3"], ["2147483649", *BAD_NUMBERS]),
    "--segments": (["1", "10"], ["7", "0", *BAD_NUMBERS]),
    "--time-gap": (["pre", "post"], ["mid"]),
}
RUN_ONLY = {
    "--steps": (["1", "20"], ["0", "2147483648", "2147483649", "10000000", *BAD_NUMBERS]),
    "--density": (["0", "0.2", "1"], ["1.5", *BAD_NUMBERS]),
    "--vehicles": (["0", "5"], ["1000000000", *BAD_NUMBERS]),
    "--p-ramp": (["0:1", "1:0.5"], ["0:2", "0.5", "a:b", "", "-0.1:1", "0:nan"]),
    "--history": (
        ["@new.npz", "@link.csv", "@dangling.csv"],
        ["@out.csv", "@fifo", "@dir", "@missing/h.npz", "@long", "@out.json"],
    ),
    "--history-rows": (["1", "5"], ["0", "100000", *BAD_NUMBERS]),
}
SWEEP_ONLY = {
    "--steps": (["1", "20"], ["0", "2147483649", *BAD_NUMBERS]),
    "--densities": (
        ["0.1,0.5", "0:1:3", "0.5"],
        [
            "0:inf:3",
            "0:1:0",
            "0:1:1000001",
            "nan:1:2",
            "0:1",
            "0.1,2",
            "1e999:1:2",
            "0:1:300001",
            *BAD_NUMBERS,
        ],
    ),
    "--vehicles": (["5,10", "0"], ["5,x", "1000", *BAD_NUMBERS]),
    "--replicas": (["1", "2"], ["0", "10001", "200001", *BAD_NUMBERS]),
    "--kernel": (["auto", "scalar", "ensemble"], ["gpu", "", "Ensemble", "ensemble ", "scalar,ensemble", "AUTO"]),
    "--family": (
        ["p=0,1", "vmax=1,2", "init=jam,random", "p0=0.5"],
        ["p=2", "vmax=1.5", "init=x", "q=1", "p=", "=1", "p=0.1,nan", "p=" + ",".join(["0.5"] * 1000)],
    ),
    "--threads": (["1", "2"], ["0", "1025", *BAD_NUMBERS]),
}
OUTS = [  # the first four can be written
    "@out.csv",
    "@new.csv",
    "@link.csv",
    "@dangling.csv",
    "@out.json",
    "@dir",
    "@side.csv",
    "@fifo",
    "@sock",
    "@missing/x.csv",
    "@long",
    "@unwritable",
    "@device",
    "",
]
JUNK = ["--frob", "--frob=1", "-x", "extra", "--", "--cells=", "--no-distributions=1", "--out", "--steps"]
EXPERIMENT_SCALES_BAD = ["0", "-1", "1e6", "nan", "inf", "x", ""]


def _sandbox() -> Path:
    """A folder with an existing output pair and every kind of awkward path."""
    d = Path(tempfile.mkdtemp(prefix="vdr-fuzz-"))
    (d / "out.csv").write_text("old csv\n")
    (d / "out.json").write_text('{"old": true}\n')
    (d / "dir").mkdir()
    (d / "side.csv").write_text("old\n")
    (d / "side.json").mkdir()
    os.mkfifo(d / "fifo")
    (d / "target.csv").write_text("target\n")
    (d / "link.csv").symlink_to(d / "target.csv")
    (d / "dangling.csv").symlink_to(d / "nowhere.csv")
    return d


def _path(token: str, d: Path, sock: Path) -> str:
    if not token.startswith("@"):
        return token
    name = token[1:]
    if name == "long":
        return str(d / ("n" * 250 + ".csv"))
    if name == "unwritable":
        return "/sys/vdr-tca-fuzz.csv" if ROOT else str(d / "ro" / "x.csv")
    if name == "device":
        return str(d / "dev")
    if name == "sock":
        return str(sock)
    return str(d / name) + "/" * name.endswith("/")  # (a trailing '/' names a folder: kept)


def _snapshot(d: Path) -> dict:
    shot = {}
    for root, dirs, files in os.walk(d):
        for name in dirs + files:
            p = Path(root) / name
            st_ = os.lstat(p)
            kind = stat.S_IFMT(st_.st_mode)
            if stat.S_ISREG(st_.st_mode):
                shot[p] = (kind, hashlib.sha256(p.read_bytes()).hexdigest(), stat.S_IMODE(st_.st_mode))
            elif stat.S_ISLNK(st_.st_mode):
                shot[p] = (kind, os.readlink(p))
            else:
                shot[p] = (kind,)
    return shot


@st.composite
def _argv(draw):
    command = draw(st.sampled_from(["run", "sweep", "histograms", "experiment", "run", "sweep", "runn", ""]))
    if command == "experiment":
        return ["experiment", *_experiment_tokens(draw)]
    if command not in ("run", "sweep", "histograms"):
        return [command] if command else []
    options = {**COMMON, **(RUN_ONLY if command == "run" else SWEEP_ONLY)}
    argv = [command, "--transient", "3", "--steps", "20", "--cells", "100"]
    if draw(st.booleans()):
        argv += ["--density", "0.2"] if command == "run" else ["--vehicles", "10,30"]
    if draw(st.integers(0, 4)):
        argv += ["--out", draw(st.sampled_from(OUTS[:4] if draw(st.booleans()) else OUTS))]
    for _ in range(draw(st.integers(0, 5))):
        roll = draw(st.integers(0, 9))
        if roll == 0:
            argv.append(draw(st.sampled_from(JUNK)))
        elif roll == 1:
            argv.append("--no-distributions")
        else:
            option = draw(st.sampled_from(sorted(options)))
            good, bad = options[option]
            argv += [option, draw(st.sampled_from(good if draw(st.integers(0, 9)) < 7 else bad))]
    return argv


def _experiment_tokens(draw) -> list[str]:
    name = draw(st.sampled_from(["tx-normal", "tx-p-ramp", "m2", "--all", "nope", "--list", ""]))
    tokens = [name] if name else []
    if name in ("m2", "--all"):  # would compute for minutes: always with a bad scale
        tokens += ["--scale", draw(st.sampled_from(EXPERIMENT_SCALES_BAD))]
    elif draw(st.booleans()):
        tokens += ["--scale", draw(st.sampled_from([*EXPERIMENT_SCALES_BAD, "0.5", "2"]))]
    if draw(st.integers(0, 3)):
        tokens += [
            "--out",
            draw(st.sampled_from(["@res", "@dir", "@out.csv", "@fifo", "@missing/deeper", "@long", ""])),
        ]
    if draw(st.booleans()):
        tokens += draw(st.sampled_from([["--threads", "0"], ["--threads", "1"], ["--frob"], ["tx-normal"]]))
    if draw(st.integers(0, 3)) == 0:
        tokens += ["--kernel", draw(st.sampled_from([*SWEEP_ONLY["--kernel"][0], *SWEEP_ONLY["--kernel"][1]]))]
    return tokens


def _check_cli_case(argv: list[str], run, suite: str | None = None) -> None:
    d = _sandbox()
    sock_path = Path(tempfile.mkdtemp(prefix="vdr-sock-")) / "s.csv"  # AF_UNIX paths are short
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    try:
        if ROOT:
            os.mknod(d / "dev", stat.S_IFCHR | 0o666, os.makedev(1, 3))
        else:
            (d / "ro").mkdir(mode=0o555)
        argv = [_path(a, d, sock_path) for a in argv]
        before = _snapshot(d)
        code, out, err = run(argv)
        kind = {0: "exit 0", 2: "refused (exit 2)"}.get(code, f"exit {code}")
        suite = suite or run.__name__
        _count(suite, kind)
        if "Traceback" in err:
            _count(suite, "tracebacks")
        assert "Traceback" not in err, (argv, err)
        assert code in (0, 2), (argv, code, err)
        if code == 2:
            assert ONE_LINE.match(err), (argv, err)
        if code != 0:
            assert _snapshot(d) == before, (argv, err)
        assert not list(d.rglob("*.part")), argv
        if code == 0 and argv[:1] in (["run"], ["sweep"], ["histograms"], ["phase"]):
            out_path = Path(argv[len(argv) - 1 - argv[::-1].index("--out") + 1])
            assert atomic.check_pair(out_path), (argv, atomic.check_pair(out_path).reason)
            doc = json.loads(out_path.with_suffix(".json").read_text())
            for name in doc["files"]:  # every file the sidecar lists is there, whole
                assert (out_path.parent / name).stat().st_size > 0, (argv, name)
            for option, value in zip(argv, argv[1:], strict=False):
                if option.startswith("--save"):
                    load_phase(value if option == "--save" else option.split("=", 1)[1])
    finally:
        sock.close()
        shutil.rmtree(sock_path.parent, ignore_errors=True)
        shutil.rmtree(d, ignore_errors=True)


def in_process(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def subprocess_run(argv):
    proc = subprocess.run(
        [sys.executable, "-m", "engine.cli", *argv], capture_output=True, text=True, timeout=120
    )
    return proc.returncode, proc.stdout, proc.stderr


@_profile(400)
@given(_argv())
def test_fuzz_command_line_in_process(argv):
    _check_cli_case(argv, in_process)


@_profile(6)
@given(_argv())
def test_fuzz_command_line_subprocess(argv):
    _check_cli_case(argv, subprocess_run)


# -- files --------------------------------------------------------------------------------------
_BASE: dict = {}


def _base_sweep() -> tuple[SweepResult, bytes]:
    if "sweep" not in _BASE:
        base = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.2, seed=3)
        spec = SweepSpec(
            base,
            (10, 30, 50),
            Measurement(5, 40),
            curves=(Curve("p=0.2", (("p", 0.2),)), Curve("vmax=3 jam", (("vmax", 3), ("init", "jam")))),
            replicas=2,
        )
        result = run_sweep(spec, threads=1)
        _BASE["sweep"] = (result, saved.save_sweep_bytes(result, {"kind": "fundamental", "name": "f"}))
    return _BASE["sweep"]


def _base_presets() -> list[dict]:
    from engine import models
    from engine.models.road import OnRamp, OpenEnds, Road, SlowZone, TrafficLight

    result, _ = _base_sweep()
    live = ModelParameters.create(300, vehicles=50, seed=7, ramp=NoiseRamp(0, 1, 100, 10))
    road = Road(TrafficLight(10, 3, 4, 1), SlowZone(20, 40, 2))
    stca = models.get("stca").create(300, vehicles=30, seed=7)
    zoo = SweepSpec(  # the new kinds: a model's own parameters in the curves, a road, local points
        models.get("bl").create(200, vehicles=0, seed=3), (5, 10), Measurement(5, 40),
        curves=(Curve("a", (("variant", "tcaplus"), ("cutoff", 3.0))), Curve("b", (("p_b", 0.5), ("gap_security", 2)))),
    )  # fmt: skip
    with_road = SweepSpec(
        models.get("stca").create(200, vehicles=0), (5, 10), Measurement(5, 40), road=road, local_tiles=(20, 10)
    )
    # an open road (issue 24) with every one of its fields: alpha, beta, the entry speed, an on-ramp
    open_road = Road(TrafficLight(10, 3, 4, 1), None, OpenEnds(0.3, 0.7, "gap"), OnRamp(100, 140, 0.2))
    open_sweep = SweepSpec(  # an open road's sweep over alpha in a family over beta (issue 24)
        models.get("tasep").create(100, vehicles=0, seed=3), (0,), Measurement(5, 40),
        curves=(Curve("b", (("beta", 0.3),)),), road=Road(ends=OpenEnds(0.5, 0.8, "gap")), rate="alpha",
        rates=(0.1, 0.6),
    )  # fmt: skip
    return [
        json.loads(presets.preset_text("live", params=stca, transient=5, name="open", road=open_road)),
        json.loads(presets.preset_text("fundamental", spec=open_sweep, name="open")),
        json.loads(presets.preset_text("distributions", spec=result.spec, name="d")),
        json.loads(presets.preset_text("live", params=live, transient=5, name="live")),
        json.loads(presets.preset_text("live", params=stca, transient=5, name="road", road=road)),
        json.loads(presets.preset_text("fundamental", spec=zoo, name="zoo")),
        json.loads(presets.preset_text("fundamental", spec=with_road, name="road")),
    ]


REPLACEMENTS = [
    None,
    10**400,
    -(2**63) - 1,
    2**31,
    "p-t",
    "lambda",
    True,
    False,
    0,
    -1,
    1,
    1.7,
    2**64,
    10**40,
    "12",
    "",
    "x" * 5000,
    [],
    [1, 2],
    {},
    {"a": 1},
    "random",
    0.5,
    -0.0,
    1e308,
    [["p", 0.5]],
    [["cells", 5]],
    [0, 1, 1, 1, 1, 1],
    "open",  # an open road's words and parts (issue 24)
    "ring",
    "gap",
    {"alpha": 0.5, "beta": 0.5, "entry_speed": "vmax"},
    {"start": 5, "end": 2, "rate": 0.5},
]


def _paths(doc, prefix=()):
    """Every path into a JSON tree (dict keys and list indices)."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


def _mutate_tree(draw, doc):
    paths = list(_paths(doc))
    path = draw(st.sampled_from(paths))
    op = draw(st.sampled_from(["replace", "delete", "add", "wrap", "nest"]))
    if not path:
        return draw(st.sampled_from(REPLACEMENTS)) if op == "replace" else [doc]
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    if op == "replace":
        parent[key] = draw(st.sampled_from(REPLACEMENTS))
    elif op == "delete":
        del parent[key]
    elif op == "add":
        if isinstance(parent, dict):
            parent[draw(st.sampled_from(["extra", "cells", "seed", "density", "vehicles"]))] = 1
        else:
            parent.append(draw(st.sampled_from(REPLACEMENTS)))
    elif op == "wrap":
        parent[key] = [parent[key]]
    else:
        nested = parent[key]
        for _ in range(draw(st.sampled_from([10, 300]))):  # deeper: the text mutations
            nested = [nested]
        parent[key] = nested
    return doc


def _mutate_text(draw, text: str) -> str:
    op = draw(st.sampled_from(["truncate", "insert", "number", "deep", "bytes"]))
    if op == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    if op == "insert":
        at = draw(st.integers(0, len(text)))
        return (
            text[:at] + draw(st.sampled_from(['"', "{", "]", ",", "\\", "\x00", "\ud800", "é"])) + text[at:]
        )
    if op == "number":
        numbers = [m.span() for m in re.finditer(r"-?\d+(\.\d+)?(e-?\d+)?", text)]
        if not numbers:
            return text
        a, b = draw(st.sampled_from(numbers))
        return (
            text[:a]
            + draw(st.sampled_from(["1e999", "-1e999", "9" * 400, "NaN", "Infinity", "1.5", "-1"]))
            + text[b:]
        )
    if op == "deep":
        return "[" * 100_000 + text + "]" * 100_000
    return text.encode("utf-8")[: draw(st.integers(0, 40))].decode("latin-1") + "\xff"


@st.composite
def _preset_text(draw):
    doc = draw(st.sampled_from(range(len(_base_presets()))))
    doc = json.loads(json.dumps(_base_presets()[doc]))
    if draw(st.booleans()):
        return json.dumps(_mutate_tree(draw, doc))
    return _mutate_text(draw, json.dumps(doc))


@_profile(300)
@given(_preset_text())
def test_fuzz_presets(text):
    try:
        preset = presets.read_preset(text)
    except strict.FileFormatError as exc:
        assert "\n" not in str(exc)
        _count("presets", "refused")
        return
    except Exception as exc:  # the defect this suite guards against
        _count("presets", f"escaped {type(exc).__name__}")
        raise
    _count("presets", "accepted")
    if preset["kind"] == "live":
        again = presets.preset_text(
            "live", params=preset["params"], transient=preset["transient"], name=preset["name"], road=preset["road"]
        )
        assert presets.read_preset(again)["params"] == preset["params"]
        assert presets.read_preset(again)["road"] == preset["road"]
        if preset["road"] is not None:
            preset["road"].vector()  # what the kernel reads: every number fits its int64
    else:
        again = presets.preset_text(preset["kind"], spec=preset["spec"], name=preset["name"])
        assert presets.read_preset(again)["spec"] == preset["spec"]


#: Junk for each field of an open road in a live preset (issue 24): what each must refuse.
OPEN_ROAD_JUNK = {
    ("ends", "alpha"): [-0.1, 1.5, "0.5", None, True, 1e308, [0.5], float("nan")],
    ("ends", "beta"): [-1, 2, "x", None, False, {}, float("inf")],
    ("ends", "entry_speed"): ["fast", "", 0, None, ["gap"], "GAP"],
    ("boundary",): ["closed", "", 1, None, True, ["open"], "Open"],
    ("on_ramp",): [{"start": 5, "end": 2, "rate": 0.5}, {"start": 0, "end": 400, "rate": 0.1},
                   {"start": 0, "end": 10, "rate": 2}, {"start": -1, "end": 10, "rate": 0.1},
                   {"start": 0, "end": 10}, {"start": 0, "end": 10, "rate": 0.1, "x": 1}, [0, 10, 0.1],
                   "0:10:0.1", {"start": 0.5, "end": 10, "rate": 0.1}, {"start": 0, "end": 1, "rate": 0.1}],
    ("ends",): [None, {}, {"alpha": 0.5}, [], "open", {"alpha": 0.5, "beta": 0.5, "entry_speed": "vmax", "x": 1}],
}  # fmt: skip


@pytest.mark.parametrize("path,junk", [(path, junk) for path, values in OPEN_ROAD_JUNK.items() for junk in values])
def test_fuzz_open_road_presets(path, junk):
    """Every field of an open road's live preset with junk in it: refused in one line (a ring's
    preset with an on-ramp or an open road's parts is refused too), never accepted as something
    else. (An on-ramp of one cell on vehicles of one cell is a valid one: it loads.)"""
    doc = _base_presets()[0]
    assert doc["road"]["boundary"] == "open"
    parent = doc["road"]
    for key in path[:-1]:
        parent = parent[key]
    parent[path[-1]] = junk
    text = json.dumps(doc)
    try:
        preset = presets.read_preset(text)
    except strict.FileFormatError as exc:
        # named where it is wrong (NaN and Infinity: not JSON at all, refused as such)
        assert "\n" not in str(exc) and (str(exc).startswith("preset.road") or "not a number" in str(exc)), str(exc)
        return
    # accepted: only what is a valid open road, and it reads back as it was written
    road = preset["road"]
    assert road is not None and road.open
    assert presets.read_preset(presets.preset_text("live", params=preset["params"], road=road))["road"] == road
    assert path == ("on_ramp",) and junk == {"start": 0, "end": 1, "rate": 0.1}, (path, junk)


def test_fuzz_a_ring_preset_with_an_open_roads_parts_is_refused():
    doc = _base_presets()[0]
    doc["road"]["boundary"] = "ring"
    try:
        road = presets.read_preset(json.dumps(doc))["road"]
    except strict.FileFormatError as exc:
        assert "\n" not in str(exc)
        return
    assert road is None or not road.open and road.on_ramp is None  # never an open road called a ring


def _members(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {name: z[name] for name in z.files}


def _pack(members: dict, pickle_ok: bool = False) -> bytes:
    buf = io.BytesIO()
    if pickle_ok:
        np.savez(buf, **members)
    else:
        np.savez_compressed(buf, **members)
    return buf.getvalue()


ARRAY_OPS = ["dtype", "shape", "drop", "negative", "nan", "huge", "empty", "object"]
DTYPES = [np.float32, np.float64, np.int32, np.int64, np.uint64, np.bool_, np.uint8, "<U3", ">f8"]


def _base_phase() -> bytes:
    """A small phase diagram on a road (the kind ``vdr-tca phase --slow-zone --save`` writes)."""
    if "phase" not in _BASE:
        from engine import models
        from engine.files.phase import save_phase_bytes
        from engine.models.road import Road, SlowZone, TrafficLight
        from engine.sweep.phase import Axis, PhaseSpec

        spec = PhaseSpec(
            models.get("stca").create(100, vehicles=0, seed=5), (10, 30), Axis("p", (0.1, 0.5)), Axis("vmax", (3, 4)),
            Measurement(5, 20), road=Road(TrafficLight(50, 3, 4), SlowZone(10, 20, 2)),
        )  # fmt: skip
        _BASE["phase"] = save_phase_bytes(spec, run_sweep(spec.sweep, threads=1), "ph")
    return _BASE["phase"]


def _base_ensemble(phase: bool) -> bytes:
    """A sweep (a phase diagram) on the ensemble kernel: its file has the runs' word seeds and
    lanes (``word_seeds``, ``lanes``) and the kernel in its meta (and its phase)."""
    key = "ensemble-phase" if phase else "ensemble"
    if key not in _BASE:
        from engine.files.phase import save_phase_bytes
        from engine.sweep.phase import Axis, PhaseSpec

        measurement = Measurement(5, 20, distributions=False)
        if phase:
            spec = PhaseSpec(
                ModelParameters.create(100, vehicles=0, seed=6), (10, 30), Axis("p", (0.1, 0.5)),
                Axis("p0", (0.0, 0.5)), measurement, kernel="ensemble",
            )  # fmt: skip
            _BASE[key] = save_phase_bytes(spec, run_sweep(spec.sweep, threads=1), "ph")
        else:
            base = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.2, seed=4)
            spec = SweepSpec(base, (10, 30, 50), measurement, replicas=2, kernel="ensemble")
            _BASE[key] = saved.save_sweep_bytes(run_sweep(spec, threads=1))
    return _BASE[key]


def _base_open(phase: bool) -> bytes:
    """A sweep over alpha on an open road in a family over beta (a phase diagram over alpha and
    beta): its file has the open road, the swept rate and its values (the phase's axes), and the
    open road's statistics (scalar_density, scalar_bulk_density, scalar_entry_rate, scalar_exit_rate)."""
    key = "open-phase" if phase else "open"
    if key not in _BASE:
        from engine import models
        from engine.files.phase import save_phase_bytes
        from engine.models.road import OpenEnds, Road
        from engine.sweep.phase import Axis, PhaseSpec

        base = models.get("tasep").create(30, vehicles=0, seed=8)
        road, measurement = Road(ends=OpenEnds(0.5, 0.5, "gap")), Measurement(5, 20, distributions=False)
        if phase:
            spec = PhaseSpec(base, (0,), Axis("alpha", (0.1, 0.9)), Axis("beta", (0.2, 1.0)), measurement,
                             branches=("jam",), road=road)  # fmt: skip
            _BASE[key] = save_phase_bytes(spec, run_sweep(spec.sweep, threads=1), "ph")
        else:
            spec = SweepSpec(base, (0, 3), measurement, curves=(Curve("b", (("beta", 0.3),)), Curve("", ())),
                             road=road, rate="alpha", rates=(0.2, 0.7), replicas=2)  # fmt: skip
            _BASE[key] = saved.save_sweep_bytes(run_sweep(spec, threads=1))
    return _BASE[key]


@st.composite
def _sweep_bytes(draw, phase: bool = False, ensemble: bool = False, open_road: bool = False):
    if open_road:
        data = _base_open(phase)
    elif ensemble:
        data = _base_ensemble(phase)
    else:
        data = _base_phase() if phase else _base_sweep()[1]
    level = draw(st.sampled_from(["meta-tree", "meta-text", "array", "zip", "member"]))
    members = _members(data)
    if level == "meta-tree":
        meta = _mutate_tree(draw, json.loads(str(members["meta"])))
        members["meta"] = np.array(json.dumps(meta))
        return _pack(members)
    if level == "meta-text":
        text = _mutate_text(draw, str(members["meta"]))
        members["meta"] = np.array(text)
        return _pack(members)
    if level == "array":
        name = draw(st.sampled_from(sorted(k for k in members if k != "meta")))
        a = members[name]
        op = draw(st.sampled_from(ARRAY_OPS))
        if op == "dtype":
            with warnings.catch_warnings(), np.errstate(invalid="ignore"):  # (NaN to an integer: junk, on purpose)
                warnings.simplefilter("ignore")
                members[name] = a.astype(draw(st.sampled_from(DTYPES)))
        elif op == "shape":
            members[name] = draw(st.sampled_from([a.T, a[None], a.reshape(-1), a[..., :1], a[:1]]))
        elif op == "drop":
            del members[name]
        elif op == "negative":
            members[name] = -np.ones_like(a) if a.dtype.kind in "if" else a
        elif op == "nan" and a.dtype.kind == "f":
            members[name] = np.full_like(a, np.nan)
        elif op == "huge" and a.dtype.kind in "iu":
            members[name] = np.full_like(a, np.iinfo(a.dtype).max)
        elif op == "empty":
            members[name] = np.zeros((0,) + a.shape[1:], a.dtype)
        elif op == "object":
            members[name] = np.array([{"x": 1}], dtype=object)
            return _pack(members, pickle_ok=True)
        return _pack(members)
    if level == "member":
        op = draw(st.sampled_from(["extra", "duplicate", "bomb"]))
        if op == "extra":
            members["evil"] = np.zeros(2)
            return _pack(members)
        if op == "bomb":
            return _with_bomb(data)
        buf = io.BytesIO(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # zipfile: "Duplicate name"
            with zipfile.ZipFile(buf, "a") as zf:
                zf.writestr("seeds.npy", b"\x93NUMPY junk")
        return buf.getvalue()
    op = draw(st.sampled_from(["truncate", "flip", "empty", "prefix"]))
    if op == "truncate":
        return data[: draw(st.integers(0, len(data) - 1))]
    if op == "flip":
        at = draw(st.integers(0, len(data) - 1))
        return data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1 :]
    if op == "empty":
        return b""
    return b"PK\x05\x06" + data


def _with_bomb(data: bytes) -> bytes:
    """``data`` plus a member of 300 MB of zeros (over the 256 MiB cap), built once per session."""
    if "bomb" not in _BASE:
        buf = io.BytesIO(data)
        with zipfile.ZipFile(buf, "a", zipfile.ZIP_DEFLATED) as zf, zf.open("scalar_bomb.npy", "w") as f:
            zeros = b"\0" * (1 << 20)
            for _ in range(300):
                f.write(zeros)
        _BASE["bomb"] = buf.getvalue()
    return _BASE["bomb"]


def _loaded(data: bytes, suite: str, load=None, refusal: str = "not a saved VDR-TCA sweep"):
    """The saved file ``data`` re-opened by ``load`` (a saved sweep's loader by default), or None
    when it was refused in one line beginning ``refusal`` (counted)."""
    with tempfile.TemporaryDirectory(prefix="vdr-fuzz-") as d:
        path = Path(d) / "s.npz"
        path.write_bytes(data)
        try:
            result = (load or saved.load_sweep)(path)
        except strict.FileFormatError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(f"{path}: {refusal}"), exc
            _count(suite, "refused")
            return None
        except Exception as exc:  # the defect this suite guards against
            _count(suite, f"escaped {type(exc).__name__}")
            raise
    _count(suite, "accepted")
    return result


@_profile(300)
@given(_sweep_bytes())
def test_fuzz_saved_sweeps(data):
    result = _loaded(data, "saved sweeps")
    if result is None:
        return
    c, p, r = len(result.spec.curves), len(result.spec.vehicles), result.spec.replicas
    assert result.completed.shape == result.seeds.shape == (c, p, r)
    assert all(a.shape == (c, p, r) and a.dtype == np.float64 for a in result.scalars.values())
    tables.sweep_csv(result)  # what the app does with it next
    tables.histogram_csv(result)


@_profile(200)
@given(_sweep_bytes(ensemble=True))
def test_fuzz_saved_ensemble_sweeps(data):
    """Mutations of a saved sweep of the ensemble kernel, its word seeds and lanes among them: it
    re-opens whole (every lane -1 or in [0, 63], a word seed only with a lane) or is refused in
    one line."""
    result = _loaded(data, "saved ensemble sweeps")
    if result is None:
        return
    assert result.lanes.shape == result.word_seeds.shape == result.completed.shape
    assert ((result.lanes >= -1) & (result.lanes < 64)).all()
    assert not ((result.lanes == -1) & (result.word_seeds != 0)).any()
    tables.sweep_csv(result)  # what the app does with it next
    c, j, r = np.argwhere(result.lanes >= 0)[0] if result.in_words else (0, 0, 0)
    result.lane(c, j, r)  # what opening a point live does


@_profile(100)
@given(_sweep_bytes(phase=True, ensemble=True))
def test_fuzz_saved_ensemble_phase_diagrams(data):
    """Mutations of a saved phase diagram on the ensemble kernel (``kernel`` in its meta and its
    phase, the lanes): it re-opens whole or is refused in one line."""
    from engine.files.phase import phase_csv

    loaded = _loaded(data, "saved ensemble phase diagrams", load_phase, "")
    if loaded is None:
        return
    spec, maps = loaded
    assert spec.kernel == maps.result.spec.kernel
    phase_csv(spec, maps)
    tables.sweep_csv(maps.result)


@_profile(150)
@given(_sweep_bytes(phase=True))
def test_fuzz_saved_phase_diagrams(data):
    """Mutations of a saved phase diagram with a road: it re-opens whole or is refused in one line."""
    from engine.files.phase import phase_csv
    from engine.sweep.phase import PhaseMaps

    loaded = _loaded(data, "saved phase diagrams", load_phase, "")
    if loaded is None:
        return
    spec, maps = loaded
    assert isinstance(maps, PhaseMaps) and spec.road is not None
    phase_csv(spec, maps)  # what the app and phase-figure do with it next


@_profile(150)
@given(_sweep_bytes(open_road=True))
def test_fuzz_saved_open_road_sweeps(data):
    """Mutations of a saved sweep over alpha on an open road (its road, rate, rates and the open
    road's statistics among them): it re-opens whole, every statistic of its road there, or is
    refused in one line."""
    from engine.sweep.result import statistics

    result = _loaded(data, "saved open-road sweeps")
    if result is None:
        return
    assert set(result.scalars) == set(statistics(result.spec))
    shape = result.completed.shape
    assert all(a.shape == shape and a.dtype == np.float64 for a in result.scalars.values())
    tables.sweep_csv(result)  # what the app does with it next
    [t.road.vector() for t in result.spec.tasks()]  # what the kernel reads


@_profile(100)
@given(_sweep_bytes(phase=True, open_road=True))
def test_fuzz_saved_open_road_phase_diagrams(data):
    """Mutations of a saved (alpha, beta) phase diagram: it re-opens whole (its phase map
    computed) or is refused in one line."""
    from engine.files.phase import phase_csv

    loaded = _loaded(data, "saved open-road phase diagrams", load_phase, "")
    if loaded is None:
        return
    spec, maps = loaded
    assert set(maps.maps) == set(spec.quantity_names)
    phase_csv(spec, maps)


# -- the engine's step counts (issue 11, item 6) ------------------------------------------------
# Calls that must refuse a count below one, or a count that is not an integer (they advanced or
# rewound one step, or failed inside Numba).
def _sim(rewind: int = 0):
    from engine.simulation import Simulation

    sim = Simulation(ModelParameters.create(100, vehicles=10), rewind_steps=rewind)
    sim.advance(5)
    return sim


def test_advance_refuses_a_bool():
    sim = _sim()
    with pytest.raises(ValueError):
        sim.advance(True)


def test_advance_refuses_a_fraction_with_a_value_error():
    with pytest.raises(ValueError):
        _sim().advance(2.5)


@pytest.mark.parametrize("limit", [0, -3])
def test_chunk_steps_refuses_a_limit_below_one(limit):
    from engine.simulation import chunk_steps

    with pytest.raises(ValueError):
        chunk_steps(10, limit)


@pytest.mark.parametrize("n", [-3, True])
def test_step_back_refuses_negative_and_bool_counts(n):
    sim = _sim(rewind=100)
    with pytest.raises(ValueError):
        sim.step_back(n)


# -- the new surfaces (issue 21): generated from the schema and the model registry ----------------
# Every value of a field comes from its type and range (engine.schema.Field): valid ones near the
# bottom of the range or at the default (cheap to run), invalid ones below, above, fractional,
# NaN, infinite, overflowing (400 digits, 2^64) and junk. A text field's valid and invalid forms
# come from its format (TEXT_VALUES).
from engine import models as _models  # noqa: E402
from engine.schema import DETECTORS, MEASUREMENT, PHASE, ROAD, SWEEP, VIDEO  # noqa: E402

HUGE = "1" + "0" * 400
OVERFLOWING = [HUGE, "-" + HUGE, "18446744073709551616", "-9223372036854775809", "1e400", "-1e400"]
JUNK_VALUES = ["", " ", "x", "nan", "-nan", "inf", "-inf", "0x10", "1,2", "1e-400", *OVERFLOWING]
#: A text field's forms: (valid, invalid); '@name' is a path in the sandbox (_path).
TEXT_VALUES = {
    "detectors": (["5", "5,25", "evenly:3", "0", "99"],
                  ["", "x", "-1", "100", "evenly:0", f"evenly:{HUGE}", HUGE, "5,x", "evenly:101", "5;6"]),
    "tiles": (["10x5", "100x5", "1x1", "7X2"], ["", "x", "0x5", "10x0", "10x", f"{HUGE}x5", f"10x{HUGE}", "-1x5", "10x5x1"]),
    "local_tiles": (["10x5", "1x1"], ["", "x", "0x5", f"10x{HUGE}", "101x5"]),
    "light": (["10", "10:3:4", "0:0:5:2", "99:1:0"],
              ["", "x", "100", "-1", "10:0:0", "10:18446744073709551616:1", f"10:3:4:{HUGE}", HUGE, "10:3", "10:3:4:5:6", "1e3"]),
    "slow_zone": (["10:20:2", "90:5:1"], ["", "10:10:2", "10:20:0", "10:20:30", f"10:{HUGE}:1", "10:20:18446744073709551616", "x", "10:20"]),
    "on_ramp": (["10:20:0.1", "0:100:1", "5:6:0"],
                ["", "x", "10:5:0.1", "10:20", "10:20:2", f"10:{HUGE}:0.1", "10:20:nan", "10:20:-0.1", "200:300:0.1", "10:20:1e400"]),
    "video": (["@v.gif"], ["", "@v.gif/", "@v.txt", "@dir", "@missing/v.gif", "@fifo", "@out.csv"]),
    "save": (["@s.npz"], ["", "@s.npz/", "@s.csv", "@dir", "@missing/s.npz", "@fifo", "@out.csv"]),
    "branches": (["homogeneous,jam", "jam", "random"], ["", "x", "jam,jam", ",", "homogeneous," * 20]),
    "p_by_speed": (["0,1,1,1,1,1", "0.5,0,0,0,0,0.1"], ["0,1", "0,a,1,1,1,1", "-0.1,1,1,1,1,1", f"0,{HUGE},1,1,1,1"]),
    "alphas": (["0:1:3", "0.2,0.8", "1", "0"], ["", " ", "x", "0:1:0", "0:1", "nan", "0,nan", "0.2,1.5", "-0.1", f"0:1:{HUGE}",
                                                 "0:inf:3", "1e999:1:2", ",", "0:1:1000001"]),
}
TEXT_VALUES["betas"] = TEXT_VALUES["alphas"]
#: An open road's axes of a phase diagram: (valid, invalid).
OPEN_AXES = (["alpha=0.2,0.9", "beta=0:1:2", "alpha=1", "beta=0,0.5"],
             ["alpha=", "alpha=0:1:0", "alpha=nan,1", "beta=0,1.5", f"alpha=0:1:{HUGE}", "alpha=0,0", "gamma=0,1", "alpha"])


def _field_values(field) -> tuple[list[str], list[str]]:
    """(valid, invalid) option values of ``field`` from its type and range."""
    if field.type == "int":
        lo, hi = int(field.lo), int(field.hi)
        good = sorted({lo, min(lo + 1, hi), min(lo + 2, hi)} | ({field.default} if field.default is not None else set()))
        good = [str(v) for v in good if v <= 20_000] + ([str(hi)] if hi <= 1000 else [])
        return good, [str(lo - 1), str(hi + 1), "2.5", *JUNK_VALUES]
    if field.type == "probability":
        return ["0", "0.5", "1", repr(field.default)], ["-0.1", "1.01", "-1e-300", *JUNK_VALUES]
    if field.type == "number":
        good = [repr(field.default)] + ([] if field.open_lo else [repr(field.lo)]) + ([repr(field.hi)] if field.hi else [])
        low = repr(field.lo) if field.open_lo else repr(field.lo - 1)
        return good, [low, *([repr(field.hi * 2)] if field.hi else []), *JUNK_VALUES]
    if field.type == "choice":
        return list(field.choices), ["", "x", field.choices[0].upper(), field.choices[0] + " "]
    return TEXT_VALUES.get(field.name, ([], ["", "x"]))


def _pick(draw, field, bad_share: int = 3):
    good, bad = _field_values(field)
    if good and draw(st.integers(0, 9)) >= bad_share:
        return draw(st.sampled_from(good))
    return draw(st.sampled_from(bad or good))


MODEL_IDS = sorted(_models.MODELS)
OTHER_OPTIONS = sorted({f.option for m in _models.MODELS.values() for f in m.fields if f.option} - {"--density", "--vehicles"})


def _base(command: str) -> list[str]:
    """A tiny valid run of ``command``: 100 cells (a vehicle of 15 cells fits 6 times), 2 + 5 steps."""
    argv = [command, "--transient", "2", "--steps", "5"]
    if command == "run":
        return argv + ["--density", "0.02"]
    return argv + ["--densities", "0.01,0.02", "--threads", "1"]


def _axis(draw, model) -> str:
    """An axis over one of ``model``'s numeric parameters (or another's, or junk), from its field."""
    fields = [f for f in model.fields if f.name in model.own or f.name == "vmax"]
    numeric = [f for f in fields if f.type in ("int", "probability", "number")]
    roll = draw(st.integers(0, 9))
    if roll == 0 or not numeric:
        return draw(st.sampled_from(["", "=", "p", "p=", "nope=1,2", "p=0:1:0", f"p=0:1:{HUGE}", "p=nan,1", "vmax=1.5,2",
                                     "headway=1,2", "lam=0.1", "update=parallel", "p=0:1", f"p={HUGE}"]))
    f = draw(st.sampled_from(numeric))
    good, bad = _field_values(f)
    a, b = draw(st.sampled_from(good)), draw(st.sampled_from(good + bad[:4] if roll < 3 else good))
    name = draw(st.sampled_from([f.name, f.option.lstrip("-")])) if f.option else f.name  # both spellings
    return f"{name}={a},{b}" if a != b else f"{name}={a}"


@st.composite
def _model_argv(draw):
    """Every model x its own options (and another model's) x generated values, in every command."""
    model = _models.get(draw(st.sampled_from(MODEL_IDS)))
    command = draw(st.sampled_from(["run", "run", "sweep", "histograms", "phase"]))
    argv = [*_base(command), "--model", model.id, "--cells", "100"]
    if command == "phase":
        x = _axis(draw, model)
        argv += ["--x", x, "--y", draw(st.sampled_from(["vmax=2,3", "p=0,1", "p0=0,0.5", "seed=1"]))]
    options = [f for f in model.fields if f.option and f.name not in ("density", "vehicles", "cells")]
    for _ in range(draw(st.integers(1, 3))):
        if draw(st.integers(0, 9)) == 0:  # another model's option: refused naming this model's
            argv += [draw(st.sampled_from(OTHER_OPTIONS)), "1"]
            continue
        f = draw(st.sampled_from(options))
        argv += [f"{f.option}={_pick(draw, f)}"]
    if command in ("sweep", "histograms") and draw(st.booleans()):
        owner = model if draw(st.integers(0, 2)) else _models.get(draw(st.sampled_from(MODEL_IDS)))  # (or another's)
        f = draw(st.sampled_from([f for f in owner.fields if f.name in owner.own] or list(owner.fields)))
        good, bad = _field_values(f)
        name = draw(st.sampled_from([f.name, (f.option or f.name).lstrip("-")]))
        values = ",".join(draw(st.lists(st.sampled_from(good[:3] + bad[:3] if good else bad[:3]), min_size=1, max_size=2)))
        argv += [f"--family={name}={values}"]
    return argv + ["--out", "@new.csv"]


@_profile(200)
@given(_model_argv())
def test_fuzz_models_own_options(argv):
    _check_cli_case(argv, in_process, "models")


LOCAL = [DETECTORS, ROAD, VIDEO]


@st.composite
def _local_argv(draw):
    """Local measurements, bottlenecks and video (their options and their files), alone and
    together, repeated sometimes, on a model of the NaSch family or another."""
    command = draw(st.sampled_from(["run", "run", "run", "sweep", "phase"]))
    model = draw(st.sampled_from(["stca", "stca", "stca", "vdr-tca", "bjh", "tasep", "kkw"]))
    argv = [*_base(command), "--model", model, "--cells", "100"]
    if command == "phase":
        argv += ["--x", "vmax=2,3", "--y", "p=0.1,0.2"]
    if command == "run":
        fields = [f for schema in LOCAL for f in schema]
    else:
        fields = [*ROAD, SWEEP["local_tiles"], SWEEP["kernel"]] if command == "sweep" else [*ROAD, PHASE["save"], PHASE["branches"], PHASE["tolerance"], SWEEP["kernel"]]
    for _ in range(draw(st.integers(1, 4))):
        f = draw(st.sampled_from(fields))
        if f.type == "flag":
            argv.append(f.option)
            continue
        value = _pick(draw, f, bad_share=1)
        argv += [f.option, value] if value and not value.startswith("-") else [f"{f.option}={value}"]
    if draw(st.integers(0, 9)) == 0:  # the same option twice
        f = draw(st.sampled_from([f for f in fields if f.type != "flag"]))
        good, _ = _field_values(f)
        argv += [f"{f.option}={good[0]}", f"{f.option}={good[-1]}"]
    out = ["@new.csv"] * 6 + ["@out.csv", "@x.csv/", "@dir", ""]
    return argv + ["--out", draw(st.sampled_from(out))]


@_profile(200)
@given(_local_argv())
def test_fuzz_local_measurements_road_and_video(argv):
    _check_cli_case(argv, in_process, "local, road, video")


@st.composite
def _open_road_argv(draw):
    """An open road (issue 24) with generated rates, entry speeds, on-ramps, bottlenecks and
    detectors, on every model, its start empty or given."""
    model = draw(st.sampled_from(MODEL_IDS))
    argv = ["run", "--transient", "2", "--steps", "5", "--model", model, "--cells", "100", "--road", "open"]
    if draw(st.booleans()):
        argv += [draw(st.sampled_from(["--vehicles", "--density"])), draw(st.sampled_from(["0", "3", "0.02", "x", HUGE]))]
    names = ["alpha", "beta", "entry_speed", "on_ramp", "light", "slow_zone", "detectors", "tiles"]
    for name in draw(st.lists(st.sampled_from(names), min_size=1, max_size=4, unique=True)):
        f = next(f for schema in LOCAL for f in schema if f.name == name)
        value = _pick(draw, f, bad_share=2)
        argv += [f.option, value] if value and not value.startswith("-") else [f"{f.option}={value}"]
    return argv + ["--out", "@new.csv"]


@_profile(150)
@given(_open_road_argv())
def test_fuzz_open_roads(argv):
    _check_cli_case(argv, in_process, "open roads")


@st.composite
def _phase_argv(draw):
    """The phase command's own options: its axes, starts, tolerance, points and saved file."""
    model = _models.get(draw(st.sampled_from(["vdr-tca", "stca", "tasep", "hs", "toca"])))
    argv = ["phase", "--transient", "2", "--steps", "5", "--model", model.id, "--cells", "100", "--threads", "1"]
    for f in [*PHASE, SWEEP["densities"], SWEEP["replicas"], SWEEP["kernel"], MEASUREMENT["segments"]]:
        roll = draw(st.integers(0, 5))
        if f.name in ("x_axis", "y_axis"):
            if roll:
                argv += [f"{f.option}={_axis(draw, model)}"]
        elif f.name == "densities":
            argv += [f.option, draw(st.sampled_from(["0.01,0.02", "0:0.02:2", "0.02", "0:1:0", "nan", HUGE, "0:1:" + HUGE]))]
        elif roll == 0:
            good, bad = _field_values(f) if f.name not in ("save",) else TEXT_VALUES["save"]
            if f.name == "replicas":
                good = ["1", "2"]
            value = draw(st.sampled_from(good + bad))
            argv += [f"{f.option}={value}"]
    return argv + ["--out", "@new.csv"]


@_profile(120)
@given(_phase_argv())
def test_fuzz_phase_command_line(argv):
    _check_cli_case(argv, in_process, "phase")


@st.composite
def _open_argv(draw):
    """Sweeps over alpha or beta and (alpha, beta) phase diagrams on an open road: the rates, the
    road's fields, the start, the phase's starts and tolerance, and what does not go together
    (--densities, --alphas with --betas, an axis on a ring, histograms)."""
    command = draw(st.sampled_from(["sweep", "sweep", "phase", "phase", "histograms"]))
    model = draw(st.sampled_from(["tasep", "tasep", "vdr-tca", "stca", "kkw"]))
    argv = [command, "--transient", "2", "--steps", "5", "--threads", "1", "--model", model, "--cells", "40"]
    if draw(st.integers(0, 9)):
        argv += ["--road", "open"]
    if command == "phase":
        for option in ("--x", "--y"):
            good, bad = OPEN_AXES
            argv.append(f"{option}={draw(st.sampled_from(good if draw(st.integers(0, 9)) < 7 else bad))}")
        fields = [*ROAD, SWEEP["vehicles"], SWEEP["densities"], PHASE["branches"], PHASE["tolerance"], PHASE["save"]]
    else:
        rate = draw(st.sampled_from([SWEEP["alphas"], SWEEP["betas"]]))
        if draw(st.integers(0, 9)):
            argv += [f"{rate.option}={_pick(draw, rate, bad_share=2)}"]
        fields = [*ROAD, SWEEP["alphas"], SWEEP["betas"], SWEEP["vehicles"], SWEEP["densities"], SWEEP["families"],
                  SWEEP["replicas"], SWEEP["kernel"]]  # fmt: skip
    for _ in range(draw(st.integers(0, 3))):
        f = draw(st.sampled_from(fields))
        if f.name == "families":
            value = draw(st.sampled_from(["beta=0.2,0.8", "alpha=0.1", "p=0,0.5", "beta=2", "alpha=nan"]))
        elif f.name == "vehicles":
            value = draw(st.sampled_from(["0", "3", "0,1", "41", "x", HUGE]))
        elif f.name == "replicas":
            value = draw(st.sampled_from(["1", "2", "0"]))
        else:
            value = _pick(draw, f, bad_share=3)
        argv.append(f"{f.option}={value}")
    return argv + ["--out", draw(st.sampled_from(["@new.csv"] * 5 + ["@out.csv", "@dir", ""]))]


@_profile(200)
@given(_open_argv())
def test_fuzz_open_road_sweeps_and_phase_diagrams(argv):
    _check_cli_case(argv, in_process, "open-road sweeps and phase diagrams")


# Every model x every one of its options x every invalid value its field's type and range give,
# one at a time (hypothesis above draws their combinations): in-process, before any work.
def _one_option_cases(fields, with_good: bool = True):
    for f in fields:
        good, bad = _field_values(f)
        for value in dict.fromkeys(bad + (good[:3] if with_good else [])):
            yield f, value


def _run_one(tmp_path, argv) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([*argv, "--out", str(tmp_path / "o.csv")])
    return code, err.getvalue()


def _assert_answer(tmp_path, argv, f, value, code, err, suite):
    _count(suite, {0: "exit 0", 2: "refused (exit 2)"}.get(code, f"exit {code}"))
    assert code in (0, 2), (argv, err)
    if code == 2:
        assert ONE_LINE.match(err) and "Traceback" not in err, (argv, err)
        assert not [p for p in tmp_path.iterdir() if p.name != "keep"], argv
    if value in OVERFLOWING or value in ("nan", "inf", "-inf", "x", " "):
        assert code == 2 and f"{f.option}: " in err, (argv, err)  # never a number too large for its type
    for p in tmp_path.iterdir():
        if p.name != "keep":
            p.unlink()


@pytest.mark.parametrize("model_id", MODEL_IDS)
def test_every_model_option_answers_every_generated_value(tmp_path, model_id):
    """Its own options (and, for the first model, the common ones: the same fields in every model)
    with every invalid value and (own options) every valid one."""
    model = _models.get(model_id)
    common = model_id == MODEL_IDS[0]
    fields = [f for f in model.fields if f.option and f.name not in ("density", "vehicles") and (common or f.name in model.own)]
    for f, value in _one_option_cases(fields, with_good=not common):
        if f.name == "cells" and value not in _field_values(f)[1]:
            value = "100" if value != "1" else value  # (a valid ring: a small one)
        argv = [*_base("run"), "--model", model_id, f"{f.option}={value}"]
        if f.name != "cells":
            argv += ["--cells", "100"]
        code, err = _run_one(tmp_path, argv)
        _assert_answer(tmp_path, argv, f, value, code, err, "every model option")


@pytest.mark.parametrize("schema", ["detectors", "road", "video", "measurement"])
def test_every_local_road_video_option_answers_every_generated_value(tmp_path, schema):
    fields = {"detectors": DETECTORS, "road": ROAD, "video": VIDEO, "measurement": MEASUREMENT}[schema]
    d = _sandbox()
    try:
        for f in fields:
            if f.type == "flag":
                continue
            good, bad = _field_values(f)
            for value in dict.fromkeys(bad + good[:2]):
                value = _path(value, d, d / "sock")
                needs = {"detector_window": ["--detector=5"], "video_kind": ["--video", str(tmp_path / "v.gif")],
                         "video_fps": ["--video", str(tmp_path / "v.gif")],
                         "video_every": ["--video", str(tmp_path / "v.gif")], "edie": ["--tiles=10x5"]}.get(f.name, [])  # fmt: skip
                argv = [*_base("run"), "--model", "stca", "--cells", "100", *needs, f"{f.option}={value}"]
                code, err = _run_one(tmp_path, argv)
                _assert_answer(tmp_path, argv, f, value, code, err, "every local, road, video option")
    finally:
        shutil.rmtree(d, ignore_errors=True)


# -- the notebook API (issue 25): keywords, as Python values, into lab.sweep, lab.run, lab.phase ----
# Each keyword is an option's field: its values come from the field's type and range (as above), as
# text and as Python numbers, and junk of every Python type (NaN, infinities, 400-digit and 2^64
# integers, booleans, lists, dicts, bytes, objects); a list for a model's parameter is a family. A
# case must give a result or a ParameterError / ValueError naming a keyword, never another exception.
from engine.lab import api as _lab_api  # noqa: E402
from engine.lab.options import Options as _LabOptions  # noqa: E402

PY_JUNK = [float("nan"), float("inf"), -float("inf"), 1e308, -1e-308, 10**400, -(10**400), 2**64, -1, 2.5, True, False,
           [], [1, "x"], [[0.1]], {"a": 1}, b"1", object(), (0.1, float("nan")), "1,2", "\n", HUGE, "0:1:0"]  # fmt: skip
#: Not fuzzed: where the runs go (a Dask cluster per case), and the threads (one).
_LAB_FIXED = ("local_cluster", "scheduler", "threads")


def _lab_field(command: str, keyword: str):
    action = _LabOptions(command).actions[keyword] if keyword in _lab_api.keywords(command) else None
    dest = action.dest if action is not None else keyword
    from engine.cli.options import model_fields

    for schema in (model_fields(), *_models.groups().values()):
        if dest in schema:
            return schema[dest]
    return None


def _python(value: str):
    """A valid option text as the Python value a notebook would type."""
    for conv in (int, float):
        try:
            return conv(value)
        except ValueError:
            pass
    return value


@st.composite
def _lab_call(draw):
    command = draw(st.sampled_from(["sweep", "sweep", "run", "phase"]))
    model = draw(st.sampled_from([*MODEL_IDS, "vdr-tca", "stca", None]))
    kw = {"transient": 2, "steps": 5, "cells": 100, "progress": False}
    if command == "run":
        kw["density"] = 0.02
    else:
        kw.update(densities="0.01,0.02", threads=1)
    if command == "phase":
        kw.update(x=draw(st.sampled_from(["vmax=2,3", ("p", 0, 1, 2), ("vmax", [2, 3]), "p0=0,0.5", ("p", 0, 1), 7,
                                          ("p", [0.1, float("nan")]), "q=1,2"])),
                  y=draw(st.sampled_from(["p=0.1,0.2", "seed=1", ("p", 0.1, 0.2, 2), None, ["p"]])))  # fmt: skip
    keywords = [k for k in _lab_api.keywords(command) if k not in (*_LAB_FIXED, "model", "x", "y")]
    for _ in range(draw(st.integers(1, 3))):
        roll = draw(st.integers(0, 19))
        if roll == 0:  # a keyword it does not take
            kw[draw(st.sampled_from(["desnities", "p_0", "out", "frob", "x_axis", "Steps"]))] = 1
            continue
        name = draw(st.sampled_from(keywords))
        f = _lab_field(command, name)
        if roll < 4 or f is None:
            kw[name] = draw(st.sampled_from(PY_JUNK))
        elif f.type == "flag":
            kw[name] = draw(st.sampled_from([True, False, 1, "yes", None]))
        else:
            good, bad = _field_values(f)
            value = draw(st.sampled_from(good + bad if good else bad or [""]))
            kw[name] = _python(value) if draw(st.booleans()) else value
            if command != "run" and f.name in ("p", "p0", "vmax") and draw(st.integers(0, 3)) == 0:
                kw[name] = [_python(v) for v in draw(st.lists(st.sampled_from(good + bad[:2]), min_size=1, max_size=3))]
    if draw(st.integers(0, 9)) == 0:
        kw["progress"] = draw(st.sampled_from(["yes", 1, None]))
    if command == "run" and draw(st.integers(0, 9)) == 0:
        kw["history"] = draw(st.sampled_from([True, "yes", 1]))
    if draw(st.integers(0, 19)) == 0:
        model = draw(st.sampled_from(["nope", "", 7, ["stca", "bjh"], ["stca", 1], object()]))
    return command, model, kw


@_profile(200)
@given(_lab_call())
def test_fuzz_the_notebook_api(call):
    from engine import lab

    command, model, kw = call
    kw = {**kw, "progress": False} if kw.get("progress") is None else kw
    try:
        result = getattr(lab, command)(model, **kw)
    except ValueError as exc:  # (ParameterError among them): one line, naming what was refused
        _count("notebook", type(exc).__name__)
        text = str(exc)
        assert "\n" not in text.strip() and ": " in text, text
        assert "Traceback" not in text
    else:
        _count("notebook", "ok")
        assert isinstance(result, lab.Result)


@_profile(40)
@given(
    st.sampled_from(["tx-normal", "fd-normal", "fd-norml", "", "FD-NORMAL", 7, None, ["fd-normal"], HUGE]),
    st.sampled_from([0.001, "0.001", 1, 0, -1, float("nan"), float("inf"), 10**400, "x", True, [0.1], None]),
    st.sampled_from([None, "scalar", "auto", "gpu", "", 3, ["scalar"]]),
)
def test_fuzz_the_notebook_apis_experiments(name, scale, kernel):
    from engine import lab

    if name == "fd-normal" and not isinstance(scale, str | list) and scale not in (0.001,):
        scale = 0.001 if scale in (1, True) else scale  # (a valid scale of a sweep figure stays tiny)
    try:
        result = lab.experiment(name, scale=scale, kernel=kernel, threads=1, progress=False)
    except ValueError as exc:
        _count("notebook experiments", type(exc).__name__)
        assert "\n" not in str(exc).strip() and ": " in str(exc), exc
    else:
        _count("notebook experiments", "ok")
        assert isinstance(result, lab.Experiment)
