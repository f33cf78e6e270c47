"""Subcommands of the ovde command line, one module each."""

from __future__ import annotations

import argparse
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


def add_study_args(p: argparse.ArgumentParser) -> None:
    """``ovde table`` / ``ovde plot``'s SWEEP list, ``--algos``, ``--seeds`` (checked by
    :func:`study_args`) and ``--finished-only``."""
    p.add_argument("sweep", metavar="SWEEP", nargs="+",
                   help="a directory with run directories below it (at any depth); several "
                        "are read as one study (then, as with --algos or --seeds, --out is "
                        "needed)")
    p.add_argument("--algos", default=None, metavar="LIST",
                   help="only the runs of these algorithms, comma-separated, e.g. ovde_g "
                        "(default: all)")
    p.add_argument("--finished-only", action="store_true",
                   help="leave out runs that have not reached their total_steps (default: "
                        "average each over the epochs it has, with a note naming it)")
    p.add_argument("--seeds", default=None, metavar="S",
                   help="only the runs of these seeds: a range 0-4, a list 0,2,5 or one seed "
                        "(default: all)")


def study_args(sweeps: list[str], out: str | None, algos: str | None,
               seeds: str | None = None) -> tuple[list[str] | None, tuple[int, ...] | None]:
    """Check ``ovde table`` / ``ovde plot``'s SWEEP list and parse ``--algos`` (a
    comma-separated list of registered algorithms) and ``--seeds`` (as ``ovde sweep``'s:
    0-4, 0,2,5 or one seed); None for either: all. Several SWEEPs (after a folder named
    twice is counted once) or a filter need ``--out``: the default folder is named after
    the first SWEEP and is where that whole sweep's files go, so a mix of sweeps or a subset
    of one would overwrite them under its name."""
    import os

    from ovde.config import ConfigError
    from ovde.registry import ALGORITHMS
    from ovde.sweep.spec import parse_seeds

    distinct = len({os.path.realpath(s) for s in sweeps})
    if out is None and (distinct > 1 or algos is not None or seeds is not None):
        what = (f"{distinct} SWEEP directories are read as one study" if distinct > 1
                else "--algos / --seeds choose some of the runs")
        raise ConfigError(f"{what}: name where the files go with --out DIR (the default "
                          "folder is the whole sweep's)")
    names = None
    if algos is not None:
        names = [a.strip() for a in algos.split(",") if a.strip()]
        if not names:
            raise ConfigError(f"--algos {algos!r}: names no algorithm")
        unknown = [a for a in names if a not in ALGORITHMS]
        if unknown:
            raise ConfigError(f"--algos: unknown algorithm(s) {', '.join(unknown)} (known: "
                              f"{', '.join(sorted(ALGORITHMS))})")
    try:
        wanted_seeds = None if seeds is None else parse_seeds(seeds)
    except ConfigError as exc:
        raise ConfigError(f"--seeds {seeds!r}: {str(exc).split(': ', 1)[1]}") from None
    return names, wanted_seeds
