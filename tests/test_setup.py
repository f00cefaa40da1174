"""scripts/setup.sh and the desktop entry.

setup.sh runs at every ./run.sh: on a complete machine it must call apt-get never (a check that
fails at random made it run apt-get update + install on about half the launches) and pip only when
something relevant changed. These tests run it against this machine and the real venv (VDR_VENV
or .venv, which ./test.sh has just set up) with stand-ins for apt-get and sudo first on PATH that
only log their calls; the stamp logic itself runs against a throwaway venv whose python fakes
pip, so that nothing here reinstalls into, or breaks, the real venv.
"""

import os
import re
import shutil
import stat
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SETUP = ROOT / "scripts" / "setup.sh"
VENV = Path(os.environ.get("VDR_VENV") or ROOT / ".venv")
STAMP_NAME = ".vdr-setup-stamp"
XCB_CURSOR = "libxcb-cursor.so.0"  # provided by the Debian package libxcb-cursor0

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="setup.sh is for Debian/Ubuntu"),
    pytest.mark.skipif(not (VENV / "bin" / "python").exists(), reason=f"no venv at {VENV}"),
]


def _write_script(path: Path, text: str) -> Path:
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return path


@pytest.fixture
def stubs(tmp_path):
    """A directory of stand-ins (apt-get, sudo, id) and the log apt-get and sudo write to."""
    bindir = tmp_path / "stubs"
    bindir.mkdir()
    log = tmp_path / "apt.log"
    log.touch()
    _write_script(
        bindir / "apt-get",
        '#!/bin/sh\necho "apt-get $* [DEBIAN_FRONTEND=${DEBIAN_FRONTEND:-}]" >> "$STUB_LOG"\n',
    )
    _write_script(bindir / "sudo", '#!/bin/sh\necho "sudo $*" >> "$STUB_LOG"\nexec "$@"\n')
    return bindir, log


def _fake_uid(bindir: Path, uid: int) -> None:
    """Make `id -u` answer uid (setup.sh uses sudo when it is not 0)."""
    real_id = shutil.which("id")
    _write_script(
        bindir / "id", f'#!/bin/sh\n[ "$1" = -u ] && {{ echo {uid}; exit 0; }}\nexec {real_id} "$@"\n'
    )


def _run(args=(), *, path: str, log: Path, env_extra=None, check=True) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("VDR_VENV", "PYTHON", "DEBIAN_FRONTEND")}
    env.update(PATH=path, STUB_LOG=str(log), VDR_VENV=str(VENV))
    env.update(env_extra or {})
    proc = subprocess.run([str(SETUP), *args], env=env, capture_output=True, text=True, timeout=600, cwd=ROOT)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def _calls(log: Path) -> list[str]:
    return log.read_text().splitlines()


def _stamp_state(venv: Path):
    st = (venv / STAMP_NAME).stat()
    return st.st_ino, st.st_mtime_ns, (venv / STAMP_NAME).read_bytes()


def _real_ldconfig() -> str:
    exe = shutil.which("ldconfig") or next(
        (p for p in ("/sbin/ldconfig", "/usr/sbin/ldconfig") if os.access(p, os.X_OK)), None
    )
    if exe is None:
        pytest.skip("no ldconfig on this machine")
    return exe


def test_complete_machine_no_apt_and_no_reinstall(stubs):
    bindir, log = stubs
    path = f"{bindir}{os.pathsep}{os.environ['PATH']}"
    # In CI ./test.sh has just run `setup.sh --test`, so this does nothing; elsewhere it may
    # install once (what ./test.sh would do).
    _run(["--test"], path=path, log=log)
    before = _stamp_state(VENV)
    for i in range(40):
        proc = _run(["--test"] if i % 2 else [], path=path, log=log)
        assert "installing" not in proc.stderr, proc.stderr
    assert _calls(log) == []
    assert _stamp_state(VENV) == before


