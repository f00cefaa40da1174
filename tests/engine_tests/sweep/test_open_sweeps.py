"""Sweeps and phase diagrams on an open road (issue 24): a sweep over the entry or exit rate
(SweepSpec.rate), families and phase axes over alpha and beta, the open road's statistics per run,
the (alpha, beta) map's phases against the TASEP's exact phase diagram, the files and the command
line."""

from __future__ import annotations

import io
import json
import math
import zipfile
from dataclasses import replace

import numpy as np
import pytest

from engine import cli, models
from engine.files.phase import load_phase, phase_csv, save_phase_bytes
from engine.files.saved import load_sweep, save_sweep_bytes
from engine.files.strict import FileFormatError
from engine.files.tables import sweep_rows
from engine.measure.measurement import Measurement
from engine.models.road import OpenEnds, Road
from engine.runs import run
from engine.schema import ParameterError
from engine.sweep import derived, words
from engine.sweep.phase import OPEN_QUANTITY_NAMES, PhaseMaps, PhaseSpec, parse_axis
from engine.sweep.result import OPEN_STATISTICS, bulk_density
from engine.sweep.runner import run_sweep
from engine.sweep.spec import SweepSpec, parse_families, parse_rates

OPEN = Road(ends=OpenEnds(0.5, 1.0))


def _tasep(cells=200, **kw):
    return models.get("tasep").create(cells, vehicles=0, **kw)


def _rate_sweep(rates=(0.1, 0.2, 0.3), rate="alpha", road=OPEN, replicas=1, steps=2000, **kw):
    return SweepSpec(
        _tasep(seed=5), (0,), Measurement(transient=1000, steps=steps, distributions=False), road=road,
        rate=rate, rates=rates, replicas=replicas, kernel="scalar", **kw,
    )  # fmt: skip


# -- the spec ------------------------------------------------------------------------------------
def test_a_rate_sweeps_points_are_its_values_on_their_own_roads():
    spec = _rate_sweep(rates=(0.1, 0.7), curves=parse_families(["p=0,0.5"]))
    assert spec.vehicles == (0, 0) and spec.x_name == "alpha" and list(spec.x) == [0.1, 0.7]
    for t in spec.tasks():
        assert t.road.ends == OpenEnds(spec.rates[t.point], 1.0)
        assert t.params.p == (0.0, 0.5)[t.curve]
    assert _rate_sweep(rate="beta", rates=(0.25,)).tasks()[0].road.ends == OpenEnds(0.5, 0.25)
    assert parse_rates("0:1:21", "alphas")[3] == 0.15  # (not 0.15000000000000002)


def test_families_over_beta_change_each_curves_road():
    spec = _rate_sweep(curves=parse_families(["beta=0.3,0.9"]))
    assert [spec.point_road(c, 0).ends.beta for c in range(2)] == [0.3, 0.9]
    assert all(t.params == spec.curve_params(t.curve).with_changes(vehicles=0, seed=t.params.seed) for t in spec.tasks())


@pytest.mark.parametrize(
    "changes, name, words_",
    [
        ({"road": None}, "alphas", "needs an open road"),
        ({"road": Road()}, "alphas", "needs an open road"),
        ({"rates": ()}, "alphas", "1 ... "),
        ({"rates": (0.2, math.nan)}, "alphas", ""),
        ({"rates": (1.5,)}, "alphas", ""),
        ({"rate": "gamma"}, "rate", ""),
        ({"rate": None}, "rate", "rates without the rate"),
        ({"vehicles": (0, 1)}, "vehicles", "one start count, or one per rate"),
        ({"curves": parse_families(["alpha=0.2,0.4"])}, "curves", "the rate the points sweep"),
    ],
)
def test_a_rate_sweep_that_is_not_one_is_refused_naming_the_field(changes, name, words_):
    spec = _rate_sweep()
    with pytest.raises(ParameterError) as exc:
        replace(spec, **changes)
    assert exc.value.name == name and words_ in exc.value.reason


def test_alpha_and_beta_families_need_an_open_road():
    with pytest.raises(ParameterError, match="need an open road"):
        SweepSpec(_tasep(), (10, 20), curves=parse_families(["beta=0.5"]))


