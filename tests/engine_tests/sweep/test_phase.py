"""Phase diagrams (engine.sweep.phase, vdr-tca phase): the grid's bookkeeping, the reduction of a cell to
its derived values against exact results and the paper's claims, the maps that fill in as points
arrive, the command line's files, and the same numbers on every backend."""

from __future__ import annotations

import dataclasses
import json
import random
import re

import numpy as np
import pytest

from engine import cli
from engine.files.phase import phase_spec_from_dict, phase_spec_to_dict
from engine.files.strict import FileFormatError, parse_json
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.schema import ParameterError
from engine.sweep.phase import QUANTITY_NAMES, PhaseMaps, PhaseSpec, cell_values, parse_axis, parse_branches
from engine.sweep.runner import run_sweep

#: K = 300 with N = 2, 4, ..., 300: the grid that holds k = 1/6, 1/3, 0.4 and 2/3 exactly.
GRID_300 = tuple(range(2, 301, 2))


def _spec(x="p0=0,0.5", y="p=0,1", cells=300, vehicles=GRID_300, steps=4000, **kw):
    base = ModelParameters.create(cells, vehicles=0, vmax=5, p0=0.0, p=0.0)
    return PhaseSpec(base, vehicles, parse_axis(x), parse_axis(y), Measurement(1000, steps, distributions=False), **kw)


@pytest.fixture(scope="module")
def corners():
    """p0 in {0, 0.5} x p in {0, 0.01, 1}, both branches, K = 300, 150 densities, 10^4 steps."""
    spec = _spec(y="p=0,0.01,1", steps=10_000)
    return spec, PhaseMaps(spec, run_sweep(spec.sweep, threads=2))


# -- the grid ------------------------------------------------------------------------------------
def test_the_sweep_has_one_curve_per_cell_and_branch_in_order():
    spec = _spec(x="p0=0:1:3", y="vmax=2,5", vehicles=(10, 20), branches=("homogeneous", "random", "jam"))
    assert spec.shape == (3, 2)
    curves = spec.sweep.curves
    assert len(curves) == 3 * 2 * 3
    for c, curve in enumerate(curves):
        ix, iy, b = spec.cell_of(c)
        assert spec.curve(ix, iy, b) == c
        assert dict(curve.changes) == {
            "p0": spec.x.values[ix], "vmax": spec.y.values[iy], "init": spec.branches[b],
        }  # fmt: skip
        params = spec.cell_params(ix, iy, b)
        assert (params.p0, params.vmax, params.init) == (spec.x.values[ix], spec.y.values[iy], spec.branches[b])


def test_axes_parse_grids_and_lists_and_refuse_what_is_not_one():
    assert parse_axis("p0=0:1:5").values == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert parse_axis("p=0:1:11").values[3] == 0.3  # not 0.30000000000000004
    assert parse_axis("vmax=1:9:5").values == (1, 3, 5, 7, 9)
    assert parse_axis("p=0.1, 0.5").values == (0.1, 0.5)
    assert parse_axis(parse_axis("p0=0:1:21").text).values == parse_axis("p0=0:1:21").values
    for bad, says in (
        ("p0", "expected NAME="),
        ("init=jam,random", "an axis varies one of"),
        ("model=stca", "an axis varies one of"),
        ("p=0:1:0", "COUNT must be in [1, 1000]"),
        ("p=0:2:3", "p must be a number in [0, 1], got 2.0"),
        ("vmax=1:2:3", "vmax takes integers"),
        ("vmax=2.5", "of integers"),
        ("p=0,0", "a value twice"),
        ("p=a:b:3", "expected p=START:STOP:COUNT"),
    ):
        with pytest.raises(ParameterError, match=re.escape(says)) as info:
            parse_axis(bad, "x_axis")
        assert info.value.name == "x_axis"
    with pytest.raises(ParameterError, match="same parameter"):
        _spec(x="p=0,1", y="p=0.5")
    assert parse_branches("homogeneous, jam") == ("homogeneous", "jam")
    with pytest.raises(ParameterError, match="unknown start"):
        parse_branches("homogeneous,free")


def test_a_cell_the_model_cannot_take_is_refused_naming_the_axes():
    with pytest.raises(ParameterError) as info:
        _spec(x="vmax=5,40", y="p=0,1", vehicles=(10,))
    assert info.value.name == "axes" and "vmax" in info.value.reason


def test_the_spec_goes_to_a_dict_and_back():
    spec = _spec(x="p0=0:1:3", y="vmax=2,5", vehicles=(10, 20), branches=("random",), replicas=2, tolerance=0.1)
    back = phase_spec_from_dict(parse_json(json.dumps(phase_spec_to_dict(spec))))
    assert back == spec
    d = phase_spec_to_dict(spec)
    d["x"]["name"] = "init"
    with pytest.raises(FileFormatError, match="an axis varies"):
        phase_spec_from_dict(d)


# -- a cell's derived values -------------------------------------------------------------------------
def _cell(corners, p0, p):
    spec, maps = corners
    ix, iy = spec.x.values.index(p0), spec.y.values.index(p)
    return {name: maps.maps[name][ix, iy] for name in QUANTITY_NAMES}


