"""The zoo's models on the ensemble kernel (engine.ensemble.words.lane_rule): each rule bit for bit
with the lane-by-lane twin, identical to the model's scalar zoo kernel where the dynamics is
deterministic, within 4 combined standard errors of it with noise, the invariants in bit form,
and the models it does not run refused with the reason (docs/conventions.md, "The ensemble
kernel")."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from engine.ensemble import naive, words
from engine.ensemble.kernel import BLOCK
from engine.kernels.layout import RULES
from engine.measure.measurement import Measurement
from engine.models import get
from engine.models.zoo import ZOO
from engine.runs import run
from engine.simulation import initial_state

FIELDS = ("flow", "speed", "stopped_fraction", "m1", "m2")
#: The twin's rule names by the kernel's codes.
NAMES = {rule.code: name for name, rule in RULES.items()}
#: Every zoo model the kernel runs: its probabilities (by parameter name) and fixed options.
MODELS = {
    "ca184": ((), {}),
    "nasch-det": ((), {}),
    "stca": (("p",), {}),
    "tasep": (("p",), {"update": "parallel"}),
    "stca-cc": (("p",), {}),
    "vdr-cc": (("p0", "p"), {}),
    "fi": (("p",), {}),
    "tt": ((), {}),
    "tt-mod": (("p", "p_t"), {}),
    "bjh": (("p", "p_s"), {}),
    "ve": (("p",), {}),
    "toca": (("p_ac", "p_dc"), {}),
}


def _lanes(model_id, cells, vmax, rng, count, probabilities=(0.0, 0.1, 0.5, 1.0)):
    model = get(model_id)
    own, fixed = MODELS[model_id]
    vmax = model.fixed.get("vmax", vmax)
    out = []
    for _ in range(count):
        kw = {name: float(rng.choice(probabilities)) for name in own}
        if "v0" not in model.fixed:
            kw["v0"] = str(rng.choice(["vmax", "zero"]))
        if model_id == "toca":  # integer products v H among them (the thresholds' edges)
            kw["headway"] = float(rng.choice([0.0, 0.6, 1.0, 1.15, 2.5, 5.0]))
        out.append(
            model.create(
                cells,
                vehicles=int(rng.integers(0, cells + 1)),
                vmax=vmax,
                seed=int(rng.integers(0, 2**63)),
                init=str(rng.choice(["random", "homogeneous", "jam"])),
                **kw,
                **fixed,
            )
        )
    return out


def _twin(lanes, measurement, word_seed):
    key = int(words.word_key(word_seed))
    m = measurement.for_ring(lanes[0].cells)
    out = []
    for r, params in enumerate(lanes):
        code, by_speed, second = words.lane_rule(params)
        x, v = initial_state(params)
        x, v, sums = naive.run_lane(
            [int(c) for c in x],
            [int(s) for s in v],
            params.cells,
            params.vmax,
            [words.threshold(p) for p in by_speed],
            key,
            r,
            m.transient,
            m.steps,
            m.segments,
            NAMES[code],
            words.threshold(second),
            params.headway if params.model == "toca" else 0.0,
        )
        order = np.argsort(x)
        out.append((np.array(x)[order], np.array(v)[order], [sums[name] for name in words.SUMS]))
    return out


@pytest.mark.parametrize("model_id", MODELS)
@pytest.mark.parametrize("cells, vmax, count, seed", [(37, 3, 24, 1), (BLOCK + 9, 5, 12, 2)])
def test_every_zoo_lane_is_its_twin_bit_for_bit(model_id, cells, vmax, count, seed):
    """Every rule the kernel has, on a ring shorter than a block and one over a block's edge,
    every start, mixed probabilities (0 and 1 among them) in every lane: each lane's end state
    and window sums are those of the lane run alone by the rule's definition, on its bits of the
    same random words."""
    rng = np.random.default_rng(seed + 10 * list(MODELS).index(model_id))
    lanes = _lanes(model_id, cells, vmax, rng, count)
    measurement = Measurement(6, 8, distributions=False)
    sums, planes = words.run_sums(lanes, measurement, 300 + seed)
    for r, (x, v, twin_sums) in enumerate(_twin(lanes, measurement, 300 + seed)):
        xk, vk = words.unpack(planes, cells, r)
        assert list(xk) == list(x) and list(vk) == list(v), r
        assert list(sums[:, r]) == twin_sums, r


def _deterministic_cases():
    for model_id, (own, _) in MODELS.items():
        for values in itertools.product((0.0, 1.0), repeat=len(own)):
            yield model_id, dict(zip(own, values, strict=True))
    for headway in (0.0, 1.0, 2.5):  # TOCA's thresholds on integer products v H too
        yield "toca", {"p_ac": 1.0, "p_dc": 1.0, "headway": headway}


@pytest.mark.parametrize("model_id, noise", list(_deterministic_cases()))
def test_deterministic_zoo_lanes_give_the_scalar_zoo_kernels_summary(model_id, noise):
    """Probabilities 0 and 1: every density, start and initial speed gives, from the same
    placement, exactly the numbers of the model's scalar zoo kernel."""
    model = get(model_id)
    _, fixed = MODELS[model_id]
    lanes = []
    for n in range(0, 301, 15):
        for init in ("random", "homogeneous", "jam"):
            kw = dict(noise, **fixed)
            if "v0" not in model.fixed:
                kw["v0"] = "zero" if n % 2 else "vmax"
            lanes.append(model.create(300, vehicles=n, seed=n, init=init, **kw))
    lanes = lanes[:64]
    measurement = Measurement(100, 200, distributions=False)
    for params, got in zip(lanes, words.run_word(lanes, measurement, 3), strict=True):
        want = run(params, measurement).summary
        for name in FIELDS:
            a, b = getattr(got, name), getattr(want, name)
            assert a == b or (math.isnan(a) and math.isnan(b)), (params.vehicles, params.init, name, a, b)


