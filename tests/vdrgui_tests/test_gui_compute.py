"""The Sweep dock's Compute setting (pytest-qt, offscreen): the app's sweeps on a Dask local
cluster or a scheduler give the threads' result and name where they ran; Check asks the scheduler
off the GUI thread and answers beside the field; a bad address is refused there; a lost worker is
said, not failed; the setting is kept in the settings; without Dask its choices are disabled."""

import json
import logging
import os
import select
import signal
import socket
import time
from pathlib import Path

import pytest
from distributed import Client, LocalCluster
from PySide6 import QtCore

from engine.compute import backends
from engine.files.saved import load_sweep
from engine.measure.measurement import Measurement
from engine.models import ModelParameters
from engine.sweep.runner import run_sweep
from engine.sweep.spec import Curve, SweepSpec
from tests.sweep_checks import assert_same as _assert_same
from tests.sweep_checks import free_port as _free_port
from vdrgui.docks import compute
from vdrgui.docks.sweep import SweepDock
from vdrgui.window.layout import open_settings

ROOT = Path(__file__).resolve().parents[2]
BASE = ModelParameters.create(100, vehicles=0, p0=0.5, p=0.2, seed=3)


def small_spec(steps=300, vehicles=(10, 30, 50, 70, 90)):
    curves = (Curve("p = 0.2", (("p", 0.2),)), Curve("p = 0.6", (("p", 0.6),)))
    return SweepSpec(BASE, vehicles, Measurement(50, steps), curves=curves)






def _choose(dock: SweepDock, kind: str, **fields) -> None:
    """Pick ``kind`` in the Compute choice and type the fields, as a person does."""
    dock.compute.form.set("compute", kind)
    for name, text in fields.items():
        widget = dock.compute.form.fields[name]
        widget.setText(str(text))
        widget.editingFinished.emit()


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(
        processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None,
        scheduler_kwargs=backends.QUIET_SCHEDULER, protocol="tcp", silence_logs=logging.ERROR,
    ) as c:  # fmt: skip
        yield c


def _sweep(qtbot, window, spec):
    assert window.runs.start(spec, "fundamental", "small")
    with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000) as got:
        pass
    return got.args[0]


def test_a_sweep_on_a_local_cluster_gives_the_threads_result_and_names_it(qtbot, window, tmp_path):
    dock = window.sweep_dock
    _choose(dock, "dask-local", local_workers=2)
    assert dock.compute.backend() == ("dask-local", 2)
    spec = small_spec()
    result = _sweep(qtbot, window, spec)
    _assert_same(run_sweep(spec, threads=2), result)
    assert result.backend == {"backend": "dask-local", "workers": 2, "threads": 2}
    assert "on a Dask local cluster, 2 workers" in dock.status.text()
    assert dock.status.text().startswith("done: 10 runs")
    # Its exports say where it ran: the CSV's sidecar, and a saved sweep re-opened.
    view = window.views["fundamental"]
    view.write_csv(tmp_path / "fd.csv")
    doc = json.loads((tmp_path / "fd.json").read_text())
    assert (doc["backend"], doc["workers"], doc["threads"]) == ("dask-local", 2, 2)
    view.write_sweep(tmp_path / "fd.npz")
    assert load_sweep(tmp_path / "fd.npz").backend == result.backend
    # And back on this computer's threads: the same numbers.
    _choose(dock, "threads")
    again = _sweep(qtbot, window, spec)
    _assert_same(result, again)
    assert again.backend["backend"] == "threads"
    assert f"on this computer, {again.backend['threads']} thread" in dock.status.text()


def test_check_shows_the_schedulers_workers_and_its_sweeps_give_the_same(qtbot, window, cluster):
    dock = window.sweep_dock
    _choose(dock, "dask-scheduler", scheduler_address=cluster.scheduler_address)
    assert dock.compute.check_row.isVisible() and not dock.compute.form.fields["local_workers"].isVisible()
    job = dock.compute.check_scheduler()
    assert job is not None and not dock.compute.check_button.isEnabled()  # the window goes on meanwhile
    qtbot.waitUntil(lambda: dock.compute.check_job is None, timeout=20_000)
    assert dock.compute.check_status.text() == "connected: 2 workers, 2 threads"
    assert dock.compute.form.errors["scheduler_address"].isHidden()
    assert dock.compute.dashboard.isHidden()  # no bokeh where it runs: no dashboard to link to
    assert dock.compute.check_button.isEnabled()
    spec = small_spec()
    result = _sweep(qtbot, window, spec)
    _assert_same(run_sweep(spec, threads=2), result)
    assert f"on Dask {cluster.scheduler_address}, 2 workers" in dock.status.text()
    with Client(cluster.scheduler_address, set_as_default=False) as c:  # left running
        assert len(c.nthreads()) == 2