def test_the_deterministic_cell_is_rule_184_like_on_both_branches(corners):
    """p0 = p = 0 is the deterministic NaSch: q = min(5k, 1 - k) from any start, so the capacity
    is 5/6 at k = 1/6, there is no capacity drop and no hysteresis, and the congested branch
    q = 1 - k has the wave speed -1 cell/step (-27 km/h) exactly."""
    v = _cell(corners, 0.0, 0.0)
    assert v["capacity"] == pytest.approx(5 / 6, abs=1e-12)
    assert v["critical_density"] == pytest.approx(1 / 6, abs=1e-12)
    assert v["capacity_vph"] == pytest.approx(3000.0)
    assert v["capacity_drop"] == pytest.approx(0.0, abs=1e-12)
    assert v["hysteresis_width"] == 0.0 and np.isnan(v["hysteresis_low"])
    assert v["wave_speed"] == pytest.approx(-1.0, abs=1e-9)
    assert v["wave_speed_kmh"] == pytest.approx(-27.0, abs=1e-7)


def test_slow_to_start_opens_the_hysteresis_loop(corners):
    """The paper (Sec. 3): metastability and a capacity drop when p0 >> p; with p0 = 0 = p nothing
    of the kind. At p0 = 0.5 the free branch keeps the deterministic capacity 5/6 while the
    congested branch (a jam that dissolves only at the rate 1 - p0) flows far lower at that
    density; the 5 % tolerance is > 3 standard deviations of a measured flow here (the spread of
    replicas is under 1.7 % of the capacity at K = 300 and 2000 steps, docs/conventions.md)."""
    v = _cell(corners, 0.5, 0.0)
    assert v["capacity"] == pytest.approx(5 / 6, abs=1e-12)
    assert v["capacity_drop"] > 0.4 * v["capacity"]
    assert v["hysteresis_low"] < v["critical_density"] <= v["hysteresis_high"]
    assert v["hysteresis_width"] > 0.2
    small_p = _cell(corners, 0.5, 0.01)
    assert small_p["capacity_drop"] > 0.3 * small_p["capacity"]
    nasch = _cell(corners, 0.0, 0.01)  # p0 = p: no slow-to-start, no loop at these sizes
    assert nasch["capacity_drop"] < 0.05 * nasch["capacity"] and nasch["hysteresis_width"] == 0.0


def test_the_jam_front_moves_back_at_the_rate_stopped_vehicles_leave(corners):
    """With p = 0 a stopped vehicle leaves with probability 1 - p0 a step and every moving one
    keeps its speed, so the congested branch is q = (1 - p0)(1 - k) - ...: its slope, the
    backward wave speed, is -(1 - p0) (a 2 % tolerance: the regression over 150 finite runs)."""
    assert _cell(corners, 0.5, 0.0)["wave_speed"] == pytest.approx(-0.5, abs=0.02)
    assert _cell(corners, 0.5, 0.01)["wave_speed"] == pytest.approx(-0.5, abs=0.02)


def test_the_extreme_case_shows_its_three_transitions(corners):
    """p0 = 0, p = 1 (the paper's Sec. 4): M2 drops to 0 at k = 1/3, 0.4 and 2/3 (on K = 300 with
    these densities exactly), the regimes FFT | DCT | DAT | HCT; the homogeneous start flows at
    speed vmax - 1 up to k = 1/6 (q = 2/3) where a jam's vehicles move at speed 1 (q = 1/6)."""
    v = _cell(corners, 0.0, 1.0)
    assert v["transitions"] == 3.0
    assert v["first_transition"] == pytest.approx(1 / 3, abs=1e-12)
    assert v["capacity"] == pytest.approx(2 / 3, abs=1e-12)
    assert v["capacity_drop"] == pytest.approx(2 / 3 - 1 / 6, abs=1e-3)


def test_one_branch_leaves_the_loop_undefined():
    spec = _spec(x="p0=0.5", y="p=0.01", branches=("random",), vehicles=tuple(range(10, 301, 10)), steps=500)
    maps = PhaseMaps(spec, run_sweep(spec.sweep, threads=1))
    v = cell_values(maps.result, spec, 0, 0)
    assert np.isfinite(v["capacity"]) and np.isfinite(v["wave_speed"])
    for name in ("capacity_drop", "hysteresis_low", "hysteresis_high", "hysteresis_width"):
        assert np.isnan(v[name]), name


