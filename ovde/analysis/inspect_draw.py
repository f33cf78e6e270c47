"""Drawing ``ovde inspect``'s figures from their numbers (``ovde.analysis.inspect``): per-action
bars (Fig. 3c), uncertainty maps (Fig. 7d-f) and state-visit heatmaps (Fig. 7a-c), each as PNG
and PDF with its numbers as CSV. Numpy and Matplotlib only (no torch)."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ovde.drawing import new_figure, save_figure, wrap_text

if TYPE_CHECKING:
    from ovde.analysis.inspect import ActionsData, MapData

COLUMNS: tuple[str, ...] = ("q_mean", "sigma_epistemic", "sigma_aleatoric", "phi", "m",
                            "objective", "sigma_q", "q_ub")
"""What ``ovde.analysis.inspect.action_values`` returns per (state, action), each [B]:

* ``q_mean``: mu of Eq. 11, the mean over critics and quantiles;
* ``sigma_epistemic``, ``sigma_aleatoric``: Eqs. 11-12 (``ovd_math.quantile_moments``);
* ``phi``: Phi_{Z^pi}(z-bar), Eq. 13 (``ovd.z_pi = "gaussian"``) or 14 (``"quantile"``);
* ``m``: Eq. 15, log(Phi / C) + 1;
* ``objective``: Eq. 9, Phi log(Phi / C) (without the constant 1 / C, docs/explorers.md);
* ``sigma_q``: DOAC's uncertainty, the std over the critics' expected values;
* ``q_ub``: DOAC's upper bound mean_k Q_k + beta_UB * sigma_q.

``phi``, ``m`` and ``objective`` are means over the K z-bar samples (K = ``ovd.k_samples``).
"""

def write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([repr(float(v)) if isinstance(v, float | np.floating) else v for v in r])
    return path


def draw_map_features(ax: Any, env_unwrapped: Any = None, walls: Sequence[Any] = (),
                      goal: Any = None) -> None:
    """The map's walls (black) and goal (blue star) on top of a heatmap (GridChaos)."""
    if env_unwrapped is not None:
        walls, goal = getattr(env_unwrapped, "walls", ()), getattr(env_unwrapped, "goal", None)
    for x0, y0, x1, y1 in walls:
        ax.plot([x0, x1], [y0, y1], color="black", lw=1.5)
    if goal is not None:
        ax.plot([goal[0]], [goal[1]], marker="*", color="tab:blue", ms=10, mec="white")


def draw_heatmap(fig: Any, ax: Any, values: np.ndarray, extent: Sequence[float], label: str,
                 log: bool = False, vmax: float | None = None, cmap: str = "viridis") -> Any:
    """``values[ix, iy]`` as an image over ``extent`` = (x0, x1, y0, y1) with a colour bar;
    ``log``: log colour (cells with 0 left blank)."""
    from matplotlib.colors import LogNorm

    v = np.asarray(values, dtype=np.float64).T  # imshow rows are y
    if log:
        top = max(1.0, float(np.nanmax(v)) if vmax is None else vmax)
        im = ax.imshow(np.where(v > 0, v, math.nan), origin="lower", extent=tuple(extent),
                       cmap=cmap, norm=LogNorm(vmin=1.0, vmax=top), interpolation="nearest")
    else:
        im = ax.imshow(v, origin="lower", extent=tuple(extent), cmap=cmap,
                       interpolation="nearest")
    fig.colorbar(im, ax=ax, label=label, fraction=0.046, pad=0.04)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    return im


BAR_SERIES: tuple[tuple[str, str], ...] = (
    ("sigma_epistemic", "σ epistemic (Eq. 11)"), ("sigma_aleatoric", "σ aleatoric (Eq. 12)"),
    ("phi", "Φ (Eq. 13/14)"), ("objective", "objective Φ log(Φ/C) (Eq. 9)"),
)
"""The left panel of the ``actions`` figure (Fig. 3c's bars)."""


def plot_actions(data: ActionsData, out_base: Path, title: str) -> list[Path]:
    """Grouped bars per action: the Fig. 3c quantities (left) and DOAC's Q_UB beside the mean
    Q (right); PNG, PDF and CSV (one row per action)."""
    fig = new_figure((11.0, 4.6))
    left, right = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    n = len(data.labels)
    x = np.arange(n)
    width = 0.8 / len(BAR_SERIES)
    for i, (key, label) in enumerate(BAR_SERIES):
        left.bar(x + (i - (len(BAR_SERIES) - 1) / 2) * width, data.values[key], width,
                 label=label, color=f"C{i}")
    left.axhline(0.0, color="black", lw=0.6)
    left.set_xticks(x, data.labels, rotation=30 if n > 6 else 0)
    left.set_title("OVD-Explorer's terms", fontsize=10)
    left.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1 - 0.08 * (n > 6)),
                ncol=2)
    left.grid(alpha=0.3, axis="y")
    # Q_UB as bars and the mean Q as marks, on an axis zoomed to them (Q is often far from 0
    # and beta_UB sigma_Q small beside it).
    q, ub = data.values["q_mean"], data.values["q_ub"]
    lo, hi = float(min(q.min(), ub.min())), float(max(q.max(), ub.max()))
    span = hi - lo if hi > lo else max(abs(hi), 1.0) * 1e-3
    bottom = lo - 0.5 * span
    right.bar(x, ub - bottom, 0.6, bottom=bottom, color="C5", label="DOAC's Q_UB")
    right.plot(x, q, "_", color="black", ms=28, mew=2, label="mean Q (Eq. 11)")
    right.set_ylim(bottom, hi + 0.3 * span)
    right.set_xticks(x, data.labels, rotation=30 if n > 6 else 0)
    right.set_title("DOAC: Q_UB = mean_k Q_k + β_UB σ_Q (axis not from 0)", fontsize=10)
    right.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1 - 0.08 * (n > 6)),
                 ncol=2)
    right.grid(alpha=0.3, axis="y")
    state = ", ".join(f"{v:.3g}" for v in data.state[:6]) + (", ..." if data.state.size > 6
                                                            else "")
    fig.suptitle(f"{title} at state ({state})", fontsize=9)
    fig.tight_layout()
    paths = save_figure(fig, out_base)
    a_dim = data.actions.shape[1]
    header = ["label", *(f"action_{j}" for j in range(a_dim)), *COLUMNS]
    rows = [[lab, *map(float, data.actions[j]), *(float(data.values[k][j]) for k in COLUMNS)]
            for j, lab in enumerate(data.labels)]
    paths.append(write_csv(out_base.with_suffix(".csv"), header, rows))
    return paths


