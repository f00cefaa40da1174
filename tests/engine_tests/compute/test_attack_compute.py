"""Attacks on where and how much a run computes (issue 21, items 9-11, 13-15 and the grid's
estimate): ``--local-cluster`` bounded by this machine, ``--scheduler`` against loopback servers
that are not Dask schedulers (each case bounded in time: a hang fails, never waits), ``vdr-tca
cluster``'s options, the video and local-measurement memory budgets checked before any work, a
full disk, and kills mid-write (no partial file under a final name).

Only loopback servers this file starts are ever connected to (the workplace forbids other
traffic): an unroutable address is imitated by a loopback listener whose queue is full (its
connects time out, as to a host that drops them)."""

import contextlib
import errno
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from engine import cli, schema
from engine.compute import backends
from engine.schema import COMPUTE, ParameterError, local_worker_limit

ROOT = Path(__file__).resolve().parents[3]
SWEEP = ["sweep", "--cells", "100", "--densities", "0.1,0.2", "--transient", "0", "--steps", "20"]
#: Seconds a scheduler has to answer in these tests (the command line's 5 s, shortened).
WAIT = 1.0
#: Seconds any case may take before it counts as a hang.
BOUND = 15.0


def _bounded(call, bound=BOUND):
    """``call()`` in a thread; a failure of the test if it has not returned within ``bound``."""
    box = {}

    def target():
        try:
            box["value"] = call()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t0 = time.monotonic()
    t.start()
    t.join(bound)
    assert not t.is_alive(), f"still running after {bound} s"
    if "error" in box:
        raise box["error"]
    return box["value"], time.monotonic() - t0


def _cli(argv, capsys):
    (code, elapsed) = _bounded(lambda: cli.main(argv))
    err = capsys.readouterr().err
    return code, err, elapsed


def _one_line_refusal(code, err, option):
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith(f"vdr-tca: error: {option}: "), err
    assert "Traceback" not in err


# -- --local-cluster ------------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["1000", "1e3", "-1", "0", "junk", "1.5", "", "9" * 400, "nan", "inf"])
def test_local_cluster_beyond_the_machine_or_junk_is_refused_before_any_worker(value, tmp_path, capsys):
    code, err, elapsed = _cli([*SWEEP, "--local-cluster", value, "--out", str(tmp_path / "a.csv")], capsys)
    _one_line_refusal(code, err, "--local-cluster")
    assert elapsed < 5 and not any(tmp_path.iterdir())
    limit, _why = local_worker_limit()
    assert f"[1, {limit}]" in err or f"at most {limit} worker" in err, err


def test_the_limit_is_the_machine_s_cores_and_memory(monkeypatch):
    monkeypatch.setattr(schema, "machine_cores", lambda: 8)
    monkeypatch.setattr(schema, "available_memory", lambda: 20 * 2**30)
    assert local_worker_limit()[0] == 8
    monkeypatch.setattr(schema, "available_memory", lambda: 3 * schema.LOCAL_WORKER_BYTES + 1)
    limit, why = local_worker_limit()
    assert limit == 3 and "8 cores" in why and f"{schema.LOCAL_WORKER_BYTES >> 20} MiB a worker" in why
    with pytest.raises(ParameterError) as info:
        COMPUTE["local_workers"].check(4)  # the app's Compute setting: the same limit
    assert info.value.reason.startswith("must be an integer in [1, 3]: at most 3 workers on this machine (8 cores, ")
    with pytest.raises(ParameterError):
        backends.local_cluster(4)  # and the engine's own entry, before anything starts
    assert COMPUTE["local_workers"].check(3) == 3


def test_1000_workers_are_refused_by_the_engine_and_the_app_field(qtbot):
    with pytest.raises(ParameterError) as info:
        backends.local_cluster(1000)
    assert "on this machine" in info.value.reason
    from vdrgui.docks.sweep import SweepDock

    dock = SweepDock()
    qtbot.addWidget(dock)
    dock.show()
    dock.compute.form.set("compute", "dask-local")
    dock.compute.form.fields["local_workers"].setText("1000")
    assert dock.compute.backend() is None
    error = dock.compute.form.errors["local_workers"]
    assert error.isVisible() and f"at most {local_worker_limit()[0]} worker" in error.text()


# -- --scheduler against servers that are not Dask schedulers ----------------------------------------
class _QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


class _QuietHTTPServer(ThreadingHTTPServer):
    def handle_error(self, request, client_address):
        pass  # the probe hangs up without reading the page


