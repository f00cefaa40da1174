"""What an experiment produces: its kind, and the names a person sees for each.

A sweep is a fundamental diagram, distributions or order parameters; a paper figure may also be a
time-space diagram. The kind decides the result tab a sweep fills, the panels a figure has and
the ``kind`` recorded in presets and saved sweeps. :class:`Kind` is a ``StrEnum``: files keep
the plain names (``"fundamental"`` ...), and a name read from a file compares equal to its member.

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


@dataclass(frozen=True)
class Titles:
    """What a kind is called: in the Sweep dock's choice, on its result tab, and on a narrow tab."""

    choice: str
    tab: str
    short: str


#: The kinds a sweep can be, in the order the docks and tabs show them.
SWEEP_KINDS = (Kind.FUNDAMENTAL, Kind.DISTRIBUTIONS, Kind.ORDER)

TITLES = {
    Kind.FUNDAMENTAL: Titles("Fundamental diagram", "Fundamental diagrams", "Fundamental"),
    Kind.DISTRIBUTIONS: Titles("Distributions", "Distributions", "Distributions"),
    Kind.ORDER: Titles("Order parameters", "Order parameters", "M1, M2"),
}
