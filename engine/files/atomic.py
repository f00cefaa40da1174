"""Outputs: every file the engine or the app writes is published atomically, beside a sidecar that
tells whether the two belong together.

Writing (:class:`AtomicOutputs`, the one writer of every output): each file is written to
``.NAME.PID-HOST.RANDOM.part`` beside its target (a symlink is followed: the file it points to is
replaced, the link stays) and renamed into place at the end, sidecars first. A reader therefore
never sees a half-written file, and :func:`check_pair` tells whether a data file and its sidecar
belong together (the sidecar records the size and SHA-256 of every file written with it; a kill
between the renames leaves a new sidecar beside an old data file, which it reports; the next write
to the same place finishes that publish). Parts left by a killed process are removed by the next
write to the same place (:func:`stale_parts`). Devices, FIFOs, sockets and folders are never
replaced (:func:`check_output_path`, :class:`OutputPathError`).

What goes into the files is :mod:`engine.files.tables` (and the codecs'). Must not import Qt, pyqtgraph or vdrgui.
"""

from __future__ import annotations

import errno
import hashlib
import os
import re
import signal
import socket
import stat
import tempfile
import threading
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.files.strict import MAX_JSON_BYTES, FileFormatError, json_text, parse_json, read_regular
from engine.schema import shown


class OutputPathError(OSError):
    """An output path that must not or cannot be written (a device, a FIFO, a socket, a folder, a
    missing or read-only folder, a name too long). An ``OSError``, like the failures of writing."""


# -- writing: temporary parts, stale parts, publishing ------------------------------------------
#: This host, in the names of temporary parts: a part is only judged stale by its pid on its host.
_HOST = f"{zlib.crc32(socket.gethostname().encode()) & 0xFFFFFFFF:08x}"
_PART = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-(?P<host>[0-9a-f]{8})\.[a-z0-9_]{8}\.part$")
_OLD_PART = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}\.part$")  # written before 0.3: no pid
#: A part nobody has touched for this long is stale whoever wrote it.
STALE_PART_AGE_S = 24 * 3600


def _part_prefix(name: str) -> str:
    return f".{name}.{os.getpid()}-{_HOST}."


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except PermissionError:  # someone else's live process
        return True
    except (ProcessLookupError, OverflowError):
        return False
    return True


def stale_parts(target) -> list[Path]:
    """The temporary parts of ``target`` left by writers that are gone: named like ours and written
    by a process of this host that has ended, or untouched for :data:`STALE_PART_AGE_S`."""
    target = Path(target)
    now = time.time()
    found = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return []
    for entry in entries:
        name = entry.name
        if not (name.startswith(f".{target.name}.") and name.endswith(".part")):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        old = now - st.st_mtime > STALE_PART_AGE_S
        m = _PART.match(name)
        if m and m["name"] == target.name:
            pid = int(m["pid"])
            gone = m["host"] == _HOST and pid != os.getpid() and not _pid_alive(pid)
            if gone or old:
                found.append(Path(entry.path))
        elif _OLD_PART.match(name) and name[1:-14] == target.name and old:
            found.append(Path(entry.path))
    return found


def _clear_stale(target: Path) -> None:
    """Remove the stale parts of ``target``; one that its (already published) sidecar describes
    while ``target`` does not match it is the rest of an interrupted publish: finish it instead."""
    parts = stale_parts(target)
    if not parts:
        return
    record = _recorded(sidecar_path(target), target.name) if target.suffix.lower() != ".json" else None
    for part in parts:
        try:
            if record is not None and not _has(target, record) and _has(part, record):
                os.replace(part, target)
            else:
                os.unlink(part)
        except OSError:
            pass


