"""The package as a wheel (issue 25): ``python -m build`` makes the sdist and, from the sdist, the
wheel (so the sdist holds what builds the wheel again); the wheel is installed with pip into a
fresh virtual environment outside the repository, and run from a folder outside it with no
PYTHONPATH: ``vdr-tca --version``, ``python -m engine``, a small sweep (its CSV byte for byte the
checkout's for the same command line) and ``python -m vdrgui --screenshot`` with its window icon.

The build copies the repository's files (git's tracked and new ones, not the ignored) to a
temporary folder first, so that it leaves nothing in the checkout. pip takes the dependencies
from the package index (its cache makes a second run faster). Slow: a fresh environment
compiles every kernel it runs (the first screenshot waits for the zoo's as the app's first start
does). All the tests of this file share the module's build and environment: one xdist group.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import time
import zipfile
from pathlib import Path

import pytest

import engine

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("wheel")]  # one build, one venv: one worker

ROOT = Path(__file__).resolve().parents[1]
NAME = "vdr_tca_explorer"
VERSION = engine.__version__
#: What the wheel installs besides its modules: data-files (pyproject.toml) -> the source.
DATA = {
    "share/applications/vdr-tca-explorer.desktop": "resources/vdr-tca-explorer.desktop",
    "share/icons/hicolor/scalable/apps/vdr-tca-explorer.svg": "resources/icons/vdr-tca-explorer.svg",
    **{
        f"share/vdr-tca-explorer/icons/vdr-tca-explorer-{n}.png": f"resources/icons/vdr-tca-explorer-{n}.png"
        for n in (64, 128, 256)
    },
}
#: A sweep small enough to compile and run in seconds, with a fixed seed.
SWEEP = ["sweep", "--densities", "0.1:0.5:3", "--cells", "200", "--steps", "100", "--transient", "20",
         "--seed", "7", "--threads", "1"]  # fmt: skip


def _repository_files() -> list[str]:
    """The repository's files as a clone would have them, plus the new ones not yet committed
    (git's tracked and untracked, never its ignored: no venv, caches, egg-info or results)."""
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT, capture_output=True, check=True,
    ).stdout  # fmt: skip
    return sorted({f for f in out.decode().split("\0") if f and (ROOT / f).is_file()})


