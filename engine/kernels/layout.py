"""The kernels' interface as plain numbers, numpy- and numba-free: what the code that calls the
kernels and the kernels themselves must agree on, named once.

- :data:`RULES`: every rule of engine.kernels.zoo by name, with its code (the branch of
  ``_rule_step``; the kernel's ``RULE_<NAME>`` constants are read from here) and the names of the
  slots of its parameter vector ``prm``, in order. A zoo entry (engine.models.zoo) names its rule
  and gives its vector by these names; the pure-Python twin (engine.kernels.zoo_naive) knows the
  rule by the same name. tests/engine_tests/models/test_models.py checks that every entry's rule has a code, a branch
  of the kernel and a twin.
- ``ROAD_*``: the road as the kernel reads it (int64[ROAD_COLUMNS], -1 where a feature is absent;
  engine.models.road.Road.vector fills it); ``OPEN_*``, ``RATE_*``, ``DRAW_*``, ``BOUNDARY_*``: the
  open road's (engine.kernels.open; engine.models.road.Road.open_vectors fills the first two).

The kernels read these as compile-time constants, and Numba's cache does not see a change in
another module: after changing a number here, clear it (``find . -name '*.nbi' -delete``).
Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from typing import NamedTuple


class Rule(NamedTuple):
    """A rule of engine.kernels.zoo: its code and the names of its parameter vector's slots
    (``None``: the vector is the VDR-TCA's noise by previous speed, p_0 ... p_vmax)."""

    code: int
    slots: tuple[str, ...] | None


RULES: dict[str, Rule] = {
    "stca": Rule(0, ("p",)),  # Nagel-Schreckenberg; with p = 0 the deterministic NaSch and rule 184
    "cruise": Rule(2, ("p_stopped", "p_moving")),  # STCA-CC (p, p) and VDR-CC (p0, p)
    "fi": Rule(3, ("p",)),  # Fukui-Ishibashi
    "tt": Rule(4, ()),  # Takayasu-Takayasu, original (deterministic, vmax = 1)
    "tt-mod": Rule(5, ("p", "p_t")),  # Takayasu-Takayasu, modified (stochastic)
    "toca": Rule(6, ("headway", "p_ac", "p_dc")),  # time-oriented CA
    "bjh": Rule(7, ("p", "p_s")),  # Benjamin-Johnson-Hui slow-to-start
    "tasep": Rule(8, ("p", "update")),  # TASEP / NaSch in one of three update schemes (UPDATE_*)
    "er": Rule(9, ("p",)),  # Emmerich-Rank (TCA+'s backward-sequential scheme)
    "cochinos": Rule(10, ()),  # Cochinos' TCA (as TCA+ defines it)
    "ve": Rule(11, ("p",)),  # velocity-effect model (Li, Wu, Jiang 2001)
    "hs": Rule(12, ("p", "lam")),  # Helbing-Schreckenberg (multi-cell)
    # brake-light model (Knospe et al. 2000, multi-cell); tcaplus: 1 for TCA+'s variant
    "bl": Rule(13, ("p_b", "p0", "p", "cutoff", "gap_security", "tcaplus")),
    # Kerner-Klenov-Wolf (multi-cell); d0 and tcaplus: TCA+'s variant (45 cells and 1, else 0)
    "kkw": Rule(14, ("accel", "decel", "k_sync", "p", "p0", "p_a1", "p_a2", "v_p", "d0", "tcaplus")),
    "vdr": Rule(15, None),  # the VDR-TCA on a road (engine.kernels.vdr is its fast kernel, without one)
}

#: The kernel interface a model plugin's rule is written against (engine.kernels.plugin,
#: docs/models.md, "Writing a model plugin"): a plugin declares the version it was written for, and
#: one of another version is refused. Raise it whenever the rule's arguments or their meaning change.
PLUGIN_API = 1
#: The rule code of every plugin's model (engine.kernels.plugin): its driver is made per rule.
PLUGIN_RULE = 16

#: TASEP's update schemes (its ``update`` slot), in the order of the model's ``update`` choice.
UPDATES = ("parallel", "random-sequential", "backward-sequential")

# The road as the kernel reads it (int64): -1 where a feature is absent.
ROAD_LIGHT, ROAD_RED, ROAD_GREEN, ROAD_OFFSET, ROAD_ZONE_START, ROAD_ZONE_END, ROAD_ZONE_VMAX = range(7)
ROAD_COLUMNS = 7

# The open road (engine.kernels.open; docs/conventions.md, "Open roads"): its integers (int64,
# -1 where absent) and its rates (float64).
OPEN_ENTRY_GAP, OPEN_RAMP_START, OPEN_RAMP_END = range(3)  # entry speed: 0 vmax, 1 the gap's
OPEN_COLUMNS = 3
RATE_ALPHA, RATE_BETA, RATE_RAMP = range(3)
RATE_COLUMNS = 3
#: The stream's numbers of a step's boundary draws (above every vehicle's: d (n + 1) + i, and the
#: random-sequential picks' 3 (L + 1)).
DRAW_EXIT, DRAW_ENTRY, DRAW_RAMP = 2**32 - 1, 2**32 - 2, 2**32 - 3
#: How far ahead of the road's end the ghost stands when the exit is open: beyond every rule's
#: horizon, so the front vehicle drives free.
OPEN_GHOST = 1 << 20
#: The per-step counts of an open road (``boundary``): vehicles entered, exited, on the road after.
BOUNDARY_ENTERED, BOUNDARY_EXITED, BOUNDARY_VEHICLES = range(3)
BOUNDARY_COLUMNS = 3
