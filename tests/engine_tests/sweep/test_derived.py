"""The derived values of a sweep (engine.sweep.derived): every row of DERIVED against a known sweep
(the paper's normal case p0 = 0.5, p = 0.01 from both starts, the deterministic NaSch p0 = p = 0
from both, the extreme case p0 = 0, p = 1), their words byte for byte as the app has always shown
them, the data a sidecar gets, a phase cell's reduction, and `vdr-tca sweep`'s sidecar."""

from __future__ import annotations

import json
import math

import pytest

from engine.cli import main
from engine.files.strict import json_text, parse_json
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep import derived, phase
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec

#: K = 300 with N = 2, 4, ..., 300: the grid that holds k = 1/6, 1/3, 0.4 and 2/3 exactly (as in
#: tests/test_phase.py, whose tolerances the checks below take).
GRID_300 = tuple(range(2, 301, 2))
EXACT = 1e-12


def _curve(label, p0, p, init):
    return Curve(label, (("p0", p0), ("p", p), ("init", init)))


@pytest.fixture(scope="module")
def known():
    """K = 300, 150 densities, T0 = 1000, T = 10^4 (test_phase's corners): the paper's case from
    both starts, the deterministic NaSch from both, the extreme case from a random start."""
    base = ModelParameters.create(300, vehicles=0, vmax=5, p0=0.5, p=0.01, seed=2004)
    curves = (
        _curve("paper, homogeneous", 0.5, 0.01, "homogeneous"),
        _curve("paper, jam", 0.5, 0.01, "jam"),
        _curve("deterministic, homogeneous", 0.0, 0.0, "homogeneous"),
        _curve("deterministic, jam", 0.0, 0.0, "jam"),
        _curve("extreme", 0.0, 1.0, "random"),
    )
    spec = SweepSpec(base, GRID_300, Measurement(1000, 10_000, distributions=False), curves=curves, kernel="scalar")
    return run_sweep(spec, threads=2)  # (the scalar kernel's numbers: the words below are 0.7.1's)


def _of(found, name, curve="any"):
    return [v for v in found if v.name == name and (curve == "any" or v.curve == curve)]


# -- the words, byte for byte -----------------------------------------------------------------------

#: What the app's Fundamental tab showed under its plots for the known sweep before the derived
#: values moved into the engine (vdrgui.plots 0.7.1, the flow panel's lines then the speed panel's).
FUNDAMENTAL_LINES = [
    "capacity paper, homogeneous: q = 0.811 veh/step (2920 veh/h) at k = 0.167",
    "capacity paper, jam: q = 0.598 veh/step (2154 veh/h) at k = 0.120",
    "capacity deterministic, homogeneous: q = 0.833 veh/step (3000 veh/h) at k = 0.167",
    "capacity deterministic, jam: q = 0.833 veh/step (3000 veh/h) at k = 0.167",
    "capacity extreme: q = 0.333 veh/step (1200 veh/h) at k = 0.333",
    "backward wave speed (regression on 'paper, jam', k in [0.17, 0.95]): -13.50 ± 0.03 km/h",
    "backward wave speed (regression on 'deterministic, jam', k in [0.22, 0.95]): -27.00 ± 0.00 km/h",
    "regime transitions (M2 minima of p0 = 0, p = 1): k = 0.3333, 0.4000, 0.6667 "
    "(I FFT, II DCT, III DAT, IV HCT between them)",
]
#: ... and its Order tab (both panels say the same line).
ORDER_LINES = ["transitions where M2 drops to zero (p0 = 0, p = 1): k = 0.3333, 0.4000, 0.6667"]


def test_the_lines_are_the_words_the_app_has_always_shown(known):
    assert derived.lines(known, ("kq", "kv")) == FUNDAMENTAL_LINES
    assert derived.lines(known, ("kv",)) == FUNDAMENTAL_LINES[-1:]
    assert derived.lines(known, ("m1", "m2")) == ORDER_LINES
    assert derived.lines(known) == FUNDAMENTAL_LINES + ORDER_LINES  # vdr-tca sweep's
    # The plots in the order of PLOTS, whatever order they are asked in; other plots show none.
    assert derived.lines(known, ("m2", "kv", "kq")) == FUNDAMENTAL_LINES + ORDER_LINES
    assert derived.lines(known, ("speed", "space_gap", "tx")) == []


