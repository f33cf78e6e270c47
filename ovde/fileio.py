"""Atomic file writes: a reader sees the old file or the new one, never half of either.

The one writer every run file goes through (metrics.csv, summary.json, checkpoints, their
manifest and kept list): the data goes to ``NAME.tmp`` beside the target, is flushed and
fsynced, renamed over the target (``os.replace``, atomic on POSIX), and the folder is fsynced
so that the rename itself survives a power loss.
"""

from __future__ import annotations

import os
from pathlib import Path


def fsync_dir(folder: Path) -> None:
    """fsync a directory (its entries: a rename into it); a no-op where the OS refuses."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. a platform without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | Path, data: str | bytes, *, unique: bool = False) -> Path:
    """Replace ``path`` with ``data`` (text is written as UTF-8) via ``NAME.tmp``, fsync and
    rename; the temporary file is removed if the write fails. ``unique``: the temporary file
    is ``.NAME.<pid>.tmp`` instead, for a file several processes may replace at once (the
    last rename wins, none sees another's half-written file). Returns ``path``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp" if unique else path.name + ".tmp")
    raw = data.encode() if isinstance(data, str) else data
    try:
        with tmp.open("wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)
    return path
