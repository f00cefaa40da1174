"""Lattice units to real-world units (the paper's Delta X = 7.5 m, Delta T = 1 s).

The only place these conversions live. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

CELL_LENGTH_M = 7.5  #: Delta X, metres per cell
TIME_STEP_S = 1.0  #: Delta T, seconds per step

VEHICLES_PER_HOUR_PER_FLOW = 3600.0 / TIME_STEP_S  #: q [veh/step] -> veh/h
KMH_PER_SPEED = CELL_LENGTH_M / TIME_STEP_S * 3.6  #: v [cells/step] -> km/h (27)
VEH_PER_KM_PER_DENSITY = 1000.0 / CELL_LENGTH_M  #: k [veh/cell] -> veh/km (133.3)


def flow_vph(q):
    """Flow in vehicles per hour from vehicles per step."""
    return q * VEHICLES_PER_HOUR_PER_FLOW


def speed_kmh(v):
    """Speed in km/h from cells per step."""
    return v * KMH_PER_SPEED


def density_per_km(k):
    """Density in vehicles per km from vehicles per cell."""
    return k * VEH_PER_KM_PER_DENSITY


def cells_to_km(cells):
    return cells * CELL_LENGTH_M / 1000.0


def steps_to_seconds(steps):
    return steps * TIME_STEP_S


#: The statistics also given in real units, and how: name -> (column, conversion).
REAL_UNITS = {
    "flow": ("flow_vph", flow_vph),
    "speed": ("speed_kmh", speed_kmh),
}
