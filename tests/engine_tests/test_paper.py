"""The paper's claims, measured on the model.

With p0 = 0 and p = 1 the model is deterministic once the vehicles are placed (R3 always fires for
moving vehicles and never for stopped ones), so those claims are checked exactly. The normal case
(p0 = 0.5, p = 0.01) is stochastic; its tolerances are stated next to each check.
"""

import numpy as np
import pytest

from engine.measure import analysis
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec

EXACT = 1e-12


@pytest.fixture(scope="module")
def extreme():
    """p0 = 0, p = 1, vmax = 5, K = 300, random start, 150 densities (k = 2/300 .. 1)."""
    base = ModelParameters.create(300, vehicles=0, p0=0.0, p=1.0, seed=2004)
    res = run_sweep(SweepSpec(base, tuple(range(2, 301, 2)), Measurement(1000, 10_000)))
    return {name: res.mean(name)[0] for name in ("flow", "speed", "speed_std", "m1", "m2")} | {
        "k": res.densities
    }


def _at(data, k):
    j = int(np.argmin(np.abs(data["k"] - k)))
    assert abs(data["k"][j] - k) < 1e-9
    return {name: values[j] for name, values in data.items()}


def test_flow_at_the_transition_densities_is_exact(extreme):
    assert _at(extreme, 1 / 3)["flow"] == pytest.approx(1 / 3, abs=EXACT)
    assert _at(extreme, 0.4)["flow"] == pytest.approx(0.2, abs=EXACT)
    assert _at(extreme, 2 / 3)["flow"] == pytest.approx(1 / 3, abs=EXACT)


def test_four_regions_of_the_fundamental_diagram(extreme):
    k, q, v, sd = extreme["k"], extreme["flow"], extreme["speed"], extreme["speed_std"]
    eps = 1e-9
    # (I) FFT: everybody at 1 cell/s, standard deviation zero (above the small capacity drop at
    # very low density that the paper sets aside).
    i = (k >= 0.1) & (k <= 1 / 3 + eps)
    assert np.allclose(v[i], 1.0, atol=EXACT) and np.allclose(sd[i], 0.0, atol=EXACT)
    # (II) DCT: flow falls linearly from 1/3 to 0.2 (q = 1 - 2k), speed from 1 to 0.5.
    ii = (k > 1 / 3 + eps) & (k < 0.4 - eps)
    assert ii.sum() >= 5
    assert np.allclose(q[ii], 1 - 2 * k[ii], atol=EXACT)
    assert np.all((v[ii] < 1) & (v[ii] > 0.5)) and np.all(np.diff(v[ii]) < 0)
    # (III) DAT: flow improves with density (non-concave region): speed 0.5 with a constant,
    # non-zero standard deviation (stop-and-go between 0 and 1).
    iii = (k >= 0.4 - eps) & (k <= 2 / 3 + eps)
    assert np.allclose(q[iii], k[iii] / 2, atol=EXACT)
    assert np.allclose(sd[iii], 0.5, atol=EXACT)
    assert np.all(np.diff(q[iii]) > 0)
    # (IV) HCT: flow depends on k only and falls to zero at the jam density: q = 1 - k.
    iv = k > 2 / 3 + eps
    assert np.allclose(q[iv], 1 - k[iv], atol=EXACT)


def test_order_parameter_m1(extreme):
    k, m1 = extreme["k"], extreme["m1"]
    eps = 1e-9
    # Blind to the first transition: no two vehicles are ever adjacent up to k = 0.4 ...
    assert np.all(m1[k <= 0.4 + eps] == 0.0)
    # ... detects the second: positive right after it ...
    iii = (k > 0.4 + eps) & (k < 2 / 3 - eps)
    assert np.all(m1[k > 0.4 + eps] > 0)
    # ... and the third only as a change of slope: in region III M1 scatters around the line from
    # (0.4, 0) to (2/3, 1/3) (slope 1.25; the scatter of about 0.01 moves a 40-point fit's slope
    # by a few hundredths), in region IV it is exactly 2k - 1.
    slope_iii = np.polyfit(k[iii], m1[iii], 1)[0]
    assert slope_iii == pytest.approx(1.25, abs=0.1)
    iv = k > 2 / 3 + eps
    assert np.allclose(m1[iv], 2 * k[iv] - 1, atol=EXACT)


def test_order_parameter_m2_vanishes_at_the_transitions(extreme):
    k, m2 = extreme["k"], extreme["m2"]
    for kt in (1 / 3, 0.4, 2 / 3):
        assert _at(extreme, kt)["m2"] == 0.0
    # ... and nowhere else inside a region, so the minima find exactly the three transitions.
    found = analysis.m2_transitions(k, m2)
    assert np.allclose(found, [1 / 3, 0.4, 2 / 3], atol=1e-9)
    names = [r[0] for r in analysis.regimes(found)]
    assert names == ["FFT", "DCT", "DAT", "HCT"]