def test_a_dashboard_is_a_link_beside_the_check(qtbot, monkeypatch):
    link = "http://127.0.0.1:8787/status"
    monkeypatch.setattr(
        backends, "check_scheduler",
        lambda address, timeout: {"address": address, "workers": 3, "threads": 6, "dashboard": link,
                                  "versions": "versions differ: numba 0.60 here, 0.59 there"},
    )  # fmt: skip
    dock = SweepDock()
    qtbot.addWidget(dock)
    dock.show()
    _choose(dock, "dask-scheduler", scheduler_address="tcp://10.0.0.5:8786")
    dock.compute.check_scheduler()
    qtbot.waitUntil(lambda: dock.compute.check_job is None, timeout=10_000)
    assert dock.compute.check_status.text() == "connected: 3 workers, 6 threads; versions differ: numba 0.60 here, 0.59 there"
    assert "c00000" in dock.compute.check_status.styleSheet()  # a mismatch is shown as a problem
    assert dock.compute.dashboard.isVisible() and f'href="{link}"' in dock.compute.dashboard.text()
    assert dock.compute.dashboard.openExternalLinks()


def test_a_bad_address_is_refused_beside_the_field(qtbot, window, monkeypatch):
    monkeypatch.setattr(backends, "SCHEDULER_TIMEOUT", 0.5)
    dock = window.sweep_dock
    error = dock.compute.form.errors["scheduler_address"]
    _choose(dock, "dask-scheduler", scheduler_address="localhost:8786")
    assert dock.compute.check_scheduler() is None  # refused at once, nothing asked
    assert error.isVisible()
    assert error.text() == "expected tcp://HOST:PORT (port 1 ... 65535), got 'localhost:8786'"
    # A sweep is not started either, and says why.
    assert window.runs.start(small_spec(), "fundamental", "refused") is False
    assert window.sweep_controller.job is None
    assert error.isVisible() and dock.status.text().startswith("not started")
    # A well-formed address nobody answers at: the reason, in red, once the check gives up.
    free = _free_port()
    _choose(dock, "dask-scheduler", scheduler_address=f"tcp://127.0.0.1:{free}")
    assert error.isHidden()
    dock.compute.check_scheduler()
    qtbot.waitUntil(lambda: dock.compute.check_job is None, timeout=10_000)
    assert error.isVisible() and "c00000" in error.styleSheet()
    assert error.text().startswith(f"cannot reach tcp://127.0.0.1:{free}: "), error.text()
    assert dock.compute.check_status.text() == ""


def test_a_sweep_on_a_scheduler_that_does_not_answer_fails_in_one_line(qtbot, window):
    offered = []
    window.offer_this_computer = lambda text: offered.append(text) or True
    free = _free_port()
    _choose(window.sweep_dock, "dask-scheduler", scheduler_address=f"tcp://127.0.0.1:{free}")
    failed = []
    window.sweep_controller.failed.connect(failed.append)
    assert window.runs.start(small_spec(), "fundamental", "nowhere")
    assert "connecting to tcp://127.0.0.1:" in window.sweep_dock.status.text()
    qtbot.waitUntil(lambda: bool(failed), timeout=30_000)  # the worker process waits 5 s for it
    assert failed[0].startswith(f"cannot reach tcp://127.0.0.1:{free}: ") and "\n" not in failed[0]
    assert window.sweep_dock.status.text().startswith(f"failed: cannot reach tcp://127.0.0.1:{free}")
    # The failure names the setting that made it, and offers this computer instead: taken, the
    # setting is this computer's threads (kept so), and the next sweep runs here.
    assert len(offered) == 1 and offered[0].startswith(f"The sweep failed: {failed[0]}.")
    assert f"Sweeps are set to run on the Dask scheduler at tcp://127.0.0.1:{free}" in offered[0]
    assert window.sweep_dock.compute.form.value("compute") == "threads"
    assert open_settings().value("compute/backend") == "threads"
    assert window.sweep_dock.compute.backend() == ("threads", None)


