"""The road: a ring (the default) or an open road with its entry and exit, and its bottlenecks: a
traffic light, a slow zone, and on an open road an on-ramp.

- **Open road** (:class:`OpenEnds`): L cells, vehicles injected before cell 0 with probability
  ``alpha`` a step (at speed vmax, or the speed their gap allows: ``entry_speed``), leaving past
  cell L - 1, the exit blocked with probability 1 - ``beta`` a step; docs/conventions.md, "Open
  roads", has the step in full (engine.kernels.open runs it).
- **On-ramp** (:class:`OnRamp`, open roads only) cells [start, end): with probability ``rate`` a
  step a vehicle merges into the longest empty run of the section.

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
    OPEN_COLUMNS,
    OPEN_ENTRY_GAP,
    OPEN_RAMP_END,
    OPEN_RAMP_START,
    RATE_ALPHA,
    RATE_BETA,
    RATE_COLUMNS,
    RATE_RAMP,
    ROAD_COLUMNS,
    ROAD_GREEN,
    ROAD_LIGHT,
    ROAD_OFFSET,
    ROAD_RED,
    ROAD_ZONE_END,
    ROAD_ZONE_START,
    ROAD_ZONE_VMAX,
)
from engine.schema import (
    MAX_CELLS,
    MAX_STEPS,
    ParameterError,
    check_choice,
    check_int,
    check_probability,
    shown,
)

#: The speeds an entering vehicle may have (``OpenEnds.entry_speed``).
ENTRY_SPEEDS = ("vmax", "gap")
#: The kinds of road (``--road``).
BOUNDARIES = ("ring", "open")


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


def _unit(obj, name: str, parts) -> None:
    """Each of ``obj``'s ``parts`` a probability in [0, 1] (ParameterError ``name`` naming it)."""
    for part in parts:
        object.__setattr__(obj, part, check_probability(name if len(parts) == 1 else part, getattr(obj, part)))


@dataclass(frozen=True)
class OpenEnds:
    """The ends of an open road: entry probability ``alpha``, exit probability ``beta`` a step,
    and the speed of an entering vehicle (``vmax`` or ``gap``: min(vmax, its gap))."""

    alpha: float
    beta: float
    entry_speed: str = "vmax"

    def __post_init__(self):
        _unit(self, "alpha", ("alpha",))
        _unit(self, "beta", ("beta",))
        object.__setattr__(self, "entry_speed", check_choice("entry_speed", self.entry_speed, ENTRY_SPEEDS))


@dataclass(frozen=True)
class OnRamp:
    """An on-ramp over cells ``start`` .. ``end`` - 1 of an open road: a vehicle merges with
    probability ``rate`` a step."""

    start: int
    end: int
    rate: float

    def __post_init__(self):
        _bounded(self, "on_ramp", {"start": MAX_CELLS - 1, "end": MAX_CELLS})
        try:
            object.__setattr__(self, "rate", check_probability("on_ramp", self.rate))
        except ParameterError as exc:
            raise ParameterError("on_ramp", f"its rate {exc.reason}") from None