class _Server:
    """A loopback server on a free port: ``silent`` (accepts, never speaks), ``random`` (sends
    bytes whose length prefix says exabytes), ``imitation`` (a Dask-like length prefix and the
    handshake's words, then nonsense, and hangs up), ``stalled`` (the same, then silence: Dask's
    own timeout never fires), ``full`` (a listener whose queue is full: connects time
    out, as to an unroutable host), ``http`` (python -m http.server's kind)."""

    def __init__(self, kind):
        self.kind, self.held, self.stop = kind, [], threading.Event()
        if kind == "http":
            self.http = _QuietHTTPServer(("127.0.0.1", 0), _QuietHandler)
            self.port = self.http.server_address[1]
            threading.Thread(target=self.http.serve_forever, daemon=True).start()
            return
        self.http = None
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        if kind == "full":
            self.sock.listen(0)
            for _ in range(3):  # fill the queue (never accepted)
                c = socket.socket()
                c.setblocking(False)
                with contextlib.suppress(BlockingIOError):
                    c.connect(("127.0.0.1", self.port))
                self.held.append(c)
            time.sleep(0.1)
            return
        self.sock.listen(16)
        self.sock.settimeout(0.1)
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while not self.stop.is_set():
            try:
                c, _ = self.sock.accept()
            except (TimeoutError, OSError):
                continue
            self.held.append(c)
            with contextlib.suppress(OSError):
                if self.kind == "random":
                    c.sendall(b"\xf0\xff\xff\xff\xff\xff\xff\x2f" + os.urandom(248))
                elif self.kind in ("imitation", "stalled"):
                    body = b"\x82\xabcompression\xc0\xafpickle-protocol\x05" + os.urandom(64)
                    c.sendall(struct.pack("<Q", 8 + len(body)) + body)
                    if self.kind == "imitation":
                        c.close()

    @property
    def address(self):
        return f"tcp://127.0.0.1:{self.port}"

    def close(self):
        self.stop.set()
        if self.http is not None:
            self.http.shutdown()
            self.http.server_close()
        else:
            self.sock.close()
        for c in self.held:
            c.close()


@pytest.fixture
def server(request):
    s = _Server(request.param)
    yield s
    s.close()


@pytest.fixture
def quick(monkeypatch):
    monkeypatch.setattr(backends, "SCHEDULER_TIMEOUT", WAIT)


@pytest.mark.parametrize(
    "server, said",
    [
        ("http", "answered, but not as a Dask scheduler (it speaks HTTP"),
        ("silent", f"accepted the connection and never answered within {WAIT:g} s"),
        ("random", "answered, but not as a Dask scheduler (bytes that are not Dask's handshake)"),
        ("full", f"cannot reach {{address}}: no answer to connecting within {WAIT:g} s"),
        ("imitation", "cannot reach {address}: "),
        ("stalled", f"cannot reach {{address}}: it began Dask's handshake and did not finish it within {2 * WAIT:g} s"),
    ],
    indirect=["server"],
)
def test_a_scheduler_address_that_is_no_scheduler_is_one_line_in_bounded_time(server, said, quick, tmp_path, capsys):
    code, err, elapsed = _cli([*SWEEP, "--scheduler", server.address, "--out", str(tmp_path / "a.csv")], capsys)
    _one_line_refusal(code, err, "--scheduler")
    assert said.format(address=server.address) in err, err
    assert "EiB" not in err and "MemoryError" not in err
    assert elapsed < 4 * WAIT + 3, elapsed
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    "address, said",
    [
        ("tls://127.0.0.1:1", "tls:// needs Dask's TLS settings"),
        ("tcp://127.0.0.1:1", "cannot reach tcp://127.0.0.1:1: Connection refused"),
        ("tcp://127.0.0.1:0", "expected tcp://HOST:PORT"),
        ("tcp://127.0.0.1", "expected tcp://HOST:PORT"),
        ("udp://127.0.0.1:8786", "expected tcp://HOST:PORT"),
        ("tcp://127.0.0.1:8786\n--x", "expected tcp://HOST:PORT"),
        ("tcp://:8786", "expected tcp://HOST:PORT"),
        ("tcp://" + "a" * 300 + ":8786", "cannot reach"),
        ("", "expected tcp://HOST:PORT"),
    ],
)
def test_malformed_and_tls_scheduler_addresses_are_one_line(address, said, quick, tmp_path, capsys):
    code, err, elapsed = _cli([*SWEEP, "--scheduler", address, "--out", str(tmp_path / "a.csv")], capsys)
    _one_line_refusal(code, err, "--scheduler")
    assert said in err and "TypeError" not in err, err
    assert elapsed < 4 * WAIT + 3