def _special(path: Path) -> str | None:
    """What ``path`` is if it exists and is not a regular file (None: missing or regular)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _target(path) -> Path:
    """Where writing ``path`` lands: the path with every symlink followed (the link is kept)."""
    given = Path(path)
    if given.name in ("", ".", "..") or str(path).endswith(("/", os.sep)):  # (Path drops a trailing /)
        raise OutputPathError(f"expected a file name, got {shown(str(path))}")
    try:
        target = Path(os.path.realpath(given))
        kind = _special(target)
    except (OSError, ValueError) as exc:
        raise OutputPathError(f"cannot write {given}: {getattr(exc, 'strerror', None) or exc}") from None
    if kind is not None:
        link = f" (a link to {target})" if target != Path(os.path.abspath(given)) else ""
        raise OutputPathError(f"{given}{link} is {kind}; expected a regular file or a new name")
    if not target.parent.is_dir():
        raise OutputPathError(f"folder does not exist: {target.parent}")
    return target


def check_output_path(path) -> Path:
    """Check before any work that ``path`` can be written, and return where it lands.

    Refuses (:class:`OutputPathError`) devices, FIFOs, sockets and folders, a missing or unwritable
    folder, a read-only file and a name too long for its folder (a temporary part is created and
    removed to be sure). A symlink is followed: its target is what gets replaced.
    """
    target = _target(path)
    if target.exists() and not os.access(target, os.W_OK):
        raise OutputPathError(f"{path} is read-only")
    try:
        fd, tmp = tempfile.mkstemp(prefix=_part_prefix(target.name), suffix=".part", dir=target.parent)
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            room = _name_max(target.parent) - len(_part_prefix("")) - len("xxxxxxxx.part")
            raise OutputPathError(
                f"name too long: {len(target.name.encode())} bytes, at most {room} in {target.parent}"
                if len(target.name.encode()) > room
                else f"path too long: {path}"
            ) from None
        if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
            raise OutputPathError(f"folder is not writable: {target.parent}") from None
        raise OutputPathError(f"cannot write in {target.parent}: {exc.strerror}") from None
    os.close(fd)
    os.unlink(tmp)
    return target


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


@dataclass
class _Part:
    given: Path  # the name the caller gave
    target: Path  # where it lands (symlinks followed)
    tmp: Path
    mode: int
    sidecar: bool = False
    published: bool = False


class _SigintDeferred:
    """Ctrl-C waits while the files are renamed into place (main thread only); it is delivered after."""

    def __enter__(self):
        self.caught = False
        self.old = None
        if threading.current_thread() is threading.main_thread():
            old = signal.getsignal(signal.SIGINT)
            if old is not None:
                signal.signal(signal.SIGINT, self._note)
                self.old = old
        return self

    def _note(self, signum, frame):
        self.caught = True

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGINT, self.old)
        return False

    def deliver(self) -> None:
        """The Ctrl-C that came while renaming, now (the handler of before is back in place)."""
        if not self.caught:
            return
        if self.old is signal.default_int_handler:
            raise KeyboardInterrupt("interrupted after the outputs were written")
        signal.raise_signal(signal.SIGINT)


class AtomicOutputs:
    """Collect output files and publish them together, or not at all: the one writer of every output.

    Use as a context manager. Each file is written to a temporary part beside its target and renamed
    into place only if the block finishes without an exception (otherwise every part is removed).
    Sidecars (:meth:`write_sidecar`, or any staged ``name.json`` beside a staged ``name.*``) are
    renamed first: the sidecar records the size and SHA-256 of every other file of the block, so a
    data file that is not (yet) the one its sidecar describes is detected (:func:`check_pair`).
    A symlinked target is followed. Devices, FIFOs, sockets and folders raise
    :class:`OutputPathError` (an ``OSError``).
    """

    def __init__(self):
        self._parts: list[_Part] = []
        self._sidecars: list[tuple[Path, dict]] = []
        self.published = False

    def __enter__(self):
        return self

    def _open(self, path, sidecar: bool = False):
        target = _target(path)
        if any(p.target == target for p in self._parts):
            raise OutputPathError(f"{path} is written twice")
        try:
            mode = stat.S_IMODE(os.stat(target).st_mode)  # keep a replaced file's permissions
        except FileNotFoundError:
            mode = 0o666 & ~_umask()
        _clear_stale(target)
        fd, tmp = tempfile.mkstemp(prefix=_part_prefix(target.name), suffix=".part", dir=target.parent)
        self._parts.append(_Part(Path(path), target, Path(tmp), mode, sidecar))
        return os.fdopen(fd, "wb")

    def write_bytes(self, path, data: bytes) -> None:
        with self._open(path) as f:
            f.write(data)
            _sync(f)

    def write_text(self, path, text: str) -> None:
        self.write_bytes(path, text.encode("utf-8"))

    def write_lines(self, path, chunks) -> None:
        """Write text given in pieces (an iterable of str): a large CSV is never held whole."""
        with self._open(path) as f:
            for chunk in chunks:
                f.write(chunk.encode("utf-8"))
            _sync(f)

    def write_npz(self, path, **arrays) -> None:
        """``numpy.savez_compressed`` straight into the part (no copy of the compressed bytes)."""
        with self._open(path) as f:
            np.savez_compressed(f, **arrays)
            _sync(f)

    def part_path(self, path) -> Path:
        """The temporary part of ``path`` (an empty file), for a writer that takes a file name
        (ffmpeg, for a video): it fills the part by name, published with the block's other files
        or removed with them. Its name ends in ``.part``: the writer must be told the type."""
        self._open(path).close()
        return self._parts[-1].tmp

    def write_sidecar(self, path, doc: dict) -> None:
        """The JSON sidecar ``doc`` plus ``files``: the size and SHA-256 of every other file of this
        block, filled in when the block ends. Published before them."""
        self._sidecars.append((Path(path), doc))

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self._cleanup()
            return False
        deferred = _SigintDeferred()
        try:
            data = [p for p in self._parts if not p.sidecar]
            for path, doc in self._sidecars:
                files = {_relative(p.given, path): _digest(p.tmp) for p in data}
                with self._open(path, sidecar=True) as f:
                    f.write(json_text({**doc, "files": files}).encode("utf-8"))
                    _sync(f)
            sidecars = {p.target.with_suffix(".json") for p in data}
            order = sorted(self._parts, key=lambda p: not (p.sidecar or p.target in sidecars))
            with deferred:
                for part in order:
                    os.chmod(part.tmp, part.mode)  # mkstemp makes 0600 files
                    os.replace(part.tmp, part.target)
                    part.published = True
                for folder in {p.target.parent for p in order}:
                    _sync_folder(folder)
            self.published = True
        except BaseException:
            self._cleanup()
            raise
        deferred.deliver()
        return False

    def _cleanup(self):
        for part in self._parts:
            if not part.published:
                try:
                    os.unlink(part.tmp)
                except OSError:
                    pass


def _sync(f) -> None:
    f.flush()
    os.fsync(f.fileno())


def _sync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _relative(data, sidecar) -> str:
    """How a sidecar names a data file: its path relative to the sidecar's folder."""
    rel = os.path.relpath(os.path.abspath(data), os.path.dirname(os.path.abspath(sidecar)))
    return rel.replace(os.sep, "/")


