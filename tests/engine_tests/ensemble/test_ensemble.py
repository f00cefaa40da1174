"""The ensemble kernel (engine.ensemble): bit for bit with its lane-by-lane twin, identical to the
scalar kernel where the dynamics is deterministic, lanes independent of each other, and the
scalar kernel's statistics where it is not (docs/conventions.md, "Measurements"), the
distributions (each lane's joint speed and gap counts) among them."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from engine.ensemble import naive, words
from engine.ensemble.kernel import BLOCK, NOISE_BITS
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.runs import run
from engine.simulation import initial_state

FIELDS = ("flow", "speed", "stopped_fraction", "m1", "m2")
#: Every field of a Summary measured with distributions.
EVERY_FIELD = (*FIELDS, "speed_std", "space_gap_mean", "space_gap_std", "time_gap_median")
COUNTS = ("speed_counts", "space_gap_counts", "time_gap_counts")


def _lanes(cells, vmax, rng, count, noise=None):
    out = []
    for _ in range(count):
        p0, p = (
            noise
            if noise is not None
            else (rng.choice([0.0, 0.1, 0.5, 1.0]), rng.choice([0.0, 0.01, 0.3, 1.0]))
        )
        out.append(
            ModelParameters.create(
                cells,
                vehicles=int(rng.integers(0, cells + 1)),
                vmax=vmax,
                p0=p0,
                p=p,
                seed=int(rng.integers(0, 2**63)),
                init=str(rng.choice(["random", "homogeneous", "jam"])),
                v0=str(rng.choice(["vmax", "zero"])),
            )
        )
    return out


def _twin(lanes, measurement, word_seed):
    key = int(words.word_key(word_seed))
    m = measurement.for_ring(lanes[0].cells)
    out = []
    for r, params in enumerate(lanes):
        x, v = initial_state(params)
        thr = [math.ceil(p * (1 << NOISE_BITS)) for p in params.p_by_speed]
        x, v, sums = naive.run_lane(
            [int(c) for c in x],
            [int(s) for s in v],
            params.cells,
            params.vmax,
            thr,
            key,
            r,
            m.transient,
            m.steps,
            m.segments,
        )
        order = np.argsort(x)
        out.append((np.array(x)[order], np.array(v)[order], [sums[name] for name in words.SUMS], sums["joint"]))
    return out


@pytest.mark.parametrize(
    "cells, vmax, count, seed, depth",
    [
        (30, 1, 64, 1, None),
        (61, 5, 17, 2, 3),
        (BLOCK + 7, 3, 64, 3, 1),
        (2 * BLOCK + 1, 5, 9, 4, 8),
        (12, 5, 64, 5, 16),  # G beyond the ring: no gap counted one by one
        (40, 9, 30, 6, 4),  # G below vmax
    ],
)
def test_every_lane_is_its_twin_bit_for_bit(cells, vmax, count, seed, depth):
    """Rings shorter than a block, over a block's edge and over two, vmax from 1 to 9, every start
    and mixed noise (p' = 0 and 1 among them): each lane's end state, window sums and joint
    (speed, gap) counts are those of the lane run alone, vehicle by vehicle, on its bits of the
    same random words; with and without distributions, whatever G (the gaps counted bit-sliced)."""
    rng = np.random.default_rng(seed)
    lanes = _lanes(cells, vmax, rng, count)
    for distributions in (False, True):
        measurement = Measurement(7, 11, distributions=distributions)
        sums, planes, joint = words.run_counts(lanes, measurement, 1000 + seed, gap_depth=depth)
        assert (joint is not None) == distributions
        for r, (x, v, twin_sums, twin_joint) in enumerate(_twin(lanes, measurement, 1000 + seed)):
            xk, vk = words.unpack(planes, cells, r)
            assert list(xk) == list(x) and list(vk) == list(v), r
            assert list(sums[:, r]) == twin_sums, r
            if distributions:
                assert np.array_equal(joint[r], twin_joint), (r, np.argwhere(joint[r] != np.array(twin_joint)))


def test_a_per_speed_noise_table_is_its_twin():
    """The general VDR: one p' per previous speed, different in every lane."""
    rng = np.random.default_rng(9)
    lanes = [
        ModelParameters.create(
            80, vehicles=int(rng.integers(1, 60)), vmax=4, p_by_speed=tuple(rng.random(5)), seed=r
        )
        for r in range(64)
    ]
    measurement = Measurement(3, 9, segments=8)
    sums, planes, joint = words.run_counts(lanes, measurement, 5)
    for r, (x, v, twin_sums, twin_joint) in enumerate(_twin(lanes, measurement, 5)):
        xk, vk = words.unpack(planes, 80, r)
        assert list(xk) == list(x) and list(vk) == list(v)
        assert list(sums[:, r]) == twin_sums
        assert np.array_equal(joint[r], twin_joint)


def test_the_joint_counts_do_not_depend_on_g_or_the_chunks(monkeypatch):
    """G only moves work between the bit-sliced counts and the gaps counted one by one, and a
    word run in chunks (the kernel called again and again) counts the same."""
    rng = np.random.default_rng(21)
    lanes = _lanes(300, 5, rng, 64, noise=(0.5, 0.1))
    measurement = Measurement(40, 60)
    want = words.run_counts(lanes, measurement, 8, gap_depth=1)[2]
    for depth in (2, 7, 16, None):
        assert np.array_equal(words.run_counts(lanes, measurement, 8, gap_depth=depth)[2], want), depth
    chunks = []
    monkeypatch.setattr(words, "CHUNK_CELL_LANES", 4 * words.LANES * 300 * 7)  # 7 steps a call
    chunked = words.run_counts(lanes, measurement, 8, on_chunk=chunks.append)[2]
    assert len(chunks) == 6 + 9 and np.array_equal(chunked, want)
    assert words.run_counts(lanes, measurement, 9)[2].tolist() != want.tolist()  # another word's noise


def _same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize("p0, p", [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)])
def test_deterministic_lanes_give_the_scalar_kernels_summary(p0, p):
    """Without noise the ensemble is the scalar kernel: every density of a sweep, from the same
    placement, gives the same numbers exactly, with distributions every statistic and class count
    (the exact pooled time-gap median among them) too."""
    cells = 300
    lanes = [
        ModelParameters.create(cells, vehicles=n, vmax=5, p0=p0, p=p, seed=n, init=init)
        for n in range(0, cells + 1, 10)
        for init in ("random", "homogeneous")
    ][:64]
    for measurement, fields in (
        (Measurement(200, 300, distributions=False), FIELDS),
        (Measurement(200, 300), EVERY_FIELD),
    ):
        for params, got in zip(lanes, words.run_word(lanes, measurement, 3), strict=True):
            want = run(params, measurement).summary
            for name in fields:
                a, b = getattr(got, name), getattr(want, name)
                assert _same(a, b), (params.vehicles, params.init, name, a, b)
            for name in COUNTS if measurement.distributions else ():
                assert np.array_equal(getattr(got, name), getattr(want, name)), (params.vehicles, name)