@pytest.mark.parametrize("server", ["stalled"], indirect=True)
def test_a_failed_client_leaves_no_traceback_behind_in_a_process(server, tmp_path):
    """The command as a person runs it (its 5 s to answer, 10 s for the handshake): stderr is the
    one line, also after the interpreter has collected the half-made client."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run(
        [sys.executable, "-m", "engine.cli", *SWEEP, "--scheduler", server.address, "--out", str(tmp_path / "a.csv")],
        capture_output=True, text=True, timeout=30, env=env,
    )  # fmt: skip
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("vdr-tca: error: --scheduler: cannot reach"), p.stderr


@pytest.mark.parametrize("server", ["http", "silent"], indirect=True)
def test_the_app_s_check_says_what_answered(server, qtbot, quick):
    from vdrgui.docks.sweep import SweepDock

    dock = SweepDock()
    qtbot.addWidget(dock)
    dock.show()
    dock.compute.form.set("compute", "dask-scheduler")
    dock.compute.form.fields["scheduler_address"].setText(server.address)
    dock.compute.form.fields["scheduler_address"].editingFinished.emit()
    t0 = time.monotonic()
    assert dock.compute.check_scheduler() is not None
    qtbot.waitUntil(lambda: dock.compute.check_job is None, timeout=int(BOUND * 1000))
    assert time.monotonic() - t0 < 4 * WAIT + 3
    error = dock.compute.form.errors["scheduler_address"]
    assert error.isVisible() and "\n" not in error.text()
    expected = "it speaks HTTP" if server.kind == "http" else "never answered"
    assert expected in error.text(), error.text()


# -- video budgets and a full disk -------------------------------------------------------------------
RUN = ["run", "--cells", "100", "--density", "0.2", "--transient", "0"]


def test_a_gif_over_its_budget_is_refused_before_the_run(tmp_path, capsys):
    argv = [*RUN, "--steps", "100000", "--video", str(tmp_path / "b.gif"), "--video-kind", "ring", "--out", str(tmp_path / "o.csv")]
    code, err, elapsed = _cli(argv, capsys)
    _one_line_refusal(code, err, "--video")
    assert "a GIF of 100,001 frames of 480 x 480 would hold 21.5 GiB of frames (at most 1)" in err
    assert elapsed < 3 and not any(tmp_path.iterdir())  # (it ran the whole 100000 steps first: 117 s)


def test_a_gif_is_streamed_its_memory_does_not_grow_with_its_frames(tmp_path):
    """600 frames of 480 x 480 that all differ (132 MiB of frames): the writer held all of them
    (the budget's 1 GiB took 2.2 GB); streamed, the process grows by a few frames only."""
    script = (
        "import resource, numpy as np\n"
        "from engine.files import video\n"
        "from engine.render.ring import frame_palette\n"
        "from PIL import GifImagePlugin, Image\n"
        "pal = frame_palette(5)\n"
        "frames = (np.full((480, 480), i % 7, np.uint8) for i in range(600))\n"
        "base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024\n"
        f"rec = video.write_video({str(tmp_path / 'big.gif')!r}, frames, 30, palette=pal)\n"
        "print(rec.frames, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024 - base)\n"
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    assert p.returncode == 0, p.stderr
    frames, grown_mib = map(int, p.stdout.split())
    assert frames == 600
    assert grown_mib < 40, grown_mib  # the frames alone are 132 MiB
    from PIL import Image

    with Image.open(tmp_path / "big.gif") as im:
        assert im.n_frames == 600


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_full_disk_says_so_in_one_line_and_keeps_the_run_s_outputs(suffix, tmp_path, capsys, monkeypatch):
    """ffmpeg's pipe breaking on a disk with no space left (faked: statvfs says 0 bytes free), or
    a GIF's write refused with ENOSPC: the video is not written, the CSV and its sidecar are (the
    work is kept), the sidecar names no video, exit 1, one line."""
    from engine.files import video
    from engine.files.atomic import check_pair

    real_statvfs = os.statvfs

    class Full:
        f_bavail, f_frsize = 0, 4096

    def broken(self, frame):
        if suffix == ".mp4":
            monkeypatch.setattr(os, "statvfs", lambda path: Full())
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(video._Mp4Writer if suffix == ".mp4" else video._GifWriter, "add", broken)
    out, vid = tmp_path / "o.csv", tmp_path / f"v{suffix}"
    code, err, _ = _cli([*RUN, "--steps", "200", "--video", str(vid), "--out", str(out)], capsys)
    monkeypatch.setattr(os, "statvfs", real_statvfs)
    assert code == 1 and err.count("\n") == 1, err
    assert f"--video: {vid}: the disk is full" in err and "Broken pipe" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.csv", "o.json"]  # no part, no video
    assert check_pair(out)
    import json

    def keys(doc):
        return set(doc) | {k for v in doc.values() if isinstance(v, dict) for k in keys(v)} if isinstance(doc, dict) else set()

    assert "video" not in keys(json.loads((tmp_path / "o.json").read_text()))


def test_a_data_file_on_a_full_disk_leaves_none_of_its_group(tmp_path, capsys, monkeypatch):
    """The pair rule: a CSV that cannot be written (ENOSPC) leaves neither it nor its sidecar."""
    from engine.files import atomic

    real = atomic.AtomicOutputs.write_lines

    def full(self, path, chunks):
        if str(path).endswith(".csv"):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(self, path, chunks)

    monkeypatch.setattr(atomic.AtomicOutputs, "write_lines", full)
    code, err, _ = _cli([*RUN, "--steps", "50", "--out", str(tmp_path / "o.csv")], capsys)
    assert code == 1 and err.count("\n") == 1 and "the disk is full" in err and "Errno" not in err, err
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0 or sys.platform != "linux", reason="mounts a 1 MiB tmpfs (root)")
def test_a_really_full_disk_tmpfs(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        p = subprocess.run(
            [sys.executable, "-m", "engine.cli", *RUN, "--cells", "300", "--steps", "600", "--video-kind", "ring",
             "--video", str(disk / "v.mp4"), "--out", str(disk / "o.csv")],
            capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)},
        )  # fmt: skip
        assert p.returncode == 1 and p.stderr.count("\n") == 1, p.stderr
        assert "the disk is full" in p.stderr
        assert sorted(x.name for x in disk.iterdir()) == ["o.csv", "o.json"]
    finally:
        subprocess.run(["umount", str(disk)], check=True)