@pytest.mark.parametrize("uid", [0, 1000], ids=["root", "user"])
def test_missing_library_installed_once(stubs, tmp_path, uid):
    bindir, log = stubs
    _fake_uid(bindir, uid)
    listing = subprocess.run([_real_ldconfig(), "-p"], capture_output=True, text=True, check=True).stdout
    assert XCB_CURSOR in listing, "this machine lacks libxcb-cursor: run ./test.sh first"
    path = f"{bindir}{os.pathsep}{os.environ['PATH']}"
    _run(["--test"], path=path, log=log)  # the stamp is current (not part of what is tested)
    before = _stamp_state(VENV)
    lacking = tmp_path / "ldconfig.out"
    lacking.write_text("".join(ln for ln in listing.splitlines(True) if XCB_CURSOR not in ln))
    _write_script(bindir / "ldconfig", f'#!/bin/sh\ncat "{lacking}"\n')

    proc = _run([], path=path, log=log)
    apt = [c for c in _calls(log) if c.startswith("apt-get")]
    assert apt == [
        "apt-get update -qq [DEBIAN_FRONTEND=]",
        "apt-get install -y -qq --no-install-recommends libxcb-cursor0 [DEBIAN_FRONTEND=noninteractive]",
    ]
    sudo = [c for c in _calls(log) if c.startswith("sudo")]
    if uid == 0:
        assert sudo == []
    else:
        assert sudo == [
            "sudo apt-get update -qq",
            "sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "
            "libxcb-cursor0",
        ]
    assert "setup: installing system packages: libxcb-cursor0" in proc.stderr
    # the stand-in installed nothing, and setup.sh says so
    assert "still missing after apt-get install: libxcb-cursor0" in proc.stderr
    assert _stamp_state(VENV) == before


def test_no_linker_cache_falls_back_to_the_library_directories(stubs):
    bindir, log = stubs
    _write_script(bindir / "ldconfig", "#!/bin/sh\nexit 1\n")  # no cache: prints nothing, fails
    path = f"{bindir}{os.pathsep}{os.environ['PATH']}"
    for _ in range(3):
        _run([], path=path, log=log)
    assert _calls(log) == []


def _path_without(tmp_path: Path, program: str) -> str:
    """A directory of links to every program on PATH but one."""
    farm = tmp_path / "farm"
    farm.mkdir()
    for d in os.environ["PATH"].split(os.pathsep):
        try:
            entries = list(os.scandir(d))
        except OSError:
            continue
        for e in entries:
            target = farm / e.name
            if e.name == program or target.exists() or target.is_symlink():
                continue
            if e.is_file() and os.access(e.path, os.X_OK):
                target.symlink_to(e.path)
    return str(farm)


@pytest.mark.parametrize(
    "program, package", [("Xvfb", "xvfb"), ("rsvg-convert", "librsvg2-bin"), ("chromium", "chromium")]
)
def test_test_programs_are_installed_for_the_tests_only(stubs, tmp_path, program, package):
    # Xvfb for the display suite, the SVG renderers for tests/vdrgui_tests/test_svg_export.py.
    bindir, log = stubs
    path = f"{bindir}{os.pathsep}{_path_without(tmp_path, program)}"
    _run(["--test"], path=f"{bindir}{os.pathsep}{os.environ['PATH']}", log=log)  # stamp current
    log.write_text("")
    for _ in range(3):
        _run([], path=path, log=log)  # what ./run.sh does: no test programs wanted
    assert _calls(log) == []
    proc = _run(["--test"], path=path, log=log)
    assert _calls(log) == [
        "apt-get update -qq [DEBIAN_FRONTEND=]",
        f"apt-get install -y -qq --no-install-recommends {package} [DEBIAN_FRONTEND=noninteractive]",
    ]
    assert f"setup: installing system packages: {package} (apt-get; usually" in proc.stderr


# --- The stamp: a throwaway venv whose python fakes pip and runs everything else for real -------

FAKE_PYTHON = """#!/bin/bash
# stands in for a venv's python: pip is logged (and fails when FAKE_PIP_FAIL is set), an install
# leaves a dist-info behind; anything else runs in the real venv's python
venv="$(cd "$(dirname "$0")/.." && pwd)"
if [ "$1" = -m ] && [ "$2" = pip ]; then
  [ "$3" = --version ] && exit 0
  echo "pip ${*:3}" >> "$PIP_LOG"
  [ -n "${FAKE_PIP_FAIL:-}" ] && { echo "ERROR: no network" >&2; exit 1; }
  mkdir -p "$venv/lib/python3.11/site-packages/fake_dep-1.0.dist-info"
  touch "$venv/bin/vdrgui"
  exit 0
fi
exec "$REAL_PYTHON" "$@"
"""

