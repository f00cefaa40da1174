"""engine.kernels.open (the open road's Numba driver) against its pure-Python twin
(engine.kernels.open_naive), bit for bit: every rule of the zoo (the TASEP in its three updates)
and the VDR-TCA, on both streams, from the empty road for 300 steps, on roads with plain ends, a
full entry at the gap's speed, an on-ramp, and (for the models that take them) a light and a slow
zone: the state, the distance travelled, the entries and the exits of every step."""

from __future__ import annotations

import numpy as np
import pytest

kopen = pytest.importorskip("engine.kernels.open")

from engine.kernels import open_naive  # noqa: E402
from engine.kernels.layout import (  # noqa: E402
    BOUNDARY_COLUMNS,
    BOUNDARY_ENTERED,
    BOUNDARY_EXITED,
    OPEN_COLUMNS,
    OPEN_ENTRY_GAP,
    OPEN_RAMP_END,
    OPEN_RAMP_START,
    RATE_ALPHA,
    RATE_BETA,
    RATE_COLUMNS,
    RATE_RAMP,
    ROAD_COLUMNS,
    ROAD_LIGHT,
    ROAD_ZONE_START,
    RULES,
)
from engine.kernels.vdr import DETAIL_COLUMNS, SERIES_COLUMNS, SERIES_SUM_SPEED, empty_local  # noqa: E402
from engine.models import MODELS, ModelParameters  # noqa: E402
from engine.simulation import rule_vector  # noqa: E402

_road = open_naive.road


def _vectors(road, cells):
    """The kernel's road, ends and rates of the twin's plain-dict road."""
    vec = np.full(ROAD_COLUMNS, -1, np.int64)
    if road["light"]:
        vec[ROAD_LIGHT : ROAD_LIGHT + 4] = road["light"]
    if road["zone"]:
        vec[ROAD_ZONE_START : ROAD_ZONE_START + 3] = road["zone"]
    ends = np.full(OPEN_COLUMNS, -1, np.int64)
    ends[OPEN_ENTRY_GAP] = 1 if road["entry_speed"] == "gap" else 0
    rates = np.zeros(RATE_COLUMNS, np.float64)
    rates[RATE_ALPHA], rates[RATE_BETA] = road["alpha"], road["beta"]
    if road["on_ramp"]:
        ends[OPEN_RAMP_START], ends[OPEN_RAMP_END], rates[RATE_RAMP] = road["on_ramp"]
    return vec, ends, rates


def _cases():
    """(id, twin rule, kernel code, kernel prm, twin prm, vmax, length, L, takes bottlenecks)."""
    out = []
    vdr = ModelParameters.create(60, vehicles=1, vmax=5, p0=0.5, p=0.2)
    pv = tuple(vdr.p_by_speed)
    out.append(("vdr-tca", "vdr", RULES["vdr"].code, np.array(pv), {"p_by_speed": pv}, 5, 1, 60, True))
    for mid, model in MODELS.items():
        if model.rule is None:
            continue
        updates = (
            ("random-sequential", "backward-sequential", "parallel") if model.rule == "tasep" else (None,)
        )
        for update in updates:
            extra = {} if update is None else {"p": 0.25, "update": update}
            p = model.create(60, vehicles=1, seed=1, **extra)
            name = mid if update is None else f"{mid}-{update}"
            takes = model.bottlenecks and update in (None, "parallel")
            code = RULES[model.rule].code
            out.append(
                (
                    name,
                    model.rule,
                    code,
                    rule_vector(p),
                    dict(p.values),
                    p.vmax,
                    p.length,
                    max(60, 12 * p.length),
                    takes,
                )
            )
    return out


CASES = _cases()
ROADS = {
    "plain": _road(0.6, 0.7),
    "full-entry-gap": _road(1.0, 0.3, entry_speed="gap"),
    "on-ramp": _road(0.3, 0.8, on_ramp=(20, 40, 0.4)),
    "light-zone": _road(0.7, 0.9, light=(30, 5, 7, 2), zone=(40, 50, 2)),
}


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_the_open_kernel_is_its_twin_bit_for_bit(case):
    name, rule, code, prm_vec, prm, vmax, length, cells, takes = case
    for road_name, road in ROADS.items():
        if road_name == "light-zone" and not takes:
            continue
        vec, ends, rates = _vectors(road, cells)
        for stream, rng in ((0, "fast"), (1, "reference")):
            cap = kopen.capacity(cells, length)
            x, v, aux = (np.zeros(cap, np.int32) for _ in range(3))
            span = np.array([cap // 2, 0, 0], np.int64)
            tx, tv, taux = [], [], []
            for t in range(1, 301):
                series = np.zeros((1, SERIES_COLUMNS), np.int64)
                boundary = np.zeros((1, BOUNDARY_COLUMNS), np.int64)
                kopen.advance(
                    code, x, v, aux, span, cells, length, vmax, prm_vec, stream, np.uint64(12345), t - 1, 1,
                    series, np.zeros((0, 0), np.int64), np.zeros((0, 0), np.int64), 1,
                    np.zeros((0, cells), np.uint8), np.zeros((0, DETAIL_COLUMNS), np.int64), np.zeros(0),
                    vec, ends, rates, boundary, np.zeros(0, np.int64), empty_local(),
                )  # fmt: skip
                tx, tv, taux, travelled, entered, exited = open_naive.step(
                    rule, tx, tv, taux, cells, length, vmax, prm, road, 12345, t, rng
                )
                s, n = int(span[0]), int(span[1])
                got = (x[s : s + n].tolist(), v[s : s + n].tolist(), aux[s : s + n].tolist())
                counts = (
                    int(series[0, SERIES_SUM_SPEED]),
                    int(boundary[0, BOUNDARY_ENTERED]),
                    int(boundary[0, BOUNDARY_EXITED]),
                )
                assert (got, counts) == ((tx, tv, taux), (travelled, entered, exited)), (road_name, rng, t)
