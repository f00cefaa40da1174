"""GUI benchmark (offscreen): launch time (warm and cold Numba cache), live steps per second,
display frames per second and the longest event-loop stall, measured with a 1 ms QTimer probe
while the live run goes as fast as possible, and while a sweep runs.

Run:  QT_QPA_PLATFORM=offscreen .venv/bin/python benchmarks/bench_gui.py [--seconds S] [--detectors]
(--detectors: only the live runs with TCA+'s 14 detectors and tiles, beside the same runs without)
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
# The user's own settings are left alone; every window starts from the default layout (the ring
# road behind the inspector; see measure).
_SETTINGS = tempfile.mkdtemp(prefix="vdr-bench-")
os.environ["VDRGUI_SETTINGS"] = os.path.join(_SETTINGS, "settings.ini")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from PySide6 import QtCore, QtWidgets  # noqa: E402

from engine.models import ModelParameters  # noqa: E402
from vdrgui.app import share_the_interpreter  # noqa: E402
from vdrgui.window.mainwindow import MainWindow  # noqa: E402
from vdrgui.workers.live import LiveConfig  # noqa: E402


class StallProbe(QtCore.QObject):
    """Fires every millisecond; the longest gap between two firings is the worst stall."""

    def __init__(self):
        super().__init__()
        self.gaps: list[float] = []
        self.timer = QtCore.QTimer(self)
        self.timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
        self.timer.setInterval(1)
        self.timer.timeout.connect(self._tick)
        self.last = None
        self.worst = 0.0

    def start(self):
        self.last = time.perf_counter()
        self.worst = 0.0
        self.timer.start()

    def stop(self):
        self.timer.stop()

    def _tick(self):
        now = time.perf_counter()
        self.gaps.append(now - self.last)
        self.worst = max(self.worst, now - self.last)
        self.last = now


def wait(app, cond, timeout=60.0):
    t0 = time.perf_counter()
    while not cond():
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 10)
        if time.perf_counter() - t0 > timeout:
            raise TimeoutError


def _long_sweep():
    """The fd-p-family sweep with steps enough to outlast a measurement."""
    from dataclasses import replace

    from engine import experiments
    from engine.measure.measurement import Measurement

    return replace(experiments.get("fd-p-family").sweep, measurement=Measurement(1000, 100_000))


def measure(
    app, cells: int, density: float, seconds: float, rate=None, with_sweep=False, ring=False, detectors=False
) -> dict:
    """A live run (as fast as possible, or at ``rate`` steps/s), the diagram shown; with
    ``with_sweep`` a sweep runs on both cores at the same time; with ``ring`` the ring road's
    dock is in front of the inspector (both drawn at display rate: the diagram and the ring); with
    ``detectors`` TCA+'s 14 detectors (windows of 60 steps) and tiles of K/10 cells by 60 steps
    measure it."""
    params = ModelParameters.create(cells, density=density, p0=0.5, p=0.5, seed=1)
    if os.path.exists(os.environ["VDRGUI_SETTINGS"]):
        os.remove(os.environ["VDRGUI_SETTINGS"])  # the default layout, not the last window's
    win = MainWindow(autorun=False, initial=LiveConfig(params, 0))
    win.interactive = False  # unattended: no questions, errors on stderr
    win.resize(1280, 800)
    win.show()
    if ring:
        win.ring_dock.raise_()
    wait(app, lambda: win.controller.buffer.params is not None and win.controller.is_ready)
    if detectors:
        from engine.measure.detectors import DetectorSpec, parse_positions

        win.detectors.apply(DetectorSpec(parse_positions("evenly:14", cells), 60, (max(1, cells // 10), 60)))
        wait(app, lambda: win.detectors.spec is not None)
    win.controller.set_rate(rate)
    win.controller.run()
    wait(app, lambda: win.controller.buffer.time > 0)
    if with_sweep:
        win.runs.start(_long_sweep(), "fundamental", "bench")
        win.tabs.setCurrentIndex(0)  # back to the live diagram while the sweep runs
    settle = time.perf_counter() + 0.5  # the first frames after a reset allocate; measure after
    while time.perf_counter() < settle:
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 5)
    probe = StallProbe()
    probe.start()
    t_start, s_start, f_start = time.perf_counter(), win.controller.buffer.time, win.frames.drawn
    r_start = win.ring_dock.view.drawn
    end = t_start + seconds
    while time.perf_counter() < end:
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 5)
    wall = time.perf_counter() - t_start
    steps = win.controller.buffer.time - s_start
    probe.stop()
    gaps = sorted(probe.gaps)
    p99 = gaps[int(0.99 * (len(gaps) - 1))] * 1000 if gaps else float("nan")
    out = {
        "steps_per_s": steps / wall,
        "fps": (win.frames.drawn - f_start) / wall,
        "ring_fps": (win.ring_dock.view.drawn - r_start) / wall,
        "stall_ms": probe.worst * 1000,
        "p99_ms": p99,
    }
    win.close()
    return out


def measure_sweep(app, seconds: float) -> dict:
    """The longest GUI stall while a sweep runs on both cores and its curves fill in."""
    win = MainWindow(autorun=False)
    win.interactive = False  # unattended: no questions, errors on stderr
    win.resize(1280, 800)
    win.show()
    wait(app, lambda: win.controller.is_ready)
    win.runs.start(_long_sweep(), "fundamental", "bench")
    settle = time.perf_counter() + 0.5
    while time.perf_counter() < settle:
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 5)
    probe = StallProbe()
    probe.start()
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 5)
    probe.stop()
    points = int(win.sweep_controller.result.completed.sum())
    win.close()
    gaps = sorted(probe.gaps)
    return {
        "stall_ms": probe.worst * 1000,
        "p99_ms": gaps[int(0.99 * (len(gaps) - 1))] * 1000,
        "points": points,
    }


LAUNCH = """
import sys, time
from PySide6 import QtCore, QtWidgets
from vdrgui.app import share_the_interpreter
from vdrgui.window.mainwindow import MainWindow
share_the_interpreter()  # as vdrgui's main does
app = QtWidgets.QApplication(["vdrgui"])
win = MainWindow()
win.resize(1280, 800)
win.show()
app.processEvents()
print("shown", flush=True)
gaps, last = [0.0], [time.perf_counter()]
def tick():
    now = time.perf_counter()
    gaps.append(now - last[0])
    last[0] = now