FAKE_BASE_PYTHON = """#!/bin/bash
# stands in for the python that makes venvs: `-m venv [--clear] DIR`
echo "venv ${*:3}" >> "$PIP_LOG"
dir="${!#}"
[ "$3" = --clear ] && rm -rf "$dir"
mkdir -p "$dir/bin"
echo "home = /nowhere" > "$dir/pyvenv.cfg"
cp "$FAKE_PYTHON_SRC" "$dir/bin/python"
"""


@pytest.fixture
def fake_venv(tmp_path, stubs):
    bindir, log = stubs
    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    (venv / "pyvenv.cfg").write_text("home = /nowhere\n")
    src = _write_script(tmp_path / "fake-python", FAKE_PYTHON)
    shutil.copy(src, venv / "bin" / "python")
    base = _write_script(tmp_path / "fake-base-python", FAKE_BASE_PYTHON)
    pip_log = tmp_path / "pip.log"
    pip_log.touch()
    env = {
        "VDR_VENV": str(venv),
        "PYTHON": str(base),
        "PIP_LOG": str(pip_log),
        "REAL_PYTHON": str(VENV / "bin" / "python"),
        "FAKE_PYTHON_SRC": str(src),
    }
    path = f"{bindir}{os.pathsep}{os.environ['PATH']}"

    def run(*args, check=True, **extra):
        pip_log.write_text("")
        proc = _run(args, path=path, log=log, env_extra={**env, **extra}, check=check)
        return proc, _calls(pip_log)

    yield venv, run
    assert _calls(log) == []  # no apt-get in any of it


def test_a_first_install_says_what_it_installs_and_how_long_it_takes(fake_venv):
    _venv, run = fake_venv
    proc, _pip = run()
    said = proc.stderr
    for name in ("numpy", "numba", "PySide6-Essentials", "pyqtgraph", "imageio", "pillow"):
        assert name in said.split("first install)", 1)[1].splitlines()[0], said  # pyproject's, named
    assert "usually 30 s to 2 min the first time" in said
    assert re.search(r"setup: installed in \d+ s; checking", said) and re.search(r"setup: done in \d+ s", said)
    assert run()[0].stderr == ""  # and then nothing


def test_stamp_reinstalls_only_when_needed(fake_venv):
    venv, run = fake_venv
    plain = f"pip install -q --disable-pip-version-check -e {ROOT}"
    with_test = f"{plain}[test]"

    proc, pip = run()
    assert pip == [plain] and "first install" in proc.stderr
    stamp = (venv / STAMP_NAME).read_text()
    assert "\nextras \n" in stamp and f"file {venv}/bin/vdrgui\n" in stamp
    assert run()[1] == []

    proc, pip = run("--test")  # a --test set-up after a plain one installs the test extra
    assert pip == [with_test] and "[test] extra is not installed yet" in proc.stderr
    for args in [(), ("--test",), (), ("--test",)]:  # and then neither reinstalls
        assert run(*args)[1] == []

    # a file the install left is gone: repaired, keeping the test extra
    shutil.rmtree(venv / "lib" / "python3.11" / "site-packages" / "fake_dep-1.0.dist-info")
    proc, pip = run()
    assert pip == [with_test] and "fake_dep-1.0.dist-info is gone" in proc.stderr
    assert run()[1] == []

    # pyproject.toml (or the path, or the python) changed: the key no longer matches
    text = (venv / STAMP_NAME).read_text()
    (venv / STAMP_NAME).write_text(text.replace("\nkey ", "\nkey 0"))
    proc, pip = run()
    assert pip == [with_test] and "changed" in proc.stderr
    assert run("--test")[1] == []


def test_extras_are_installed_when_asked_and_kept(fake_venv):
    """``--extras dask`` (or VDR_EXTRAS=dask ./run.sh): the command the app's Compute hint names
    for this installation."""
    venv, run = fake_venv
    plain = f"pip install -q --disable-pip-version-check -e {ROOT}"
    assert run()[1] == [plain]
    proc, pip = run("--extras", "dask")
    assert pip == [f"{plain}[dask]"] and "[dask] extra is not installed yet" in proc.stderr
    assert "\nextras dask\n" in (venv / STAMP_NAME).read_text()
    assert run()[1] == [] and run("--extras", "dask")[1] == []  # kept; asked again: nothing to do
    assert run(VDR_EXTRAS="dask")[1] == []
    assert run("--test")[1] == [f"{plain}[dask,test]"]  # the test tools beside it
    assert run("--extras=cluster", VDR_EXTRAS="dask")[1] == [f"{plain}[cluster,dask,test]"]
    for args, extra in ((("--extras", "dsak"), {}), ((), {"VDR_EXTRAS": "nope"})):
        proc, pip = run(*args, check=False, **extra)
        assert proc.returncode == 2 and pip == [] and "setup: unknown extra" in proc.stderr
        assert "dask" in proc.stderr and "cluster" in proc.stderr  # the known ones named
    proc, _pip = run("--extras", check=False)
    assert proc.returncode == 2 and "usage: scripts/setup.sh [--test] [--extras LIST]" in proc.stderr