def _sem(values):
    return np.std(values, ddof=1) / math.sqrt(len(values))


NOISY = [
    ("stca", {"p": 0.3}),
    ("tasep", {"p": 0.4, "update": "parallel"}),
    ("stca-cc", {"p": 0.3}),
    ("vdr-cc", {"p0": 0.6, "p": 0.1}),
    ("fi", {"p": 0.4}),
    ("tt-mod", {"p": 0.1, "p_t": 0.6}),
    ("bjh", {"p": 0.1, "p_s": 0.6}),
    ("ve", {"p": 0.3}),
    ("toca", {"p_ac": 0.7, "p_dc": 0.6}),
]


@pytest.mark.parametrize("model_id, noise", NOISY)
def test_noisy_zoo_lanes_agree_with_the_scalar_zoo_kernel_within_four_standard_errors(model_id, noise):
    """64 replicas of a point on each kernel (independent noise) at a free, a middle and a dense
    density: the means of flow, speed, stopped fraction, M1 and M2 within 4 combined standard
    errors of the model's scalar zoo kernel."""
    model = get(model_id)
    measurement = Measurement(500, 1000, distributions=False)
    for density in (0.08, 0.25, 0.5):
        lanes = [model.create(500, density=density, seed=100 + r, **noise) for r in range(64)]
        ensemble = words.run_word(lanes, measurement, 2024)
        scalar = [
            run(model.create(500, density=density, seed=900 + r, **noise), measurement).summary
            for r in range(64)
        ]
        for name in FIELDS:
            a = np.array([getattr(s, name) for s in ensemble])
            b = np.array([getattr(s, name) for s in scalar])
            se = math.hypot(_sem(a), _sem(b))
            assert abs(a.mean() - b.mean()) <= 4 * se + 1e-12, (density, name, a.mean(), b.mean(), se)


def _shift(row, e, cells):
    """The row of words seen from e cells ahead: out[c] = row[(c + e) mod K]."""
    return np.roll(row[:cells], -e)


@pytest.mark.parametrize("model_id", MODELS)
def test_zoo_invariants_hold_in_bit_form_step_by_step(model_id):
    """From every start, step after step: each lane keeps its vehicles, the thermometer planes
    are nested (one vehicle per cell: two on a cell would be one fewer), and a vehicle of speed v
    at cell c came from cell c - v, which was occupied, over cells c - v + 1 .. c that were
    empty (v <= min(vmax, gap); but for VE, whose vehicles move into the room their leaders
    leave)."""
    rng = np.random.default_rng(5 + list(MODELS).index(model_id))
    cells, vmax = 45, 4
    lanes = _lanes(model_id, cells, vmax, rng, 64, probabilities=(0.1, 0.5, 0.9))
    vmax = lanes[0].vmax
    before = words.pack(lanes)
    for t in range(1, 25):
        _, after = words.run_sums(lanes, Measurement(0, t, distributions=False), 8)
        counts = words.lane_bits(after[0, :cells]).sum(axis=1)
        assert list(counts) == [p.vehicles for p in lanes]
        for j in range(1, vmax + 1):
            assert not np.any(after[j, :cells] & ~after[j - 1, :cells])
        occupied = before[0, :cells]
        for speed in range(vmax + 1):
            exact = after[speed, :cells] & ~(after[speed + 1, :cells] if speed < vmax else np.uint64(0))
            assert not np.any(exact & ~_shift(occupied, -speed, cells)), (t, speed)  # came from c - v
            for e in range(speed if model_id != "ve" else 0):  # over empty cells c - e, e < v
                assert not np.any(exact & _shift(occupied, -e, cells)), (t, speed, e)
        before = after


