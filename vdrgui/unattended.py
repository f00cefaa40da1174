"""``vdrgui --screenshot`` / ``--report``: the window run without anybody at it, then closed.

:class:`Unattended` waits for the work started (a live reset, then ``--run-steps`` steps or
``--run-seconds`` of running; or every point of a preset's sweep or phase diagram), saves the
window's picture and writes the report, and closes the window. Errors go to stderr (the window is
not interactive); a failure of the work ends the run at once with exit code 1.
"""

from __future__ import annotations

import json
import sys
import time

from PySide6 import QtCore

PROG = "vdrgui"
#: The run gives up after this long (a sweep that never finishes).
GIVE_UP_MS = 600_000


class Unattended(QtCore.QObject):
    """Drives ``win`` for an unattended run. ``screenshot``, ``report``: the files asked for
    (None: not asked); ``run_steps``, ``run_seconds``: the live run before (0 and None: none);
    ``sweep``: a sweep or phase diagram is started (the screenshot waits for all its points).
    :attr:`code` is the exit code once the application's loop has ended."""

    def __init__(self, app, win, *, screenshot=None, report=None, run_steps=0, run_seconds=None, sweep=False):
        super().__init__(win)
        self.app, self.win = app, win
        self.screenshot, self.report = screenshot, report
        self.run_steps, self.run_seconds, self.sweep = run_steps, run_seconds, sweep
        self.code = 1
        self.failed = False
        self.started: float | None = None  # the live step the run was measured from
        self.clock: float | None = None  # its wall-clock time (a live run)
        self.target: int | None = None  # the step --run-steps waits for
        win.interactive = False
        win.controller.reset_done.connect(self._reset)
        win.controller.stepped.connect(self._stepped)
        # After the window's own slots (show_failure writes the reason to stderr).
        win.controller.failed.connect(self._failed)
        win.sweep_controller.failed.connect(self._failed)
        if sweep:
            win.sweep_controller.finished.connect(lambda _result: QtCore.QTimer.singleShot(300, self.finish))
        QtCore.QTimer.singleShot(GIVE_UP_MS, self._give_up)

    def _reset(self, _params):
        if self.sweep or self.started is not None:
            return
        # From the reset's own step: a fast run may be far on by the time this slot runs.
        self.started = t0 = self.win.controller.buffer.reset_time
        self.clock = time.perf_counter()
        if self.run_seconds is not None:  # a precise timer: a coarse one may fire 5 % early
            timer = QtCore.QTimer(self.win)
            timer.setSingleShot(True)
            timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
            timer.timeout.connect(self.finish)
            timer.start(int(self.run_seconds * 1000))
        elif self.run_steps:
            self.target = t0 + self.run_steps
            self.win.controller.step(self.run_steps)
        else:
            QtCore.QTimer.singleShot(100, self.finish)

    def _stepped(self, t):
        if self.target is not None and t >= self.target:
            self.target = None
            QtCore.QTimer.singleShot(100, self.finish)

    def finish(self):
        """The work is done: the screenshot and the report, then the window closes."""
        win = self.win
        steps = win.controller.buffer.time - (self.started or 0)
        elapsed = None if self.clock is None else time.perf_counter() - self.clock  # a live run
        if self.run_seconds is not None:
            win.controller.pause()
        win.frames.refresh()
        self.app.processEvents()
        ok = True
        if self.screenshot and not win.grab().save(self.screenshot):
            sys.stderr.write(f"{PROG}: error: could not write {self.screenshot}\n")
            ok = False
        if self.report and not self._write_report(steps, elapsed):
            ok = False
        self.code = 0 if ok else 1
        self._close()

    def _write_report(self, steps: int, elapsed: float | None) -> bool:
        from .report import window_report

        win = self.win
        rate = win.rate.currentData()
        report = {
            "steps": int(steps),
            "time": int(win.controller.buffer.time),
            "seconds": None if elapsed is None else round(elapsed, 3),
            "rate": "max" if rate is None else rate,
            "rate_text": win.rate.currentText(),
            **window_report(win),
        }
        try:
            write_json(self.report, report)
        except OSError as exc:
            sys.stderr.write(f"{PROG}: error: could not write {self.report}: {exc}\n")
            return False
        return True

    def _give_up(self):
        sys.stderr.write(f"{PROG}: error: timed out before the screenshot\n")
        self._close()

    def _failed(self, _message=""):
        """The work failed (the window has written why to stderr): no screenshot, no report,
        exit 1 at once. Nobody is there to wait for."""
        if self.failed:
            return
        self.failed = True
        self.code = 1
        self._close()

    def _close(self):
        self.win.close()
        self.app.quit()


def write_json(path: str, data: dict) -> None:
    from engine.files.atomic import AtomicOutputs

    with AtomicOutputs() as files:
        files.write_text(path, json.dumps(data, indent=1) + "\n")
