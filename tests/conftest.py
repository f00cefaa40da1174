"""Shared test set-up: Qt runs offscreen, settings go to a temporary file, and no test may leave a
worker thread running (the napari-style dangling-thread check)."""

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402

# Under pytest-xdist (./test.sh: -n auto --dist loadgroup) every worker is a process of its own:
# the settings file and tmp_path are per test (below, and pytest's per-worker basetemp), Xvfb picks
# a free display (-displayfd), Dask clusters and schedulers listen on free ports, and Numba's
# cache is safe for processes that compile at once (it writes a unique temporary file and
# renames it into place; a lost entry is compiled again).
SHARED_SCOPES = ("module", "class", "package")


def pytest_collection_modifyitems(config, items):
    """The tests of a file that share a fixture built once per module (a Dask cluster, a long
    sweep of the paper, the display tests' Xvfb) run on one xdist worker, so that it is built
    once; every other test goes to whichever worker is free (``--dist loadgroup``)."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        defs = info.name2fixturedefs.values()
        if any(d and d[-1].scope in SHARED_SCOPES for d in defs):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


@pytest.fixture(autouse=True, scope="session")
def _configured_as_the_app():
    """pyqtgraph and the interpreter configured as the app's main does (vdrgui.plots.style, the switch
    interval), so that the window is tested as it runs."""
    from vdrgui.app import share_the_interpreter
    from vdrgui.plots.style import configure

    configure()
    share_the_interpreter()


@pytest.fixture(autouse=True)
def _isolated_settings(tmp_path, monkeypatch):
    monkeypatch.setenv("VDRGUI_SETTINGS", str(tmp_path / "settings.ini"))


@pytest.fixture(autouse=True)
def _no_unexpected_questions(monkeypatch):
    """A question nobody answers would hang an offscreen test: a test that expects one sets the
    window's confirm_* hook; any other fails the test (pytest-qt reports it)."""
    from PySide6 import QtWidgets

    def unexpected(_parent, title, text, *args, **kwargs):
        raise AssertionError(f"unexpected question: {title}: {text}")

    monkeypatch.setattr(QtWidgets.QMessageBox, "question", unexpected)


class StartedThreads:
    """The QThreads started during a test (``QtCore.QThread.start`` is watched)."""

    def __init__(self):
        self.threads = []

    def running(self) -> list[str]:
        """The names of those still running. A thread whose C++ object is gone was stopped and
        deleted with its parent."""
        import shiboken6

        return [t.objectName() for t in self.threads if shiboken6.isValid(t) and t.isRunning()]


@pytest.fixture(autouse=True)
def qthreads(request, monkeypatch):
    """Every QThread a GUI test starts; the test fails if one is still running at its end."""
    if "qtbot" not in request.fixturenames:
        yield None
        return
    from PySide6 import QtCore

    started, start = StartedThreads(), QtCore.QThread.start

    def watched_start(thread, *args, **kwargs):
        started.threads.append(thread)
        return start(thread, *args, **kwargs)

    monkeypatch.setattr(QtCore.QThread, "start", watched_start)
    yield started
    running = started.running()
    assert not running, f"test left QThreads running: {running}"


@pytest.fixture
def open_window(qtbot):
    """A function: a main window with the live model ``params``, reset and paused (closed
    afterwards). A test file wanting another model than ``window``'s makes its own ``window``
    with it."""
    from vdrgui.window.mainwindow import MainWindow
    from vdrgui.workers.live import LiveConfig

    opened = []

    def open_(params):
        win = MainWindow(autorun=False, initial=LiveConfig(params, 0))
        qtbot.addWidget(win)
        win.show()
        qtbot.waitSignal(win.controller.reset_done, timeout=60_000).wait()
        opened.append(win)
        return win

    yield open_
    for win in opened:
        win.close()


@pytest.fixture
def window(open_window):
    """A main window on a small ring (K = 100, N = 20), reset and paused; closed afterwards."""
    from engine.models import ModelParameters

    return open_window(ModelParameters.create(100, vehicles=20))
