"""The metrics schema: ``metrics.csv``'s columns, their order, its writer and its reader.

Torch-free, below the loop (``ovde.trainer``), the callbacks that write the file and the
analysis that reads it (docs/runs.md explains each column). One row per epoch:

1. ``LOOP_COLUMNS``, what the loop itself measures;
2. the columns each registered learner, then each registered explorer, declares
   (``register_learner(..., columns=...)``, ``register_explorer(..., columns=...)``): the
   built-in ones in the order of ``ovde.registry.BUILTIN_MODULES``, then extensions in
   registration order. A value that does not apply to the run (``phi`` for SAC) is ``nan``;
3. every other quantity a learner, explorer or callback records, in sorted order.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ovde.config import ConfigError
from ovde.fileio import atomic_write

LOOP_COLUMNS: tuple[str, ...] = (
    "epoch", "env_steps", "wall_s", "eval_return_mean", "eval_return_std", "train_return",
    "reached_goal",
)
"""The loop's own columns, first in every metrics.csv."""

REQUIRED_COLUMNS: tuple[str, ...] = (
    "epoch", "env_steps", "wall_s", "eval_return_mean", "reached_goal",
)
"""The columns the tables and figures read (``read_metrics``' default)."""


def fixed_columns() -> tuple[str, ...]:
    """``LOOP_COLUMNS`` and then every registered component's declared columns, without
    repeats (this imports the built-in learners and explorers, and so torch)."""
    from ovde.registry import component_columns

    out = list(LOOP_COLUMNS)
    for c in component_columns():
        if c not in out:
            out.append(c)
    return tuple(out)


def metric_columns(rows: Sequence[dict[str, float]],
                   fixed: Sequence[str] | None = None) -> list[str]:
    """``fixed`` (default ``fixed_columns()``) first, then every other key of ``rows``,
    sorted."""
    fixed = fixed_columns() if fixed is None else tuple(fixed)
    extra = sorted({k for r in rows for k in r} - set(fixed))
    return [*fixed, *extra]


def order_row(row: dict[str, float], fixed: Sequence[str]) -> dict[str, float]:
    """One epoch's row in column order: every ``fixed`` column (``nan`` where ``row`` lacks
    it), then ``row``'s other keys sorted; values as floats."""
    full = {c: math.nan for c in fixed}
    full.update(row)
    extra = sorted(k for k in full if k not in fixed)
    return {c: float(full[c]) for c in (*fixed, *extra)}


def write_metrics_csv(path: Path, rows: Sequence[dict[str, float]],
                      fixed: Sequence[str] | None = None) -> None:
    """Write ``rows`` (columns: ``metric_columns(rows, fixed)``; a key a row lacks is
    ``nan``; each value by ``csv_number``) atomically (``ovde.fileio.atomic_write``)."""
    cols = metric_columns(rows, fixed)
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow({k: csv_number(k, r.get(k, math.nan)) for k in cols})
    atomic_write(path, buf.getvalue())


def csv_number(key: str, value: float) -> str:
    """``epoch`` and ``env_steps`` as integers (``1``, not ``1.0``); every other value as the
    shortest repr that reads back as the same float."""
    v = float(value)
    return str(int(v)) if key in ("epoch", "env_steps") and v.is_integer() else repr(v)


def read_metrics(path: Path, columns: Sequence[str] | None = REQUIRED_COLUMNS
                 ) -> dict[str, np.ndarray]:
    """``columns`` of a metrics.csv (None: every column) as float arrays [epochs].

    ConfigError naming the file and line if a column asked for is missing, a row has the
    wrong number of fields, a value is not a number, or the epochs are not 1, 2, 3, ...
    """
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ConfigError(f"{path}: {exc.strerror}") from None
    except (csv.Error, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not a CSV file ({exc})") from None
    if not rows:
        raise ConfigError(f"{path}: empty (no header row)")
    header = [h.strip() for h in rows[0]]
    wanted = list(header if columns is None else columns)
    missing = [c for c in wanted if c not in header]
    if missing:
        raise ConfigError(f"{path}: missing column(s) {', '.join(missing)} (docs/runs.md "
                          "lists the columns)")
    idx = {c: header.index(c) for c in wanted}
    cols: dict[str, list[float]] = {c: [] for c in wanted}
    for lineno, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise ConfigError(f"{path} line {lineno}: {len(row)} fields, the header has "
                              f"{len(header)}")
        for c, i in idx.items():
            try:
                cols[c].append(float(row[i]))
            except ValueError:
                raise ConfigError(f"{path} line {lineno}: {c}={row[i]!r} is not a number"
                                  ) from None
    out = {c: np.asarray(v, dtype=np.float64) for c, v in cols.items()}
    if "epoch" in out:
        expected = np.arange(1, out["epoch"].shape[0] + 1, dtype=np.float64)
        if not np.array_equal(out["epoch"], expected):
            bad = int(np.flatnonzero(out["epoch"] != expected)[0])
            raise ConfigError(f"{path} line {bad + 2}: epoch={out['epoch'][bad]:g}, expected "
                              f"{bad + 1} (one row per epoch, 1, 2, 3, ...)")
    return out