def test_open_roads_stay_on_the_scalar_kernel():
    spec = replace(_rate_sweep(rates=tuple(np.linspace(0, 1, 70))), kernel="ensemble")
    packed, rest = words.plan(spec)
    assert packed == [] and len(rest) == 70


# -- what a point measures -----------------------------------------------------------------------
def test_a_sweep_point_is_its_run_with_its_seed_and_road():
    spec = _rate_sweep(rates=(0.2, 0.8))
    res = run_sweep(spec, threads=2)
    for t in spec.tasks():
        alone = run(t.params, t.measurement, road=t.road).summary
        c, j, r = t.curve, t.point, t.replica
        assert res.scalars["flow"][c, j, r] == alone.flow
        assert res.scalars["density"][c, j, r] == alone.road.density
        assert res.scalars["bulk_density"][c, j, r] == bulk_density(alone.road.profile)
        assert res.scalars["entry_rate"][c, j, r] == alone.road.entry_rate
        assert res.scalars["exit_rate"][c, j, r] == alone.road.exit_rate
    assert set(res.scalars) == {*res.statistics} and set(OPEN_STATISTICS) <= set(res.scalars)


def test_the_low_density_current_is_alpha_times_one_minus_alpha():
    """Random-sequential TASEP, beta = 1: J = alpha (1 - alpha), the bulk density alpha (DEHP;
    finite-L corrections are exponentially small this far from alpha = 1/2), within 4 standard
    errors of 4 replicas plus 0.005 for the transient's remains (measured: the runs at L = 200
    relax in about 2 L / (1 - 2 alpha) steps, inside the 1000 of the transient)."""
    spec = _rate_sweep(replicas=4, steps=4000)
    res = run_sweep(spec, threads=2)
    for j, a in enumerate(spec.rates):
        j_sem, rho_sem = res.sem("flow")[0, j], res.sem("bulk_density")[0, j]
        assert abs(res.mean("flow")[0, j] - a * (1 - a)) < 4 * j_sem + 0.005, (a, res.mean("flow")[0, j])
        assert abs(res.mean("bulk_density")[0, j] - a) < 4 * rho_sem + 0.01, (a, res.mean("bulk_density")[0, j])


def test_bulk_density_is_the_mean_of_the_middle_half():
    assert bulk_density(np.array([9, 9, 1, 3, 9, 9, 9, 9], float)) == (1 + 3 + 9 + 9) / 4
    assert bulk_density(np.array([0.5, 1.0])) == 0.75  # (L < 4: every cell)
    assert math.isnan(bulk_density(np.zeros(0)))


# -- the files -----------------------------------------------------------------------------------
def test_the_csv_has_the_swept_rate_first_then_the_other_and_the_measured_density():
    spec = _rate_sweep(rate="beta", rates=(0.3, 0.9), replicas=2, steps=500)
    res = run_sweep(spec, threads=2)
    columns, rows = sweep_rows(res)
    assert columns[:9] == [
        "beta", "alpha", "density", "bulk_density", "entry_rate", "exit_rate", "upstream_rate", "vehicles", "cells",
    ]  # fmt: skip
    assert columns[9] == "flow" and "density_sem" in columns and "bulk_density_sem" in columns
    assert [r[:2] for r in rows] == [[0.3, 0.5], [0.9, 0.5]]
    for j, row in enumerate(rows):
        assert row[2] == res.mean("density")[0, j] and row[9] == res.mean("flow")[0, j]
    assert derived.lines(res) == []  # (a density sweep's values: none on an open road)


