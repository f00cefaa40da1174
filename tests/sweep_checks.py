"""Helpers the backend tests share: two sweep results the same bit for bit, a free local port."""

import socket

import numpy as np

from engine.measure.observables import SCALARS


def assert_same(a, b) -> None:
    """Every statistic, seed, class count and completion flag of two SweepResults equal (NaN
    where NaN)."""
    for name in SCALARS:
        assert np.array_equal(a.scalars[name], b.scalars[name], equal_nan=True), name
    for name in ("seeds", "speed_counts", "space_gap_counts", "time_gap_counts", "completed"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