def test_a_bjh_lane_depends_on_its_word_seed_lane_and_start_only():
    """The second draw and the marks are a lane's own: lane 5 gives the same whatever the other
    lanes hold (here: empty rings), and another word's noise another result."""
    model = get("bjh")
    lanes = [model.create(200, density=0.3, p=0.2, p_s=0.5, seed=r) for r in range(64)]
    alone = [model.create(200, vehicles=0, seed=0)] * 64
    alone[5] = lanes[5]
    measurement = Measurement(50, 100, distributions=False)
    full, _ = words.run_sums(lanes, measurement, 77)
    single, _ = words.run_sums(alone, measurement, 77)
    assert list(full[:, 5]) == list(single[:, 5])
    other, _ = words.run_sums(alone, measurement, 78)
    assert list(other[:, 5]) != list(single[:, 5])


@pytest.mark.parametrize("model_id", ["bjh", "tt-mod", "ve", "toca"])
def test_a_zoo_word_is_the_same_in_chunks_of_one_step(model_id, monkeypatch):
    """The state a rule keeps between steps (BJH's marks, the look-ahead's copy of the ring's
    first cells) survives the kernel calls: a word run one step per call gives the same sums and
    end state as in one call."""
    rng = np.random.default_rng(21)
    lanes = _lanes(model_id, 70, 4, rng, 64, probabilities=(0.2, 0.5))
    measurement = Measurement(15, 25, distributions=False)
    whole, planes = words.run_sums(lanes, measurement, 9)
    monkeypatch.setattr(words, "CHUNK_CELL_LANES", 1)
    calls = []
    chunked, chunked_planes = words.run_sums(lanes, measurement, 9, on_chunk=calls.append)
    assert len(calls) == 40
    assert np.array_equal(whole, chunked) and np.array_equal(planes, chunked_planes)


def test_every_zoo_model_runs_on_the_ensemble_or_is_refused_with_its_reason():
    """The models above run on it; every other zoo entry (the sequential TASEP schemes among
    them) is refused naming the model and why, and a word of two rules is refused."""
    measurement = Measurement(10, 10, distributions=False)
    for model in ZOO:
        params = model.create(1500, vehicles=20)
        reason = words.refusal(params, measurement)
        if model.id in MODELS and model.id != "tasep":
            assert reason is None, model.id
        else:
            assert reason.startswith(f"the ensemble kernel does not run {model.name}: it "), reason
            assert words.NOT_ON_THE_ENSEMBLE[model.rule] in reason
    assert words.refusal(get("tasep").create(100, density=0.2, update="parallel"), measurement) is None
    mixed = [get("stca").create(100, density=0.2), get("bjh").create(100, density=0.2)]
    with pytest.raises(ValueError, match="share the kernel's rule"):
        words.run_sums(mixed, measurement, 1)


def test_auto_weighs_a_zoo_models_words_by_their_draws():
    """``auto`` (the default) prices a zoo model's word by every draw it makes: BJH with p = 0
    but p_s = 0.5 needs random words, with both 0 none; a word of short noisy rings pays, and its
    sweep runs."""
    from engine.sweep import words as sweep_words
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import SweepSpec

    measurement = Measurement(20, 40, distributions=False)
    for p_s, random in ((0.5, True), (0.0, False)):
        base = get("bjh").create(100, vehicles=0, p=0.0, p_s=p_s, seed=2)
        spec = SweepSpec(base, tuple(range(0, 101, 2)), measurement, replicas=2)
        assert spec.kernel == "auto"
        packed, rest = sweep_words.plan(spec)
        assert len(packed) == 2 and not rest  # 102 runs of K = 100: two words, both paying
        assert sweep_words._noise(packed[0].tasks[0].params)[-1] == p_s
        assert any(0 < p < 1 for t in packed[0].tasks for p in sweep_words._noise(t.params)) == random
    result = run_sweep(spec, threads=1)
    assert result.completed.all()


