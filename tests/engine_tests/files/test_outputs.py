"""Output safety (issue 11, items 3, 4 and 8): what ``--out`` may replace, paths checked before the
computation, the CSV and its sidecar never mixed unnoticed, no ``.part`` left behind, and SIGKILL /
SIGINT at random moments of a write."""

import os
import random
import re
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from engine.cli import main
from engine.files import atomic, strict

RUN = ["run", "--density", "0.2", "--transient", "5", "--steps", "30"]
ONE_LINE = re.compile(r"^vdr-tca: error: (--[a-z][a-z0-9-]*|[A-Z]+): \S[^\n]*\n$")
ROOT = os.geteuid() == 0


def _cli(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, err


def _refused(args, capsys, option):
    code, err = _cli(args, capsys)
    assert code == 2, err
    assert ONE_LINE.match(err), err
    assert err.startswith(f"vdr-tca: error: {option}: "), err
    return err


def _parts(folder, pid: int | None = None) -> list[str]:
    """The temporary parts under ``folder`` (only those of process ``pid`` if given)."""
    mark = "" if pid is None else f".{pid}-"
    return sorted(p.name for p in Path(folder).rglob("*.part") if mark in p.name)


def _old_pair(tmp_path, name="x"):
    csv, side = tmp_path / f"{name}.csv", tmp_path / f"{name}.json"
    csv.write_text("old csv\n")
    side.write_text('{"old": true}\n')
    return csv, side


# -- item 3: what --out may replace -------------------------------------------------------------
@pytest.mark.skipif(not ROOT, reason="creating a device node needs root")
def test_a_device_is_refused_not_replaced(tmp_path, capsys):
    null = tmp_path / "null"  # a copy of /dev/null: the real one is never put at risk
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    err = _refused([*RUN, "--out", null], capsys, "--out")
    assert "device" in err
    assert stat.S_ISCHR(os.stat(null).st_mode)
    assert sorted(os.listdir(tmp_path)) == ["null"]  # and no null.json


def test_a_fifo_a_socket_and_a_folder_are_refused(tmp_path, capsys):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    assert "FIFO" in _refused([*RUN, "--out", fifo], capsys, "--out")
    assert "FIFO" in _refused([*RUN, "--out", tmp_path / "y.csv", "--history", fifo], capsys, "--history")
    sock_path = tmp_path / "s.csv"
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(sock_path))
        assert "socket" in _refused([*RUN, "--out", sock_path], capsys, "--out")
    finally:
        sock.close()
    (tmp_path / "d.csv").mkdir()
    assert "folder" in _refused([*RUN, "--out", tmp_path / "d.csv"], capsys, "--out")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and stat.S_ISSOCK(os.stat(sock_path).st_mode)
    assert sorted(os.listdir(tmp_path)) == ["d.csv", "pipe.csv", "s.csv"]