def test_a_saved_open_sweep_reopens_with_its_road_rates_and_statistics(tmp_path):
    spec = _rate_sweep(rates=(0.2, 0.6), curves=parse_families(["beta=0.4,1"]), steps=300)
    res = run_sweep(spec, threads=2)
    path = tmp_path / "open.npz"
    path.write_bytes(save_sweep_bytes(res))
    back = load_sweep(path)
    assert back.spec == spec
    for name in res.statistics:
        assert np.array_equal(back.scalars[name], res.scalars[name], equal_nan=True), name
    # strict: an open sweep without one of its statistics, a ring's with an open road's
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    for drop in ("scalar_bulk_density.npy", "scalar_exit_rate.npy"):
        bad = tmp_path / "bad.npz"
        with zipfile.ZipFile(bad, "w") as zf:
            for n, b in members.items():
                if n != drop:
                    zf.writestr(n, b)
        with pytest.raises(FileFormatError, match=f"no {drop[:-4]} array"):
            load_sweep(bad)
    ring = SweepSpec(_tasep(), (10, 20), Measurement(10, 20), kernel="scalar")
    ring_bytes = save_sweep_bytes(run_sweep(ring, threads=1))
    buf = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(ring_bytes)) as src, zipfile.ZipFile(buf, "w") as zf:
        for n in src.namelist():
            zf.writestr(n, src.read(n))
        zf.writestr("scalar_bulk_density.npy", members["scalar_bulk_density.npy"])
    (tmp_path / "ring.npz").write_bytes(buf.getvalue())
    with pytest.raises(FileFormatError, match="not an array of this sweep"):
        load_sweep(tmp_path / "ring.npz")


@pytest.mark.parametrize(
    "meta, message",
    [
        ({"rate": "alpha", "rates": [0.1, 2]}, "meta.rates"),
        ({"rate": "alpha", "rates": "0.1"}, "meta.rates"),
        ({"rate": "delta", "rates": [0.1]}, "meta.rate"),
        ({"rate": "alpha"}, "meta.rates"),
        ({"rates": [0.1]}, "meta.rate"),
    ],
)
def test_a_saved_sweeps_bad_rates_are_refused_naming_the_field(tmp_path, meta, message):
    res = run_sweep(_rate_sweep(rates=(0.2,), steps=100), threads=1)
    data = save_sweep_bytes(res)
    with zipfile.ZipFile(io.BytesIO(data)) as src:
        members = {n: src.read(n) for n in src.namelist()}
    d = json.loads(str(np.load(io.BytesIO(members["meta.npy"]))[()]))
    d.pop("rate"), d.pop("rates")
    d.update(meta)
    out = io.BytesIO()
    np.save(out, np.array(json.dumps(d)))
    members["meta.npy"] = out.getvalue()
    bad = tmp_path / "bad.npz"
    with zipfile.ZipFile(bad, "w") as zf:
        for n, b in members.items():
            zf.writestr(n, b)
    with pytest.raises(FileFormatError, match=message):
        load_sweep(bad)


# -- the (alpha, beta) phase diagram ---------------------------------------------------------------
def _exact_phase(a: float, b: float) -> int:
    """The TASEP's phase (Derrida, Evans, Hakim, Pasquier 1993): MC when alpha, beta >= 1/2, else
    LD when alpha < beta, HD when beta < alpha (on alpha = beta < 1/2 either)."""
    if a >= 0.5 and b >= 0.5:
        return derived.MAXIMAL_CURRENT
    return derived.LOW_DENSITY if a < b else derived.HIGH_DENSITY


def _open_phase(update="random-sequential", p=0.0, n=11, cells=200, tolerance=0.05, steps=2000):
    base = _tasep(cells, update=update, p=p, seed=3)
    spec = PhaseSpec(
        base, (0,), parse_axis(f"alpha=0:1:{n}"), parse_axis(f"beta=0:1:{n}"),
        Measurement(transient=600, steps=steps, distributions=False), branches=("homogeneous",), road=OPEN,
        tolerance=tolerance, kernel="scalar",
    )  # fmt: skip
    return spec, PhaseMaps(spec, run_sweep(spec.sweep, threads=2))


@pytest.fixture(scope="module")
def tasep_map():
    return _open_phase()