# -- local measurements' memory ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "extra, option, said",
    [
        (["--cells", "100000", "--steps", "2000", "--tiles", "1x1"], "--tiles", "100,000 x 2,000 tiles"),
        (["--cells", "100000", "--steps", "2000", "--detector", "evenly:100000", "--detector-window", "1"],
         "--detector", "100,000 detectors x 2,000 windows"),
        (["--cells", "100000", "--steps", "2000", "--detector", "evenly:100000", "--detector-window", "2000",
          "--vehicle-records"], "--vehicle-records", "crossing records"),
    ],
)  # fmt: skip
def test_local_measurements_over_their_budget_are_refused_before_the_run(extra, option, said, tmp_path, capsys):
    argv = ["run", "--density", "0.2", "--transient", "0", *extra, "--out", str(tmp_path / "o.csv")]
    code, err, elapsed = _cli(argv, capsys)
    _one_line_refusal(code, err, option)
    assert said in err and "GiB" in err and "1024 MiB memory budget" in err, err
    assert elapsed < 3 and not any(tmp_path.iterdir())  # (a MemoryError after 20 s; 4.3 GB past 60 s)


def test_local_measurements_within_budget_still_run(tmp_path, capsys):
    argv = [*RUN, "--steps", "200", "--detector", "evenly:10", "--detector-window", "10", "--tiles", "10x10",
            "--vehicle-records", "--out", str(tmp_path / "o.csv")]  # fmt: skip
    code, err, _ = _cli(argv, capsys)
    assert code == 0, err


def test_the_detectors_dock_refuses_what_its_view_could_not_keep(qtbot, open_window):
    from engine.models import ModelParameters

    win = open_window(ModelParameters.create(100_000, density=0.01, seed=1))
    dock = win.detector_dock
    dock.inputs.set("tiles", "1x1")
    assert dock.validate() is None
    error = dock.inputs.errors["tiles"]
    assert error.isVisible() and "memory budget" in error.text() and "100,000 x 2,000 tiles" in error.text()
    assert not dock.request_apply()
    dock.inputs.set("tiles", "100x100")
    assert dock.validate() is not None


# -- grids: refused at once when too large, an estimate before a large one --------------------------
def test_a_million_cell_phase_grid_is_refused_at_once(tmp_path, capsys):
    argv = ["phase", "--cells", "100", "--densities", "0.1,0.2", "--steps", "100", "--transient", "0",
            "--x", "p=0:1:1000", "--y", "p0=0:1:1000", "--out", str(tmp_path / "ph.csv")]  # fmt: skip
    code, err, elapsed = _cli(argv, capsys)
    _one_line_refusal(code, err, "--x")
    assert "1000 x 1000 cells" in err and "over the limit of 200,000 runs" in err, err
    assert elapsed < 3, elapsed  # (25 s and 990 MB to build every cell first)


