"""``vdrgui``: open the main window; ``--screenshot`` for documentation and checks (docs/architecture.md, "GUI contract")."""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

PROG = "vdrgui"
#: The icon's files in a checkout (the one source); an installed wheel has them under share/.
ICONS = Path(__file__).resolve().parent.parent / "resources" / "icons"
#: The distribution whose installed files' record lists the icons of an installed wheel.
DISTRIBUTION = "vdr-tca-explorer"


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
        help="open with a paper figure's preset and start its runs (phase-p0-p, phase-tasep-open, phase-nasch-open: the "
        "Presets menu's phase diagrams)",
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


class _Refused(Exception):
    """An option refused: its message, after ``vdrgui: error:`` (exit code 2)."""


@dataclass(frozen=True)
class _Start:
    """What the window starts with: a live run (``initial``; None: the default), a sweep of a
    paper figure (``sweep``: the experiment) or the Presets menu's phase diagram (``phase``)."""

    initial: object = None
    sweep: object = None
    phase: str | None = None  # a phase diagram preset's name (vdrgui.docks.phase.PRESETS)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("figure", "phase-figure"):
        return _figures(argv[0], argv[1:])
    args = build_parser().parse_args(argv)
    try:
        rate_given, rate, size = _checked(args)
        start = _start_of(args.preset)
    except _Refused as exc:
        return _fail(str(exc))
    unattended = bool(args.screenshot or args.report)
    from PySide6 import QtGui

    app = _application()
    if size is None and QtGui.QGuiApplication.platformName() == "offscreen":
        size = (1280, 800)  # the offscreen screen is small; documentation shots use this size
    win = _window(args, start, size, autorun=not unattended or args.run_seconds is not None)
    if rate_given:
        win.set_rate(rate)
    interrupted = close_on_interrupt(app, win)
    if unattended:
        return _run_unattended(app, win, args, start, interrupted)
    win.show()
    win.runs.announce_compute()
    if start.sweep is not None:
        win.runs.load_experiment(start.sweep)
    elif start.phase:
        win.runs.load_phase_preset(start.phase)
    code = app.exec()
    return 130 if interrupted() else code


def _figures(command: str, argv: list[str]) -> int:
    """``vdrgui figure`` and ``vdrgui phase-figure`` (offscreen without a display)."""
    if not _has_display():
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    from . import figures

    return (figures.main if command == "figure" else figures.phase_main)(argv)


def _checked(args) -> tuple[bool, float | None, tuple[int, int] | None]:
    """The options checked before any work (``_Refused`` names the first refused): the rate
    (given, steps per second or None) and the window size (None: the default). Chooses the
    offscreen platform for an unattended run without a display."""
    if args.run_steps < 0:
        raise _Refused("--run-steps: must be an integer >= 0")
    if args.run_seconds is not None and not (0 < args.run_seconds <= 3600):
        raise _Refused("--run-seconds: must be a number of seconds above 0 and at most 3600")
    if args.run_seconds is not None and args.run_steps:
        raise _Refused("--run-seconds: give either --run-steps or --run-seconds, not both")
    try:
        rate_given, rate = _parse_rate(args.rate)
    except ValueError:
        raise _Refused(f"--rate: expected a number of steps per second from 1 to 10000000, or max; got {args.rate!r}") from None
    if not 1 <= args.history_mb <= 65536:
        raise _Refused("--history-mb: must be an integer from 1 to 65536")
    size = None
    if args.size is not None:
        try:
            size = tuple(int(v) for v in args.size.lower().split("x"))
            if len(size) != 2 or not all(200 <= v <= 16384 for v in size):
                raise ValueError
        except ValueError:
            raise _Refused(f"--size: expected WIDTHxHEIGHT, each from 200 to 16384 pixels; got {args.size!r}") from None
    unattended = bool(args.screenshot or args.report)
    for option, path in (("--screenshot", args.screenshot), ("--report", args.report)):
        if path is not None:  # writable, a file name (not '', not a folder): before any work
            from engine.cli.options import UsageError, check_outputs

            try:
                check_outputs([(option, path, False)])
            except UsageError as exc:
                raise _Refused(str(exc)) from None
    if (args.run_steps or args.run_seconds is not None) and not unattended:
        raise _Refused("--run-steps/--run-seconds: only with --screenshot or --report")
    if unattended and not _has_display():
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    elif not _has_display():
        raise _Refused("no display found; set DISPLAY, or use --screenshot (runs offscreen)")
    return rate_given, rate, size


