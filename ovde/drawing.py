"""The figure helpers every drawing module shares (``ovde.plots``, ``ovde.analysis.figures``,
``ovde.analysis.inspect_draw``).

Matplotlib is used through ``Figure`` and the Agg canvas directly, so drawing never changes
the user's pyplot backend and works without a display; it is imported on first use.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Any


def wrap_text(text: str, width: int, indent: str = "") -> str:
    """``text`` with each of its lines wrapped at spaces to ``width`` characters (the
    continuation lines start with ``indent``): titles and legend entries that carry an
    algorithm's setting would otherwise run into the next panel."""
    return "\n".join(textwrap.fill(line, width, break_long_words=False,
                                    break_on_hyphens=False, subsequent_indent=indent)
                      for line in text.split("\n"))


def new_figure(size: tuple[float, float]) -> Any:
    """A ``matplotlib.figure.Figure`` of ``size`` inches at 100 dpi on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100)
    FigureCanvasAgg(fig)
    return fig


def panel_figure(n_panels: int, panel: tuple[float, float] = (5.0, 3.4)
                 ) -> tuple[Any, list[Any]]:
    """A figure of ``n_panels`` axes, at most 3 per row, each about ``panel`` inches (the
    figure at least 6 inches wide, 0.8 inches added for the titles), and its axes."""
    cols = min(3, n_panels)
    rows = math.ceil(n_panels / cols)
    fig = new_figure((max(6.0, panel[0] * cols), panel[1] * rows + 0.8))
    axes = [fig.add_subplot(rows, cols, i + 1) for i in range(n_panels)]
    return fig, axes


def save_figure(fig: Any, out_base: Path, *, tight_layout: bool = False) -> list[Path]:
    """``out_base``.png and ``out_base``.pdf (the folder created); ``tight_layout`` first if
    asked."""
    if tight_layout:
        fig.tight_layout()
    out_base.parent.mkdir(parents=True, exist_ok=True)
    paths = [out_base.with_suffix(".png"), out_base.with_suffix(".pdf")]
    for p in paths:
        fig.savefig(p)
    return paths
