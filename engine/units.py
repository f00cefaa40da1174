"""Lattice units to real-world units (the paper's Delta X = 7.5 m, Delta T = 1 s; a model of
another cell length passes its own, engine.models: Model.cell_length_m).

The only place these conversions live. Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

CELL_LENGTH_M = 7.5  #: Delta X, metres per cell
TIME_STEP_S = 1.0  #: Delta T, seconds per step

VEHICLES_PER_HOUR_PER_FLOW = 3600.0 / TIME_STEP_S  #: q [veh/step] -> veh/h


def flow_vph(q):
    """Flow in vehicles per hour from vehicles per step."""
    return q * VEHICLES_PER_HOUR_PER_FLOW


def speed_kmh(v, cell_m: float = CELL_LENGTH_M):
    """Speed in km/h from cells per step (cells of ``cell_m`` metres)."""
    return v * (cell_m / TIME_STEP_S * 3.6)


def density_per_km(k, cell_m: float = CELL_LENGTH_M):
    """Density in vehicles per km from vehicles per cell (cells of ``cell_m`` metres)."""
    return k * (1000.0 / cell_m)


def cells_to_km(cells, cell_m: float = CELL_LENGTH_M):
    return cells * cell_m / 1000.0


def steps_to_seconds(steps):
    return steps * TIME_STEP_S

