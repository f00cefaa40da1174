"""``vdrgui``: open the main window; ``--screenshot`` for documentation and checks (docs/architecture.md, "GUI contract")."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

PROG = "vdrgui"
ICONS = Path(__file__).resolve().parent.parent / "resources" / "icons"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"{PROG}: error: {message}\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        allow_abbrev=False,
        description="VDR-TCA Explorer desktop app: opens the main window, which starts the paper's "
        "Fig. 2 run at 60 steps/s.",
        epilog="vdrgui figure NAME|--all|--list --out DIR draws the paper's figures headless "
        "(see vdrgui figure --help); vdrgui phase-figure SAVED.npz --out FILE.png a saved phase diagram.",
    )
    p.add_argument(
        "--preset",
        metavar="NAME",
        help="open with a paper figure's preset and start its runs (phase-p0-p: the Presets menu's phase diagram)",
    )
    p.add_argument(
        "--screenshot", metavar="PNG", help="save the whole window once the started work is done, then exit"
    )
    p.add_argument(
        "--run-steps", type=int, default=0, metavar="N", help="with --screenshot: run N live steps first"
    )
    p.add_argument(
        "--run-seconds",
        type=float,
        default=None,
        metavar="S",
        help="with --screenshot or --report: run live for S seconds of wall time first",
    )
    p.add_argument(
        "--rate",
        default=None,
        metavar="N|max",
        help="steps per second of the live run (the Speed box; 60 unless given), or max",
    )
    p.add_argument(
        "--report",
        metavar="JSON",
        help="write steps run, rate, screen and window geometry and every clipped widget, then exit",
    )
    p.add_argument(
        "--size",
        default=None,
        metavar="WxH",
        help="window size (default: 1280x800, or less to fit the screen)",
    )
    p.add_argument(
        "--view",
        choices=("inspector", "ring"),
        default=None,
        help="bring a dock to the front: the lattice inspector (the default) or the ring road",
    )
    p.add_argument(
        "--history-mb",
        type=int,
        default=64,
        metavar="MB",
        help="memory for the live diagram's history, which you can pan back through (64)",
    )
    return p


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or os.environ.get(
        "QT_QPA_PLATFORM", ""
    ) in ("offscreen", "minimal", "vnc")


def _parse_rate(text: str | None) -> tuple[bool, float | None]:
    """--rate: (given, steps per second or None for as fast as possible)."""
    if text is None:
        return False, None
    if text.strip().lower() == "max":
        return True, None
    value = float(text)  # ValueError: reported by the caller
    if not (math.isfinite(value) and 1 <= value <= 10_000_000):
        raise ValueError(text)
    return True, value


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "figure":
        if not _has_display():
            os.environ["QT_QPA_PLATFORM"] = "offscreen"
        from .figures import main as figure_main

        return figure_main(argv[1:])
    if argv and argv[0] == "phase-figure":
        if not _has_display():
            os.environ["QT_QPA_PLATFORM"] = "offscreen"
        from .figures import phase_main

        return phase_main(argv[1:])
    args = build_parser().parse_args(argv)
    if args.run_steps < 0:
        return _fail("--run-steps: must be an integer >= 0")
    if args.run_seconds is not None and not (0 < args.run_seconds <= 3600):
        return _fail("--run-seconds: must be a number of seconds above 0 and at most 3600")
    if args.run_seconds is not None and args.run_steps:
        return _fail("--run-seconds: give either --run-steps or --run-seconds, not both")
    try:
        rate_given, rate = _parse_rate(args.rate)
    except ValueError:
        return _fail(f"--rate: expected a number of steps per second from 1 to 10000000, or max; got {args.rate!r}")
    if not 1 <= args.history_mb <= 65536:
        return _fail("--history-mb: must be an integer from 1 to 65536")
    size = None
    if args.size is not None:
        try:
            size = tuple(int(v) for v in args.size.lower().split("x"))
            if len(size) != 2 or not all(200 <= v <= 16384 for v in size):
                raise ValueError
        except ValueError:
            return _fail(f"--size: expected WIDTHxHEIGHT, each from 200 to 16384 pixels; got {args.size!r}")
    unattended = bool(args.screenshot or args.report)
    for option, path in (("--screenshot", args.screenshot), ("--report", args.report)):
        if path is not None:  # writable, a file name (not '', not a folder): before any work
            from engine.cli import UsageError, check_outputs

            try:
                check_outputs([(option, path, False)])
            except UsageError as exc:
                return _fail(str(exc))
    if (args.run_steps or args.run_seconds is not None) and not unattended:
        return _fail("--run-steps/--run-seconds: only with --screenshot or --report")
    if unattended and not _has_display():
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    elif not _has_display():
        return _fail("no display found; set DISPLAY, or use --screenshot (runs offscreen)")

    from engine import experiments

    from .docks.phase import PRESET_NAME

    initial = None
    sweep_exp = None
    phase = args.preset == PRESET_NAME
    if args.preset and not phase:
        if args.preset not in experiments.EXPERIMENTS:
            return _fail(
                f"--preset: unknown figure {args.preset!r}; known: {', '.join(experiments.EXPERIMENTS)}, "
                f"{PRESET_NAME}"
            )
        exp = experiments.get(args.preset)
        if exp.sweep is not None:
            sweep_exp = exp
        else:
            from .workers.live import LiveConfig

            ts = exp.timespace[0]
            initial = LiveConfig(ts.params, ts.transient, road=ts.road)

    from PySide6 import QtCore, QtGui, QtWidgets

    from .plots.style import configure
    from .window.mainwindow import MainWindow

    configure()
    share_the_interpreter()
    _quiet_offscreen_notes()
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([PROG])
    app.setApplicationName("VDR-TCA Explorer")
    app.setOrganizationName("VDR-TCA")
    app.setDesktopFileName("vdr-tca-explorer")  # resources/vdr-tca-explorer.desktop
    app.setWindowIcon(application_icon())
    offscreen = QtGui.QGuiApplication.platformName() == "offscreen"
    if size is None and offscreen:
        size = (1280, 800)  # the offscreen screen is small; documentation shots use this size
    autorun = not unattended or args.run_seconds is not None
    win = MainWindow(autorun=autorun, initial=initial, history_mb=args.history_mb, size=size)
    if rate_given:
        win.set_rate(rate)
    if args.view == "ring":
        win.ring_dock.raise_()
    if args.preset and initial is not None and initial.params.ramp is not None:
        win.window_steps.setValue(initial.params.ramp.duration)
    interrupted = close_on_interrupt(app, win)
    if not unattended:
        win.show()
        win.runs.announce_compute()
        if sweep_exp is not None:
            win.runs.load_experiment(sweep_exp)
        elif phase:
            win.runs.load_phase_preset()
        code = app.exec()
        return 130 if interrupted() else code

    win.interactive = False
    win.show()
    result = {"code": 1}
    started = {"time": None, "target": None}

    def on_reset(_params):
        if sweep_exp is not None or phase or started["time"] is not None:
            return
        # From the reset's own step: a fast run may be far on by the time this slot runs.
        started["time"] = t0 = win.controller.buffer.reset_time
        started["clock"] = time.perf_counter()
        if args.run_seconds is not None:  # a precise timer: a coarse one may fire 5 % early
            timer = QtCore.QTimer(win)
            timer.setSingleShot(True)
            timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
            timer.timeout.connect(finish)
            timer.start(int(args.run_seconds * 1000))
        elif args.run_steps:
            started["target"] = t0 + args.run_steps
            win.controller.step(args.run_steps)
        else:
            QtCore.QTimer.singleShot(100, finish)

    def on_stepped(t):
        if started["target"] is not None and t >= started["target"]:
            started["target"] = None
            QtCore.QTimer.singleShot(100, finish)

    def finish():
        steps = win.controller.buffer.time - (started["time"] or 0)
        elapsed = time.perf_counter() - started["clock"] if "clock" in started else None  # a live run
        if args.run_seconds is not None:
            win.controller.pause()
        win.frames.refresh()
        app.processEvents()
        ok = True
        if args.screenshot and not win.grab().save(args.screenshot):
            sys.stderr.write(f"{PROG}: error: could not write {args.screenshot}\n")
            ok = False
        if args.report:
            from .report import window_report

            report = {
                "steps": int(steps),
                "time": int(win.controller.buffer.time),
                "seconds": None if elapsed is None else round(elapsed, 3),
                "rate": "max" if win.rate.currentData() is None else win.rate.currentData(),
                "rate_text": win.rate.currentText(),
                **window_report(win),
            }
            try:
                _write_json(args.report, report)
            except OSError as exc:
                sys.stderr.write(f"{PROG}: error: could not write {args.report}: {exc}\n")
                ok = False
        result["code"] = 0 if ok else 1
        win.close()
        app.quit()

    def give_up():
        sys.stderr.write(f"{PROG}: error: timed out before the screenshot\n")
        win.close()
        app.quit()

    def failed(_message=""):
        """The work failed (the window has written why to stderr): no screenshot, no report,
        exit 1 at once. Nobody is there to wait for."""
        if result.get("failed"):
            return
        result["failed"] = True
        result["code"] = 1
        win.close()
        app.quit()

    win.controller.reset_done.connect(on_reset)
    win.controller.stepped.connect(on_stepped)
    # After the window's own slots (show_failure writes the reason to stderr).
    win.controller.failed.connect(failed)
    win.sweep_controller.failed.connect(failed)
    if sweep_exp is not None or phase:  # the screenshot waits for all the sweep's points (cells)
        win.sweep_controller.finished.connect(lambda _result: QtCore.QTimer.singleShot(300, finish))
        started_work = win.runs.load_experiment(sweep_exp) if sweep_exp is not None else win.runs.load_phase_preset()
        if not started_work:  # the Compute setting refused: the reason is under its field
            sys.stderr.write(f"{PROG}: error: {win.sweep_dock.compute.refusal()}\n")
            win.close()
            interrupted()  # (the handler given back)
            return 1
    QtCore.QTimer.singleShot(600_000, give_up)
    app.exec()
    return 130 if interrupted() else result["code"]


def close_on_interrupt(app, win):
    """Ctrl-C in the terminal (SIGINT) closes the window as its close button does: workers
    stopped and waited for, the layout saved (a sweep computing asks first, as a close does).
    Qt's event loop runs no Python between events, so the signal also writes to a socket whose
    notifier wakes the loop (no polling). Returns a function to call once the loop has ended:
    whether SIGINT came (the previous handler is put back)."""
    import signal
    import socket

    from PySide6 import QtCore

    came = []
    reader, writer = socket.socketpair()
    for s in (reader, writer):
        s.setblocking(False)
    signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    notifier = QtCore.QSocketNotifier(reader.fileno(), QtCore.QSocketNotifier.Type.Read, app)

    def drain():
        try:
            reader.recv(64)
        except OSError:
            pass

    def interrupted(_signum, _frame):
        came.append(True)
        sys.stderr.write(f"{PROG}: interrupted: closing the window\n")
        QtCore.QTimer.singleShot(0, win.close)

    notifier.activated.connect(drain)
    previous = signal.signal(signal.SIGINT, interrupted)

    def came_and_undo() -> bool:
        """Whether SIGINT came; the handler and the socket are given back (the loop is over)."""
        signal.signal(signal.SIGINT, previous)
        signal.set_wakeup_fd(-1)
        notifier.setEnabled(False)
        reader.close()
        writer.close()
        return bool(came)

    return came_and_undo


def share_the_interpreter() -> None:
    """Workers run Python between their (GIL-free) kernel calls; a short switch interval lets the
    GUI thread take the GIL back within a millisecond instead of the default five."""
    sys.setswitchinterval(min(sys.getswitchinterval(), 0.001))


def _write_json(path: str, data: dict) -> None:
    from engine.outputs import AtomicOutputs

    with AtomicOutputs() as files:
        files.write_text(path, json.dumps(data, indent=1) + "\n")


#: What Qt's offscreen platform says whenever a dock is laid out: true and of no use to a user.
_OFFSCREEN_NOTE = "This plugin does not support propagateSizeHints()"


def _quiet_offscreen_notes():
    """Leave the offscreen platform's layout note out of stderr; every other message passes."""
    if os.environ.get("QT_QPA_PLATFORM") != "offscreen":
        return
    from PySide6 import QtCore

    previous = None

    def handler(mode, context, message):
        if message != _OFFSCREEN_NOTE:
            if previous is not None:
                previous(mode, context, message)
            else:
                sys.stderr.write(message + "\n")

    previous = QtCore.qInstallMessageHandler(handler)


def application_icon():
    """The window icon, from resources/icons (an empty icon if the folder is not there)."""
    from PySide6 import QtGui

    icon = QtGui.QIcon()
    for path in sorted(ICONS.glob("vdr-tca-explorer*.*")):
        icon.addFile(str(path))
    return icon


def _fail(message: str) -> int:
    sys.stderr.write(f"{PROG}: error: {message}\n")
    return 2


if __name__ == "__main__":
    sys.exit(main())