def _clean_env(venv: Path | None = None) -> dict:
    """This process's environment without what would let the checkout in: no PYTHONPATH, no
    active venv, no user site; ``venv``'s bin first on PATH."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["PYTHONNOUSERSITE"] = "1"
    env["QT_QPA_PLATFORM"] = "offscreen"
    if venv is not None:
        env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return env


def _run(argv, cwd, env, timeout=900) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert done.returncode == 0, f"{argv}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done


def _own_installation() -> dict:
    """What installing the wheel into this (the checkout's) environment by mistake would change:
    the package's record and how it was installed (editable, from where), and its scripts. By
    content, not time: a reinstall of the same kind leaves them as they were."""
    from importlib import metadata

    try:
        dist = metadata.distribution("vdr-tca-explorer")
    except metadata.PackageNotFoundError:
        return {}
    seen = {name: dist.read_text(name) for name in ("RECORD", "direct_url.json")}
    for script in ("vdr-tca", "vdrgui"):
        path = Path(sys.prefix) / "bin" / script
        seen[script] = path.read_text() if path.is_file() else None
    return seen


@pytest.fixture(scope="module")
def before():
    """This (the checkout's) environment's installation of the package, before the build and the install."""
    return _own_installation()


@pytest.fixture(scope="module")
def built(tmp_path_factory, before):
    """(sdist, wheel): ``python -m build`` on a copy of the repository's files."""
    src, dist = tmp_path_factory.mktemp("source"), tmp_path_factory.mktemp("dist")
    for f in _repository_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    t = time.perf_counter()
    _run([sys.executable, "-m", "build", "--outdir", dist, src], cwd=dist, env=_clean_env())
    print(f"\npython -m build: {time.perf_counter() - t:.1f} s", file=sys.stderr)
    sdist, wheel = dist / f"{NAME}-{VERSION}.tar.gz", dist / f"{NAME}-{VERSION}-py3-none-any.whl"
    assert sorted(dist.iterdir()) == sorted([sdist, wheel])
    return sdist, wheel


@pytest.fixture(scope="module")
def installed(tmp_path_factory, built):
    """(the fresh venv, a working folder outside the repository) with the wheel installed."""
    venv, work = tmp_path_factory.mktemp("venv"), tmp_path_factory.mktemp("work")
    for folder in (venv, work):
        assert not folder.resolve().is_relative_to(ROOT)
    env = _clean_env()
    t = time.perf_counter()
    _run([sys.executable, "-m", "venv", "--clear", venv], cwd=work, env=env)
    _run(
        [venv / "bin" / "python", "-m", "pip", "install", "--disable-pip-version-check", "-q", built[1]],
        cwd=work,
        env=env,
    )
    print(f"\nfresh venv and pip install: {time.perf_counter() - t:.1f} s", file=sys.stderr)
    return venv, work


def test_the_wheel_holds_the_package_and_the_app_s_files_and_nothing_else(built):
    names = zipfile.ZipFile(built[1]).namelist()
    data = f"{NAME}-{VERSION}.data/data/"
    info = f"{NAME}-{VERSION}.dist-info/"
    modules = {n for n in names if n.split("/")[0] in ("engine", "vdrgui")}
    assert modules == {f for f in _repository_files() if f.split("/")[0] in ("engine", "vdrgui")}
    assert {n[len(data) :] for n in names if n.startswith(data)} == set(DATA)
    assert set(names) == modules | {n for n in names if n.startswith((data, info))}
    assert not [
        n for n in names if n.startswith(("tests/", "docs/", "benchmarks/", "scripts/", "resources/"))
    ]
    assert not [n for n in names if "__pycache__" in n or n.endswith((".pyc", ".nbi", ".nbc"))]
    wheel = zipfile.ZipFile(built[1])
    for installed_as, source in DATA.items():  # the very files of resources/: no copy to keep in step
        assert wheel.read(data + installed_as) == (ROOT / source).read_bytes(), installed_as
    entry_points = wheel.read(info + "entry_points.txt").decode()
    assert "vdr-tca = engine.cli:main" in entry_points and "vdrgui = vdrgui.app:main" in entry_points


def test_the_sdist_holds_what_builds_the_wheel_and_no_more(built):
    """``python -m build`` built the wheel from the unpacked sdist (above), so it holds all the
    wheel needs: the sources, the build's configuration and resources/; no tests, docs, scripts
    or benchmarks (MANIFEST.in)."""
    top = f"{NAME}-{VERSION}/"
    with tarfile.open(built[0]) as tar:
        names = {m.name[len(top) :] for m in tar.getmembers() if m.isfile()}
    sources = {f for f in _repository_files() if f.split("/")[0] in ("engine", "vdrgui")}
    made = {n for n in names if n.startswith(f"{NAME}.egg-info/")} | {
        "PKG-INFO",
        "setup.cfg",
    }  # by setuptools
    assert names == {"pyproject.toml", "README.md", "MANIFEST.in", *DATA.values(), *sources} | made


def test_the_commands_run_from_the_wheel_outside_the_repository(installed):
    venv, work = installed
    env = _clean_env(venv)
    where = _run(
        [venv / "bin" / "python", "-c", "import engine, vdrgui; print(engine.__file__, vdrgui.__file__)"],
        work,
        env,
    )
    for path in where.stdout.split():
        assert Path(path).resolve().is_relative_to(venv.resolve()), where.stdout  # not the checkout's
    version = _run([venv / "bin" / "vdr-tca", "--version"], work, env).stdout.split()
    assert version == ["vdr-tca", VERSION]
    assert _run([venv / "bin" / "python", "-m", "engine", "--version"], work, env).stdout.split() == version
    helps = [_run([*cmd, "sweep", "--help"], work, env).stdout for cmd in
             ([venv / "bin" / "vdr-tca"], [venv / "bin" / "python", "-m", "engine"])]  # fmt: skip
    assert helps[0] == helps[1] and helps[0].startswith("usage: vdr-tca sweep")


def test_a_sweep_from_the_wheel_is_the_checkout_s_byte_for_byte(installed, tmp_path, capsys):
    from engine.cli import main
    from engine.files.tables import CURVE_COLUMNS, LANE_COLUMNS, SWEEP_COLUMNS

    venv, work = installed
    _run([venv / "bin" / "vdr-tca", *SWEEP, "--out", "fd.csv"], work, _clean_env(venv))
    csv = (work / "fd.csv").read_text()
    assert csv.splitlines()[0].split(",") == [*SWEEP_COLUMNS, *CURVE_COLUMNS, *LANE_COLUMNS]
    assert len(csv.splitlines()) == 1 + 3
    assert json.loads((work / "fd.json").read_text())["version"] == VERSION
    assert main([*SWEEP, "--out", str(tmp_path / "fd.csv")]) == 0, capsys.readouterr().err
    assert csv == (tmp_path / "fd.csv").read_text()


def test_the_app_from_the_wheel_takes_a_screenshot_with_its_icon(installed):
    venv, work = installed
    env = _clean_env(venv)
    _run(
        [venv / "bin" / "python", "-m", "vdrgui", "--screenshot", "shot.png", "--report", "shot.json"],
        work,
        env,
    )
    png = (work / "shot.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000
    report = json.loads((work / "shot.json").read_text())
    assert [[n, n] for n in (64, 128, 256)] == [s for s in report["icon"] if s[0] in (64, 128, 256)], report[
        "icon"
    ]
    files = _run([venv / "bin" / "python", "-c", "from vdrgui.app import icon_files; print(*icon_files(), sep='\\n')"],
                 work, env).stdout.split()  # fmt: skip
    assert sorted(Path(f).name for f in files) == sorted(Path(s).name for s in DATA.values() if "icons" in s)
    assert all(Path(f).is_relative_to(venv.resolve()) for f in files), files
    entry = venv / "share" / "applications" / "vdr-tca-explorer.desktop"
    assert entry.read_bytes() == (ROOT / "resources" / "vdr-tca-explorer.desktop").read_bytes()


def test_the_checkout_s_environment_was_left_as_it_was(installed, before):
    assert _own_installation() == before
