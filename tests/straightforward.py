"""The first, straightforward Numba kernel of the engine (one branchy pass per step), kept for
comparison: the benchmarks measure the engine's kernel against it side by side, and a test checks
that both give the same trajectories and counts bit for bit.

(Its original docstring follows.) The VDR-TCA rule set R1-R4 and the per-step measurements.

This module is the only place where the rules live. Kernels are private to the engine: they assume
clean, validated input (see :mod:`engine.models`) and write into preallocated arrays.

State layout: ``x`` (int32[N]) are the cells of the vehicles in ring order, i.e. the leader of
vehicle ``i`` is vehicle ``(i + 1) % N``; ``v`` (int32[N]) their speeds. Vehicles never overtake, so
the order is kept forever and index ``i`` labels a vehicle for the whole run.

Randomness is counter based: the uniform number xi drawn by R3 for vehicle ``i`` in step ``t``
(1-based) is output number ``t * 2**32 + i`` of the SplitMix64 generator started at ``key``, with
its upper 53 bits scaled to [0, 1). It depends on nothing else, so a run is reproducible from its
seed, independent of thread count and chunking, and any earlier state can be recomputed exactly.

Must not import Qt, pyqtgraph or vdrgui; keep every helper the kernels call in this module
(Numba's cache does not see changes across modules).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Columns of the per-step series a kernel writes (int64 counts, exact).
SERIES_SUM_SPEED = 0  # sum of v_i(t)
SERIES_STOPPED = 1  # number of vehicles with v_i(t) = 0
SERIES_ZERO_GAP = 2  # number of vehicles with an occupied cell right ahead after the move
SERIES_M2_NUMERATOR = 3  # sum over segments of (L n_l - N)^2
SERIES_COLUMNS = 4

# Columns of the per-vehicle record of a single detailed step.
DETAIL_GAP = 0  # space gap g_s(t-1) used by R2
DETAIL_V_R2 = 1  # speed after R2
DETAIL_R3_FIRED = 2  # 1 if xi < p' (R3 applied), else 0
DETAIL_COLUMNS = 3


@njit(nogil=True, cache=True, inline="always")
def uniform(key, t, i):
    """xi in [0, 1) for vehicle ``i`` in step ``t`` (see module docstring)."""
    counter = (np.uint64(t) << np.uint64(32)) | np.uint64(i)
    z = key + (counter + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(nogil=True, cache=True)
def advance(
    x,
    v,
    ncells,
    vmax,
    ptable,
    key,
    t0,
    nsteps,
    series,
    joint_pre,
    joint_post,
    nsegments,
    history,
    detail,
    xi_out,
):
    """As :func:`engine.kernels.vdr.advance` (same arguments, same results) on the reference stream
    only, so without its ``stream`` argument: one branchy pass per step."""
    n = x.shape[0]
    seglen = ncells // nsegments
    segment_counts = np.zeros(nsegments, np.int64)
    per_step_rows = ptable.shape[0] > 1
    want_series = series.shape[0] > 0
    want_pre = joint_pre.shape[0] > 0
    want_post = joint_post.shape[0] > 0
    want_history = history.shape[0] > 0
    want_detail = detail.shape[0] > 0
    for s in range(nsteps):
        t = t0 + s + 1
        prow = s if per_step_rows else 0
        sum_speed = 0
        stopped = 0
        x_first = x[0] if n > 0 else 0
        for i in range(n):
            # R1-R4 for vehicle i. Its leader i + 1 has not moved yet in this pass, except the
            # leader of the last vehicle, vehicle 0, whose old cell was saved in x_first.
            x_lead = x[i + 1] if i + 1 < n else x_first
            gap = x_lead - x[i] - 1
            if gap < 0:
                gap += ncells
            v_prev = v[i]
            p_prime = ptable[prow, v_prev]  # R1
            v_new = min(v_prev + 1, gap, vmax)  # R2
            xi = uniform(key, t, i)
            fired = xi < p_prime
            if want_detail:
                detail[i, 0] = gap
                detail[i, 1] = v_new
                detail[i, 2] = 1 if fired else 0
                xi_out[i] = xi
            if fired and v_new > 0:  # R3
                v_new -= 1
            if want_pre:
                joint_pre[v_new, gap] += 1
            sum_speed += v_new
            if v_new == 0:
                stopped += 1
            v[i] = v_new
            x_new = x[i] + v_new  # R4
            if x_new >= ncells:
                x_new -= ncells
            x[i] = x_new
        if want_series or want_post:
            zero_gap = 0
            segment_counts[:] = 0
            for i in range(n):
                x_lead = x[i + 1] if i + 1 < n else x[0]
                gap = x_lead - x[i] - 1
                if gap < 0:
                    gap += ncells
                if gap == 0:
                    zero_gap += 1
                if want_post:
                    joint_post[v[i], gap] += 1
                segment_counts[x[i] // seglen] += 1
            if want_series:
                m2_numerator = 0
                for seg in range(nsegments):
                    d = nsegments * segment_counts[seg] - n
                    m2_numerator += d * d
                series[s, 0] = sum_speed
                series[s, 1] = stopped
                series[s, 2] = zero_gap
                series[s, 3] = m2_numerator
        if want_history:
            row = t % history.shape[0]
            history[row, :] = 0
            for i in range(n):
                history[row, x[i]] = 1 + v[i]


@njit(nogil=True, cache=True)
def render_row(x, v, out):
    """Write the configuration into ``out`` (uint8[K]): 0 empty, 1 + v a vehicle at speed v."""
    out[:] = 0
    for i in range(x.shape[0]):
        out[x[i]] = 1 + v[i]