def test_a_deterministic_word_of_long_gaps_gives_the_scalar_kernels_distributions():
    """Free flow on a long ring (gaps up to hundreds of cells, every one counted one by one past
    G) and vmax = 1 .. 3 (other joint shapes): the scalar kernel's summaries exactly."""
    for vmax in (1, 3):
        lanes = [
            ModelParameters.create(2000, vehicles=n, vmax=vmax, p0=0.0, p=0.0, seed=n, init="random")
            for n in (1, 2, 3, 5, 8, 13, 40, 100, 400, 1000, 1999, 2000)
        ]
        measurement = Measurement(50, 80)
        for params, got in zip(lanes, words.run_word(lanes, measurement, 4), strict=True):
            want = run(params, measurement).summary
            for name in EVERY_FIELD:
                assert _same(getattr(got, name), getattr(want, name)), (vmax, params.vehicles, name)
            for name in COUNTS:
                assert np.array_equal(getattr(got, name), getattr(want, name)), (vmax, params.vehicles, name)


def test_a_lane_depends_on_its_word_seed_lane_and_start_only():
    """Lane 5's result is the same whatever the other lanes hold (here: empty rings)."""
    rng = np.random.default_rng(4)
    lanes = _lanes(200, 5, rng, 64, noise=(0.5, 0.2))
    alone = [ModelParameters.create(200, vehicles=0, vmax=5, seed=0)] * 64
    alone[5] = lanes[5]
    measurement = Measurement(50, 100, distributions=False)
    full, _ = words.run_sums(lanes, measurement, 77)
    single, _ = words.run_sums(alone, measurement, 77)
    assert list(full[:, 5]) == list(single[:, 5])
    other, _ = words.run_sums(alone, measurement, 78)
    assert list(other[:, 5]) != list(single[:, 5])  # a different word's noise


