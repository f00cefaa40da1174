"""What an experiment or a run produces: its kind, and the name of each kind of sweep.

A sweep is a fundamental diagram, distributions or order parameters; a paper figure may also be a
time-space diagram; a phase diagram is a sweep over every cell of a grid. The kind decides the
result tab a run fills, the panels a figure has and the ``kind`` recorded in presets and saved
sweeps. :class:`Kind` is a ``StrEnum``: files keep the plain names (``"fundamental"`` ...), and a
name read from a file compares equal to its member.

Imports nothing but the standard library.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Kind(enum.StrEnum):
    TIMESPACE = "timespace"
    FUNDAMENTAL = "fundamental"
    DISTRIBUTIONS = "distributions"
    ORDER = "order"
    PHASE = "phase"


@dataclass(frozen=True)
class Titles:
    """What a kind of sweep is called where it is chosen (the Sweep dock, the schema's ``kind``).
    The app's tab titles are its own (``vdrgui.window.docks.TABS``)."""

    choice: str


#: The kinds a sweep can be, in the order the docks and tabs show them.
SWEEP_KINDS = (Kind.FUNDAMENTAL, Kind.DISTRIBUTIONS, Kind.ORDER)

TITLES = {
    Kind.FUNDAMENTAL: Titles("Fundamental diagram"),
    Kind.DISTRIBUTIONS: Titles("Distributions"),
    Kind.ORDER: Titles("Order parameters"),
}
