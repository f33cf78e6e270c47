"""The score windows of the paper's tables, below the loop, the run summary and the tables.

``window_size`` is the one definition of how many final epochs a score averages; summary.json
(``ovde.runs``), the tables (``ovde.analysis.tables``) and the studies all call it. Numpy only.

- ``last100``: the last ``min(last, epochs)`` epochs (Tables 5 and 6, "average return over
  last 100 epoch").
- ``last8pct``: the last ``ceil(8% of the training epochs)``, at least 1, at most ``last``
  (Table 3, "last 8% epoch (or at most the last 100 epoch)"); the training epochs are those
  after the warm-up (``warmup_epochs``), the paper's epochs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ovde.config import ConfigError

METRICS: tuple[str, ...] = ("last100", "last8pct")
"""The score windows, by name (``ovde table --metric``)."""


def check_choice(name: str, value: str, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``; ConfigError naming ``name`` otherwise."""
    if value not in choices:
        raise ConfigError(f"{name} {value!r}: choose one of {', '.join(choices)}")
    return value


def window_size(epochs: int, metric: str, last: int = 100, warmup: int = 0) -> int:
    """Epochs averaged: ``min(last, epochs)`` (``last100``) or ``ceil(0.08 * (epochs -
    warmup))``, at least 1, at most ``last`` (``last8pct``: 8% of the training epochs, the
    paper's epochs; integer arithmetic, so 1250 training epochs give 100)."""
    check_choice("--metric", metric, METRICS)
    if epochs <= 0:
        return 0
    if metric == "last100":
        return min(last, epochs)
    return min(epochs, max(1, min(last, -(-8 * max(0, epochs - warmup) // 100))))


def warmup_epochs(learning_starts: int, steps_per_epoch: int) -> int:
    """Epochs that end before the first update, ``learning_starts // steps_per_epoch``: the
    warm-up, which rlkit collects before its epoch 0 and ovde counts as epochs
    (docs/decisions.md)."""
    return max(0, int(learning_starts) // max(1, int(steps_per_epoch)))


def last_fraction_mean(values: list[float], cap: int = 100, warmup: int = 0) -> float:
    """Mean of the last ``window_size(len(values), "last8pct", cap, warmup)`` values: Table 3's
    "last 8% epoch (or at most the last 100 epoch)" over the epochs after ``warmup`` warm-up
    epochs (the paper's epochs are training epochs). nan values are skipped."""
    k = window_size(len(values), "last8pct", cap, warmup)
    tail = [v for v in values[-k:] if not math.isnan(v)] if k else []
    return float(np.mean(tail)) if tail else math.nan