def test_invariants_hold_in_bit_form_over_many_words():
    """Vehicles per lane conserved, thermometer planes nested (v >= j implies v >= j - 1), over
    random words."""
    rng = np.random.default_rng(11)
    for trial in range(12):
        cells = int(rng.integers(8, 700))
        vmax = int(rng.integers(1, min(7, cells)))
        lanes = _lanes(cells, vmax, rng, 64)
        _, planes = words.run_sums(
            lanes, Measurement(0, int(rng.integers(1, 40)), distributions=False), trial
        )
        counts = words.lane_bits(planes[0, :cells]).sum(axis=1)
        assert list(counts) == [p.vehicles for p in lanes]
        for j in range(1, vmax + 1):
            assert not np.any(planes[j, :cells] & ~planes[j - 1, :cells])
        assert list(planes[0, cells:]) == list(planes[0, :vmax])  # the mirror


def _sem(values):
    return np.std(values, ddof=1) / math.sqrt(len(values))


@pytest.mark.parametrize(
    "p0, p, density",
    [(0.5, 0.01, 0.05), (0.5, 0.01, 0.15), (0.5, 0.01, 0.5), (0.0, 0.5, 0.2), (0.0, 0.5, 0.5), (0.0, 0.25, 0.7)],
)
def test_noisy_lanes_agree_with_the_scalar_kernel_within_four_standard_errors(p0, p, density):
    """64 replicas of one point on each kernel (independent noise), measured with distributions:
    the means of every statistic and the fraction of every class of the three distributions
    within 4 combined standard errors (the normal case's slow-to-start points in free flow, below
    and above its capacity, and the extreme's neighbours)."""
    cells = 500
    base = dict(vmax=5, p0=p0, p=p, init="random")
    measurement = Measurement(500, 1000)
    lanes = [ModelParameters.create(cells, density=density, seed=100 + r, **base) for r in range(64)]
    ensemble = words.run_word(lanes, measurement, 2024)
    scalar = [
        run(ModelParameters.create(cells, density=density, seed=900 + r, **base), measurement).summary
        for r in range(64)
    ]
    columns = {name: [getattr(s, name) for s in ensemble] for name in EVERY_FIELD}, {
        name: [getattr(s, name) for s in scalar] for name in EVERY_FIELD
    }
    for name in COUNTS:
        for kernel_columns, summaries in zip(columns, (ensemble, scalar), strict=True):
            fractions = np.array([getattr(s, name) / getattr(s, name).sum() for s in summaries])
            for c in range(fractions.shape[1]):
                kernel_columns[f"{name}[{c}]"] = fractions[:, c]
    checked = 0
    for name in columns[0]:
        a, b = np.asarray(columns[0][name]), np.asarray(columns[1][name])
        if name == "time_gap_median" and not (np.isfinite(a).all() and np.isfinite(b).all()):
            # +inf where half the vehicle-steps are stopped: the replicas' share of it agrees
            pa, pb = np.isinf(a).mean(), np.isinf(b).mean()
            assert abs(pa - pb) <= 4 * math.sqrt((pa * (1 - pa) + pb * (1 - pb)) / 64) + 1e-12, (pa, pb)
            continue
        se = math.hypot(_sem(a), _sem(b))
        assert abs(a.mean() - b.mean()) <= 4 * se + 1e-12, (name, a.mean(), b.mean(), se)
        checked += 1
    assert checked >= len(EVERY_FIELD) - 1 + 6 + 11 + 12


# -- sweeps on the ensemble kernel (engine.sweep.words) ------------------------------------------
def _sweep(p0, p, replicas=1, distributions=False, **extra):
    from engine.sweep.spec import Curve, SweepSpec

    base = ModelParameters.create(200, vehicles=0, vmax=5, p0=p0, p=p, seed=31)
    curves = (Curve("random"), Curve("jam", (("init", "jam"),)))
    vehicles = tuple(range(0, 201, 5))
    measurement = Measurement(100, 200, distributions=distributions)
    return SweepSpec(base, vehicles, measurement, curves, replicas=replicas, **extra)