MAP_PANELS: tuple[tuple[str, str, str], ...] = (
    ("sigma_aleatoric", "σ aleatoric (Eq. 12; Fig. 7d)", "σ aleatoric"),
    ("ratio", "σ epistemic / σ aleatoric (Fig. 7e)", "ratio"),
    ("sigma_q", "DOAC's σ_Q, std of the critics' Q (Fig. 7f)", "σ_Q"),
)


def plot_map(data: MapData, out_base: Path, title: str, env_unwrapped: Any = None
             ) -> list[Path]:
    """Three maps (Fig. 7d-f) at the policy's mean action; PNG, PDF and CSV (one row per grid
    state)."""
    dx = (data.xs[1] - data.xs[0]) if data.xs.size > 1 else 1.0
    dy = (data.ys[1] - data.ys[0]) if data.ys.size > 1 else 1.0
    extent = (data.xs[0] - dx / 2, data.xs[-1] + dx / 2, data.ys[0] - dy / 2,
              data.ys[-1] + dy / 2)
    fig = new_figure((13.5, 4.4))
    for i, (key, label, short) in enumerate(MAP_PANELS):
        ax = fig.add_subplot(1, 3, i + 1)
        draw_heatmap(fig, ax, data.values[key], extent, short, cmap="magma")
        draw_map_features(ax, env_unwrapped)
        ax.set_title(label, fontsize=9)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    paths = save_figure(fig, out_base)
    n = data.xs.size
    o_dim, a_dim = data.states.shape[-1], data.actions.shape[-1]
    header = ["ix", "iy", *(f"obs_{j}" for j in range(o_dim)),
              *(f"action_{j}" for j in range(a_dim)), *COLUMNS, "ratio"]
    rows = [[ix, iy, *map(float, data.states[ix, iy]), *map(float, data.actions[ix, iy]),
             *(float(data.values[k][ix, iy]) for k in (*COLUMNS, "ratio"))]
            for ix in range(n) for iy in range(n)]
    paths.append(write_csv(out_base.with_suffix(".csv"), header, rows))
    return paths


def visits_csv(path: Path, panels: Sequence[tuple[str, np.ndarray]],
               extent: Sequence[float]) -> Path:
    """One row per cell: ix, iy, the cell's centre and each panel's visits."""
    bins = panels[0][1].shape[0]
    x0, x1, y0, y1 = extent
    rows = [[ix, iy, x0 + (ix + 0.5) * (x1 - x0) / bins, y0 + (iy + 0.5) * (y1 - y0) / bins,
             *(int(c[ix, iy]) for _, c in panels)] for ix in range(bins) for iy in range(bins)]
    return write_csv(path, ["ix", "iy", "x", "y", *(name for name, _ in panels)], rows)


VISIT_COLUMNS = 5
VISIT_TITLE_WIDTH = 48
"""A visits panel's title wraps at this many characters (a setting-qualified algorithm's
label is about 90), so that the titles of neighbouring panels do not overlap."""


def plot_visits(panels: Sequence[tuple[str, np.ndarray]], extent: Sequence[float],
                out_base: Path, title: str, env_unwrapped: Any = None,
                walls: Sequence[Any] = (), goal: Any = None) -> list[Path]:
    """State-visit heatmaps side by side on one log colour scale (Fig. 7a-c), with the map's
    walls and goal, at most ``VISIT_COLUMNS`` to a row (a study's 20 runs in one row would be
    unreadable); PNG, PDF and CSV."""
    cols = min(VISIT_COLUMNS, len(panels))
    rows = -(-len(panels) // cols)
    fig = new_figure((4.4 * cols + 0.6, 4.3 * rows))
    top = max(1.0, *(float(c.max()) for _, c in panels))
    for i, (name, counts) in enumerate(panels):
        ax = fig.add_subplot(rows, cols, i + 1)
        draw_heatmap(fig, ax, counts, extent, "visits", log=True, vmax=top)
        draw_map_features(ax, env_unwrapped, walls, goal)
        ax.set_title(wrap_text(f"{name} ({int(counts.sum())} steps)", VISIT_TITLE_WIDTH),
                     fontsize=9)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    paths = save_figure(fig, out_base)
    paths.append(visits_csv(out_base.with_suffix(".csv"), panels, extent))
    return paths


