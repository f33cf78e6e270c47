"""Figures drawn from a run's files (results are data: no retraining to redraw).

Matplotlib is used through ``Figure`` and the Agg canvas directly, so drawing never changes
the user's pyplot backend and works without a display.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ovde.drawing import new_figure
from ovde.metrics import read_metrics


def plot_learning_curve(metrics_csv: Path, out: Path, title: str = "") -> Path:
    """Evaluation return (mean +/- std over the evaluation episodes) against env steps."""
    m = read_metrics(Path(metrics_csv), columns=None)
    fig = new_figure((6.0, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    if m:
        x, y, s = m["env_steps"], m["eval_return_mean"], m["eval_return_std"]
        ax.plot(x, y, color="tab:blue", lw=1.5, label="evaluation return")
        ax.fill_between(x, y - s, y + s, color="tab:blue", alpha=0.2, lw=0)
        if np.any(np.isfinite(m["train_return"])):
            ax.plot(x, m["train_return"], color="tab:orange", lw=1.0, alpha=0.8,
                    label="training return")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.set_title(title or "learning curve", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out)
    return Path(out)


def plot_state_visits(counts: np.ndarray, out: Path,
                      walls: Sequence[tuple[float, float, float, float]] = (),
                      goal: tuple[float, float] | None = None, title: str = "",
                      extent: tuple[float, float, float, float] = (-1.0, 1.0, -1.0, 1.0)
                      ) -> Path:
    """Heatmap of visit counts (``counts[ix, iy]``) over ``extent`` = (x0, x1, y0, y1),
    log colour scale, with the map's walls (black) and goal (blue star) drawn on top."""
    from matplotlib.colors import LogNorm

    fig = new_figure((4.6, 4.0))
    ax = fig.add_subplot(1, 1, 1)
    c = np.asarray(counts, dtype=np.float64).T  # imshow rows are y
    vmax = max(1.0, float(c.max()))
    im = ax.imshow(np.where(c > 0, c, math.nan), origin="lower", extent=extent,
                   cmap="viridis", norm=LogNorm(vmin=1.0, vmax=vmax), interpolation="nearest")
    fig.colorbar(im, ax=ax, label="visits")
    for x0, y0, x1, y1 in walls:
        ax.plot([x0, x1], [y0, y1], color="black", lw=2)
    if goal is not None:
        ax.plot([goal[0]], [goal[1]], marker="*", color="tab:blue", ms=12, mec="white")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_title(title or f"state visits ({int(c.sum())} steps)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out)
    return Path(out)