def test_the_tasep_map_has_the_exact_phase_boundaries_within_a_grid_step(tasep_map):
    """Each cell's phase is the exact one of the cell or of a neighbour one grid step (0.1) away:
    the boundaries alpha = beta < 1/2 and alpha, beta = 1/2 are where DEHP put them, within the
    grid's resolution; a cell two steps or more from every boundary is named exactly. L = 200,
    2000 steps: tolerance 0.05 stands above the run's spread of J (about 1 %) and below the 16 %
    by which J = alpha (1 - alpha) falls two steps from alpha = 1/2."""
    spec, maps = tasep_map
    phase = maps.maps["phase"]
    assert maps.complete and np.isfinite(phase).all()
    h = 0.1
    for ix, a in enumerate(spec.x.values):
        for iy, b in enumerate(spec.y.values):
            near = {_exact_phase(a + da, b + db) for da in (-h, 0, h) for db in (-h, 0, h)}
            assert phase[ix, iy] in near, (a, b, phase[ix, iy], near)
            if len(near) == 1:
                assert phase[ix, iy] == near.pop(), (a, b)
    counts = np.bincount(phase.astype(int).ravel(), minlength=3)
    assert (counts > 10).all()  # every phase is there
    assert abs(np.nanmax(maps.maps["current"]) - 0.25) < 0.01  # the plateau: 1/4 (+ 3/(8L))


def test_the_map_files_carry_the_phase_and_reopen(tasep_map, tmp_path):
    spec, maps = tasep_map
    text = phase_csv(spec, maps)
    lines = text.splitlines()
    assert lines[0] == "alpha,beta,quantity,value,unit"
    assert [ln.split(",")[2] for ln in lines[1 : 1 + len(OPEN_QUANTITY_NAMES)]] == list(OPEN_QUANTITY_NAMES)
    path = tmp_path / "map.npz"
    path.write_bytes(save_phase_bytes(spec, maps.result, "map"))
    spec2, maps2 = load_phase(path)
    assert spec2 == spec and spec2.tolerance == 0.05
    for name in OPEN_QUANTITY_NAMES:
        assert np.array_equal(maps2.maps[name], maps.maps[name], equal_nan=True), name


def test_the_parallel_tasep_maximal_current_starts_at_one_minus_sqrt_p():
    """Parallel TASEP (hop 1 - p): the maximal-current phase begins at alpha_c = 1 - sqrt(p)
    (Evans, Rajewsky, Speer 1999; de Gier, Nienhuis 1999): 0.5 at p = 0.25, 0.29 at p = 0.5 -- the
    boundary moves with p. Along beta = 1, the smallest alpha named maximal current is within one
    step (0.1) of alpha_c."""
    for p in (0.25, 0.5):
        spec, maps = _open_phase("parallel", p)
        row = maps.maps["phase"][:, -1]
        first = min(a for a, ph in zip(spec.x.values, row, strict=True) if ph == derived.MAXIMAL_CURRENT)
        assert abs(first - (1 - math.sqrt(p))) <= 0.1 + 1e-9, (p, first)
        assert abs(np.nanmax(maps.maps["current"]) - (1 - math.sqrt(p)) / 2) < 0.01  # J_max


