"""The time left of a long computation, from its progress reports: the one estimate the command
line (``vdr-tca sweep``, ``phase`` …) and the app's Sweep and Phase docks show.

The first reports come while the work starts (a worker process, a backend opening, kernels
loading, the first chunks of every thread): an estimate from the time since the start, or from
the first few per cent, was three times too long (27 s left for a sweep done in 8.8 s). So there
is none until the work has gone on for :attr:`TimeLeft.AFTER_S` seconds and
:attr:`TimeLeft.AFTER_WORK` of it since the first report; then it is the work left at the rate
measured since that report. The work is counted in vehicle-steps, so runs of different sizes
weigh what they cost.
"""

from __future__ import annotations


class TimeLeft:
    """Call with ``(now, done, total)`` (seconds on any clock, units of work): the seconds left,
    or None while the rate is not yet measured."""

    AFTER_S = 2.0
    AFTER_WORK = 0.05

    def __init__(self):
        self._first: tuple[float, float] | None = None  # (time, work done) of the first report

    def __call__(self, now: float, done: float, total: float) -> float | None:
        if self._first is None:
            self._first = (now, done)
        t1, done1 = self._first
        if total <= 0 or now - t1 < self.AFTER_S or (done - done1) / total < self.AFTER_WORK:
            return None
        return (total - done) * (now - t1) / (done - done1)
