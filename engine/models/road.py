"""Bottlenecks on the ring: a traffic light and a slow zone.

- **Traffic light** at cell boundary b (the stop line between cells b-1 and b; boundary 0 lies
  between cells K-1 and 0, as for the detectors of engine.measure.detectors), red for ``red`` steps then
  green for ``green`` steps, the cycle shifted by ``offset``: the light is red during step t (the
  move from state t-1 to state t) when (t - 1 + offset) mod (red + green) < red. On red the stop
  line is an obstacle in the gap computation, a standing vehicle at cell b: the vehicle nearest
  upstream of it sees at most the empty cells up to the line, so no vehicle ever passes it on red
  (TCA+ only stopped a vehicle that stood on cell 0, so one could jump the light).
- **Slow zone** [start, end) (cells, wrapping round the ring when end < start) with its own
  maximum speed: a vehicle whose front is in the zone moves at most ``vmax`` cells in a step,
  as a speed limit acting on the gap (the gap it sees is at most the zone's vmax).

Both act through the gap, which is exact for the rules that use the gap only as a bound on the
new speed (the Nagel-Schreckenberg family: engine.models, ``Model.bottlenecks``). The kernel's
layout of a road is engine.kernels.layout's ``ROAD_*`` (engine.kernels.zoo reads it).

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from engine.kernels.layout import (
    ROAD_COLUMNS,
    ROAD_GREEN,
    ROAD_LIGHT,
    ROAD_OFFSET,
    ROAD_RED,
    ROAD_ZONE_END,
    ROAD_ZONE_START,
    ROAD_ZONE_VMAX,
)
from engine.schema import MAX_CELLS, MAX_STEPS, ParameterError, check_int, shown


def _bounded(obj, name: str, highest: dict) -> None:
    """Each of ``obj``'s ``highest`` fields an integer in [0, highest] (ParameterError ``name``
    naming the part): the road's numbers fit the kernel's int64 before anything uses them."""
    for part, hi in highest.items():
        try:
            value = check_int(name, getattr(obj, part), 0, hi)
        except ParameterError as exc:
            raise ParameterError(name, f"its {part} {exc.reason}") from None
        object.__setattr__(obj, part, value)


@dataclass(frozen=True)
class TrafficLight:
    """A traffic light at cell boundary ``position``: red ``red`` steps, green ``green`` steps."""

    position: int
    red: int = 30
    green: int = 60
    offset: int = 0

    def __post_init__(self):  # every int in range before it meets the kernel's int64
        _bounded(self, "light", {"position": MAX_CELLS - 1, "red": MAX_STEPS, "green": MAX_STEPS, "offset": MAX_STEPS})

    def is_red(self, step: int) -> bool:
        """Whether the light is red during step ``step`` (the move to state ``step``)."""
        return (step - 1 + self.offset) % (self.red + self.green) < self.red


@dataclass(frozen=True)
class SlowZone:
    """Cells ``start`` .. ``end`` - 1 (wrapping) where no vehicle moves more than ``vmax``."""

    start: int
    end: int
    vmax: int

    def __post_init__(self):
        _bounded(self, "slow_zone", {"start": MAX_CELLS - 1, "end": MAX_CELLS - 1, "vmax": MAX_STEPS})

    def length(self, cells: int) -> int:
        return (self.end - self.start) % cells or cells

    def contains(self, cell, cells: int):
        return (np.asarray(cell) - self.start) % cells < self.length(cells)


@dataclass(frozen=True)
class Road:
    """The bottlenecks of a ring: an optional traffic light and an optional slow zone."""

    light: TrafficLight | None = None
    zone: SlowZone | None = None

    @property
    def empty(self) -> bool:
        return self.light is None and self.zone is None

    def check(self, params) -> None:
        """Raise ParameterError ('light' or 'slow_zone') for what does not fit ``params`` on its
        ring; whether their model takes a bottleneck at all is engine.models.check_road's
        question (the one entry: it asks that first, then this)."""
        cells = params.cells
        if not self.empty:
            if getattr(params, "update", "parallel") != "parallel":
                which = "light" if self.light is not None else "slow_zone"
                raise ParameterError(which, f"needs the parallel update, not {params.update}")
            if getattr(params, "ramp", None) is not None:
                raise ParameterError("ramp", "a p schedule and a bottleneck do not go together")
        if self.light is not None:
            lt = self.light
            if not 0 <= lt.position < cells:
                raise ParameterError("light", f"the stop line must be a cell boundary in [0, {cells}), got {lt.position}")
            if lt.red < 0 or lt.green < 0 or lt.red + lt.green < 1:
                raise ParameterError("light", f"red and green must be >= 0 steps with a cycle >= 1, got {lt.red}:{lt.green}")
            if lt.offset < 0:
                raise ParameterError("light", f"the offset must be >= 0, got {lt.offset}")
        if self.zone is not None:
            z = self.zone
            for name, value in (("start", z.start), ("end", z.end)):
                if not 0 <= value < cells:
                    raise ParameterError("slow_zone", f"its {name} must be a cell in [0, {cells}), got {value}")
            if z.start == z.end:
                raise ParameterError("slow_zone", "start and end are the same cell: an empty zone")
            if params.vmax < 2:
                raise ParameterError("slow_zone", f"needs a model vmax >= 2 to slow down to, not {params.vmax}")
            if not 1 <= z.vmax < params.vmax:
                raise ParameterError("slow_zone", f"its vmax must be in [1, {params.vmax - 1}] (below the model's), got {z.vmax}")

    def vector(self) -> np.ndarray:
        """int64[ROAD_COLUMNS], the layout engine.kernels.zoo reads."""
        out = np.full(ROAD_COLUMNS, -1, np.int64)
        if self.light is not None:
            lt = self.light
            out[[ROAD_LIGHT, ROAD_RED, ROAD_GREEN, ROAD_OFFSET]] = (lt.position, lt.red, lt.green, lt.offset)
        if self.zone is not None:
            z = self.zone
            out[[ROAD_ZONE_START, ROAD_ZONE_END, ROAD_ZONE_VMAX]] = (z.start, z.end, z.vmax)
        return out

    def label(self) -> str:
        """A short description ("" without bottlenecks), e.g. for a status bar."""
        parts = []
        if self.light is not None:
            lt = self.light
            parts.append(f"light at {lt.position} (red {lt.red}, green {lt.green})")
        if self.zone is not None:
            z = self.zone
            parts.append(f"slow zone {z.start}-{z.end - 1} at vmax {z.vmax}")
        return ", ".join(parts)

    def to_dict(self) -> dict:
        return {
            "light": None if self.light is None else vars(self.light).copy(),
            "slow_zone": None if self.zone is None else vars(self.zone).copy(),
        }


NO_ROAD = Road()


def light_text(light: TrafficLight | None) -> str:
    """The text :func:`parse_light` reads back ("" for none)."""
    return "" if light is None else f"{light.position}:{light.red}:{light.green}:{light.offset}"


def zone_text(zone: SlowZone | None) -> str:
    """The text :func:`parse_zone` reads back ("" for none)."""
    return "" if zone is None else f"{zone.start}:{zone.end}:{zone.vmax}"


def parse_road(light: str, zone: str) -> Road | None:
    """The road the texts of ``--light`` and ``--slow-zone`` (or the dock's fields) give, not yet
    checked against a model; None when both are empty. Raises ParameterError ('light',
    'slow_zone')."""
    light, zone = (str(light or "").strip(), str(zone or "").strip())
    if not light and not zone:
        return None
    return Road(parse_light(light) if light else None, parse_zone(zone) if zone else None)


def parse_light(text: str) -> TrafficLight:
    """``CELL[:RED:GREEN[:OFFSET]]`` (steps; default red 30, green 60, offset 0)."""
    m = re.fullmatch(r"\s*(\d+)(?::(\d+):(\d+)(?::(\d+))?)?\s*", str(text))
    if not m:
        raise ParameterError("light", f"expected CELL[:RED:GREEN[:OFFSET]] in cells and steps, got {shown(text)}")
    cell, red, green, offset = m.groups()
    return TrafficLight(int(cell), int(red or 30), int(green or 60), int(offset or 0))


def parse_zone(text: str) -> SlowZone:
    """``START:END:VMAX``: cells START .. END-1 with a maximum speed VMAX."""
    m = re.fullmatch(r"\s*(\d+):(\d+):(\d+)\s*", str(text))
    if not m:
        raise ParameterError("slow_zone", f"expected START:END:VMAX (cells, cells, cells/step), got {shown(text)}")
    return SlowZone(*(int(g) for g in m.groups()))