timer = QtCore.QTimer()
timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
timer.timeout.connect(tick)
timer.start(1)
t0 = time.perf_counter()
while not win.controller.is_ready and time.perf_counter() - t0 < 120:
    app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 5)
print("compiled", flush=True)
print(f"stall {max(gaps)}", flush=True)
win.close()
"""


def measure_launch(cold: bool) -> dict:
    """Seconds from starting a fresh interpreter to the window shown, and to the engine ready;
    ``cold`` uses an empty Numba cache (the first launch ever, kernels compile in the background)."""
    import subprocess
    import tempfile

    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    with tempfile.TemporaryDirectory() as cache:
        if cold:
            env["NUMBA_CACHE_DIR"] = cache
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-c", LAUNCH],
            cwd=str(Path(__file__).resolve().parents[1]),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        times = {}
        for line in proc.stdout:
            key, _, value = line.strip().partition(" ")
            times[key] = float(value) if value else time.perf_counter() - t0
        proc.wait()
    return times


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--detectors", action="store_true", help="only the live runs with and without detectors")
    args = ap.parse_args()
    share_the_interpreter()  # as vdrgui's main does
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    print(f"offscreen Qt, {os.cpu_count()} cores; {args.seconds:g} s per case")
    if args.detectors:
        for cells, k, rate in ((300, 1 / 6, 60), (300, 1 / 6, None), (1000, 0.2, None), (100_000, 0.2, None)):
            for det in (False, True):
                r = measure(app, cells, k, args.seconds, rate=rate, detectors=det)
                print(
                    f"  K={cells:>6} k={k:.3f}, {'as fast as possible' if rate is None else f'{rate} steps/s'}, "
                    f"{'14 detectors + tiles' if det else 'no detectors'}: {r['steps_per_s']:>10,.0f} steps/s, "
                    f"{r['fps']:5.1f} frames/s, longest GUI stall {r['stall_ms']:6.1f} ms (99% of gaps "
                    f"< {r['p99_ms']:.1f} ms)"
                )
        return
    measure_launch(cold=False)  # fills the Numba cache if this checkout has never run
    for cold in (False, True):
        r = measure_launch(cold)
        print(
            f"  launch, {'cold (empty) Numba cache' if cold else 'warm Numba cache'}: window shown after "
            f"{r.get('shown', float('nan')):.2f} s, engine ready after {r.get('compiled', float('nan')):.2f} s, "
            f"longest GUI stall meanwhile {1000 * r.get('stall', float('nan')):.0f} ms"
        )
    for cells, k in ((300, 1 / 6), (1000, 0.2), (10_000, 0.2), (100_000, 0.2), (1_000_000, 0.2)):
        r = measure(app, cells, k, args.seconds)
        print(
            f"  K={cells:>6} k={k:.3f}, as fast as possible: {r['steps_per_s']:>10,.0f} steps/s, "
            f"{r['fps']:5.1f} frames/s, longest GUI stall {r['stall_ms']:6.1f} ms (99% of gaps "
            f"< {r['p99_ms']:.1f} ms)"
        )
    for cells, k in ((300, 1 / 6), (10_000, 0.2), (1_000_000, 0.2)):
        for ring in (False, True):
            r = measure(app, cells, k, args.seconds, rate=60 if cells == 300 else None, ring=ring)
            print(
                f"  K={cells:>7} {'at 60 steps/s' if cells == 300 else 'as fast as possible'}, ring road "
                f"{'shown' if ring else 'hidden'}: {r['steps_per_s']:>10,.0f} steps/s, diagram "
                f"{r['fps']:5.1f} frames/s, ring {r['ring_fps']:5.1f} frames/s, longest GUI stall "
                f"{r['stall_ms']:6.1f} ms (99% of gaps < {r['p99_ms']:.1f} ms)"
            )
    r = measure_sweep(app, args.seconds)
    print(
        f"  sweep running (fd-p-family, curves filling in): longest GUI stall {r['stall_ms']:.1f} ms "
        f"(99% of gaps < {r['p99_ms']:.1f} ms), {r['points']} points drawn"
    )
    r = measure(app, 1000, 0.2, args.seconds, with_sweep=True)
    print(
        f"  K=  1000 as fast as possible while the sweep runs: {r['steps_per_s']:>10,.0f} steps/s, "
        f"{r['fps']:5.1f} frames/s, longest GUI stall {r['stall_ms']:6.1f} ms (99% of gaps "
        f"< {r['p99_ms']:.1f} ms)"
    )
    r = measure(app, 300, 1 / 6, args.seconds, rate=60)
    print(
        f"  K=   300 at 60 steps/s: {r['steps_per_s']:.1f} steps/s, {r['fps']:.1f} frames/s, "
        f"longest GUI stall {r['stall_ms']:.1f} ms"
    )


if __name__ == "__main__":
    main()