def test_a_sweep_over_zoo_models_packs_each_rule_in_its_own_words_and_is_the_scalar_sweep():
    """A family over models (the STCA, BJH, Emmerich-Rank) without noise on the ensemble kernel:
    the STCA's and BJH's runs go into words of their own rule, Emmerich-Rank's stay scalar, and
    every number is the scalar sweep's."""
    from dataclasses import replace

    from engine.sweep import words as sweep_words
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import Curve, SweepSpec

    base = get("stca").create(150, vehicles=0, p=0.0, seed=4)
    curves = (
        Curve("stca"),
        Curve("bjh", (("model", "bjh"), ("p", 0.0), ("p_s", 1.0))),
        Curve("er", (("model", "er"), ("p", 0.0))),
    )
    spec = SweepSpec(
        base, tuple(range(0, 151, 10)), Measurement(60, 120, distributions=False), curves, kernel="scalar"
    )
    packed, rest = sweep_words.pack(spec.tasks(), spec.base.seed)
    assert [len(w.tasks) for w in packed] == [16, 16]
    assert [{t.params.model for t in w.tasks} for w in packed] == [{"stca"}, {"bjh"}]
    assert {t.params.model for t in rest} == {"er"}
    scalar = run_sweep(spec, threads=1)
    ensemble = run_sweep(replace(spec, kernel="ensemble"), threads=2)
    for name in FIELDS:
        assert np.array_equal(ensemble.scalars[name], scalar.scalars[name], equal_nan=True), name


@pytest.mark.parametrize(
    "model_args", [["--model", "bjh", "--p", "0", "--p-s", "1"], ["--model", "fi", "--p", "1"]]
)
def test_vdr_tca_sweep_model_kernel_ensemble_writes_the_scalar_zoo_numbers_without_noise(
    tmp_path, model_args
):
    """From the command line: a zoo model without noise on the ensemble kernel writes the scalar
    kernel's CSV byte for byte but for its word seed and lane columns, and its sidecar counts
    the runs the ensemble took (all of them);
    a model it does not run (Cochinos') runs on the scalar kernel, counted 0."""
    import json

    from engine.cli import main

    args = ["sweep", "--cells", "200", "--densities", "0:1:21", "--transient", "50", "--steps", "100",
            "--no-distributions", "--threads", "2"]  # fmt: skip
    assert main([*args, *model_args, "--kernel", "scalar", "--out", str(tmp_path / "s.csv")]) == 0
    assert main([*args, *model_args, "--kernel", "ensemble", "--out", str(tmp_path / "e.csv")]) == 0
    ens = [line.rsplit(",", 2) for line in (tmp_path / "e.csv").read_text().splitlines()]
    assert ens[0][1:] == ["word_seed", "lane"] and [int(lane) for _, _, lane in ens[1:]] == list(range(21))
    assert (tmp_path / "s.csv").read_text() == "".join(line + "\n" for line, _, _ in ens)
    assert json.loads((tmp_path / "e.json").read_text())["ensemble_runs"] == 21
    assert main([*args, "--model", "cochinos", "--kernel", "ensemble", "--out", str(tmp_path / "t.csv")]) == 0
    assert json.loads((tmp_path / "t.json").read_text())["ensemble_runs"] == 0


def test_the_distributions_of_a_zoo_rule_of_its_own_stay_on_the_scalar_kernel():
    """The ensemble's joint counts are checked against the scalar Tally for the VDR-TCA's rule
    (and its zoo cases) only: a BJH sweep measured with distributions runs on the scalar kernel
    under ``ensemble`` (the same numbers as ``scalar``), an STCA one in words."""
    from dataclasses import replace as _replace

    from engine.measure.measurement import Measurement as _M
    from engine.models import registry
    from engine.sweep import words as sweep_words
    from engine.sweep.runner import run_sweep
    from engine.sweep.spec import SweepSpec

    for model_id, in_words in (("bjh", False), ("stca", True)):
        base = registry.get(model_id).create(100, vehicles=0, seed=3)
        spec = SweepSpec(base, (10, 30, 60), _M(20, 40), kernel="ensemble")
        packed, rest = sweep_words.plan(spec)
        assert (bool(packed), len(rest)) == ((True, 0) if in_words else (False, 3)), model_id
        if not in_words:
            a, b = run_sweep(spec, threads=1), run_sweep(_replace(spec, kernel="scalar"), threads=1)
            assert a.space_gap_counts.tobytes() == b.space_gap_counts.tobytes()
