"""Shared test set-up: Qt runs offscreen, settings go to a temporary file, and no test may leave a
worker thread running (the napari-style dangling-thread check)."""

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _isolated_settings(tmp_path, monkeypatch):
    monkeypatch.setenv("VDRGUI_SETTINGS", str(tmp_path / "settings.ini"))


@pytest.fixture(autouse=True)
def _no_dangling_threads(request):
    yield
    if "qtbot" not in request.fixturenames:
        return
    from vdrgui import live

    running = [t.objectName() for t in list(live.THREADS) if t.isRunning()]
    assert not running, f"test left QThreads running: {running}"