@pytest.mark.parametrize("distributions", [False, True])
def test_a_deterministic_sweep_on_the_ensemble_kernel_is_the_scalar_sweep(distributions):
    """p0, p in {0, 1}: every run of a two-curve sweep (82 runs: two words) gives the scalar
    kernel's numbers exactly, whatever the threads; with distributions every statistic and the
    pooled class counts too."""
    from engine.sweep.runner import run_sweep

    spec = _sweep(0.0, 1.0, distributions=distributions)
    scalar = run_sweep(spec, threads=1)
    for threads in (1, 2):
        ens = run_sweep(replace(spec, kernel="ensemble"), threads=threads)
        for name in EVERY_FIELD if distributions else FIELDS:
            assert np.array_equal(ens.scalars[name], scalar.scalars[name], equal_nan=True), name
        for name in COUNTS:
            assert np.array_equal(getattr(ens, name), getattr(scalar, name)), name


def test_an_ensemble_sweep_is_the_same_on_any_threads_and_agrees_with_the_scalar_one():
    """With noise: byte-identical numbers on 1 and 2 threads; 4 replicas per point, every point
    of the flow curve within 4 combined standard errors of the scalar sweep's (a handful of 82
    points may stray beyond 3: none beyond 4 here)."""
    from engine.sweep.runner import run_sweep

    spec = _sweep(0.5, 0.1, replicas=4)
    one = run_sweep(replace(spec, kernel="ensemble"), threads=1)
    two = run_sweep(replace(spec, kernel="ensemble"), threads=2)
    for name in FIELDS:
        assert np.array_equal(one.scalars[name], two.scalars[name], equal_nan=True), name
    scalar = run_sweep(spec, threads=2)
    for name in ("flow", "stopped_fraction", "m1"):
        a, b = one.scalars[name], scalar.scalars[name]
        se = np.hypot(a.std(axis=2, ddof=1), b.std(axis=2, ddof=1)) / 2  # sem of 4 replicas each
        diff = np.abs(a.mean(axis=2) - b.mean(axis=2))
        assert np.all((diff <= 4 * se + 1e-9) | np.isnan(diff)), (name, np.max(diff / np.maximum(se, 1e-12)))


def test_runs_the_ensemble_kernel_does_not_take_stay_on_the_scalar_kernel():
    """A sweep pairing the time gaps after the move runs every run on the scalar kernel: the same
    numbers."""
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import SweepSpec

    spec = _sweep(0.5, 0.1)
    spec = SweepSpec(spec.base, spec.vehicles[:5], Measurement(50, 60, time_gap="post"), spec.curves)
    a = run_sweep(spec, threads=1)
    b = run_sweep(replace(spec, kernel="ensemble"), threads=1)
    for name in ("flow", "speed_std", "time_gap_median"):
        assert np.array_equal(a.scalars[name], b.scalars[name], equal_nan=True)


def test_cancel_stops_an_ensemble_sweep_within_a_chunk():
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import SweepSpec

    spec = _sweep(0.5, 0.1)
    spec = SweepSpec(spec.base, spec.vehicles, Measurement(100, 10**6, distributions=False), spec.curves)
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 3

    result = run_sweep(replace(spec, kernel="ensemble"), threads=1, should_stop=stop)
    assert not result.completed.any()


def test_vdr_tca_sweep_kernel_ensemble_writes_the_scalar_numbers_without_noise_and_names_its_kernel(tmp_path, capsys):
    """From the command line: without noise the ensemble's CSV is the scalar kernel's byte for
    byte but for its last two columns (each row's word seed and lane); its sidecar names the
    kernel and the word rule, the scalar's does not (as before); ``auto`` (the default) takes the
    word here, which pays (21 runs of K = 200), and writes the ensemble's bytes."""
    import json

    from engine.cli import main

    args = ["sweep", "--cells", "200", "--densities", "0:1:21", "--p0", "0", "--p", "1", "--transient", "50",
            "--steps", "100", "--no-distributions", "--threads", "2"]  # fmt: skip
    assert main([*args, "--kernel", "scalar", "--out", str(tmp_path / "s.csv")]) == 0
    assert main([*args, "--kernel", "ensemble", "--out", str(tmp_path / "e.csv")]) == 0
    assert main([*args, "--out", str(tmp_path / "a.csv")]) == 0
    ens = [line.rsplit(",", 2) for line in (tmp_path / "e.csv").read_text().splitlines()]
    assert ens[0][1:] == ["word_seed", "lane"] and [int(lane) for _, _, lane in ens[1:]] == list(range(21))
    assert (tmp_path / "s.csv").read_text() == "".join(line + "\n" for line, _, _ in ens)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "e.csv").read_bytes()
    scalar, ensemble, auto = (json.loads((tmp_path / f"{n}.json").read_text()) for n in ("s", "e", "a"))
    assert "kernel" not in scalar and "word_rule" not in scalar
    assert ensemble["kernel"] == "ensemble" and "spawn_key=(2**32 - 1, w)" in ensemble["word_rule"]
    assert ensemble["ensemble_runs"] == 21  # every run: K = 200 > vmax, no distributions
    assert auto["kernel"] == "auto" and auto["ensemble_runs"] == 21
    assert main([*args, "--kernel", "gpu", "--out", str(tmp_path / "g.csv")]) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert err.startswith("vdr-tca: error: --kernel: ") and "scalar" in err and "ensemble" in err, err
    assert not (tmp_path / "g.csv").exists()