def test_open_phases_names_an_exact_map_exactly():
    """On the TASEP's exact large-L current and bulk density the rule gives the exact phases off
    the boundaries (LD: alpha < beta, HD: beta < alpha, MC: both >= 1/2; tolerance 0.02 moves the
    MC boundary by sqrt(0.02) / 2 = 0.07 at most)."""
    grid = np.linspace(0, 1, 41)
    a, b = np.meshgrid(grid, grid, indexing="ij")
    mc = (a >= 0.5) & (b >= 0.5)
    current = np.where(mc, 0.25, np.where(a < b, a * (1 - a), b * (1 - b)))
    bulk = np.where(mc, 0.5, np.where(a < b, a, 1 - b))
    phase = derived.open_phases(current, bulk, 0.02)
    far = (np.abs(a - 0.5) > 0.071) & (np.abs(b - 0.5) > 0.071) & (np.abs(a - b) > 1e-9) | mc
    exact = np.vectorize(_exact_phase)(a, b)
    assert np.array_equal(phase[far], exact[far])
    nan = current.copy()
    nan[3, 4] = np.nan
    assert np.isnan(derived.open_phases(nan, bulk, 0.02)[3, 4])
    assert np.isnan(derived.open_phases(np.zeros((2, 2)), np.zeros((2, 2)), 0.02)).all()  # no current: no phase
    # a map that stops short of the maximal current (alpha, beta <= 0.4): J still grows at its
    # edge, a ridge, and no cell is named MC; its low and high density halves still are
    short = (a <= 0.4) & (b <= 0.4)
    n = int(np.sqrt(short.sum()))
    part = derived.open_phases(current[short].reshape(n, n), bulk[short].reshape(n, n), 0.02)
    assert derived.MAXIMAL_CURRENT not in part
    sub_a, sub_b = a[short].reshape(n, n), b[short].reshape(n, n)
    assert (part[sub_a < sub_b - 0.1] == derived.LOW_DENSITY).all()
    assert (part[sub_b < sub_a - 0.1] == derived.HIGH_DENSITY).all()


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"road": None}, "x"),
        ({"branches": ("homogeneous", "jam")}, "branches"),
        ({"vehicles": (0, 10)}, "vehicles"),
    ],
)
def test_an_open_phase_diagram_that_is_not_one_is_refused(kw, name):
    args = {"road": OPEN, "branches": ("homogeneous",), "vehicles": (0,)} | kw
    with pytest.raises(ParameterError) as exc:
        PhaseSpec(_tasep(), args.pop("vehicles"), parse_axis("alpha=0,1"), parse_axis("beta=0,1"), **args)
    assert exc.value.name == name


# -- the command line ----------------------------------------------------------------------------
def test_sweep_over_alpha_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "a.csv"
    argv = ["sweep", "--model", "tasep", "--road", "open", "--cells", "100", "--alphas", "0.1,0.9", "--beta", "0.3",
            "--transient", "100", "--steps", "200", "--vehicles", "5", "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    lines = out.read_text().splitlines()
    assert lines[0].startswith("alpha,beta,density,bulk_density,entry_rate,exit_rate,upstream_rate,vehicles,cells,flow,")
    assert [ln.split(",")[:2] for ln in lines[1:]] == [["0.1", "0.3"], ["0.9", "0.3"]]
    assert [ln.split(",")[7] for ln in lines[1:]] == ["5", "5"]
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["rate"] == "alpha" and doc["rates"] == [0.1, 0.9] and doc["road"]["boundary"] == "open"


def test_phase_over_alpha_and_beta_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "p.csv"
    argv = ["phase", "--model", "tasep", "--road", "open", "--cells", "50", "--x", "alpha=0.2,1", "--y", "beta=0.2,1",
            "--transient", "100", "--steps", "300", "--out", str(out), "--save", str(tmp_path / "p.npz")]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    rows = out.read_text().splitlines()
    assert rows[0] == "alpha,beta,quantity,value,unit" and len(rows) == 1 + 4 * len(OPEN_QUANTITY_NAMES)
    doc = json.loads((tmp_path / "p.json").read_text())
    assert doc["phases"] == {"0": "low density", "1": "high density", "2": "maximal current"}
    assert doc["phase"]["tolerance"] == 0.03 and doc["phase"]["branches"] == ["random"]
    spec, maps = load_phase(tmp_path / "p.npz")
    assert spec.open and maps.complete
    points = (tmp_path / "p.points.csv").read_text().splitlines()
    assert points[0].startswith("alpha,beta,density,") and len(points) == 5


@pytest.mark.parametrize(
    "argv, message",
    [
        (["sweep", "--cells", "50", "--alphas", "0:1:3"], "--alphas: sweeps the rate of an open road: give --road open"),
        (["sweep", "--cells", "50", "--road", "open"], "--alphas: required on an open road"),
        (["sweep", "--cells", "50", "--road", "open", "--alphas", "0:1:3", "--densities", "0.1"], "--densities: an open"),
        (["sweep", "--cells", "50", "--road", "open", "--alphas", "0:2:3"], "--alphas: rates must be in [0, 1]"),
        (["sweep", "--cells", "50", "--road", "open", "--alphas", "nan"], "--alphas:"),
        (["sweep", "--cells", "50", "--road", "open", "--alphas", ""], "--alphas:"),
        (["sweep", "--cells", "50", "--road", "open", "--alphas", "0.1", "--betas", "0.2"], "--betas: not allowed with"),
        (["sweep", "--cells", "50", "--road", "open", "--betas", "0.1,0.2", "--vehicles", "1,2,3"], "--vehicles: one start"),
        (["sweep", "--cells", "50", "--road", "open", "--alphas", "0.1", "--vehicles", "51"], "--vehicles:"),
        (["sweep", "--cells", "50", "--road", "open", "--alphas", "0.1", "--family", "alpha=0.2"], "--family:"),
        (["sweep", "--cells", "50", "--densities", "0.1", "--family", "beta=0.2"], "--family:"),
        (["histograms", "--cells", "50", "--road", "open", "--alphas", "0.1"], "--road: histograms"),
        (["phase", "--cells", "50", "--x", "alpha=0,1", "--y", "p=0,1", "--densities", "0.1"], "--x: alpha: an entry"),
        (["phase", "--cells", "50", "--road", "open", "--x", "alpha=0,1", "--y", "beta=0,1", "--densities", "0.1"],
         "--densities: an open road's cell is one run"),
        (["phase", "--cells", "50", "--road", "open", "--x", "alpha=0,1", "--y", "beta=0,1", "--branches",
          "homogeneous,jam"], "--branches: an open road's cell is one run from one start"),
        (["phase", "--cells", "50", "--road", "open", "--x", "alpha=0,nan", "--y", "beta=0,1"], "--x:"),
        (["phase", "--cells", "50", "--road", "open", "--x", "alpha=0:1:0", "--y", "beta=0,1"], "--x:"),
        (["phase", "--cells", "50", "--road", "open", "--x", "alpha=0,1", "--y", "beta=0,1e300"], "--y:"),
    ],
)
def test_bad_open_road_sweeps_are_one_line_exit_2(argv, message, tmp_path, capsys):
    out = tmp_path / "x.csv"
    assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"vdr-tca: error: {message}"), err
    assert list(tmp_path.iterdir()) == []