def test_a_scheduler_set_at_launch_that_cannot_be_reached_is_said_at_once(qtbot):
    """The setting is the machine's: a scheduler gone since the last session is found at launch,
    before any sweep fails, and this computer offered; declined, the setting stays."""
    from vdrgui.window.mainwindow import MainWindow

    free = _free_port()
    settings = open_settings()
    settings.setValue("compute/backend", "dask-scheduler")
    settings.setValue("compute/scheduler", f"tcp://127.0.0.1:{free}")
    settings.sync()
    win = MainWindow(autorun=False)
    qtbot.addWidget(win)
    offered = []
    win.offer_this_computer = lambda text: offered.append(text) or False
    win.show()
    win.runs.announce_compute()
    assert f"the Dask scheduler at tcp://127.0.0.1:{free}" in win.statusBar().full_message()
    qtbot.waitUntil(lambda: bool(offered), timeout=60_000)  # (the probe imports Dask in the background: slow on a loaded machine)
    assert offered[0].startswith(f"The scheduler cannot be reached: cannot reach tcp://127.0.0.1:{free}")
    assert "Run sweeps on this computer instead?" in offered[0]
    assert win.sweep_dock.compute.form.value("compute") == "dask-scheduler"  # declined: kept
    qtbot.waitUntil(lambda: win.sweep_dock.compute.check_job is None, timeout=60_000)
    win.close()


@pytest.mark.parametrize(
    "setting, args",
    [
        ({"backend": "dask-scheduler", "scheduler": "tcp://127.0.0.1:{free}"}, ["--preset", "fd-p-family"]),
        ({"backend": "dask-scheduler", "scheduler": "tcp://127.0.0.1:{free}"}, ["--preset", "phase-p0-p"]),
        ({"backend": "dask-local", "workers": "100000"}, ["--preset", "fd-p-family"]),
    ],
)
@pytest.mark.parametrize("mode", ["--screenshot", "--report"])
def test_an_unattended_run_whose_sweep_fails_exits_at_once(tmp_path, setting, args, mode):
    """Issue 21, item 19: the Compute setting on a scheduler nobody answers (or refused) made
    ``vdrgui --preset ... --screenshot`` print the error and never exit."""
    import subprocess
    import sys

    free = _free_port()
    ini = tmp_path / "settings.ini"
    ini.write_text("[compute]\n" + "".join(f"{k}={v.format(free=free)}\n" for k, v in setting.items()))
    env = {**os.environ, "VDRGUI_SETTINGS": str(ini), "QT_QPA_PLATFORM": "offscreen"}
    out = tmp_path / ("x.png" if mode == "--screenshot" else "r.json")
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "vdrgui", *args, mode, str(out)], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 1, proc.stderr
    assert time.perf_counter() - t0 < 60  # the 5 s connection timeout and the start-up, not 600 s
    lines = [line for line in proc.stderr.splitlines() if line.startswith("vdrgui: ")]
    assert len(lines) == 1 and lines[0].startswith("vdrgui: error: "), proc.stderr
    if setting["backend"] == "dask-scheduler":
        assert f"the Dask scheduler at tcp://127.0.0.1:{free}" in lines[0]
        assert '"This computer"' in lines[0]
    else:
        assert "the Compute setting (a Dask local cluster of 100000 workers) is refused" in lines[0]
    assert not out.exists()


def test_cancel_while_a_scheduler_is_being_reached_ends_at_once(qtbot, window):
    """A scheduler that takes the connection and never answers: reaching it cannot be
    interrupted (5 s), so Cancel ends the worker process after OPEN_CANCEL_WAIT instead of holding
    the window (and its close) up; nothing ran, nothing is lost."""
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(4)  # accepts connections (the kernel's backlog), never speaks
    try:
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        _choose(window.sweep_dock, "dask-scheduler", scheduler_address=address)
        returned = []
        window.sweep_controller.finished.connect(returned.append)
        assert window.runs.start(small_spec(), "fundamental", "silent")
        # The worker process is reaching it: its connection waits in the socket's backlog.
        qtbot.waitUntil(lambda: bool(select.select([silent], [], [], 0)[0]), timeout=60_000)
        t0 = time.monotonic()
        qtbot.mouseClick(window.sweep_dock.cancel_button, QtCore.Qt.MouseButton.LeftButton)
        qtbot.waitUntil(lambda: bool(returned), timeout=4_000)
        assert time.monotonic() - t0 < 3.0  # OPEN_CANCEL_WAIT (1 s) and the process's end
        assert not returned[0].completed.any()
        assert window.sweep_dock.status.text() == "cancelled at 0 % of the work: 0 of 10 runs kept (0 %)"  # not "connecting"
    finally:
        silent.close()