def test_a_curve_still_rising_at_its_densest_point_has_no_capacity():
    base = ModelParameters.create(300, vehicles=0, p0=0.0, p=0.0)
    rising = run_sweep(SweepSpec(base, (6, 12, 18, 24), Measurement(100, 100, distributions=False)), threads=1)
    (v,) = derived.values(rising, "kq")
    assert v.name == "capacity" and v.data["in_range"] is False and v.data["k"] == 24 / 300
    assert v.text == (
        "highest flow (at the end of the densities swept: no capacity in range) K=300, vmax=5, p0=0, p=0, "
        "random: q = 0.400 veh/step (1440 veh/h) at k = 0.080"
    )


# -- each row against the known sweep -----------------------------------------------------------------


def test_capacity_of_each_curve(known):
    """The deterministic NaSch's capacity 5/6 at k = 1/6 from either start (test_phase's values),
    the extreme case's 1/3 at k = 1/3 (test_paper's exact flow there, the first of its two
    maxima: 1/3 again at 2/3)."""
    found = derived.values(known, "kq")
    caps = {v.curve: v.data for v in _of(found, "capacity")}
    assert sorted(caps) == [0, 1, 2, 3, 4]
    for c in (2, 3):
        assert caps[c]["q"] == pytest.approx(5 / 6, abs=EXACT) and caps[c]["k"] == pytest.approx(1 / 6, abs=EXACT)
        assert caps[c]["q_vph"] == pytest.approx(3000.0) and caps[c]["in_range"]
    assert caps[4]["q"] == pytest.approx(1 / 3, abs=EXACT) and caps[4]["k"] == pytest.approx(1 / 3, abs=EXACT)
    # The paper's metastable free branch: above its congested branch's capacity.
    assert caps[0]["q"] > caps[1]["q"]


def test_capacity_needs_three_points(known):
    few = SweepSpec(known.spec.base, (30, 60), known.spec.measurement, curves=known.spec.curves[2:3])
    result = run_sweep(few, threads=1)
    assert derived.values(result, "kq") == []
    result = run_sweep(SweepSpec(few.base, (30, 60, 90), few.measurement, curves=few.curves), threads=1)
    assert [v.name for v in derived.values(result, "kq")] == ["capacity"]


def test_backward_wave_speed_of_the_curves_started_from_a_jam(known):
    """-(1 - p0) cells/step: -1 (-27 km/h) exactly for the deterministic case, -0.5 within
    test_phase's 2 % for the paper's; none for the curves that start otherwise."""
    waves = {v.curve: v.data for v in _of(derived.values(known, "kq"), "wave_speed")}
    assert sorted(waves) == [1, 3]
    assert waves[3]["slope"] == pytest.approx(-1.0, abs=1e-9) and waves[3]["kmh"] == pytest.approx(-27.0, abs=1e-7)
    assert waves[1]["slope"] == pytest.approx(-0.5, abs=0.02)
    assert waves[1]["kmh"] == pytest.approx(-13.5, abs=1.5)  # test_paper's
    # Regressed from 5 % of the packing density beyond the capacity up to 95 % of it (284 / 300).
    (cap,) = _of(derived.values(known, "kq"), "capacity", 1)
    assert waves[1]["k_from"] >= cap.data["k"] + 0.05 and waves[1]["k_to"] == 284 / 300