# -- maps that fill in -----------------------------------------------------------------------------
def test_maps_fill_in_cell_by_cell_whatever_the_order_of_the_points():
    spec = _spec(x="p0=0,0.5", y="p=0.1,0.5", vehicles=tuple(range(10, 301, 20)), steps=300, replicas=2)
    whole = PhaseMaps(spec, run_sweep(spec.sweep, threads=2))
    points = []
    run_sweep(spec.sweep, threads=2, on_point=points.append)
    random.Random(3).shuffle(points)
    maps = PhaseMaps(spec)
    completed = []
    for i, p in enumerate(points):
        cell = maps.add(p)
        if cell is not None:
            completed.append(cell)
            assert maps.done.sum() == len(completed)
        if i < len(points) - 1:
            assert not maps.complete
        assert np.isnan(maps.maps["capacity"][~maps.done]).all()
    assert sorted(completed) == [(0, 0), (0, 1), (1, 0), (1, 1)] and maps.complete
    for name in QUANTITY_NAMES:
        np.testing.assert_array_equal(maps.maps[name], whole.maps[name], err_msg=name)


# -- the command line ------------------------------------------------------------------------------
PHASE_ARGS = ["phase", "--cells", "100", "--x", "p0=0,0.5", "--y", "p=0.1,1", "--vehicles", "10,20,30,40,50",
              "--transient", "100", "--steps", "300"]  # fmt: skip


def test_phase_writes_a_long_csv_the_points_and_a_sidecar(tmp_path):
    out = tmp_path / "ph.csv"
    assert cli.main([*PHASE_ARGS, "--out", str(out)]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert rows.dtype.names == ("p0", "p", "quantity", "value", "unit")
    assert len(rows) == 4 * len(QUANTITY_NAMES)
    assert list(rows["quantity"][: len(QUANTITY_NAMES)]) == list(QUANTITY_NAMES)
    points = np.genfromtxt(tmp_path / "ph.points.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert len(points) == 4 * 2 * 5 and set(points["init"]) == {"homogeneous", "jam"}
    doc = json.loads((tmp_path / "ph.json").read_text())
    assert doc["kind"] == "phase" and doc["backend"] == "threads" and doc["cells_done"] == doc["cells"] == 4
    spec = phase_spec_from_dict(doc["phase"])
    maps = PhaseMaps(spec, run_sweep(spec.sweep, threads=1))  # the file's numbers, re-run from its spec
    cap = rows["value"][rows["quantity"] == "capacity"]
    np.testing.assert_array_equal(cap, maps.maps["capacity"].ravel())
    # every points row's seed is the one the sidecar's rule gives
    assert points["seed"][0] == doc["seeds"][0][0][0]


@pytest.mark.parametrize(
    ("change", "says"),
    [
        (["--x", "p0=0:1"], "--x: expected p0=START:STOP:COUNT"),
        (["--y", "p0=0,1"], "--y: the two axes vary the same parameter (p0)"),
        (["--branches", "homogeneous,up"], "--branches: unknown start 'up'"),
        (["--tolerance", "0"], "--tolerance: must be"),
        (["--y", "vmax=5,40"], "--x: "),  # a cell the model cannot take: named by the axes
        (["--model", "kkw", "--x", "p=0,0.5", "--y", "vmax=5,6"], "--vehicles: at most K / 15 = 6 vehicles"),
    ],
)
def test_bad_phase_options_are_one_line_errors(change, says, tmp_path, capsys):
    assert cli.main([*PHASE_ARGS, *change, "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vdr-tca: error: {says}"), err
    assert len(err.splitlines()) == 1 and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_phase_files_are_byte_identical_on_a_dask_cluster(tmp_path):
    pytest.importorskip("distributed")
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert cli.main([*PHASE_ARGS, "--threads", "2", "--out", str(a)]) == 0
    assert cli.main([*PHASE_ARGS, "--local-cluster", "2", "--out", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "a.points.csv").read_bytes() == (tmp_path / "b.points.csv").read_bytes()
    assert json.loads((tmp_path / "b.json").read_text())["backend"] == "dask-local"


def test_cells_finish_one_after_another():
    """A phase diagram's runs start cell by cell (SweepSpec.group, run_order): on one thread
    every cell completes before the next one's first run, so the map fills in as it goes; on
    two, cells of the scalar kernel still complete in order (a word of the ensemble kernel holds
    64 runs of consecutive cells, so two words in flight may finish out of order). The numbers
    do not depend on it."""
    for kernel in ("scalar", "ensemble"):
        spec = _spec(x="p0=0,0.5", y="p=0.1,0.5", vehicles=tuple(range(10, 301, 20)), steps=100, kernel=kernel)
        assert spec.sweep.group == 2
        for threads in (1, 2) if kernel == "scalar" else (1,):
            maps = PhaseMaps(spec)
            order = []
            run_sweep(spec.sweep, threads=threads, on_point=lambda p, o=order, m=maps: o.append(m.add(p)))
            completed = [c for c in order if c is not None]
            assert completed == [(0, 0), (0, 1), (1, 0), (1, 1)], (kernel, threads)
            if threads == 1:  # each cell's last run completes it
                runs_per_cell = 2 * len(spec.vehicles)
                assert [i for i, c in enumerate(order) if c is not None] == [
                    runs_per_cell * (i + 1) - 1 for i in range(4)
                ]
        ungrouped = run_sweep(dataclasses.replace(spec.sweep, group=0), threads=2)
        np.testing.assert_array_equal(ungrouped.scalars["flow"], maps.result.scalars["flow"])
