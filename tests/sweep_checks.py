"""Helpers the backend tests share: two sweep results the same bit for bit, a free local port,
a command stopped by Ctrl-C."""

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np

from engine.measure.observables import SCALARS


def assert_same(a, b) -> None:
    """Every statistic (an open road's too), seed, class count and completion flag of two
    SweepResults equal (NaN where NaN)."""
    assert set(a.scalars) == set(b.scalars) >= set(SCALARS)
    for name in a.scalars:
        assert np.array_equal(a.scalars[name], b.scalars[name], equal_nan=True), name
    for name in ("seeds", "speed_counts", "space_gap_counts", "time_gap_counts", "completed"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def assert_ctrl_c_is_one_line(args, cwd, after: float = 3.0) -> None:
    """``vdr-tca ARGS`` (minutes of work) interrupted by SIGINT ``after`` s: exit 130, one line,
    no traceback, nothing written in ``cwd``."""
    script = os.path.join(os.path.dirname(sys.executable), "vdr-tca")
    proc = subprocess.Popen([script, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(after)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (proc.returncode, err)
    assert err.splitlines()[-1] == "vdr-tca: error: interrupted; no output written", err
    assert "Traceback" not in err and list(cwd.iterdir()) == []