def test_vdr_tca_histograms_kernel_ensemble_runs_on_the_ensemble_and_writes_the_scalar_numbers_without_noise(tmp_path):
    """``histograms --kernel ensemble``: every run on the ensemble kernel (the sidecar counts
    them), the CSV the scalar kernel's byte for byte where the dynamics is deterministic; with
    noise the same columns, and a run of --time-gap post stays on the scalar kernel."""
    import json

    from engine.cli import main

    args = ["histograms", "--cells", "300", "--densities", "0.05:0.95:10", "--p0", "0", "--p", "1",
            "--transient", "50", "--steps", "100", "--threads", "2"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "s.csv")]) == 0
    assert main([*args, "--kernel", "ensemble", "--out", str(tmp_path / "e.csv")]) == 0
    assert (tmp_path / "s.csv").read_bytes() == (tmp_path / "e.csv").read_bytes()
    sidecar = json.loads((tmp_path / "e.json").read_text())
    assert sidecar["kernel"] == "ensemble" and sidecar["ensemble_runs"] == 10
    noisy = [*args[:5], "--p0", "0.5", "--p", "0.01", *args[9:], "--kernel", "ensemble"]
    assert main([*noisy, "--out", str(tmp_path / "n.csv")]) == 0
    assert json.loads((tmp_path / "n.json").read_text())["ensemble_runs"] == 10
    head = (tmp_path / "n.csv").read_text().splitlines()[0]
    assert head == (tmp_path / "s.csv").read_text().splitlines()[0]
    assert main([*noisy, "--time-gap", "post", "--out", str(tmp_path / "p.csv")]) == 0
    assert json.loads((tmp_path / "p.json").read_text())["ensemble_runs"] == 0


def test_a_saved_ensemble_sweep_keeps_its_kernel(tmp_path):
    from engine.files import saved
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import SweepSpec

    spec = _sweep(0.5, 0.1)
    spec = SweepSpec(spec.base, spec.vehicles[:4], Measurement(20, 30, distributions=False), kernel="ensemble")
    result = run_sweep(spec, threads=1)
    path = tmp_path / "e.npz"
    path.write_bytes(saved.save_sweep_bytes(result))
    back = saved.load_sweep(path)
    assert back.spec.kernel == "ensemble" and np.array_equal(back.scalars["flow"], result.scalars["flow"])


def test_ctrl_c_stops_an_ensemble_sweep_in_one_line_and_writes_nothing(tmp_path):
    """The kill suite's promise on the new path: SIGINT while the words run, exit 130, one line,
    no file."""
    from tests.sweep_checks import assert_ctrl_c_is_one_line

    assert_ctrl_c_is_one_line(  # minutes of work: still running at the signal
        ["sweep", "--cells", "2000", "--densities", "0:1:64", "--replicas", "4", "--steps", "1000000",
         "--no-distributions", "--kernel", "ensemble", "--out", "x.csv"],
        tmp_path,
    )  # fmt: skip


