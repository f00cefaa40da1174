"""How a run is measured: :class:`Measurement` (the transient, the measured window, the M2
segments, the time-gap pairing) and the default number of M2 segments of a ring.

Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from engine.schema import MEASUREMENT, ParameterError

_M = MEASUREMENT


def m2_segments(cells: int) -> int:
    """L, the number of M2 segments for a ring of ``cells`` cells when none is given (the live
    readout, a sweep or run without ``--segments``): the paper's 10 when it divides K, else the
    largest divisor of K below 10. The one place this default is decided."""
    return max(d for d in range(1, 11) if cells % d == 0)


@dataclass(frozen=True)
class Measurement:
    """How a run is measured: discard ``transient`` steps, then measure ``steps`` steps.

    Attributes
    ----------
    transient : int
        T0, steps discarded before measuring.
    steps : int
        T_sim, measured steps (every observable is taken after R4 of each of them).
    segments : int or None
        L, the number of equal segments for M2; must divide K. None (not given): the ring's,
        :func:`m2_segments` (:meth:`for_ring`; a sweep, a phase diagram and a run decide it so).
    time_gap : {'pre', 'post'}
        Pairing of the time gap: ``pre`` = gap before the move / new speed (default), ``post`` =
        gap after the move / new speed.
    distributions : bool
        Accumulate the joint (speed, gap) counts behind the speed spread, every space-gap and
        time-gap statistic and the distributions (default). ``False`` measures only flow, mean
        speed, stopped fraction, M1 and M2 -- about twice as fast on small rings, where the
        counting costs as much as the rules -- and leaves the others NaN.
    """

    transient: int = _M["transient"].default
    steps: int = _M["steps"].default
    segments: int = _M["segments"].default
    time_gap: str = _M["time_gap"].default
    distributions: bool = _M["distributions"].default

    def __post_init__(self):
        for name in ("transient", "steps", "segments", "time_gap", "distributions"):
            if name == "segments" and self.segments is None:
                continue
            object.__setattr__(self, name, _M[name].check(getattr(self, name)))

    def for_ring(self, cells: int) -> Measurement:
        """This measurement with its M2 segments decided for a ring of ``cells`` cells: the L
        given, else :func:`m2_segments` (which fits every ring)."""
        return self if self.segments is not None else replace(self, segments=m2_segments(cells))

    def check(self, params) -> None:
        """Raise :class:`ParameterError` if this measurement does not fit ``params`` (an L that
        was given and does not divide K; an L not given fits every ring)."""
        if self.segments is not None and params.cells % self.segments:
            raise ParameterError(
                "segments",
                f"the number of cells ({params.cells}) must be divisible by the number of "
                f"M2 segments ({self.segments})",
            )
