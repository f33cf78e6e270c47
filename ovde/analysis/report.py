"""Small helpers for Markdown reports of a study: run ids, number cells, Markdown tables and
per-group means (``ovde.analysis.tables``' formatters and the study scripts in ``studies/``).

Standard library and numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RunId:
    """A sweep's run id, ``ALGO__ENV[__KEY=VALUE...]__sSEED`` (docs/experiments.md), parsed."""

    algo: str
    env: str
    grid: tuple[str, ...]
    """The ``key=value`` parts, in their order in the id (``explore_step=0.005``)."""
    seed: int | None
    """From the final ``s<seed>`` part; None if the id has none."""

    @classmethod
    def parse(cls, run_id: str) -> RunId:
        parts = run_id.split("__")
        seed = None
        if len(parts) > 2 and parts[-1][:1] == "s" and parts[-1][1:].isdigit():
            seed = int(parts[-1][1:])
        return cls(parts[0], parts[1] if len(parts) > 1 else "",
                   tuple(p for p in parts[2:] if "=" in p), seed)


def setting_of(run_dir: Path, algo: str) -> str:
    """``algo`` and the grid values of the run directory's id: ``ovde_g explore_step=0.005``
    (the env is not part of it)."""
    return " ".join([algo, *RunId.parse(Path(run_dir).name).grid])


def fmt_cell(v: object) -> str:
    """A report cell: floats to 4 significant digits (``nan`` as is), None as ``-``."""
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return "-" if v is None else str(v)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]],
                   right_from: int | None = None) -> list[str]:
    """The lines of a Markdown table: columns from ``right_from`` on right-aligned (None:
    all left); a ``|`` inside a cell is escaped."""
    right = len(header) if right_from is None else right_from

    def esc(c: str) -> str:
        return c.replace("|", "\\|")

    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---" if i < right else "---:" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(esc(c) for c in row) + " |" for row in rows]
    return lines


def group_means(rows: Sequence[dict[str, Any]], key: Callable[[dict[str, Any]], Hashable],
                cols: Sequence[str]) -> list[tuple[Any, int, list[str]]]:
    """Per group of ``rows`` (``key(row)``, in sorted order): the group, its number of rows
    and, per column of ``cols``, the mean of its non-nan values as a ``fmt_cell`` (``nan``
    when there are none)."""
    out = []
    for k in sorted({key(r) for r in rows}):  # type: ignore[type-var]
        rs = [r for r in rows if key(r) == k]
        cells = []
        for c in cols:
            vals = [float(r[c]) for r in rs if not math.isnan(float(r[c]))]
            cells.append(fmt_cell(float(np.mean(vals))) if vals else "nan")
        out.append((k, len(rs), cells))
    return out