def test_vmax_1_moves_the_first_transition_to_two_thirds():
    base = ModelParameters.create(300, vehicles=0, vmax=1, p0=0.0, p=0.9, seed=5)
    res = run_sweep(SweepSpec(base, tuple(range(15, 300, 15)), Measurement(1000, 10_000)))
    k, q, v = res.densities, res.mean("flow")[0], res.mean("speed")[0]
    # The flow rises all the way up to k = 2/3 (no transition at 1/3 or 0.4, where the vmax = 5
    # flow turns down) and then follows the heavily congested branch q = 1 - k of vmax = 5.
    below, above = k < 2 / 3 - 1e-9, k > 2 / 3 + 1e-9
    assert np.all(np.diff(q[below]) > 0)
    assert np.allclose(q[above], 1 - k[above], atol=EXACT)
    assert analysis.capacity(k, q)[0] == pytest.approx(2 / 3, abs=0.05 + 1e-9)  # grid step 0.05
    # A lone vehicle stops with p and restarts at once: mean speed 1 / (1 + p).
    assert v[0] == pytest.approx(1 / 1.9, rel=0.01)


def test_homogeneous_start_keeps_everybody_at_vmax_minus_one():
    # Fig. 8: a homogeneous start with every gap >= vmax keeps all vehicles at vmax - 1 forever;
    # a random start brings them down to the slowest vehicle's speed.
    for vmax in (3, 4, 5):
        base = ModelParameters.create(1000, vehicles=0, vmax=vmax, p0=0.0, p=1.0, init="homogeneous")
        kmax = 1 / (vmax + 1)
        vehicles = tuple(n for n in range(20, 334, 20) if n / 1000 <= kmax)
        res = run_sweep(SweepSpec(base, vehicles, Measurement(1000, 2000)))
        assert np.allclose(res.mean("speed")[0], vmax - 1, atol=EXACT)
    rnd = ModelParameters.create(1000, vehicles=0, p0=0.0, p=1.0, init="random", seed=11)
    res = run_sweep(SweepSpec(rnd, (100, 150, 200, 300), Measurement(1000, 2000)))
    assert np.allclose(res.mean("speed")[0], 1.0, atol=EXACT)


@pytest.fixture(scope="module")
def normal_fd():
    """p0 = 0.5, p = 0.01, K = 1000, T0 = 1000, T = 1e4: homogeneous versus superjam start."""
    base = ModelParameters.create(1000, vehicles=0, p0=0.5, p=0.01, seed=42)
    curves = (Curve("homogeneous", (("init", "homogeneous"),)), Curve("jam", (("init", "jam"),)))
    res = run_sweep(SweepSpec(base, tuple(range(50, 951, 25)), Measurement(1000, 10_000), curves=curves))
    return res.densities, res.mean("flow")


@pytest.mark.slow
def test_normal_case_hysteresis(normal_fd):
    k, q = normal_fd
    hom, jam = q
    # Free-flow branch (homogeneous start): q = k (vmax - p) up to k = 0.15, metastable beyond the
    # density where the jam branch breaks down. Stochastic: 2 % allows for the occasional
    # slowdown's ripple (each of N vehicles slows with p = 0.01 per step).
    free = k <= 0.15 + 1e-9
    assert np.allclose(hom[free], k[free] * (5 - 0.01), rtol=0.02)
    # At k = 0.15 the two branches differ by a capacity drop of over 0.25 veh/step.
    j = int(np.argmin(np.abs(k - 0.15)))
    assert hom[j] - jam[j] > 0.25
    # Both branches meet again in the congested regime.
    assert np.allclose(hom[k >= 0.3], jam[k >= 0.3], atol=0.02)


@pytest.mark.slow
def test_normal_case_backward_wave_speed(normal_fd):
    k, q = normal_fd
    wave = analysis.congested_wave_speed(k, q[1])
    # Paper: about -13.5 km/h (= -(1 - p0) cells/s: the jam front moves back one cell per
    # departing vehicle, which leaves with probability 1 - p0 per step). 1.5 km/h covers the
    # finite-size and regression error (stderr is ~0.1 km/h here).
    assert wave.kmh == pytest.approx(-13.5, abs=1.5)
    assert abs(analysis.units.speed_kmh(wave.stderr)) < 0.5


@pytest.mark.slow
def test_normal_case_median_time_gap_near_critical_density():
    base = ModelParameters.create(300, vehicles=0, p0=0.5, p=0.01, seed=7)
    res = run_sweep(SweepSpec(base, tuple(range(30, 51, 2)), Measurement(500, 50_000)))
    k, q, med = res.densities, res.mean("flow")[0], res.mean("time_gap_median")[0]
    kc, _ = analysis.capacity(k, q)
    assert 0.12 < kc < 0.16
    # The median time gap at the critical density lies "somewhat above" the CA-184 optimum of
    # 1 s: 1.2 s (time gaps here take values g / v, i.e. steps of 0.2 s at v = 5).
    assert med[k == kc][0] == pytest.approx(1.2, abs=0.1)
    assert np.nanmin(med) > 1.0


def test_regime_transitions_on_a_grid_that_misses_them():
    # K = 1000 with k = 0.01 .. 1 never hits 1/3 or 2/3 exactly; the deepest M2 minima are the
    # grid points next to the transitions.
    base = ModelParameters.create(1000, vehicles=0, p0=0.0, p=1.0, seed=8)
    res = run_sweep(SweepSpec(base, tuple(range(10, 1001, 10)), Measurement(1000, 1000)))
    found = analysis.regime_transitions(res.densities, res.mean("m2")[0], segment_length=100)
    assert np.allclose(found, [0.33, 0.40, 0.67])
    # A curve that stays at light densities has no regimes to find.
    light = res.densities <= 1 / 3
    assert analysis.regime_transitions(res.densities[light], res.mean("m2")[0][light], 100) is None