def test_a_large_sweep_says_its_runs_updates_and_time_before_it_starts(tmp_path, capsys, monkeypatch):
    from engine.sweep import runner

    monkeypatch.setattr(runner, "ANNOUNCE_SECONDS", 0.0)  # (a small sweep, announced as a large one is)
    code, err, _ = _cli([*SWEEP, "--threads", "1", "--out", str(tmp_path / "a.csv")], capsys)
    assert code == 0
    est = runner.estimate_sizes(1, (10, 20), type("M", (), {"transient": 0, "steps": 20})(), 1, 1)
    assert err == f"sweep: {runner.estimate_text(est)}\n"
    assert est["runs"] == 2 and est["updates"] == 30 * 20


def test_the_sweep_and_phase_docks_show_the_estimate_as_one_types(qtbot):
    from vdrgui.docks.phase import PhaseDock
    from vdrgui.docks.sweep import SweepDock

    for dock in (SweepDock(), PhaseDock()):
        qtbot.addWidget(dock)
        dock.show()
        dock.refresh_estimate()
        first = dock.estimate_label.text()
        assert " runs, " in first and "vehicle-updates: " in first and " on " in first, first
        dock.inputs.set("replicas", "3")
        dock.refresh_estimate()
        assert dock.estimate_label.text() != first
        dock.inputs.set("replicas", "junk")
        dock.refresh_estimate()
        assert dock.estimate_label.text() == ""  # nothing to estimate (the refusal comes on Start)


# -- vdr-tca cluster's options (--dry-run: nothing submitted) --------------------------------------------
CLUSTER = ["cluster", "slurm", "--dry-run", "--cores", "4", "--memory", "4GB", "--walltime", "01:00:00"]


@pytest.mark.parametrize(
    "extra, option",
    [
        (["--jobs", "0"], "--jobs"), (["--jobs", "9" * 30], "--jobs"), (["--jobs", "junk"], "--jobs"),
        (["--memory", "1"], "--memory"), (["--memory", "-4GB"], "--memory"), (["--port", "70000"], "--port"),
        (["--port", "-1"], "--port"), (["--processes", "3"], "--processes"), (["--processes", "0"], "--processes"),
        (["--cores", "1000000"], "--cores"), (["--walltime", "junk"], "--walltime"),
        (["--interface", "eth0;rm -rf /"], "--interface"), (["--account", "a b"], "--account"),
        (["--queue", ""], "--queue"), (["--queue", "q\n#SBATCH --x"], "--queue"),
        (["--config", "/nonexistent/x.yaml"], "--config"),
    ],
)  # fmt: skip
def test_cluster_options_are_refused_in_one_line(extra, option, capsys):
    t0 = time.monotonic()
    code = cli.main([*CLUSTER, *extra])  # (in the main thread: the command sets signal handlers)
    _one_line_refusal(code, capsys.readouterr().err, option)
    assert time.monotonic() - t0 < 5


def test_cluster_dry_run_keeps_a_hostile_directive_a_comment(capsys, tmp_path):
    marker = tmp_path / "pwned"
    code = cli.main([*CLUSTER, "--job-extra", f"$(touch {marker})"])
    out = capsys.readouterr().out
    assert code == 0 and not marker.exists()
    assert f"#SBATCH $(touch {marker})" in out.splitlines()  # a directive line, never run by a shell


# -- kills mid-write: no partial file under a final name ---------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_a_kill_while_the_video_is_written_leaves_no_file_under_a_final_name(sig, tmp_path):
    argv = [sys.executable, "-m", "engine.cli", *RUN, "--cells", "300", "--steps", "20000", "--video-kind", "ring",
            "--video", str(tmp_path / "v.gif"), "--video-every", "10", "--out", str(tmp_path / "o.csv")]  # fmt: skip
    p = subprocess.Popen(argv, env={**os.environ, "PYTHONPATH": str(ROOT)}, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not any(x.name.endswith(".part") for x in tmp_path.iterdir()):  # the video's part is being written
            assert p.poll() is None and time.monotonic() < deadline, "the video never started"
            time.sleep(0.05)
        time.sleep(0.2)
        p.send_signal(sig)
        p.wait(30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        err = p.stderr.read()
        p.stderr.close()
    names = {x.name for x in tmp_path.iterdir()}
    assert not names & {"v.gif", "o.csv", "o.json"}, names
    if sig != signal.SIGKILL:  # (a SIGKILL leaves its part, removed by the next write there)
        assert p.returncode != 0
    if sig == signal.SIGINT:
        assert not names and err.count("\n") == 1, (names, err)  # cleaned up, one line