def test_vdr_tca_experiment_and_vdrgui_figure_take_the_kernel(tmp_path, capsys):
    """``--kernel`` on the paper's figures: the sidecar names what ran (the scalar kernel's as
    before), the deterministic curve of the m2 figure (p0 = 0, p = 1) is the same on both, byte
    for byte, and the noisy ones differ (the ensemble's noise is its own); a
    bad kernel is one line, exit 2, before any work, from both front ends."""
    import json
    import subprocess
    import sys

    from engine.cli import main

    for kernel in ("scalar", "ensemble", "auto"):
        argv = ["experiment", "m2", "--scale", "0.01", "--kernel", kernel, "--out", str(tmp_path / kernel)]
        assert main(argv) == 0, capsys.readouterr().err
    doc = {k: json.loads((tmp_path / k / "m2.json").read_text()) for k in ("scalar", "ensemble", "auto")}
    assert "kernel" not in doc["scalar"]
    assert doc["ensemble"]["kernel"] == "ensemble" and doc["auto"]["kernel"] == "auto"
    runs = len(doc["scalar"]["vehicles"]) * doc["scalar"]["replicas"] * len(doc["scalar"]["curves"])
    assert doc["ensemble"]["ensemble_runs"] == runs
    assert 0 < doc["auto"]["ensemble_runs"] <= runs
    rows = {k: (tmp_path / k / "m2.csv").read_text().splitlines() for k in doc}
    column = rows["scalar"][0].split(",").index("p")

    width = len(rows["scalar"][0].split(","))  # (the ensemble's rows end in word_seed, lane)

    def curve(lines, p):
        return [x.split(",")[:width] for x in lines[1:] if float(x.split(",")[column]) == p]

    assert len(curve(rows["scalar"], 1.0)) == len(doc["scalar"]["vehicles"])
    assert curve(rows["scalar"], 1.0) == curve(rows["ensemble"], 1.0) == curve(rows["auto"], 1.0)
    assert curve(rows["scalar"], 0.1) != curve(rows["ensemble"], 0.1)
    capsys.readouterr()
    assert main(["experiment", "m2", "--kernel", "gpu", "--out", str(tmp_path / "g")]) == 2
    assert capsys.readouterr().err.startswith("vdr-tca: error: --kernel: ")
    proc = subprocess.run(
        [sys.executable, "-m", "vdrgui", "figure", "m2", "--kernel", "gpu", "--out", str(tmp_path / "f")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--kernel" in proc.stderr, proc.stderr
    assert not (tmp_path / "g").exists() and not (tmp_path / "f").exists()


def test_runs_on_the_reference_stream_stay_on_the_scalar_kernel():
    """--rng reference asks for the scalar kernel's reference stream: under ``auto`` and
    ``ensemble`` those runs keep it (the same numbers as on ``scalar``); on the fast stream the
    same sweep goes in words."""
    from engine.sweep import words as sweep_words
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import SweepSpec

    for rng in ("reference", "fast"):
        base = ModelParameters.create(200, vehicles=0, p0=0.5, p=0.1, seed=5, rng=rng)
        spec = SweepSpec(base, tuple(range(20, 200, 20)), Measurement(20, 50, distributions=False), kernel="ensemble")
        packed, rest = sweep_words.plan(spec)
        assert (len(packed), len(rest)) == ((0, 9) if rng == "reference" else (1, 0))
    scalar = run_sweep(replace(spec, base=replace(base, rng="reference"), kernel="scalar"), threads=1)
    for kernel in ("ensemble", "auto"):
        other = run_sweep(replace(spec, base=replace(base, rng="reference"), kernel=kernel), threads=1)
        assert np.array_equal(other.scalars["flow"], scalar.scalars["flow"])


def test_what_stays_on_the_scalar_kernel_with_distributions():
    """Time gaps paired after the move, and the distributions of a ring whose word's joint counts
    would pass JOINT_BYTES; the same ring without distributions, and the largest one with, fit."""
    from engine.sweep import words as sweep_words
    from engine.sweep.spec import PointTask

    largest = words.JOINT_BYTES // (8 * (words.LANES + 1) * 6)
    cases = [
        (ModelParameters.create(1000, vehicles=100), Measurement(time_gap="post"), "--time-gap post"),
        (ModelParameters.create(largest + 1, vehicles=100), Measurement(), f"over {largest:,} cells"),
        (ModelParameters.create(largest + 1, vehicles=100), Measurement(distributions=False), None),
        (ModelParameters.create(largest, vehicles=100), Measurement(), None),
    ]
    for params, measurement, said in cases:
        reason = words.refusal(params, measurement)
        assert (reason is None) == (said is None) and (said is None or said in reason), reason
        assert sweep_words.fits(PointTask(0, 0, 0, params, measurement)) == (said is None)