def test_a_lost_worker_is_said_and_the_sweep_completes_the_same(qtbot, window):
    spec = small_spec(steps=60_000, vehicles=(30, 40, 50, 60, 70, 80))
    with LocalCluster(
        processes=True, n_workers=2, threads_per_worker=1, dashboard_address=None, env=backends.WORKER_ENV,
        scheduler_kwargs=backends.QUIET_SCHEDULER, silence_logs=logging.ERROR,
    ) as cluster, Client(cluster, set_as_default=False) as client:  # fmt: skip
        pids = sorted(client.run(os.getpid).values())
        _choose(window.sweep_dock, "dask-scheduler", scheduler_address=cluster.scheduler_address)
        notices, killed = [], []
        window.sweep_controller.notice.connect(notices.append)
        assert window.runs.start(spec, "fundamental", "lossy")
        job = window.sweep_controller.job

        def kill_one(_job, _point):
            if not killed:  # the other bundles run or wait on both workers
                os.kill(pids[0], signal.SIGKILL)
                killed.append(1)

        job.partial.connect(kill_one, QtCore.Qt.ConnectionType.DirectConnection)  # in the job's thread
        with qtbot.waitSignal(window.sweep_controller.finished, timeout=120_000) as got:
            pass
    assert killed and notices == [backends.LOST_WORKER]
    # (the status bar's message is a timed one: read before the comparison's own sweep, seconds long)
    assert window.statusBar().full_message() == f"sweep: {backends.LOST_WORKER}"
    assert backends.LOST_WORKER in window.sweep_dock.status.text()
    _assert_same(run_sweep(spec, threads=2), got.args[0])


def test_the_setting_is_kept_in_the_settings_not_in_presets(qtbot):
    settings = open_settings()
    dock = SweepDock(settings=settings)
    qtbot.addWidget(dock)
    _choose(dock, "dask-scheduler", scheduler_address="tcp://10.1.2.3:8786")
    _choose(dock, "dask-scheduler", local_workers=5)
    settings.sync()
    again = SweepDock(settings=open_settings())
    qtbot.addWidget(again)
    assert again.compute.backend() == ("dask-scheduler", "tcp://10.1.2.3:8786")
    assert again.compute.form.value("local_workers") == "5"
    assert open_settings().value("compute/backend") == "dask-scheduler"


def test_without_dask_its_choices_are_disabled_with_the_install_hint(qtbot, monkeypatch):
    settings = open_settings()
    settings.setValue("compute/backend", "dask-local")  # kept from a machine that had it
    monkeypatch.setattr(compute, "dask_installed", lambda: False)
    dock = SweepDock(settings=settings)
    qtbot.addWidget(dock)
    dock.show()
    choice = dock.compute.form.fields["compute"]
    enabled = {choice.itemData(i): choice.model().item(i).isEnabled() for i in range(choice.count())}
    assert enabled == {"threads": True, "dask-local": False, "dask-scheduler": False}
    assert dock.compute.hint.isVisible() and backends.DASK_EXTRA in dock.compute.hint.text()
    # Issue 21, item 5: the command that works here (a bare pip may be another Python's, and the
    # package is not on the index under its name), and that a restart is needed.
    assert backends.DASK_EXTRA == f"{ROOT / 'scripts' / 'setup.sh'} --extras dask"
    assert "restart the app" in dock.compute.hint.text()
    tip = choice.itemData(choice.findData("dask-local"), QtCore.Qt.ItemDataRole.ToolTipRole)
    assert backends.DASK_EXTRA in tip and "restart" in tip
    assert dock.compute.backend() == ("threads", None)


def test_the_install_command_outside_a_checkout_is_this_pythons_pip(tmp_path, monkeypatch):
    import sys

    monkeypatch.setattr(backends, "__file__", str(tmp_path / "site-packages" / "engine" / "compute" / "backends.py"))
    assert backends.install_extra_command("dask") == f"{sys.executable} -m pip install 'vdr-tca-explorer[dask]'"
