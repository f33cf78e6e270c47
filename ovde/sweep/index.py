"""The sweep's index, ``SWEEP_DIR/sweep.json``: its format, atomic writes, reading it back, and
the check that a directory belongs to a spec. Only the sweep's parent writes it.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ovde.config import ConfigError
from ovde.fileio import atomic_write
from ovde.runlock import LOCK_NAME
from ovde.sweep.spec import SweepSpec

FORMAT = "ovde-sweep/1"
"""Written into every ``sweep.json``; a directory whose index has another value is refused."""
INDEX = "sweep.json"
RUNS = "runs"
ERRORS = "errors"
"""``SWEEP_DIR/errors/<run_id>.txt``: the full traceback of a failed run (the index keeps one
line)."""

STATUSES = ("pending", "running", "done", "failed")
def now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def write_index(path: Path, index: dict[str, Any]) -> None:
    """Replace ``sweep.json`` atomically: a reader sees the old or the new file, never half."""
    atomic_write(path, json.dumps(index, indent=1, default=str) + "\n", unique=True)


def read_index(sweep_dir: str | Path) -> dict[str, Any]:
    """The parsed ``SWEEP_DIR/sweep.json`` (ConfigError if missing or not a sweep index)."""
    path = Path(sweep_dir) / INDEX
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"{path}: {exc.strerror}") from None
    except ValueError as exc:
        raise ConfigError(f"{path}: not a valid sweep index ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"{path}: not an ovde sweep index (expected format {FORMAT!r})")
    return data


def comparable(spec: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in spec.items() if k != "description"}


def check_sweep_dir(sweep_dir: Path, spec: SweepSpec) -> dict[str, Any] | None:
    """The existing index of ``sweep_dir`` if it was made by ``spec``, None for a new or
    empty directory; ConfigError (nothing touched) for any other directory."""
    if sweep_dir.exists() and not sweep_dir.is_dir():
        raise ConfigError(f"sweep dir {sweep_dir}: exists and is not a directory")
    if not sweep_dir.exists() or all(p.name == LOCK_NAME for p in sweep_dir.iterdir()):
        return None
    if not (sweep_dir / INDEX).exists():
        raise ConfigError(f"sweep dir {sweep_dir}: exists, is not empty and has no {INDEX}; "
                          "if it is this spec's sweep, rebuild the index with the same command "
                          "and --repair; otherwise choose a new directory")
    old = read_index(sweep_dir)
    new = json.loads(json.dumps(spec.to_dict(), default=str))
    before = comparable(old.get("spec") or {})
    after = comparable(new)
    if before != after:
        diff = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        raise ConfigError(f"sweep dir {sweep_dir} was created by a different spec (differs "
                          f"in: {', '.join(diff)}); rerun it with its own spec (kept in "
                          f"{INDEX}) or choose a new directory")
    return old


def finished_summary(run_dir: Path) -> dict[str, Any] | None:
    """The run's summary.json, or None when it has none or it is damaged (not a JSON
    object): then the run is resumed, which rewrites it."""
    try:
        data = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None
