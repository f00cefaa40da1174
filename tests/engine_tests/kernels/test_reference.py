"""The Numba kernel agrees bit for bit with the pure-Python reference step on the same stream."""

import numpy as np
import pytest

from engine.kernels import vdr
from engine.kernels import vdr_naive as naive  # the VDR-TCA's pure-Python twin
from engine.models import ModelParameters, NoiseRamp
from engine.simulation import Simulation, derive_streams, initial_state, noise_table

CASES = [
    dict(cells=60, density=0.3, vmax=5, p0=0.5, p=0.01),
    dict(cells=50, density=0.5, vmax=5, p0=0.0, p=1.0),
    dict(cells=40, density=0.25, vmax=3, p0=0.3, p=0.6),
    dict(cells=30, density=0.9, vmax=2, p0=0.0, p=0.9),
    dict(cells=20, density=0.05, vmax=1, p0=0.2, p=0.5),  # a single vehicle
    dict(cells=40, density=1.0, vmax=5, p0=0.5, p=0.5),  # full ring
    dict(cells=40, vehicles=12, vmax=4, p_by_speed=(0.7, 0.1, 0.3, 0.5, 0.9)),
    dict(cells=40, vehicles=10, vmax=5, p0=0.0, p=0.0, ramp=NoiseRamp(0.0, 1.0, duration=30)),
    # Enough vehicles that M2 carries its segment boundaries from step to step instead of
    # counting them (kernels._M2_PACKED_MAX_VEHICLES).
    dict(cells=400, density=0.6, vmax=5, p0=0.3, p=0.4),
    # Rings longer than the gaps the interleaved copies of the joint counts cover
    # (kernels._COPIES_BYTES): 2,730 cells for vmax = 5, 528 for vmax = 30, whose longer gaps are
    # counted straight into the joint counts.
    dict(cells=3000, density=0.1, vmax=5, p0=0.5, p=0.5),
    dict(cells=3000, vehicles=4, vmax=30, p0=0.5, p=0.5),
]


def _params(case, init, v0, seed, rng="fast"):
    case = dict(case)
    if "vehicles" not in case:
        case["vehicles"] = round(case.pop("density") * case["cells"])
    return ModelParameters.create(init=init, v0=v0, seed=seed, rng=rng, **case)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("init", ["random", "homogeneous", "jam"])
@pytest.mark.parametrize("v0", ["vmax", "zero"])
@pytest.mark.parametrize("rng", ["fast", "reference"])
def test_kernel_matches_reference_bit_for_bit(case, init, v0, rng):
    params = _params(case, init, v0, seed=1234, rng=rng)
    segments = 10 if params.cells % 10 == 0 else 1
    sim = Simulation(params)
    joint_pre = np.zeros((params.vmax + 1, params.cells), np.int64)
    joint_post = np.zeros_like(joint_pre)
    x, v = (list(map(int, a)) for a in initial_state(params))
    _, key = derive_streams(params.seed)
    ref_pre = np.zeros_like(joint_pre)
    ref_post = np.zeros_like(joint_pre)
    t = 0
    for chunk in (1, 7, 1, 25, 3):  # uneven chunks: chunking must not change anything
        series = sim.advance(chunk, joint_pre=joint_pre, joint_post=joint_post, segments=segments)
        for s in range(chunk):
            t += 1
            pv = noise_table(params, t, 1)[0]
            x, v, gaps = naive.step(x, v, params.cells, params.vmax, pv, int(key), t, rng)
            for i in range(len(x)):
                ref_pre[v[i], gaps[i]] += 1
                ref_post[v[i], (x[(i + 1) % len(x)] - x[i] - 1) % params.cells] += 1
            m = naive.measure(x, v, params.cells, segments)
            row = series[s]
            assert row[vdr.SERIES_SUM_SPEED] == sum(v)
            assert row[vdr.SERIES_STOPPED] == m["stopped"]
            assert row[vdr.SERIES_ZERO_GAP] / params.cells == pytest.approx(m["m1"], abs=1e-15)
            m2 = row[vdr.SERIES_M2_NUMERATOR] / (segments * params.cells**2)
            assert m2 == pytest.approx(m["m2"], rel=1e-12, abs=1e-15)
        assert sim.positions.tolist() == x
        assert sim.speeds.tolist() == v
    assert np.array_equal(joint_pre, ref_pre)
    assert np.array_equal(joint_post, ref_post)


def test_stream_is_the_documented_splitmix64():
    key = np.uint64(0xDEADBEEF12345678)
    for t, i in [(1, 0), (1, 1), (2, 0), (12345, 678), (2**31, 2**32 - 1)]:
        assert vdr.uniform(key, t, i) == naive.uniform(int(key), t, i)


def test_stream_is_uniform():
    key = derive_streams(7)[1]
    xs = np.array([naive.uniform(int(key), t, i) for t in range(1, 201) for i in range(50)])
    # 10,000 draws: each decile holds 1,000 +- 4.5 sigma (sigma = 30).
    counts = np.histogram(xs, bins=10, range=(0, 1))[0]
    assert np.all(np.abs(counts - 1000) < 135), counts
    assert 0.0 <= xs.min() and xs.max() < 1.0