@dataclass(frozen=True)
class Road:
    """A ring with optional bottlenecks (a traffic light, a slow zone), or, with ``ends``, an
    open road (with optionally an on-ramp as well)."""

    light: TrafficLight | None = None
    zone: SlowZone | None = None
    ends: OpenEnds | None = None
    on_ramp: OnRamp | None = None

    @property
    def empty(self) -> bool:
        """A plain ring: no bottleneck, not open."""
        return self.light is None and self.zone is None and self.ends is None and self.on_ramp is None

    @property
    def open(self) -> bool:
        return self.ends is not None

    @property
    def boundary(self) -> str:
        return "open" if self.open else "ring"

    @property
    def bottlenecks(self) -> bool:
        """A light or a slow zone (what only some models take: ``Model.bottlenecks``)."""
        return self.light is not None or self.zone is not None

    def check(self, params) -> None:
        """Raise ParameterError ('light' or 'slow_zone') for what does not fit ``params`` on its
        ring; whether their model takes a bottleneck at all is engine.models.check_road's
        question (the one entry: it asks that first, then this)."""
        cells = params.cells
        if self.on_ramp is not None:
            r = self.on_ramp
            if not self.open:
                raise ParameterError("on_ramp", "needs an open road (--road open): on a ring it would add vehicles for ever")
            if not 0 <= r.start < r.end <= cells:
                raise ParameterError("on_ramp", f"must be cells START:END with 0 <= START < END <= {cells}, got {r.start}:{r.end}")
            if r.end - r.start < params.length:
                raise ParameterError("on_ramp", f"is shorter than a vehicle ({params.length} cells)")
        if self.open:
            if getattr(params, "ramp", None) is not None:
                raise ParameterError("ramp", "a p schedule and an open road do not go together")
            if self.zone is not None and self.zone.end <= self.zone.start:
                raise ParameterError("slow_zone", "on an open road it must not wrap: START < END")
            if cells < params.length:
                raise ParameterError("cells", f"an open road must hold a vehicle ({params.length} cells)")
        if self.bottlenecks:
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

    def open_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        """(int64[OPEN_COLUMNS], float64[RATE_COLUMNS]): the entry speed and the on-ramp, and the
        rates alpha, beta and the on-ramp's, as engine.kernels.open reads them."""
        ends = np.full(OPEN_COLUMNS, -1, np.int64)
        rates = np.zeros(RATE_COLUMNS, np.float64)
        if self.ends is not None:
            ends[OPEN_ENTRY_GAP] = ENTRY_SPEEDS.index(self.ends.entry_speed)
            rates[[RATE_ALPHA, RATE_BETA]] = (self.ends.alpha, self.ends.beta)
        if self.on_ramp is not None:
            ends[[OPEN_RAMP_START, OPEN_RAMP_END]] = (self.on_ramp.start, self.on_ramp.end)
            rates[RATE_RAMP] = self.on_ramp.rate
        return ends, rates

    def label(self) -> str:
        """A short description ("" for a plain ring), e.g. for a status bar."""
        parts = []
        if self.ends is not None:
            e = self.ends
            parts.append(f"open road (alpha {e.alpha:g}, beta {e.beta:g}" + (", entry at the gap's speed)" if e.entry_speed == "gap" else ")"))
        if self.on_ramp is not None:
            r = self.on_ramp
            parts.append(f"on-ramp {r.start}-{r.end - 1} at rate {r.rate:g}")
        if self.light is not None:
            lt = self.light
            parts.append(f"light at {lt.position} (red {lt.red}, green {lt.green})")
        if self.zone is not None:
            z = self.zone
            parts.append(f"slow zone {z.start}-{z.end - 1} at vmax {z.vmax}")
        return ", ".join(parts)

    def to_dict(self) -> dict:
        out = {
            "light": None if self.light is None else vars(self.light).copy(),
            "slow_zone": None if self.zone is None else vars(self.zone).copy(),
        }
        if self.open:  # (a ring's dict is as before 0.10: older readers read it)
            out["boundary"] = "open"
            out["ends"] = vars(self.ends).copy()
            out["on_ramp"] = None if self.on_ramp is None else vars(self.on_ramp).copy()
        return out


NO_ROAD = Road()


def light_text(light: TrafficLight | None) -> str:
    """The text :func:`parse_light` reads back ("" for none)."""
    return "" if light is None else f"{light.position}:{light.red}:{light.green}:{light.offset}"


def zone_text(zone: SlowZone | None) -> str:
    """The text :func:`parse_zone` reads back ("" for none)."""
    return "" if zone is None else f"{zone.start}:{zone.end}:{zone.vmax}"


def parse_road(
    light: str, zone: str, road: str = "ring", alpha=0.5, beta=0.5, entry_speed: str = "vmax", on_ramp: str = ""
) -> Road | None:
    """The road the texts of ``--light``, ``--slow-zone`` and ``--on-ramp`` and the values of
    ``--road``, ``--alpha``, ``--beta`` and ``--entry-speed`` (or the dock's fields) give, not yet
    checked against a model; None for a plain ring. The open road's values are read only for an
    open road. Raises ParameterError ('light', 'slow_zone', 'road', 'alpha', 'beta', 'entry_speed',
    'on_ramp')."""
    light, zone, ramp = (str(t or "").strip() for t in (light, zone, on_ramp))
    road = check_choice("road", road, BOUNDARIES)
    if road == "ring" and ramp:
        raise ParameterError("on_ramp", "needs an open road (--road open): on a ring it would add vehicles for ever")
    ends = OpenEnds(alpha, beta, entry_speed)  # (checked on a ring as well: a bad value is never silent)
    if road == "ring" and not light and not zone:
        return None
    ends = ends if road == "open" else None
    return Road(
        parse_light(light) if light else None,
        parse_zone(zone) if zone else None,
        ends,
        parse_on_ramp(ramp) if ramp else None,
    )


def on_ramp_text(ramp: OnRamp | None) -> str:
    """The text :func:`parse_on_ramp` reads back ("" for none)."""
    return "" if ramp is None else f"{ramp.start}:{ramp.end}:{ramp.rate:g}"


def parse_on_ramp(text: str) -> OnRamp:
    """``START:END:RATE``: cells START .. END-1, a merge with probability RATE a step."""
    m = re.fullmatch(r"\s*(\d+):(\d+):([0-9.eE+-]+)\s*", str(text))
    if not m:
        raise ParameterError("on_ramp", f"expected START:END:RATE (cells, cells, a probability), got {shown(text)}")
    try:
        rate = float(m.group(3))
    except ValueError:
        raise ParameterError("on_ramp", f"its rate must be a number in [0, 1], got {shown(m.group(3))}") from None
    return OnRamp(int(m.group(1)), int(m.group(2)), rate)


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