def _digest(path) -> dict:
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return {"bytes": size, "sha256": h.hexdigest()}


def _has(path, record: dict) -> bool:
    """Whether the file at ``path`` is the one ``record`` ({bytes, sha256}) describes."""
    try:
        return os.path.getsize(path) == record["bytes"] and _digest(path) == record
    except OSError:
        return False


def _recorded(sidecar, name: str) -> dict | None:
    """The record of ``name`` in a sidecar's ``files``, or None (no sidecar, no such record)."""
    try:
        doc = parse_json(read_regular(sidecar, MAX_JSON_BYTES))
        record = doc["files"][name]
        if set(record) == {"bytes", "sha256"} and isinstance(record["bytes"], int):
            return {"bytes": record["bytes"], "sha256": str(record["sha256"])}
    except (FileFormatError, KeyError, TypeError):
        pass
    return None


@dataclass(frozen=True)
class PairCheck:
    """The answer of :func:`check_pair`: true when the files belong together; ``reason`` says why not."""

    ok: bool
    reason: str

    def __bool__(self) -> bool:
        return self.ok


def check_pair(path) -> PairCheck:
    """Whether a data file and its JSON sidecar belong together.

    ``path`` is a data file (``name.csv``, checked against ``name.json``) or a sidecar (every file it
    records is checked). The sidecar records the size and SHA-256 of each file written with it, so a
    data file from another run, or one whose writing was interrupted, never passes.
    """
    path = Path(path)
    sidecar = path if path.suffix.lower() == ".json" else sidecar_path(path)
    try:
        doc = parse_json(read_regular(sidecar, MAX_JSON_BYTES))
    except FileFormatError as exc:
        return PairCheck(False, f"{sidecar}: {exc}")
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, dict) or not files:
        return PairCheck(
            False, f"{sidecar} records no file sizes and checksums (not written by vdr-tca 0.3+)"
        )
    names = list(files) if path == sidecar else [_relative(path, sidecar)]
    for name in names:
        record = _recorded(sidecar, name)
        if record is None:
            return PairCheck(False, f"{sidecar} does not describe {name}")
        data = sidecar.parent / name
        if not data.is_file():
            return PairCheck(False, f"{data} is missing (described by {sidecar.name})")
        if not _has(data, record):
            return PairCheck(
                False,
                f"{data} is not the file {sidecar.name} describes (size or SHA-256 differ): "
                "written by another run, or its writing was interrupted",
            )
    return PairCheck(True, f"{sidecar.name} describes {', '.join(names)}")


def sidecar_path(path) -> Path:
    """``name.csv`` -> ``name.json`` (``name.npz`` -> ``name.json``)."""
    return Path(path).with_suffix(".json")
