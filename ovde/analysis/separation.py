"""When one algorithm's learning curve separates from another's: Fig. 4(b)'s claim ("OVDE above
DSAC from about the middle of training") as numbers (docs/experiments.md, "Separation").

Descriptive statistics of the curves that ``ovde plot --kind curves`` draws
(``ovde.analysis.figures.curves``: each seed's evaluation return smoothed by a trailing moving
average of ``smooth`` epochs, cut to the epochs every seed has, averaged over the seeds). For
each pair of algorithms in a setting, X is the one whose curve ends higher (on a tie, the
first in the table's order) and Y the other:

- **end gap**: X's curve minus Y's at the last epoch;
- **mean gap**: the same, averaged over the training epochs (those after the warm-up);
- **share above**: the share of the training epochs at which X's curve is strictly above Y's;
- **separation epoch**: the first training epoch from which X's curve is strictly above Y's at
  every epoch to the end; none where the curves end tied.

Epochs count from the run's start, the warm-up included, as every table does (the paper's
training epoch is ours minus the warm-up). These describe the mean curves of a few seeds; they
are not a test (the probability of improvement, pi.md, is the one with an interval).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ovde.analysis.collect import Study, setting_label
from ovde.analysis.report import markdown_table
from ovde.analysis.tables import run_warmup_epochs


@dataclass(frozen=True)
class Gap:
    """How curve ``x`` stands against curve ``y`` over the training epochs (pure numbers)."""

    end_gap: float
    mean_gap: float
    share_above: float
    separation_index: int | None
    """Index into the curves of the separation epoch; None where the curves end tied or
    there is no training epoch."""


def gap(x: np.ndarray, y: np.ndarray, start: int) -> Gap:
    """``x`` against ``y`` (two curves [epochs], equal length, ``x[-1] >= y[-1]``) from index
    ``start`` (the first training epoch) on: the end gap, the mean gap and the share of those
    epochs with ``x > y``, and the first index from which ``x > y`` holds to the end."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"curves of shapes {x.shape} and {y.shape}: need two equal 1-d curves")
    if start < 0 or start >= x.size:
        return Gap(math.nan, math.nan, math.nan, None)
    d = x[start:] - y[start:]
    if d[-1] < 0:
        raise ValueError("x must be the curve that ends higher (x[-1] >= y[-1])")
    above = d > 0
    index: int | None = None
    if above[-1]:
        below = np.flatnonzero(~above)
        index = start + (int(below[-1]) + 1 if below.size else 0)
    return Gap(float(d[-1]), float(d.mean()), float(above.mean()), index)


@dataclass(frozen=True)
class SeparationRow:
    """One pair of algorithms in one setting."""

    setting: tuple[tuple[str, Any], ...]
    x: str
    y: str
    seeds_x: int
    seeds_y: int
    epochs: int
    """The epochs both curves have (the shortest seed's)."""
    warmup: int
    smooth: int
    gap: Gap
    separation_epoch: int | None


def separation(study: Study, smooth: int = 10) -> list[SeparationRow]:
    """Every pair of algorithms within each setting that has two or more (X the one that ends
    higher), in the table's order."""
    from ovde.analysis.figures import curves

    groups = study.groups()
    out = []
    for setting, panel in curves(study, smooth=smooth).items():
        warm = max(run_warmup_epochs(r) for runs in groups[setting].values() for r in runs)
        for i, a in enumerate(panel):
            for b in panel[i + 1:]:
                n = min(a.epochs.size, b.epochs.size)
                x, y = (b, a) if b.mean[n - 1] > a.mean[n - 1] else (a, b)
                g = gap(x.mean[:n], y.mean[:n], warm)
                epoch = None if g.separation_index is None else int(x.epochs[g.separation_index])
                out.append(SeparationRow(setting, x.algorithm, y.algorithm, x.seeds, y.seeds, n,
                                         warm, smooth, g, epoch))
    return out


def separation_caption(smooth: int) -> str:
    return (f"Separation of the learning curves (the mean over seeds of each seed's evaluation "
            f"return, smoothed by a trailing moving average of {smooth} epochs, as `ovde plot "
            f"--kind curves` draws them), for each pair of algorithms in a setting, X the one "
            f"that ends higher: X - Y at the last epoch and averaged over the training epochs "
            f"(after the warm-up), the share of the training epochs with X above Y, and the "
            f"first epoch from which X stays above Y to the end (epochs from the run's start, "
            f"the warm-up included; none: the curves end tied). Descriptive, not a test: "
            f"pi.md has the intervals.")


def _num(x: float, digits: int = 2) -> str:
    return "" if not math.isfinite(x) else f"{x:.{digits}f}"


def separation_markdown(rows: Sequence[SeparationRow]) -> str:
    cells = [[setting_label(r.setting), r.x, r.y, f"{r.seeds_x} / {r.seeds_y}", str(r.epochs),
              str(r.warmup), _num(r.gap.end_gap), _num(r.gap.mean_gap),
              _num(r.gap.share_above, 3),
              "none" if r.separation_epoch is None else str(r.separation_epoch)]
             for r in rows]
    header = ["setting", "X (ends higher)", "Y", "seeds", "epochs", "warm-up",
              "X - Y at the end", "mean X - Y", "share X above Y", "X above Y from epoch"]
    return (separation_caption(rows[0].smooth if rows else 10) + "\n\n"
            + "\n".join(markdown_table(header, cells, right_from=3)) + "\n")


def separation_csv(rows: Sequence[SeparationRow]) -> str:
    from ovde.analysis.tables import _csv, _csv_num

    return _csv(["setting", "x", "y", "seeds_x", "seeds_y", "epochs", "warmup_epochs",
                 "smooth", "end_gap", "mean_gap", "share_above", "separation_epoch"],
                [[setting_label(r.setting), r.x, r.y, r.seeds_x, r.seeds_y, r.epochs,
                  r.warmup, r.smooth, _csv_num(r.gap.end_gap), _csv_num(r.gap.mean_gap),
                  _csv_num(r.gap.share_above),
                  "" if r.separation_epoch is None else r.separation_epoch] for r in rows])