def test_initial_conditions():
    k = 300
    for n in (0, 1, 7, 100, 299, 300):
        hom, v = initial_state(ModelParameters.create(k, vehicles=n, init="homogeneous"))
        assert hom.tolist() == [i * k // n for i in range(n)] if n else hom.size == 0
        assert np.all(v == 5)
        jam, _ = initial_state(ModelParameters.create(k, vehicles=n, init="jam"))
        assert jam.tolist() == list(range(n))
        rnd, _ = initial_state(ModelParameters.create(k, vehicles=n, init="random", seed=3))
        assert len(set(rnd.tolist())) == n and np.all(np.diff(rnd) > 0)
        assert np.all((0 <= rnd) & (rnd < k))
    _, v = initial_state(ModelParameters.create(k, vehicles=10, v0="zero"))
    assert np.all(v == 0)
    a, _ = initial_state(ModelParameters.create(k, vehicles=50, seed=1))
    b, _ = initial_state(ModelParameters.create(k, vehicles=50, seed=2))
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("case", CASES[:4] + CASES[6:])
def test_engine_kernel_matches_the_straightforward_kernel(case):
    # tests/straightforward.py is the first, one-pass kernel the benchmarks compare against: the
    # multi-pass vectorised kernel must give the same trajectory and the same counts on the
    # reference stream (the only one the straightforward kernel has).
    from tests import straightforward

    params = _params(case, "random", "vmax", seed=99, rng="reference")
    segments = 10 if params.cells % 10 == 0 else 1
    x1, v1 = initial_state(params)
    x2, v2 = x1.copy(), v1.copy()
    _, key = derive_streams(params.seed)
    shape = (params.vmax + 1, params.cells)
    out = []

    def engine_advance(x, v, cells, vmax, ptable, *rest):
        vdr.advance(x, v, cells, vmax, ptable, vdr.STREAM_REFERENCE, *rest, vdr.empty_local())

    for advance, x, v in ((engine_advance, x1, v1), (straightforward.advance, x2, v2)):
        series = np.zeros((40, vdr.SERIES_COLUMNS), np.int64)
        pre, post = np.zeros(shape, np.int64), np.zeros(shape, np.int64)
        hist = np.zeros((40, params.cells), np.uint8)
        advance(
            x,
            v,
            params.cells,
            params.vmax,
            noise_table(params, 1, 40),
            key,
            0,
            40,
            series,
            pre,
            post,
            segments,
            hist,
            *vdr.empty_detail(),
        )
        out.append((x, v, series, pre, post, hist))
    for a, b in zip(*out, strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("seed", range(5))
def test_m2_methods_agree_with_the_definition(seed):
    # The kernel counts M2's segments in two ways (outright on small rings, by carried
    # boundaries on large ones): both must equal the definition on any ring configuration,
    # vehicles on segment boundaries and rotated ring orders included.
    rng = np.random.default_rng(seed)
    for _ in range(40):
        segments = int(rng.choice([1, 2, 5, 10, 16]))
        cells = segments * int(rng.integers(1, 40))
        n = int(rng.integers(1, min(cells, 255) + 1))
        x = np.sort(rng.choice(cells, n, replace=False)).astype(np.int32)
        x = np.roll(x, -int(rng.integers(0, n)))  # ring order from any vehicle
        ref = naive.measure(x.tolist(), [0] * n, cells, segments)["m2"] * segments * cells**2
        counted = vdr._m2_counted(x, cells, segments)
        carried = vdr._m2_numerator(x, cells, segments, 5, np.full(segments, -1, np.int64))
        assert counted == carried == pytest.approx(ref, abs=1e-6)


@pytest.mark.parametrize("vmax", [1, 3, 5, 9])
def test_m2_carried_boundaries_follow_a_run(vmax):
    # _m2_numerator carries its boundary indices from one step to the next: along real runs
    # (vehicles crossing boundaries and wrapping around the ring) it must keep giving the
    # definition's value, also where the kernel itself would count outright (small rings, L > 16).
    for cells, density, segments in ((300, 0.3, 10), (400, 0.6, 20), (360, 0.1, 36), (200, 0.9, 4)):
        params = ModelParameters.create(cells, density=density, vmax=vmax, p0=0.3, p=0.4, seed=vmax)
        sim = Simulation(params)
        first = np.full(segments, -1, np.int64)
        for _ in range(60):
            sim.advance(1, series=False)
            x = sim.positions
            ref = naive.measure(x.tolist(), [0] * len(x), cells, segments)["m2"] * segments * cells**2
            assert vdr._m2_numerator(x, cells, segments, vmax, first) == pytest.approx(ref, abs=1e-6)


def test_pair_keys_hold_the_longest_rings_allowed():
    # The joint-count key (g (vmax + 1) + v) 8 + i % 8 passes 2**31 on the longest rings: it
    # wraps in int32 and is read back as uint32, exact below 2**32 for every K and vmax allowed.
    from engine.models import MAX_VMAX
    from engine.schema import MAX_CELLS

    bins = MAX_VMAX + 1
    assert ((MAX_CELLS - 1) * bins + MAX_VMAX) * 8 + 7 < 2**32
    for g, v, i in (
        (MAX_CELLS - 1, MAX_VMAX, 12345),
        (70_000_000 // bins, 3, 7),
        (0, 0, 0),
        (5, 2, 2**40 + 3),
    ):
        key = vdr._pair_key(np.int32(g), np.int32(v), np.int64(i), np.int32(bins))
        b = int(np.uint32(np.int32(key))) >> 3
        assert int(np.uint32(np.int32(key))) == (g * bins + v) * 8 + i % 8
        assert (b % bins, b // bins) == (v, g)
