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