def test_hysteresis_loop_of_the_first_homogeneous_and_jam_curves(known):
    """The paper's curves: up the free branch, down the capacity drop (over 0.25 veh/step, as
    test_paper finds at k = 0.15), back along the jam's branch."""
    (v,) = _of(derived.values(known, "kq"), "hysteresis")
    assert (v.curve, v.data["free"], v.data["jam"], v.text) == (None, 0, 1, None)
    assert [a[0] for a in v.data["arrows"]] == ["rise", "drop", "recovery"]
    assert v.data["drop"] > 0.25
    # Either start missing, or too few points: no loop.
    one = SweepSpec(known.spec.base, known.spec.vehicles[:10], known.spec.measurement, curves=known.spec.curves[:1])
    assert _of(derived.values(run_sweep(one, threads=1), "kq"), "hysteresis") == []


def test_regimes_of_the_first_extreme_curve(known):
    for plot in ("kq", "kv"):
        (v,) = _of(derived.values(known, plot), "regimes")
        assert v.curve == 4
        assert v.data["transitions"] == pytest.approx([1 / 3, 0.4, 2 / 3], abs=EXACT)
        assert [(r["numeral"], r["name"]) for r in v.data["regimes"]] == [
            ("I", "FFT"), ("II", "DCT"), ("III", "DAT"), ("IV", "HCT")
        ]  # fmt: skip
        edges = [(r["from"], r["to"]) for r in v.data["regimes"]]
        assert edges[0][0] == 0.0 and edges[-1][1] == 1.0 and edges[1][0] == v.data["transitions"][0]


def test_m2_transitions_of_each_extreme_curve(known):
    for plot in ("m1", "m2"):
        (v,) = derived.values(known, plot)
        assert (v.name, v.curve) == ("transitions", 4)
        assert v.data["transitions"] == pytest.approx([1 / 3, 0.4, 2 / 3], abs=EXACT)


def test_capacity_drop_of_a_phase_cell_and_its_loop_only_where_it_has_one(known):
    """A phase cell's values (cell_values) on the paper's branches: the capacity drop over 30 %
    of the capacity (test_phase's, at p0 = 0.5, p = 0.01), the loop around the critical density,
    the jam front's -0.5 cells/step; drawn from those values (the capacity_drop row); a cell whose
    branches agree (the deterministic one) draws no hysteresis arrows."""
    k, flow, m2 = known.densities, known.mean("flow"), known.mean("m2")
    cell = derived.cell_values(
        k, flow[0:2], m2[1], cell_m=7.5, packing=1.0, segment_length=30, tolerance=phase.HYSTERESIS_TOLERANCE
    )
    assert cell["capacity_drop"] > 0.3 * cell["capacity"]
    assert cell["hysteresis_low"] < cell["critical_density"] <= cell["hysteresis_high"]
    assert cell["wave_speed"] == pytest.approx(-0.5, abs=0.02)
    (v,) = _of(derived.values(known, "kq", cell=cell), "capacity_drop")
    assert v.data == {"k": cell["critical_density"], "q": cell["capacity"], "drop": cell["capacity_drop"]}
    assert _of(derived.values(known, "kq"), "capacity_drop") == []  # a sweep, not a cell
    flat = derived.cell_values(
        k, flow[2:4], m2[3], cell_m=7.5, packing=1.0, segment_length=30, tolerance=phase.HYSTERESIS_TOLERANCE
    )
    assert flat["hysteresis_width"] == 0.0 and "hysteresis_low" not in flat
    assert flat["capacity_drop"] == pytest.approx(0.0, abs=EXACT)
    assert _of(derived.values(known, "kq", cell=flat), "hysteresis") == []


