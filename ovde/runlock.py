"""One process per run directory: a lock file naming its holder (docs/runs.md, "Hostile
conditions").

``RunLock(run_dir).acquire()`` creates ``run_dir/.lock`` and takes an exclusive ``flock`` on
it, then writes the holder's pid, host and start time into it. A second process that tries
the same directory fails to take the lock and is refused with one line naming the holder.
The kernel drops a ``flock`` when its process ends, however it ends (SIGKILL included), so a
lock file left by a killed process is stale by construction: the next process takes the lock,
reports whose it was (and that the pid no longer runs), and overwrites the record. The lock
is never judged by the file's content alone, so a reused pid or a run directory copied from
another machine cannot block a run. ``release()`` removes the file (and the directory, if
``acquire`` created it and nothing else was written).

Limits: ``flock`` is POSIX (Linux, macOS; elsewhere no lock is taken); on a network
filesystem it is only as reliable as the filesystem's lock support (NFSv4 supports it; some
older mounts lock per machine only).
"""

from __future__ import annotations

import errno
import json
import os
import socket
import stat
import time
from pathlib import Path
from typing import Any

from ovde.errors import RunError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX (Windows): no lock is taken
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".lock"
"""The lock file inside a run directory; ``ovde.runs`` ignores it when it asks whether a
directory is empty."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _read(fd: int) -> dict[str, Any]:
    try:
        raw = os.pread(fd, 4096, 0)
        data = json.loads(raw.decode() or "{}")
    except (OSError, ValueError, UnicodeDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def _describe(info: dict[str, Any]) -> str:
    since = info.get("started")
    when = f", since {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(since))}" \
        if isinstance(since, (int, float)) else ""
    return f"pid {info.get('pid', '?')} on host {info.get('host', '?')}{when}"


def _try_lock(fd: int, tries: int = 5, wait_s: float = 0.02) -> bool:
    """An exclusive lock on ``fd``, retried briefly: another process's ``holder()`` peek holds
    a shared lock for a moment."""
    for i in range(tries):
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if i + 1 < tries:
                time.sleep(wait_s)
    return False


_OPEN_FLAGS = os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
"""A lock file is never followed through a symlink, and opening a FIFO put in its place does
not block."""


def _regular(fd: int, path: Path) -> None:
    """RunError unless ``fd`` is a regular file (a FIFO, socket or device named like the lock
    file is refused, not waited on)."""
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file"
        raise RunError(f"{path}: the run's lock file is {kind}; remove it if no ovde process "
                       "runs there")


def _open_lock(path: Path, flags: int) -> int:
    """``os.open`` of a lock file, with a one-line RunError for a directory or a symlink in
    its place."""
    try:
        fd = os.open(path, flags | _OPEN_FLAGS, 0o644)
    except IsADirectoryError:
        raise RunError(f"{path}: the run's lock file is a directory; remove it if no ovde "
                       "process runs there") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise RunError(f"{path}: the run's lock file is a symlink; remove it if no ovde "
                           "process runs there") from None
        raise
    _regular(fd, path)
    return fd


def holder(run_dir: Path) -> dict[str, Any] | None:
    """The record of the process that holds ``run_dir``'s lock now, or None (no lock file, or
    a stale one). Creates nothing; RunError when the lock file is not a regular file."""
    path = Path(run_dir) / LOCK_NAME
    if fcntl is None:  # pragma: no cover
        return None
    try:
        fd = _open_lock(path, os.O_RDONLY)
    except (FileNotFoundError, NotADirectoryError):
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _read(fd)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def in_use_error(run_dir: Path, info: dict[str, Any]) -> RunError:
    if "pid" not in info:  # locked, but no ovde record in the file
        return RunError(f"{run_dir / LOCK_NAME} is locked by a process that is not ovde (the "
                        "file holds no ovde record); stop that process, or choose another "
                        "directory")
    return RunError(f"{run_dir} is in use by another ovde process ({_describe(info)}); wait "
                    "for it to finish or stop it, or choose another directory")


class RunLock:
    """The exclusive lock of one run directory (module docstring)."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_NAME
        self.fd: int | None = None
        self.created_dir = False
        self.stale: dict[str, Any] | None = None
        """The record of a killed holder whose lock was taken over, else None."""

    def acquire(self) -> RunLock:
        """Take the lock or raise RunError naming its holder. Returns self."""
        if self.fd is not None or fcntl is None:
            return self
        if not self.run_dir.exists():
            self.run_dir.mkdir(parents=True)
            self.created_dir = True
        while True:
            fd = _open_lock(self.path, os.O_RDWR | os.O_CREAT)
            if not _try_lock(fd):
                info = _read(fd)
                os.close(fd)
                self._undo_dir()
                raise in_use_error(self.run_dir, info)
            # The previous holder may have removed the file between our open and flock: then
            # we hold a lock on a file that no longer has this name; try again.
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        previous = _read(fd)
        if previous:
            self.stale = {**previous, "alive": isinstance(previous.get("pid"), int)
                          and previous.get("host") == socket.gethostname()
                          and _pid_alive(previous["pid"])}
        record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                             "started": time.time()}).encode()
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, record, 0)
            os.fsync(fd)
        except OSError:
            os.close(fd)
            self._undo_dir()
            raise
        self.fd = fd
        return self

    def stale_message(self) -> str | None:
        """One line about a stale lock that was taken over, or None."""
        if not self.stale:
            return None
        state = "no longer holds it" + ("" if self.stale["alive"] else " (not running)")
        return (f"[ovde] {self.path}: took over the stale lock of {_describe(self.stale)}, "
                f"which {state}")

    def release(self) -> None:
        """Remove the lock file and let go of the lock. In a directory that can no longer be
        written the file stays; it is stale and the next run takes it over."""
        if self.fd is None:
            return
        try:
            # Only the file this lock holds: if someone removed it and another process
            # created and locked a new one under the same name, that one is not ours.
            if os.stat(self.path).st_ino == os.fstat(self.fd).st_ino:
                self.path.unlink()
        except OSError:  # read-only (left stale, taken over next time) or already gone
            pass
        os.close(self.fd)
        self.fd = None
        self._undo_dir()

    def _undo_dir(self) -> None:
        if self.created_dir:
            try:
                self.run_dir.rmdir()  # only if empty: nothing else was written
            except OSError:
                pass
            else:
                self.created_dir = False

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
