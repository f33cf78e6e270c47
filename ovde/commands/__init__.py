"""Subcommands of the ovde command line, one module each."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def writes_to(out: Path, flag_given: bool) -> Iterator[None]:
    """Turn an OSError on a file under ``out`` (a read-only study, a full disk) into one
    ConfigError line naming the file; where ``out`` is the default (inside the study),
    the line says how to write elsewhere."""
    from ovde.cli import os_error_line
    from ovde.config import ConfigError

    try:
        yield
    except OSError as exc:
        where = Path(str(exc.filename)) if exc.filename is not None else None
        inside = where is not None and (where == out or out in where.parents)
        if not inside:
            raise
        hint = "" if flag_given else "; write the files elsewhere with --out DIR"
        raise ConfigError(f"{os_error_line(exc)}{hint}") from None


def study_args(sweeps: list[str], out: str | None, algos: str | None) -> list[str] | None:
    """Check ``ovde table`` / ``ovde plot``'s SWEEP list and parse ``--algos``: several
    SWEEPs need ``--out`` (the default folder is named after the first, which would then
    hold a mix of several sweeps under one sweep's name), and ``--algos`` is a
    comma-separated list of registered algorithms (None: all)."""
    from ovde.config import ConfigError
    from ovde.registry import ALGORITHMS

    if len(sweeps) > 1 and out is None:
        raise ConfigError(f"{len(sweeps)} SWEEP directories are read as one study: name "
                          "where its files go with --out DIR")
    if algos is None:
        return None
    names = [a.strip() for a in algos.split(",") if a.strip()]
    if not names:
        raise ConfigError(f"--algos {algos!r}: names no algorithm")
    unknown = [a for a in names if a not in ALGORITHMS]
    if unknown:
        raise ConfigError(f"--algos: unknown algorithm(s) {', '.join(unknown)} (known: "
                          f"{', '.join(sorted(ALGORITHMS))})")
    return names