def test_cell_values_give_the_phase_quantities_and_the_phase_reduces_through_them(known):
    k, flow, m2 = known.densities, known.mean("flow"), known.mean("m2")
    one = derived.cell_values(k, flow[4:5], m2[4], cell_m=7.5, packing=1.0, segment_length=30, tolerance=0.05)
    # From a random start M2 has small minima below k = 0.1 too (the paper sets them aside; a
    # cell counts them): at least the three transitions, the first at or below 1/3.
    assert one["transitions"] >= 3.0 and one["first_transition"] <= 1 / 3 + EXACT
    short = derived.cell_values(k[:9], flow[4:5, :9], m2[4, :9], cell_m=7.5, packing=1.0, segment_length=30, tolerance=0.05)
    assert "transitions" not in short  # fewer than analysis.TRANSITION_MIN_POINTS points
    assert "capacity_drop" not in one  # one branch: no drop, no loop
    both = derived.cell_values(k, flow[0:2], m2[1], cell_m=7.5, packing=1.0, segment_length=30, tolerance=0.05)
    assert set(both) | set(one) <= set(phase.QUANTITY_NAMES)
    assert {"capacity", "capacity_drop", "hysteresis_low", "hysteresis_width", "wave_speed_kmh"} <= set(both)
    # engine.sweep.phase.cell_values: the cell's arrays through derived.cell_values, NaN for the rest.
    spec = phase.PhaseSpec(
        known.spec.base, GRID_300[::5], phase.parse_axis("p0=0.5"), phase.parse_axis("p=0.01"),
        Measurement(200, 400, distributions=False),
    )  # fmt: skip
    result = run_sweep(spec.sweep, threads=2)
    values = phase.cell_values(result, spec, 0, 0)
    direct = derived.cell_values(
        result.densities, result.mean("flow"), result.mean("m2")[-1], cell_m=7.5, packing=1.0,
        segment_length=30, tolerance=spec.tolerance,
    )  # fmt: skip
    assert list(values) == list(phase.QUANTITY_NAMES)
    for name in phase.QUANTITY_NAMES:
        assert values[name] == direct[name] if name in direct else math.isnan(values[name]), name


# -- the table, the data --------------------------------------------------------------------------------


@pytest.mark.parametrize("row", derived.DERIVED, ids=lambda r: r.name)
def test_every_row_finds_its_value_in_the_known_sweep(known, row):
    cell = {"capacity_drop": 0.5, "critical_density": 0.15, "capacity": 0.8, "hysteresis_low": 0.1}
    for plot in row.plots:
        found = _of(derived.values(known, plot, cell=cell), row.name)
        assert found, (row.name, plot)
    assert row.rule and row.label and row.unit and set(row.plots) <= set(derived.PLOTS)
    assert derived.row(row.name) is row


def test_records_are_the_values_as_strict_json(known):
    records = derived.records(known)
    assert [r["text"] for r in records if r["text"] is not None] == derived.lines(known)
    names = [r["name"] for r in records]
    assert names == ["capacity"] * 5 + ["wave_speed"] * 2 + ["hysteresis", "regimes", "transitions"]
    assert parse_json(json_text({"derived_values": records}))["derived_values"] == json.loads(json.dumps(records))
    assert records[0]["unit"] == derived.row("capacity").unit and records[0]["curve"] == 0


# -- vdr-tca sweep ----------------------------------------------------------------------------------------


def test_vdr_tca_sweep_sidecars_carry_the_derived_values(tmp_path, capsys):
    out = tmp_path / "fd.csv"
    args = ["sweep", "--cells", "300", "--p0", "0.5", "--p", "0.01", "--transient", "300", "--steps", "500",
            "--vehicles", ",".join(str(n) for n in range(15, 300, 15)), "--family", "init=homogeneous,jam",
            "--seed", "42", "--out", str(out)]  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    meta = json.loads((tmp_path / "fd.json").read_text())
    assert meta["derived"][0].startswith("capacity init=homogeneous: q = ")
    assert any(line.startswith("backward wave speed (regression on 'init=jam'") for line in meta["derived"])
    assert [r["text"] for r in meta["derived_values"] if r["text"]] == meta["derived"]
    # Additive: every other key is the one the sidecar has always had, in its place.
    assert [k for k in meta if k not in ("derived", "derived_values")][-3:] == ["elapsed_s", "conventions", "files"]
    assert list(meta).index("derived") == list(meta).index("conventions") + 1
    capsys.readouterr()
    hist = tmp_path / "h.csv"
    assert main(["histograms", *args[1:-1], str(hist)]) == 0
    assert "derived" not in json.loads((tmp_path / "h.json").read_text())  # the histograms have none