def test_the_writer_refuses_special_files_too(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(atomic.OutputPathError, match="FIFO"):
        with atomic.AtomicOutputs() as files:
            files.write_text(fifo, "x")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and _parts(tmp_path) == []


def test_a_symlinked_out_is_followed_and_the_link_kept(tmp_path, capsys):
    data = tmp_path / "data"
    data.mkdir()
    target = data / "run-1.csv"
    target.write_text("old\n")
    link = tmp_path / "latest.csv"
    link.symlink_to(target)
    dangling = tmp_path / "new.csv"
    dangling.symlink_to(data / "run-2.csv")
    for out in (link, dangling):
        code, err = _cli([*RUN, "--out", out], capsys)
        assert code == 0, err
        assert out.is_symlink()
        assert atomic.check_pair(out), atomic.check_pair(out).reason
    assert target.read_text().startswith("step,flow")
    assert (data / "run-2.csv").read_text().startswith("step,flow")
    assert (tmp_path / "latest.json").is_file() and not (tmp_path / "latest.json").is_symlink()
    assert _parts(tmp_path) == []


def test_a_replaced_file_keeps_its_permissions(tmp_path, capsys):
    out = tmp_path / "x.csv"
    out.write_text("old\n")
    out.chmod(0o640)
    assert _cli([*RUN, "--out", out], capsys)[0] == 0
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o640


# -- item 4: every output path checked before the computation -----------------------------------
def test_a_folder_where_the_sidecar_goes_is_refused_before_anything_is_written(tmp_path, capsys):
    csv = tmp_path / "x.csv"
    csv.write_text("old csv\n")
    (tmp_path / "x.json").mkdir()
    err = _refused([*RUN, "--out", csv], capsys, "--out")
    assert "x.json" in err and "folder" in err
    assert csv.read_text() == "old csv\n"
    for command in (
        ["sweep", "--vehicles", "10", "--steps", "10"],
        ["histograms", "--vehicles", "10", "--steps", "10"],
    ):
        _refused([*command, "--out", csv], capsys, "--out")
    assert csv.read_text() == "old csv\n" and _parts(tmp_path) == []


def test_unwritable_folders_and_long_names_are_refused_before_the_computation(tmp_path, capsys):
    if ROOT:
        folder = Path("/sys")  # not writable even for root
    else:
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
    err = _refused([*RUN, "--steps", "3000000", "--out", folder / "x.csv"], capsys, "--out")
    assert "writable" in err or "cannot write" in err
    long = tmp_path / ("n" * 240 + ".csv")  # fits the folder, but not its temporary name
    err = _refused([*RUN, "--steps", "3000000", "--out", long], capsys, "--out")
    assert "too long" in err
    _refused(
        [*RUN, "--out", tmp_path / "y.csv", "--history", tmp_path / ("h" * 300 + ".npz")], capsys, "--history"
    )
    _refused(["sweep", "--vehicles", "5", "--out", tmp_path / ("s" * 300 + ".csv")], capsys, "--out")
    assert _parts(tmp_path) == [] and not long.exists()


def test_experiment_outputs_are_checked_before_the_computation(tmp_path, capsys):
    out = tmp_path / "res"
    out.mkdir()
    (out / "tx-normal-1.npz").mkdir()
    err = _refused(["experiment", "tx-normal", "--out", out], capsys, "--out")
    assert "tx-normal-1.npz" in err
    assert sorted(os.listdir(out)) == ["tx-normal-1.npz"]
    code, err = _cli(["experiment", "tx-normal", "--out", tmp_path / "fresh"], capsys)
    assert code == 0, err
    assert atomic.check_pair(tmp_path / "fresh" / "tx-normal.json")


# -- item 4: the pair check and the publish order -----------------------------------------------
def test_the_sidecar_records_its_files_and_check_pair_tells_a_mixed_pair(tmp_path, capsys):
    out, hist = tmp_path / "x.csv", tmp_path / "tx.npz"
    assert _cli([*RUN, "--out", out, "--history", hist], capsys)[0] == 0
    side = atomic.sidecar_path(out)
    assert atomic.check_pair(out) and atomic.check_pair(side)
    doc = strict.parse_json(side.read_bytes())
    assert set(doc["files"]) == {"x.csv", "tx.npz"}
    assert doc["files"]["x.csv"]["bytes"] == out.stat().st_size
    other = tmp_path / "other.csv"
    assert _cli([*RUN, "--seed", "5", "--p", "0.5", "--out", other], capsys)[0] == 0
    os.replace(other, out)  # a new CSV beside an old sidecar
    check = atomic.check_pair(out)
    assert not check and "not the file" in check.reason
    assert not atomic.check_pair(side)
    hist.write_bytes(b"")
    assert not atomic.check_pair(side)
    assert not atomic.check_pair(tmp_path / "nothing.csv")
    (tmp_path / "old.csv").write_text("a\n")
    (tmp_path / "old.json").write_text("{}")
    assert "records no" in atomic.check_pair(tmp_path / "old.csv").reason


KILL_BETWEEN_RENAMES = textwrap.dedent(
    """
    import os, signal, sys
    real = os.replace
    def replace(src, dst):
        real(src, dst)
        if str(dst).endswith(".json"):  # the sidecar is published first: die right after it
            os.kill(os.getpid(), signal.SIGKILL)
    os.replace = replace
    from engine.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def test_a_kill_between_the_renames_is_detected_and_finished_by_the_next_write(tmp_path, capsys):
    csv, _ = _old_pair(tmp_path)
    args = [*RUN, "--seed", "3", "--out", str(csv)]
    proc = subprocess.run(
        [sys.executable, "-c", KILL_BETWEEN_RENAMES, *args], capture_output=True, timeout=120
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert csv.read_text() == "old csv\n"  # the new sidecar is in place, the CSV is not
    check = atomic.check_pair(csv)
    assert not check and "interrupted" in check.reason
    assert len(_parts(tmp_path)) == 1
    # The next write to the same place finishes that publish before it writes (here it then fails).
    with pytest.raises(RuntimeError):
        with atomic.AtomicOutputs() as files:
            files.write_text(csv, "newer\n")
            raise RuntimeError("the next run fails")
    assert atomic.check_pair(csv) and csv.read_text().startswith("step,flow")
    assert _parts(tmp_path) == []


def test_stale_parts_of_dead_writers_are_removed_by_the_next_run(tmp_path, capsys):
    out = tmp_path / "x.csv"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = atomic._HOST
    stale = [
        tmp_path / f".x.csv.{dead.pid}-{host}.abcdefgh.part",
        tmp_path / f".x.json.{dead.pid}-{host}.ijklmnop.part",
        tmp_path / ".x.csv.qrstuvwx.part",  # 0.2 naming: removed when a day old
    ]
    alive = [
        tmp_path / f".x.csv.{os.getpid()}-{host}.abcdefgh.part",  # a live writer's
        tmp_path / f".x.csv.{dead.pid}-0badc0de.abcdefgh.part",  # another host's, recent
        tmp_path / ".other.csv.1-00000000.abcdefgh.part",  # another file's
        tmp_path / ".x.csv.recentxx.part",
    ]
    for p in stale + alive:
        p.write_text("partial")
    day = time.time() - 2 * 24 * 3600
    os.utime(stale[2], (day, day))
    assert _cli([*RUN, "--out", out], capsys)[0] == 0
    assert sorted(_parts(tmp_path)) == sorted(p.name for p in alive)


def test_ctrl_c_while_publishing_waits_for_the_renames(tmp_path, monkeypatch):
    csv, _ = _old_pair(tmp_path)
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 1:
            signal.raise_signal(signal.SIGINT)
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(KeyboardInterrupt, match="after the outputs were written"):
        with atomic.AtomicOutputs() as files:
            files.write_text(csv, "new csv\n")
            files.write_sidecar(atomic.sidecar_path(csv), {"new": True})
    assert len(calls) == 2 and str(calls[0]).endswith(".json")
    assert atomic.check_pair(csv) and csv.read_text() == "new csv\n"
    assert _parts(tmp_path) == []


# -- item 8: SIGKILL and SIGINT at random moments of a write ------------------------------------
#: A process with the engine loaded that forks one ``vdr-tca run`` (engine.cli.main) per line of
#: stdin ("STDERR_FILE ARGS..."): prints the child's pid, then its exit code (negative: the signal).
#: Forking spares each trial the 0.6 s of imports, so 50 trials fit in well under a minute.
FORKER = textwrap.dedent(
    """
    import os, signal, sys
    from engine.kernels import vdr
    from engine.cli import main
    vdr.warm_up()
    for line in sys.stdin:
        err, *argv = line.split()
        pid = os.fork()
        if pid == 0:
            fd = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd, 2)
            signal.signal(signal.SIGINT, signal.default_int_handler)
            code = main(argv)
            sys.stderr.flush()
            os._exit(code)
        print(pid, flush=True)
        _, status = os.waitpid(pid, 0)
        print(os.waitstatus_to_exitcode(status), flush=True)
    """
)


def _args(seed: int, csv) -> list[str]:
    """A run that writes about 2.5 MB (60000 rows); the seed makes two versions differ."""
    return [
        *RUN[:-2],
        "--steps",
        "60000",
        "--p0",
        "0.3",
        "--p",
        "0.4",
        "--seed",
        str(seed),
        "--out",
        str(csv),
    ]


def _state(csv, versions):
    """Which version the CSV is if check_pair says the pair matches; 'interrupted' if it says a
    new sidecar waits for its CSV (a kill between the renames); 'mixed' otherwise (never)."""
    check = atomic.check_pair(csv)
    if check:
        content = csv.read_bytes()
        return next((name for name, data in versions.items() if content == data), "mixed")
    return "interrupted" if "interrupted" in check.reason else "mixed"


def _first_part(folder, pid) -> float:
    """Wait until process ``pid`` has created its first part under ``folder``; the time then."""
    t0 = time.monotonic()
    while not _parts(folder, pid) and time.monotonic() - t0 < 20:
        time.sleep(0.0005)
    return time.monotonic()


def test_sigkill_and_sigint_at_random_moments_of_a_write(tmp_path):
    rng = random.Random(20240611)
    folder = tmp_path / "out"
    folder.mkdir()
    csv = folder / "x.csv"
    # Two versions of a few MB that differ; each trial writes one of them over the other.
    versions = {}
    for seed in (1, 2):
        assert main(_args(seed, csv)) == 0
        versions[seed] = csv.read_bytes()
    assert len(versions[1]) > 2 << 20 and versions[1] != versions[2]
    outcomes = {}
    t_start = time.monotonic()
    forker = subprocess.Popen(
        [sys.executable, "-c", FORKER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        # How long a write takes here (from its first part to its end): the kills are spread over it.
        writing = []
        for seed in (1, 2):
            forker.stdin.write(" ".join([str(tmp_path / "err.txt"), *_args(seed, csv)]) + "\n")
            forker.stdin.flush()
            pid = int(forker.stdout.readline())
            t0 = _first_part(folder, pid)
            assert int(forker.stdout.readline()) == 0
            writing.append(time.monotonic() - t0)
        window = 1.1 * max(writing)
        for trial in range(50):
            current = 1 if csv.read_bytes() == versions[1] else 2
            assert csv.read_bytes() == versions[current] and atomic.check_pair(csv)
            seed = 3 - current
            sig = signal.SIGKILL if trial % 3 else signal.SIGINT
            err_file = tmp_path / f"err-{trial}.txt"
            forker.stdin.write(" ".join([str(err_file), *_args(seed, csv)]) + "\n")
            forker.stdin.flush()
            pid = int(forker.stdout.readline())
            # Kill while it writes: from its first part to just after its end.
            _first_part(folder, pid)
            time.sleep(rng.uniform(0, window))
            try:
                os.kill(pid, sig)
            except ProcessLookupError:  # already done
                pass
            code = int(forker.stdout.readline())
            err = err_file.read_text()
            state = _state(csv, {"old": versions[current], "new": versions[seed]})
            key = f"{sig.name} exit {code} -> {state}"
            outcomes[key] = outcomes.get(key, 0) + 1
            assert state in ("old", "new", "interrupted"), (trial, state)
            assert code != 0 or state == "new", (trial, code, state)  # done: the new pair
            assert "Traceback" not in err and len(err.splitlines()) <= 1, err
            if sig == signal.SIGINT:
                assert code in (0, 130) and state != "interrupted", (code, state, err)
                assert _parts(folder, pid) == [], "Ctrl-C removes its own parts"
            else:
                assert code in (0, -signal.SIGKILL), (code, err)
            # The next run to the same place leaves a complete pair and no part.
            if trial % 5 == 4 or state == "interrupted":
                assert main(_args(seed, csv)) == 0
                assert _parts(folder) == []
                assert csv.read_bytes() == versions[seed] and atomic.check_pair(csv)
    finally:
        forker.stdin.close()
        forker.wait(timeout=60)
        forker.stdout.close()
    elapsed = time.monotonic() - t_start
    print(
        f"\nkill test: 50 trials in {elapsed:.1f} s, writes of {window:.2f} s: {dict(sorted(outcomes.items()))}"
    )
    assert _parts(folder) == []
    assert sum(outcomes.values()) == 50  # (its time is printed, not asserted: a loaded machine is slow)
