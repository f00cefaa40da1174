"""``vdrgui``: open the main window; ``--screenshot`` for documentation and checks (DESIGN §5)."""

from __future__ import annotations

import argparse
import os
import sys

PROG = "vdrgui"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"{PROG}: error: {message}\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, allow_abbrev=False, description="VDR-TCA Explorer desktop app.")
    p.add_argument("--preset", metavar="NAME", help="open with a paper figure's preset and start its runs")
    p.add_argument(
        "--screenshot", metavar="PNG", help="save the whole window once the started work is done, then exit"
    )
    p.add_argument(
        "--run-steps", type=int, default=0, metavar="N", help="with --screenshot: run N live steps first"
    )
    p.add_argument(
        "--size", default="1280x800", metavar="WxH", help="window size for --screenshot (1280x800)"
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "figure":
        if not _has_display():
            os.environ["QT_QPA_PLATFORM"] = "offscreen"
        from .figures import main as figure_main

        return figure_main(argv[1:])
    args = build_parser().parse_args(argv)
    if args.run_steps < 0:
        return _fail("--run-steps: must be an integer >= 0")
    if not 1 <= args.history_mb <= 65536:
        return _fail("--history-mb: must be an integer from 1 to 65536")
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        return _fail(f"--size: expected WIDTHxHEIGHT, got {args.size!r}")
    if args.screenshot:
        folder = os.path.dirname(os.path.abspath(args.screenshot))
        if not os.path.isdir(folder):
            return _fail(f"--screenshot: folder does not exist: {folder}")
        if not _has_display():
            os.environ["QT_QPA_PLATFORM"] = "offscreen"
    elif not _has_display():
        return _fail("no display found; set DISPLAY, or use --screenshot (runs offscreen)")

    from engine import experiments

    initial = None
    sweep_exp = None
    if args.preset:
        if args.preset not in experiments.EXPERIMENTS:
            return _fail(
                f"--preset: unknown figure {args.preset!r}; known: {', '.join(experiments.EXPERIMENTS)}"
            )
        exp = experiments.get(args.preset)
        if exp.sweep is not None:
            sweep_exp = exp
        else:
            from .live import LiveConfig

            ts = exp.timespace[0]
            initial = LiveConfig(ts.params, ts.transient)

    from PySide6 import QtCore, QtWidgets

    from .mainwindow import MainWindow

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([PROG])
    app.setApplicationName("VDR-TCA Explorer")
    app.setOrganizationName("VDR-TCA")
    win = MainWindow(autorun=not args.screenshot, initial=initial, history_mb=args.history_mb)
    if args.preset and initial is not None and initial.params.ramp is not None:
        win.window_steps.setValue(initial.params.ramp.duration)
    if not args.screenshot:
        win.show()
        if sweep_exp is not None:
            win.load_experiment(sweep_exp)
        return app.exec()

    win.interactive = False
    win.resize(width, height)
    win.show()
    result = {"code": 1}
    target = {"time": None}

    def on_reset(_params):
        if sweep_exp is not None:
            return
        t0 = win.controller.buffer.time
        target["time"] = t0 + args.run_steps
        if args.run_steps:
            win.controller.step(args.run_steps)
        else:
            QtCore.QTimer.singleShot(100, grab)

    def on_stepped(t):
        if target["time"] is not None and args.run_steps and t >= target["time"]:
            target["time"] = None
            QtCore.QTimer.singleShot(100, grab)

    def grab():
        win.refresh()
        app.processEvents()
        ok = win.grab().save(args.screenshot)
        result["code"] = 0 if ok else 1
        if not ok:
            sys.stderr.write(f"{PROG}: error: could not write {args.screenshot}\n")
        win.close()
        app.quit()

    def give_up():
        sys.stderr.write(f"{PROG}: error: timed out before the screenshot\n")
        win.close()
        app.quit()

    win.controller.reset_done.connect(on_reset)
    win.controller.stepped.connect(on_stepped)
    if sweep_exp is not None:  # the figure's sweep runs; the screenshot waits for all its points
        win.load_experiment(sweep_exp)
        win.job.done.connect(lambda *_: QtCore.QTimer.singleShot(300, grab))
    QtCore.QTimer.singleShot(600_000, give_up)
    app.exec()
    return result["code"]


def _fail(message: str) -> int:
    sys.stderr.write(f"{PROG}: error: {message}\n")
    return 2


if __name__ == "__main__":
    sys.exit(main())
