"""The app on a real X display (Xvfb, the xcb platform, not offscreen), as a user meets it: the
window fits the screen, no text is cut, the Speed box is the rate run. ``pytest -m display``.

Each test starts its own Xvfb at the screen size it checks and runs the app in a subprocess
(Qt chooses its platform once per process; the rest of the suite runs offscreen).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.display

HERE = Path(__file__).resolve().parents[1]  # tests/
VDRGUI = [sys.executable, "-m", "vdrgui"]
#: Rates are measured over 3 s of wall time on a shared 2-core machine; the target is 10 %.
RATE_TOLERANCE = 0.10


@pytest.fixture(scope="module", params=["1366x768", "1920x1080"])
def screen(request):
    yield from _xvfb(request.param)


@pytest.fixture(scope="module")
def small_screen():
    yield from _xvfb("1024x700")


def _xvfb(size: str):
    if shutil.which("Xvfb") is None:
        pytest.fail("Xvfb is missing: ./test.sh installs it (Debian package xvfb)")
    read, write = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", f"{size}x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        pytest.fail(f"Xvfb did not start at {size}")
    try:
        yield {"display": f":{number}", "size": tuple(int(v) for v in size.split("x"))}
    finally:
        proc.terminate()
        proc.wait(10)


def _env(screen, tmp_path) -> dict:
    env = dict(os.environ)
    env.update(DISPLAY=screen["display"], QT_QPA_PLATFORM="xcb", VDRGUI_SETTINGS=str(tmp_path / "s.ini"))
    env.pop("WAYLAND_DISPLAY", None)
    return env


def _report(screen, tmp_path, *args) -> dict:
    report = tmp_path / "report.json"
    proc = subprocess.run(
        [*VDRGUI, "--screenshot", str(tmp_path / "shot.png"), "--report", str(report), *args],
        env=_env(screen, tmp_path),
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "", proc.stderr
    return json.loads(report.read_text())


def _drive(screen, tmp_path, task) -> dict:
    proc = subprocess.run(
        [sys.executable, str(HERE / "display_driver.py"), task],
        env=_env(screen, tmp_path),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def _fits(window: dict, available: dict) -> bool:
    return (
        window["x"] >= available["x"]
        and window["y"] >= available["y"]
        and window["x"] + window["width"] <= available["x"] + available["width"]
        and window["y"] + window["height"] <= available["y"] + available["height"]
    )


@pytest.mark.parametrize("rate", [30, 60])
def test_launch_fits_the_screen_cuts_no_text_and_runs_at_the_rate_shown(screen, tmp_path, rate):
    r = _report(screen, tmp_path, "--run-seconds", "3", "--rate", str(rate))
    assert r["platform"] == "xcb"
    assert (r["screen"]["width"], r["screen"]["height"]) == screen["size"]
    assert _fits(r["window"], r["available"]), r
    assert r["clipped"] == []
    assert r["rate"] == rate
    measured = r["steps"] / r["seconds"]
    assert abs(measured - rate) <= RATE_TOLERANCE * rate, r


def test_the_rate_holds_after_any_sequence_of_speed_changes(screen, tmp_path):
    if screen["size"] != (1366, 768):
        pytest.skip("the rates do not depend on the screen: measured once")
    for row in _drive(screen, tmp_path, "rates")["rates"]:
        selected, measured = row["selected"], row["measured"]
        assert abs(measured - selected) <= RATE_TOLERANCE * selected, row


def test_every_dock_and_tab_cuts_no_text(screen, tmp_path):
    seen = _drive(screen, tmp_path, "views")
    assert _fits(seen["window"], seen["available"])
    assert {k: v for k, v in seen["clipped"].items() if v} == {}


def test_a_small_screen_gets_a_window_that_fits_with_every_control_reachable(small_screen, tmp_path):
    r = _report(small_screen, tmp_path)
    assert _fits(r["window"], r["available"]), r
    seen = _drive(small_screen, tmp_path, "views")
    assert _fits(seen["window"], seen["available"])
    assert {k: v for k, v in seen["clipped"].items() if v} == {}


def test_a_saved_layout_larger_than_the_screen_is_not_restored_as_is(small_screen, tmp_path):
    env = _env(small_screen, tmp_path)
    # A layout saved at 1900 x 1050 on a large screen, then opened on the small one.
    code = (
        "from PySide6 import QtWidgets; from vdrgui.window.mainwindow import MainWindow;"
        "app = QtWidgets.QApplication([]); w = MainWindow(autorun=False, size=(1900, 1050)); w.show();"
        "app.processEvents(); w.close()"
    )
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=120)
    assert "window" in (tmp_path / "s.ini").read_text()  # the large layout was saved
    r = _report(small_screen, tmp_path)
    assert _fits(r["window"], r["available"]), r


def test_the_wheel_scrolls_the_sweep_dock_and_changes_none_of_its_inputs(screen, tmp_path):
    """Item 1 of issue 21: the X server's wheel (xdotool) over the Sweep dock's drop-downs (the
    Initial condition and the lowest one in view at the top) at the screen's size scrolls the dock
    and leaves every value as it was (Initial condition random, Time-gap pairing pre)."""
    if screen["size"] != (1366, 768):
        pytest.skip("the dock must scroll: checked at 1366x768, where it does")
    if shutil.which("xdotool") is None:
        pytest.fail("xdotool is missing: ./test.sh installs it (Debian package xdotool)")
    seen = _drive(screen, tmp_path, "wheel")
    assert seen["maximum"] > 0, "the Sweep dock does not scroll at 1366x768: nothing was checked"
    for one in seen["passes"]:
        assert one["under"][0] == f"sweep_{one['start']}", one  # the wheel began over the drop-down
        assert one["bottom"] > one["top"] and one["end"] < one["bottom"], one  # the dock scrolled
    assert seen["changed"] == {}
    assert seen["values"]["sweep_init"] == "random" and seen["values"]["sweep_time_gap"] == "pre"


def test_the_note_under_a_family_over_models_is_shown_whole(screen, tmp_path):
    seen = _drive(screen, tmp_path, "notes")
    assert "STCA p = 0.1" in seen["text"]
    assert seen["height"] >= seen["needed"], seen  # a wrapped label in a dock was squeezed
    assert seen["clipped"] == []


def test_an_open_road_is_chosen_run_and_refused_as_a_user_does_it(screen, tmp_path):
    """Issue 24 on a real display: the Road choice, alpha and beta typed, Reset, the run and a
    change of speed, a bad alpha refused under its field; no text cut in any dock."""
    r = _drive(screen, tmp_path, "open_road")
    assert r["rows_shown"] and r["clipped_dock"] == []
    assert r["road"]["boundary"] == "open" and r["road"]["ends"]["alpha"] == 0.3 and r["road"]["ends"]["beta"] == 0.9
    assert r["crossed"][0] > 0 and r["crossed"][0] - r["crossed"][1] == r["on_road"]  # vehicles came and went
    selected = r["selected"]
    if selected is not None:  # (a rate, not "as fast as possible")
        assert abs(r["measured"] - selected) <= RATE_TOLERANCE * selected, r
    assert r["ring_title"] == "Open road"
    assert {k: v for k, v in r["clipped"].items() if v} == {}
    assert "[0, 1]" in r["alpha_refused"] and not r["reset_after_refusal"] and r["clipped_refusal"] == []
