"""The scalar kernel's word stream: lane r of an ensemble word re-run alone on the scalar kernel
(engine.simulation.WordLane) is that lane's run, bit for bit: end state, window sums, summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine import models
from engine.ensemble import words
from engine.ensemble.kernel import BLOCK
from engine.kernels import vdr, vdr_naive
from engine.measure.measurement import Measurement
from engine.measure.observables import SCALARS
from engine.models import ModelParameters
from engine.models.road import parse_road
from engine.runs import run
from engine.schema import ParameterError
from engine.simulation import Simulation, WordLane, derive_streams
from tests.engine_tests.ensemble.test_ensemble import _lanes


def _same_summary(a, b) -> bool:
    for name in SCALARS:
        x, y = getattr(a, name), getattr(b, name)
        if not (x == y or (math.isnan(x) and math.isnan(y))):
            return False
    return all(
        np.array_equal(getattr(a, n), getattr(b, n)) for n in ("speed_counts", "space_gap_counts", "time_gap_counts")
    )


def _scalar_lane(params, measurement, word_seed, lane):
    """The lane on the scalar kernel: its end state (ascending cells) and its summary."""
    m = measurement.for_ring(params.cells)
    sim = Simulation(params, lane=WordLane(word_seed, lane))
    sim.advance(m.transient + m.steps, series=False)
    order = np.argsort(sim.positions)
    summary = run(params, measurement, lane=WordLane(word_seed, lane)).summary
    return sim.positions[order], sim.speeds[order], summary


@pytest.mark.parametrize(
    "cells, vmax, seed, noise",
    [
        (30, 1, 1, None),
        (61, 5, 2, (0.5, 0.01)),
        (BLOCK - 1, 2, 3, None),
        (BLOCK + 7, 3, 4, (0.5, 0.01)),
        (2 * BLOCK + 1, 5, 5, None),
        (400, 4, 6, (0.2, 0.3)),
        (12, 5, 7, (0.5, 0.5)),
    ],
)
@pytest.mark.parametrize("distributions", [False, True])
def test_a_lane_on_the_scalar_kernel_is_the_ensemble_lane_bit_for_bit(cells, vmax, seed, noise, distributions):
    """Every lane of a full word (every start, mixed or the paper's noise, rings below a block,
    across its edges, vmax 1 to 5): the scalar run on its word stream ends in the same state
    and gives the same summary as the lane in the word, with distributions every one of them
    and the exact time-gap median too."""
    rng = np.random.default_rng(seed)
    lanes = _lanes(cells, vmax, rng, 64, noise)
    measurement = Measurement(13, 17, segments=1, distributions=distributions)
    word_seed = 4242 + seed
    sums, planes = words.run_sums(lanes, measurement, word_seed)
    summaries = words.run_word(lanes, measurement, word_seed)
    for r in (0, 1, 31, 32, 33, 62, 63, int(rng.integers(2, 62))):
        x, v, summary = _scalar_lane(lanes[r], measurement, word_seed, r)
        xk, vk = words.unpack(planes, cells, r)
        assert list(x) == list(xk) and list(v) == list(vk), r
        assert _same_summary(summary, summaries[r]), r


def test_the_paper_noise_with_every_statistic_and_a_lane_alone_in_an_empty_word():
    """p0 = 0.5, p = 0.01 at the paper's measurement shape (segments, window): the lane in a full
    word, the lane alone in an otherwise empty word and the scalar run all agree."""
    cells = 500
    lanes = [
        ModelParameters.create(cells, vehicles=n, vmax=5, p0=0.5, p=0.01, seed=900 + n, init=init)
        for n in range(0, cells, 16)
        for init in ("random", "homogeneous")
    ][:64]
    measurement = Measurement(100, 300)  # with distributions: the exact median too
    full = words.run_word(lanes, measurement, 12)
    for r in (3, 40, 63):
        alone = [ModelParameters.create(cells, vehicles=0, vmax=5, seed=0)] * 64
        alone[r] = lanes[r]
        single = words.run_word(alone, measurement, 12)
        _, _, scalar = _scalar_lane(lanes[r], measurement, 12, r)
        assert _same_summary(full[r], single[r])
        assert _same_summary(full[r], scalar)
        assert full[r].flow > 0


def test_the_word_stream_is_its_twin_and_depends_on_the_cell_lane_and_step():
    key = derive_streams(77)[1]
    for t, c, lane in ((1, 0, 0), (5, 123, 31), (9, 4000, 32), (2, 7, 63)):
        k1, k2 = vdr.step_keys(key, t)
        m = int(vdr.word_bits(np.int32(c), lane, np.uint32(k1), np.uint32(k2)))
        assert m / 2**16 == vdr_naive.word_uniform(int(key), t, c, lane)
    draws = {vdr_naive.word_uniform(int(key), t, c, lane) for t in (1, 2) for c in (0, 1) for lane in (0, 40)}
    assert len(draws) == 8


def test_a_lane_on_the_twin_step_is_the_kernel_step():
    params = ModelParameters.create(90, vehicles=40, vmax=5, p0=0.5, p=0.3, seed=3)
    sim = Simulation(params, lane=WordLane(8, 17))
    x, v = [int(c) for c in sim.positions], [int(s) for s in sim.speeds]
    key = int(derive_streams(8)[1])
    for t in range(1, 30):
        x, v, _ = vdr_naive.step(x, v, 90, 5, params.p_by_speed, key, t, "word", 17)
        sim.advance(1, series=False)
        assert list(sim.positions) == x and list(sim.speeds) == v


def test_a_detailed_step_and_step_back_stay_on_the_lane():
    params = ModelParameters.create(200, vehicles=60, vmax=5, p0=0.5, p=0.2, seed=1)
    lane = WordLane(5, 9)
    sim = Simulation(params, lane=lane, rewind_steps=50, checkpoint_interval=8)
    sim.advance(20, series=False)
    record, _ = sim.step_detailed()
    assert np.array_equal(record.r3_fired, record.xi < record.p_prime)
    after = sim.positions
    sim.step_back(5)
    sim.advance(5, series=False)
    assert np.array_equal(sim.positions, after)
    plain = Simulation(params, lane=lane)
    plain.advance(21, series=False)
    assert np.array_equal(plain.positions, after) and plain.lane == lane
    assert str(lane) == "word seed 5, lane 9"


@pytest.mark.parametrize("seed, lane", [(-1, 0), (0, 64), (0, -1), (True, 0), (0, 1.5), (2**64, 0)])
def test_a_bad_word_lane_is_refused(seed, lane):
    with pytest.raises(ParameterError):
        WordLane(seed, lane)


def test_a_lane_is_the_vdr_tca_without_a_road():
    params = ModelParameters.create(100, vehicles=10)
    road = parse_road("", "10:20:2")
    with pytest.raises(ParameterError, match="lane"):
        Simulation(params, road=road, lane=WordLane(1, 0))


# -- the word seed and lane in the results and files --------------------------------------------


def _ensemble_spec(**extra):
    from engine.sweep.spec import Curve, SweepSpec

    base = ModelParameters.create(150, vehicles=0, vmax=5, p0=0.5, p=0.01, seed=8)
    curves = (Curve("random"), Curve("jam", (("init", "jam"),)), Curve("p=0.3", (("p", 0.3),)))
    return SweepSpec(
        base, tuple(range(0, 151, 6)), Measurement(40, 80, distributions=False), curves, kernel="ensemble", **extra
    )


def _csv_rows(text):
    lines = text.splitlines()
    header = lines[0].split(",")
    return header, [dict(zip(header, line.split(","), strict=True)) for line in lines[1:]]


def test_every_csv_row_of_an_ensemble_sweep_names_a_lane_that_re_run_alone_gives_its_bytes():
    """The sweep CSV's word_seed and lane (its first replica's, as ``seed``): that run re-run alone
    on the scalar kernel's word stream gives the row's statistics byte for byte (as the CSV
    writes a number: its shortest repr)."""
    from engine.files import tables
    from engine.measure.observables import REAL_UNITS
    from engine.sweep.runner import run_sweep

    spec = _ensemble_spec()
    result = run_sweep(spec, threads=2)
    assert result.in_words and (result.lanes >= 0).all()
    header, rows = _csv_rows(tables.sweep_csv(result))
    assert header[-2:] == ["word_seed", "lane"] and header[:-2] == tables.sweep_rows(result)[0][:-2]
    assert len({(r["word_seed"], r["lane"]) for r in rows}) == len(rows)  # 78 runs: two words
    assert {r["word_seed"] for r in rows} == {str(w) for w in np.unique(result.word_seeds)}
    for row in rows[::5]:
        c, n = int(row["curve"]), int(row["vehicles"])
        params = spec.curve_params(c).with_changes(vehicles=n, seed=int(row["seed"]))
        summary = run(params, spec.measurement, lane=WordLane(int(row["word_seed"]), int(row["lane"]))).summary
        for name in SCALARS:
            value = getattr(summary, name)
            assert row[name] == repr(float(value)), (c, n, name)
            if name in REAL_UNITS:
                column, convert = REAL_UNITS[name]
                assert row[column] == repr(float(convert(value, models.of(params).cell_length_m))), (c, n, column)


def test_a_scalar_sweep_has_no_lanes_and_its_csv_no_lane_columns():
    from dataclasses import replace

    from engine.files import tables
    from engine.sweep.runner import run_sweep

    result = run_sweep(replace(_ensemble_spec(), kernel="scalar", vehicles=(30, 60)), threads=1)
    assert not result.in_words and result.lane(0, 0, 0) is None
    assert "lane" not in tables.sweep_rows(result)[0]


def test_runs_left_to_the_scalar_kernel_in_an_ensemble_sweep_have_empty_lane_fields():
    from dataclasses import replace

    from engine.files import tables
    from engine.sweep.runner import run_sweep

    spec = replace(_ensemble_spec(), vehicles=(30, 60), measurement=Measurement(10, 20, time_gap="post"))
    result = run_sweep(spec, threads=1)
    _, rows = _csv_rows(tables.sweep_csv(result))
    assert all(r["word_seed"] == "" and r["lane"] == "" for r in rows)


def test_a_saved_ensemble_sweep_keeps_its_lanes_and_a_file_without_them_still_opens(tmp_path):
    import io
    import json

    from engine.files import saved
    from engine.sweep.result import NO_LANE
    from engine.sweep.runner import run_sweep

    result = run_sweep(_ensemble_spec(), threads=1)
    path = tmp_path / "e.npz"
    path.write_bytes(saved.save_sweep_bytes(result))
    back = saved.load_sweep(path)
    assert np.array_equal(back.word_seeds, result.word_seeds) and np.array_equal(back.lanes, result.lanes)
    assert back.lane(1, 3, 0) == result.lane(1, 3, 0) is not None
    # 0.8.0 wrote the kernel but no lanes: it opens, every lane unknown
    with np.load(path) as z:
        members = {k: z[k] for k in z.files if k not in ("word_seeds", "lanes")}
    meta = json.loads(str(members["meta"]))
    meta["version"] = "0.8.0"
    members["meta"] = np.array(json.dumps(meta))
    buf = io.BytesIO()
    np.savez_compressed(buf, **members)
    old = tmp_path / "old.npz"
    old.write_bytes(buf.getvalue())
    back = saved.load_sweep(old)
    assert (back.lanes == NO_LANE).all() and np.array_equal(back.scalars["flow"], result.scalars["flow"], equal_nan=True)
    # a scalar sweep's file has no lane arrays (as before)
    from dataclasses import replace

    scalar = run_sweep(replace(_ensemble_spec(), kernel="scalar", vehicles=(30,)), threads=1)
    with np.load(io.BytesIO(saved.save_sweep_bytes(scalar))) as z:
        assert "lanes" not in z.files and "word_seeds" not in z.files


@pytest.mark.parametrize(
    "change, message",
    [
        ("lanes-only", "lanes without word_seeds"),
        ("lane-64", "lanes: a lane is -1"),
        ("lane-minus-2", "lanes: a lane is -1"),
        ("seed-without-lane", "word_seeds: a run in no word"),
        ("float-lanes", "lanes: float64"),
        ("scalar-kernel", "scalar kernel"),
    ],
)
def test_junk_lanes_in_a_saved_sweep_are_refused_in_one_line(tmp_path, change, message):
    import io
    import json

    from engine.files import saved, strict
    from engine.sweep.runner import run_sweep

    data = saved.save_sweep_bytes(run_sweep(replace_spec_small(), threads=1))
    with np.load(io.BytesIO(data)) as z:
        m = {k: z[k] for k in z.files}
    if change == "lanes-only":
        del m["word_seeds"]
    elif change == "lane-64":
        m["lanes"] = np.full_like(m["lanes"], 64)
    elif change == "lane-minus-2":
        m["lanes"] = np.full_like(m["lanes"], -2)
    elif change == "seed-without-lane":
        m["lanes"] = np.full_like(m["lanes"], -1)
    elif change == "float-lanes":
        m["lanes"] = m["lanes"].astype(np.float64)
    else:
        meta = json.loads(str(m["meta"]))
        del meta["kernel"]
        m["meta"] = np.array(json.dumps(meta))
    buf = io.BytesIO()
    np.savez_compressed(buf, **m)
    path = tmp_path / "bad.npz"
    path.write_bytes(buf.getvalue())
    with pytest.raises(strict.FileFormatError, match=message) as exc:
        saved.load_sweep(path)
    assert "\n" not in str(exc.value)


def replace_spec_small():
    from dataclasses import replace

    return replace(_ensemble_spec(), vehicles=(30, 60, 90))


# -- the phase diagram on the ensemble kernel -----------------------------------------------------


def _phase(kernel="ensemble"):
    from engine.sweep.phase import Axis, PhaseSpec

    return PhaseSpec(
        ModelParameters.create(120, vehicles=0, vmax=5, seed=2), tuple(range(0, 121, 12)),
        Axis("p0", (0.0, 0.5)), Axis("p", (0.01, 0.3)), Measurement(30, 60, distributions=False), kernel=kernel,
    )  # fmt: skip


def test_a_phase_diagram_on_the_ensemble_kernel_keeps_its_kernel_and_lanes(tmp_path):
    from engine.files import tables
    from engine.files.phase import load_phase, phase_sidecar, phase_spec_to_dict, save_phase_bytes
    from engine.sweep.phase import PhaseMaps, cell_sweep
    from engine.sweep.runner import run_sweep

    spec = _phase()
    assert spec.sweep.kernel == "ensemble"
    result = run_sweep(spec.sweep, threads=2)
    maps = PhaseMaps(spec, result)
    assert maps.complete and result.in_words
    doc = phase_sidecar(spec, maps)
    assert doc["phase"]["kernel"] == "ensemble" and doc["kernel"] == "ensemble"
    assert "kernel" not in phase_spec_to_dict(_phase("scalar"))  # (a scalar phase's files as before)
    header, rows = _csv_rows(tables.sweep_csv(maps.result))  # NAME.points.csv
    assert header[-2:] == ["word_seed", "lane"] and all(r["lane"] != "" for r in rows)
    cell = cell_sweep(result, spec, 1, 0)
    assert cell.spec.kernel == "ensemble" and cell.lane(1, 2, 0) == result.lane(spec.curve(1, 0, 1), 2, 0)
    path = tmp_path / "p.npz"
    path.write_bytes(save_phase_bytes(spec, result, "p"))
    back, back_maps = load_phase(path)
    assert back == spec and np.array_equal(back_maps.result.lanes, result.lanes)
    # the lane of a cell's point re-run alone is that point
    c = spec.curve(1, 1, 0)
    lane = result.lane(c, 4, 0)
    params = spec.sweep.curve_params(c).with_changes(vehicles=spec.vehicles[4], seed=int(result.seeds[c, 4, 0]))
    assert run(params, spec.measurement, lane=lane).summary.flow == result.scalars["flow"][c, 4, 0]


def test_vdr_tca_phase_kernel_ensemble_from_the_command_line(tmp_path, capsys):
    import json

    from engine.cli import main

    args = ["phase", "--cells", "100", "--densities", "0:1:6", "--x", "p0=0,0.5", "--y", "p=0.1,0.2",
            "--transient", "10", "--steps", "20", "--no-distributions", "--threads", "1"]  # fmt: skip
    assert main([*args, "--kernel", "ensemble", "--out", str(tmp_path / "e.csv"), "--save", str(tmp_path / "e.npz")]) == 0
    doc = json.loads((tmp_path / "e.json").read_text())
    assert doc["phase"]["kernel"] == "ensemble" and doc["ensemble_runs"] == 2 * 2 * 2 * 6
    header = (tmp_path / "e.points.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["word_seed", "lane"]
    from engine.files.phase import load_phase

    assert load_phase(tmp_path / "e.npz")[0].kernel == "ensemble"
    assert main([*args, "--kernel", "scalar", "--out", str(tmp_path / "s.csv")]) == 0
    scalar = json.loads((tmp_path / "s.json").read_text())
    assert "kernel" not in scalar["phase"] and "lane" not in (tmp_path / "s.points.csv").read_text()
    capsys.readouterr()
    assert main([*args, "--kernel", "gpu", "--out", str(tmp_path / "g.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vdr-tca: error: --kernel: ") and "ensemble" in err[0], err
    assert not any(tmp_path.glob("g.*"))
    # On Dask a word is one task: the same points, byte for byte.
    assert main([*args[:-2], "--kernel", "ensemble", "--local-cluster", "2", "--out", str(tmp_path / "d.csv")]) == 0
    assert (tmp_path / "d.points.csv").read_bytes() == (tmp_path / "e.points.csv").read_bytes()
    assert (tmp_path / "d.csv").read_bytes() == (tmp_path / "e.csv").read_bytes()


def test_ctrl_c_stops_a_phase_diagram_on_the_ensemble_kernel_in_one_line(tmp_path):
    from tests.sweep_checks import assert_ctrl_c_is_one_line

    assert_ctrl_c_is_one_line(  # minutes of work: still running at the signal
        ["phase", "--cells", "2000", "--densities", "0:1:32", "--x", "p0=0,0.5", "--y", "p=0.1,0.2",
         "--steps", "1000000", "--no-distributions", "--kernel", "ensemble", "--out", "x.csv"],
        tmp_path,
    )  # fmt: skip
