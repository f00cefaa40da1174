"""The fast random stream is statistically equivalent to the reference (SplitMix64) stream.

The two streams give different trajectories for the same seed, so they are compared the way two
independent experiments are: R replicas (different seeds) per stream, the replica means compared
with a two-sample z score, |mean_fast - mean_ref| < 4.5 standard errors of the difference.
With 16 + 16 replicas and estimated variances the score is about a t statistic with 30 degrees
of freedom: about 1 in 10,000 per comparison by chance, about 0.5 % for the whole test (which is
deterministic: fixed seeds, so a pass stays a pass until the kernels change). Its power, measured:
running the reference stream with p = 0.51 instead of 0.5 gives z = 5.8-6.5 on flow and speed
spread, so a bias as small as 2 % in the slowdown probability fails it. The stream itself is
checked for uniformity and for correlations between neighbouring vehicles and consecutive steps.
"""

import numpy as np
import pytest

from engine.kernels import vdr
from engine.kernels import vdr_naive as naive  # the VDR-TCA's pure-Python twin
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.runs import run
from engine.simulation import derive_streams

REPLICAS = 16
Z_MAX = 4.5

# The regimes where the noise matters: normal conditions near capacity (metastable), in the jam,
# NaSch-like symmetric noise, and strong noise at low density.
CASES = [
    dict(cells=300, vehicles=50, p0=0.5, p=0.01, init="homogeneous"),
    dict(cells=300, vehicles=120, p0=0.5, p=0.01, init="random"),
    dict(cells=300, vehicles=90, p0=0.5, p=0.5, init="random"),
    dict(cells=300, vehicles=30, p0=0.0, p=0.75, init="random"),
]
OBSERVABLES = ("flow", "speed_std", "stopped_fraction", "space_gap_mean", "space_gap_std", "m1", "m2")


def _replicas(case, rng):
    m = Measurement(transient=500, steps=20_000)
    rows = []
    for seed in range(REPLICAS):
        params = ModelParameters.create(seed=1000 + seed, rng=rng, **case)
        s = run(params, m).summary
        rows.append([getattr(s, name) for name in OBSERVABLES] + list(s.speed_counts / s.speed_counts.sum()))
    return np.array(rows)


@pytest.mark.parametrize("case", CASES)
def test_fast_stream_gives_the_reference_statistics(case):
    fast, ref = _replicas(case, "fast"), _replicas(case, "reference")
    names = list(OBSERVABLES) + [f"P(v={v})" for v in range(fast.shape[1] - len(OBSERVABLES))]
    se = np.sqrt(fast.var(axis=0, ddof=1) / REPLICAS + ref.var(axis=0, ddof=1) / REPLICAS)
    diff = fast.mean(axis=0) - ref.mean(axis=0)
    # Observables with no spread in either stream (e.g. an empty speed class) must agree exactly.
    z = np.divide(np.abs(diff), se, out=np.where(diff == 0, 0.0, np.inf), where=se > 0)
    bad = [
        f"{n}: fast {f:.5g} ref {r:.5g} z={zz:.1f}"
        for n, f, r, zz in zip(names, fast.mean(0), ref.mean(0), z, strict=True)
        if zz >= Z_MAX
    ]
    assert not bad, bad


def test_fast_stream_matches_its_definition():
    key = np.uint64(0xDEADBEEF12345678)
    for t, i in [(1, 0), (1, 1), (2, 0), (12345, 678), (2**31, 2**32 - 1), (2**32 - 1, 7)]:
        assert vdr.fast_uniform(key, t, i) == naive.fast_uniform(int(key), t, i)


def test_fast_stream_is_uniform_and_uncorrelated():
    key = int(derive_streams(7)[1])
    steps, vehicles = 200, 500
    xs = np.array([[naive.fast_uniform(key, t, i) for i in range(vehicles)] for t in range(1, steps + 1)])
    n = xs.size  # 100,000 draws
    # Deciles: 10,000 +- 4.5 sigma (sigma = 95).
    counts = np.histogram(xs, bins=10, range=(0, 1))[0]
    assert np.all(np.abs(counts - n / 10) < 4.5 * np.sqrt(n * 0.1 * 0.9)), counts
    assert 0.0 <= xs.min() and xs.max() < 1.0
    # Correlation of neighbouring vehicles, of consecutive steps, and of the indicator R3 uses
    # (xi < p) for a small p: each within 4.5 / sqrt(n) of zero.
    for a, b in ((xs[:, :-1], xs[:, 1:]), (xs[:-1], xs[1:]), (xs[:-1] < 0.01, xs[1:] < 0.01)):
        r = np.corrcoef(a.ravel(), b.ravel())[0, 1]
        assert abs(r) < 4.5 / np.sqrt(a.size), r
    # Pairs in a 10 x 10 grid of (xi_i, xi_i+1): a chi-square test of independence, 99 degrees of
    # freedom (mean 99, sd 14): below 99 + 5 sd.
    pairs = np.histogram2d(xs[:, :-1].ravel(), xs[:, 1:].ravel(), bins=10, range=[[0, 1], [0, 1]])[0]
    expected = pairs.sum() / 100
    chi2 = ((pairs - expected) ** 2 / expected).sum()
    assert chi2 < 99 + 5 * 14, chi2