# -- the kill suite --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "args",
    [
        ["sweep", "--model", "tasep", "--road", "open", "--cells", "2000", "--alphas", "0:1:21", "--beta", "0.8",
         "--steps", "1000000", "--no-distributions", "--out", "x.csv"],
        ["phase", "--model", "tasep", "--road", "open", "--cells", "1000", "--x", "alpha=0:1:21", "--y", "beta=0:1:21",
         "--steps", "1000000", "--out", "x.csv", "--save", "x.npz"],
    ],
    ids=["sweep", "phase"],
)
def test_ctrl_c_stops_an_open_road_sweep_or_phase_diagram_in_one_line_and_writes_nothing(tmp_path, args):
    """SIGINT while the open road's runs run (minutes of work: still running at the signal):
    exit 130, one line, no file."""
    from tests.sweep_checks import assert_ctrl_c_is_one_line

    assert_ctrl_c_is_one_line(args, tmp_path)


def test_the_on_ramp_plateau_figure_shows_the_upstream_current_level_off():
    # engine.experiments' onramp-plateau, at half its steps: the current upstream of the ramp grows
    # with alpha, then stays at its plateau over the last half of alpha (within 0.03: one run's
    # current over 10,000 steps spreads by 0.0064 (8 seeds at alpha = 0.8): ten such runs span about 3.1 of
    # that, 0.02, and 0.03 is 4.7 of it)
    from dataclasses import replace

    from engine import experiments
    from engine.sweep.runner import run_sweep

    spec = experiments.get("onramp-plateau").sweep
    spec = replace(spec, measurement=Measurement(transient=6000, steps=10_000, distributions=False))
    res = run_sweep(spec, threads=1)
    up = res.mean("upstream_rate")[0]
    half = len(up) // 2
    assert up[0] < 0.1 and up[half:].max() - up[half:].min() < 0.03, up
    assert (np.diff(up[: half - 2]) > 0).all()  # below it, the entry's own
    assert (res.mean("upstream_rate")[0] < res.mean("entry_rate")[0]).all()  # the ramp's merges on top