def _start_of(preset: str | None) -> _Start:
    """What ``--preset`` starts: a paper figure's sweep or live run, or the phase diagram."""
    from engine import experiments

    from .docks.phase import PRESETS

    if preset is None:
        return _Start()
    if preset in PRESETS:
        return _Start(phase=preset)
    if preset not in experiments.EXPERIMENTS:
        raise _Refused(
            f"--preset: unknown figure {preset!r}; known: {', '.join(experiments.EXPERIMENTS)}, {', '.join(PRESETS)}"
        )
    exp = experiments.get(preset)
    if exp.sweep is not None:
        return _Start(sweep=exp)
    from .workers.live import LiveConfig

    ts = exp.timespace[0]
    return _Start(initial=LiveConfig(ts.params, ts.transient, road=ts.road))


def _application():
    """The QApplication, configured once (pyqtgraph, the interpreter, the offscreen notes)."""
    from PySide6 import QtWidgets

    from .plots.style import configure

    configure()
    share_the_interpreter()
    _quiet_offscreen_notes()
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([PROG])
    app.setApplicationName("VDR-TCA Explorer")
    app.setOrganizationName("VDR-TCA")
    app.setDesktopFileName("vdr-tca-explorer")  # resources/vdr-tca-explorer.desktop
    app.setWindowIcon(application_icon())
    return app


def _window(args, start: _Start, size, autorun: bool):
    from .window.mainwindow import MainWindow

    win = MainWindow(autorun=autorun, initial=start.initial, history_mb=args.history_mb, size=size)
    if args.view == "ring":
        win.ring_dock.raise_()
    if start.initial is not None and start.initial.params.ramp is not None:
        win.window_steps.setValue(start.initial.params.ramp.duration)
    return win


def _run_unattended(app, win, args, start: _Start, interrupted) -> int:
    """--screenshot / --report: the window driven by :class:`~vdrgui.unattended.Unattended`."""
    from .unattended import Unattended

    sweep = start.sweep is not None or start.phase is not None  # the screenshot waits for all its points (cells)
    run = Unattended(
        app, win, screenshot=args.screenshot, report=args.report, run_steps=args.run_steps,
        run_seconds=args.run_seconds, sweep=sweep,
    )  # fmt: skip
    win.show()
    if sweep:
        started = (
            win.runs.load_experiment(start.sweep) if start.sweep is not None else win.runs.load_phase_preset(start.phase)
        )
        if not started:  # the Compute setting refused: the reason is under its field
            sys.stderr.write(f"{PROG}: error: {win.sweep_dock.compute.refusal()}\n")
            win.close()
            interrupted()  # (the handler given back)
            return 1
    app.exec()
    return 130 if interrupted() else run.code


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


def _quiet_offscreen_notes():
    """Leave the offscreen platform's layout note out of stderr; every other message passes."""
    if os.environ.get("QT_QPA_PLATFORM") != "offscreen":
        return
    from .figures import quiet_offscreen_notes

    quiet_offscreen_notes()


def icon_files() -> list[Path]:
    """The window icon's files (SVG and PNGs): a checkout's resources/icons, else those an
    installed wheel put under share/ (pyproject.toml's data-files), found through the files
    its installation recorded, wherever its prefix is (a venv, ``--user``, /usr/local).
    Empty when neither is there."""
    found = sorted(ICONS.glob("vdr-tca-explorer*.*"))
    if found:
        return found
    from importlib import metadata

    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return []
    files = (Path(dist.locate_file(f)).resolve() for f in dist.files or () if "share" in f.parts)
    return sorted(
        (p for p in files if p.name.startswith("vdr-tca-explorer") and p.suffix in (".png", ".svg") and p.is_file()),
        key=lambda p: p.name,
    )


def application_icon():
    """The window icon, from :func:`icon_files` (an empty icon if there are none)."""
    from PySide6 import QtGui

    icon = QtGui.QIcon()
    for path in icon_files():
        icon.addFile(str(path))
    return icon


def _fail(message: str) -> int:
    sys.stderr.write(f"{PROG}: error: {message}\n")
    return 2


if __name__ == "__main__":
    sys.exit(main())
