"""Closing the app: Ctrl-C in its terminal (SIGINT) closes it as the window's close does (workers
stopped and waited for, the layout saved), and a close that waits for a sweep's workers says so
with a busy cursor once the "Quit anyway?" box has gone."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from PySide6 import QtCore, QtWidgets

from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.spec import SweepSpec


def _threads(pid: int) -> set[str]:
    names = set()
    for task in Path(f"/proc/{pid}/task").glob("*/comm"):
        try:
            names.add(task.read_text().strip())
        except OSError:
            pass
    return names


def test_ctrl_c_in_the_terminal_closes_the_app_as_its_close_does(tmp_path):
    ini = tmp_path / "settings.ini"
    env = {**os.environ, "VDRGUI_SETTINGS": str(ini), "QT_QPA_PLATFORM": "offscreen"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "vdrgui", "--size", "900x700"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        end = time.monotonic() + 90
        while "vdr-live" not in _threads(proc.pid):  # the window is up and its engine started
            assert proc.poll() is None and time.monotonic() < end, "the app did not start"
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "vdrgui: interrupted: closing the window" in err
    assert "window" in ini.read_text()  # the layout was saved: the window's close ran


def test_a_close_that_waits_for_a_sweep_says_so_with_a_busy_cursor(qtbot, window):
    base = ModelParameters.create(400, vehicles=0, p0=0.5, p=0.2, seed=3)
    spec = SweepSpec(base, tuple(range(10, 400, 10)), Measurement(500, 20_000), replicas=4)
    asked, seen = [], {}
    window.confirm_close = lambda: asked.append(True) or True
    shutdown = window.sweep_controller.shutdown

    def watched():
        seen["message"] = window.statusBar().full_message()
        cursor = QtWidgets.QApplication.overrideCursor()
        seen["cursor"] = None if cursor is None else cursor.shape()
        shutdown()

    window.sweep_controller.shutdown = watched
    assert window.runs.start(spec, "fundamental", "long")
    qtbot.waitUntil(lambda: window.sweep_controller.computing)
    window.close()
    assert asked == [True]
    assert seen == {"message": "Stopping the sweep and closing…", "cursor": QtCore.Qt.CursorShape.WaitCursor}
    assert QtWidgets.QApplication.overrideCursor() is None  # given back