def test_failed_install_is_retried(fake_venv):
    venv, run = fake_venv
    proc, pip = run(check=False, FAKE_PIP_FAIL="1")
    assert proc.returncode != 0 and "no network" in proc.stderr and "pip install failed" in proc.stderr
    assert not (venv / STAMP_NAME).exists()
    proc, pip = run()
    assert len(pip) == 1 and (venv / STAMP_NAME).exists()


def test_venv_whose_python_is_gone_is_made_anew(fake_venv):
    venv, run = fake_venv
    run("--test")
    (venv / "bin" / "python").unlink()
    (venv / "bin" / "python").symlink_to(venv / "no-such-python")  # its base interpreter removed
    proc, pip = run()
    assert pip == [f"venv --clear {venv}", f"pip install -q --disable-pip-version-check -e {ROOT}"]
    assert "does not run: making the venv anew" in proc.stderr
    assert run()[1] == []


# --- Icon and desktop entry ---------------------------------------------------------------------

ICONS = ROOT / "resources" / "icons"


def test_icon_files():
    root = ET.parse(ICONS / "vdr-tca-explorer.svg").getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg" and root.get("viewBox") == "0 0 256 256"
    for size in (64, 128, 256):
        data = (ICONS / f"vdr-tca-explorer-{size}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        width, height, depth, colour = struct.unpack(">IIBB", data[16:26])
        assert (width, height, depth, colour) == (size, size, 8, 6)  # 8-bit RGBA


def _desktop_exec_argv(value: str) -> list[str]:
    """The argv of an Exec value (Desktop Entry spec 1.4: string escapes, then quoting)."""
    s = value.replace("\\\\", "\x00").replace("\\s", " ").replace("\x00", "\\")
    argv, cur, quoted, i = [], "", False, 0
    while i < len(s):
        c = s[i]
        if quoted and c == "\\":
            cur, i = cur + s[i + 1], i + 2
            continue
        if c == '"':
            quoted = not quoted
        elif c == " " and not quoted:
            argv.append(cur)
            cur = ""
        else:
            cur += c
        i += 1
    return [*argv, cur.replace("%%", "%")]


@pytest.mark.parametrize("venv_name", ["venv", 'odd $venv "q" 100%'])
def test_install_desktop_entry(tmp_path, venv_name):
    venv = tmp_path / venv_name
    (venv / "bin").mkdir(parents=True)
    _write_script(venv / "bin" / "vdrgui", "#!/bin/sh\n")
    data = tmp_path / "share"
    env = {**os.environ, "XDG_DATA_HOME": str(data), "VDR_VENV": str(venv)}
    script = ROOT / "scripts" / "install-desktop-entry.sh"
    subprocess.run([str(script)], env=env, check=True, capture_output=True, timeout=60)

    entry = data / "applications" / "vdr-tca-explorer.desktop"
    fields = dict(ln.split("=", 1) for ln in entry.read_text().splitlines() if "=" in ln)
    assert fields["Name"] == "VDR-TCA Explorer" and fields["Categories"] == "Science;Education;"
    assert _desktop_exec_argv(fields["Exec"]) == [str(venv / "bin" / "vdrgui")]
    icon = Path(fields["Icon"])
    assert icon.is_absolute() and icon.read_bytes() == (ICONS / "vdr-tca-explorer-256.png").read_bytes()
    for size in (64, 128):
        assert (data / "icons" / "hicolor" / f"{size}x{size}" / "apps" / "vdr-tca-explorer.png").exists()
    assert (data / "icons" / "hicolor" / "scalable" / "apps" / "vdr-tca-explorer.svg").exists()
    validate = shutil.which("desktop-file-validate")
    if validate:
        res = subprocess.run([validate, str(entry)], capture_output=True, text=True)
        assert res.returncode == 0, res.stdout + res.stderr

    subprocess.run([str(script), "--uninstall"], env=env, check=True, capture_output=True, timeout=60)
    assert not entry.exists() and not icon.exists()
