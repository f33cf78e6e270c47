"""State visits: counts per cell of a grid over the env's 2-D position, per window of env
steps (``StateVisits``, ``VisitWindows``; docs/inspect.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ovde.callbacks.base import Callback, Step
from ovde.config import ConfigError

if TYPE_CHECKING:
    from ovde.trainer import Trainer


VISIT_BINS = 50
"""Cells per axis of the state-visit grid (GridChaos: 0.04 wide, less than the base 0.1)."""


def position_spec(env: Any) -> tuple[tuple[int, int], tuple[tuple[float, float], ...]] | None:
    """``(position_dims, position_bounds)`` if the env exposes a 2-D position, else None.

    The protocol (docs/architecture.md): the env, or one of its wrappers, has the attributes
    ``position_dims = (i, j)``, the observation entries that hold the position, and
    ``position_bounds = ((x_low, x_high), (y_low, y_high))``. GridChaos has them;
    ``ovde.envs.wrappers.PositionObservation`` adds them to any env.
    """
    try:
        dims = env.get_wrapper_attr("position_dims")
        bounds = env.get_wrapper_attr("position_bounds")
    except AttributeError:
        return None
    dims = (int(dims[0]), int(dims[1]))
    bounds = ((float(bounds[0][0]), float(bounds[0][1])),
              (float(bounds[1][0]), float(bounds[1][1])))
    return dims, bounds


@dataclass
class VisitWindows:
    """State-visit counts per window of ``window`` env steps, stored sparsely.

    Window k holds the steps k * window + 1 .. (k + 1) * window (env steps counted from 1, the
    position of the state each action was taken in). Closed windows are kept as the flat
    indices ``ix * bins + iy`` of their visited cells and those cells' counts, concatenated;
    window k's entries are ``cells[offsets[k]:offsets[k + 1]]``. ``partial`` is the window in
    progress (dense). Memory: 8 bytes (int32 cell + int32 count) per visited cell per window,
    so at most 8 * min(window, bins**2) bytes per window and 8 bytes per env step in all;
    a GridChaos run of 135,000 steps with window 1000 keeps at most 1.1 MB (docs/inspect.md).
    """

    window: int
    bins: int
    extent: tuple[float, float, float, float]
    """(x0, x1, y0, y1): the position bounds the grid covers."""
    cells: np.ndarray
    """int32 [nnz] flat cell index ix * bins + iy."""
    counts: np.ndarray
    """int32 [nnz] visits of that cell in its window."""
    offsets: np.ndarray
    """int64 [closed windows + 1]."""
    partial: np.ndarray
    """int64 [bins, bins] the window in progress."""
    env_steps: int
    """Steps recorded: closed windows * window + the partial window's visits."""

    @property
    def closed(self) -> int:
        return int(self.offsets.shape[0] - 1)

    def dense(self, k: int) -> np.ndarray:
        """Window k's counts [bins, bins] (``counts[ix, iy]``); k == closed is ``partial``."""
        if k == self.closed:
            return self.partial.copy()
        out = np.zeros(self.bins * self.bins, dtype=np.int64)
        lo, hi = int(self.offsets[k]), int(self.offsets[k + 1])
        np.add.at(out, self.cells[lo:hi], self.counts[lo:hi])
        return out.reshape(self.bins, self.bins)

    def between(self, start: int, stop: int) -> np.ndarray:
        """The visits of env steps start + 1 .. stop [bins, bins]: the windows from
        start / window to stop / window (the partial window when ``stop`` is the last
        recorded step). ``start`` and ``stop`` must be window boundaries (or ``stop`` =
        ``env_steps``); ConfigError naming the nearest ones otherwise."""
        w = self.window
        if not 0 <= start < stop <= self.env_steps:
            raise ConfigError(f"--from {start} --to {stop}: need 0 <= from < to <= "
                              f"{self.env_steps} (the steps recorded)")
        if start == 0 and stop == self.env_steps:
            return self.total()
        if w <= 0:
            raise ConfigError(f"--from {start} --to {stop}: this run kept no visit windows "
                              f"(visit_window=0), only the whole run's (--from 0 --to "
                              f"{self.env_steps})")
        for name, v in (("--from", start), ("--to", stop)):
            if v % w and v != self.env_steps:
                raise ConfigError(f"{name} {v}: visits are recorded per window of {w} env "
                                  f"steps; use a multiple of {w} (e.g. {v // w * w} or "
                                  f"{min(-(-v // w) * w, self.env_steps)})")
        out = np.zeros((self.bins, self.bins), dtype=np.int64)
        for k in range(start // w, -(-stop // w)):
            out += self.dense(k)
        return out

    def total(self) -> np.ndarray:
        """Every window plus the partial one: the whole-run counts."""
        out = self.partial.astype(np.int64).ravel().copy()
        np.add.at(out, self.cells, self.counts)
        return out.reshape(self.bins, self.bins)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """What ``state_visits_windows.npz`` holds (``from_arrays`` reads it back)."""
        return {"window": np.array(self.window), "bins": np.array(self.bins),
                "extent": np.array(self.extent, dtype=np.float64), "cells": self.cells,
                "counts": self.counts, "offsets": self.offsets, "partial": self.partial,
                "env_steps": np.array(self.env_steps)}

    @classmethod
    def from_arrays(cls, a: Any) -> VisitWindows:
        ext = [float(v) for v in np.asarray(a["extent"])]
        return cls(int(a["window"]), int(a["bins"]), (ext[0], ext[1], ext[2], ext[3]),
                   np.asarray(a["cells"], dtype=np.int32),
                   np.asarray(a["counts"], dtype=np.int32),
                   np.asarray(a["offsets"], dtype=np.int64),
                   np.asarray(a["partial"], dtype=np.int64), int(a["env_steps"]))


class StateVisits(Callback):
    """Visits per cell of a ``bins`` x ``bins`` grid over the env's 2-D position, all training
    steps (the position of the state each action was taken in); at the end
    ``state_visits.npy`` (``counts[ix, iy]``), ``state_visits.png`` and, with ``window`` > 0,
    ``state_visits_windows.npz`` (``VisitWindows``: the counts per window of ``window`` env
    steps, which add up to ``state_visits.npy``) in the run directory.

    Memory: ``bins**2`` int64 counts for the whole run and for the window in progress (20 kB
    each for 50 x 50), plus the closed windows, sparse: 8 bytes per visited cell per window
    (``VisitWindows``). Closing a window (every ``window`` steps) costs one pass over the
    window's ``bins**2`` cells.
    """

    def __init__(self, env: Any, bins: int = VISIT_BINS, window: int = 0) -> None:
        spec = position_spec(env)
        if spec is None:
            raise ValueError("StateVisits needs an env with position_dims and position_bounds "
                             "(see ovde.callbacks.position_spec)")
        (self.ix, self.iy), ((self.x0, self.x1), (self.y0, self.y1)) = spec
        self.bins = int(bins)
        self.window = int(window)
        self.counts = np.zeros((self.bins, self.bins), dtype=np.int64)
        self.partial = np.zeros((self.bins, self.bins), dtype=np.int64)
        self._cells: list[np.ndarray] = []
        self._wcounts: list[np.ndarray] = []
        self.run_dir: Path | None = None

    def cell(self, obs: np.ndarray) -> tuple[int, int]:
        """The grid cell of an observation's position (clipped to the grid)."""
        b = self.bins
        ix = int((float(obs[self.ix]) - self.x0) / (self.x1 - self.x0) * b)
        iy = int((float(obs[self.iy]) - self.y0) / (self.y1 - self.y0) * b)
        return min(max(ix, 0), b - 1), min(max(iy, 0), b - 1)

    def on_run_start(self, trainer: Trainer, run_dir: Path | None) -> None:
        self.run_dir = run_dir

    def on_step(self, trainer: Trainer, step: Step) -> None:
        c = self.cell(step.obs)
        self.counts[c] += 1
        if self.window:
            self.partial[c] += 1
            if trainer.env_steps % self.window == 0:
                self._close_window()

    def _close_window(self) -> None:
        flat = self.partial.ravel()
        nz = np.flatnonzero(flat)
        self._cells.append(nz.astype(np.int32))
        self._wcounts.append(flat[nz].astype(np.int32))
        self.partial[...] = 0

    def windows(self) -> VisitWindows:
        """The per-window record so far (``VisitWindows``; with ``window`` 0 the whole-run
        counts as its partial window)."""
        extent = (self.x0, self.x1, self.y0, self.y1)
        if not self.window:
            return VisitWindows(0, self.bins, extent, np.zeros(0, np.int32),
                                np.zeros(0, np.int32), np.zeros(1, np.int64),
                                self.counts.copy(), int(self.counts.sum()))
        sizes = [len(c) for c in self._cells]
        offsets = np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]).astype(np.int64)
        cells = np.concatenate(self._cells) if self._cells else np.zeros(0, np.int32)
        counts = np.concatenate(self._wcounts) if self._wcounts else np.zeros(0, np.int32)
        steps = len(self._cells) * self.window + int(self.partial.sum())
        return VisitWindows(self.window, self.bins, extent, cells.astype(np.int32),
                            counts.astype(np.int32), offsets, self.partial.copy(), steps)

    def on_run_end(self, trainer: Trainer) -> None:
        if self.run_dir is None:
            return
        from ovde import plots

        np.save(self.run_dir / "state_visits.npy", self.counts)
        if self.window:
            arrays: dict[str, Any] = self.windows().to_arrays()
            np.savez_compressed(self.run_dir / "state_visits_windows.npz", **arrays)
        u = trainer.env.unwrapped
        plots.plot_state_visits(self.counts, self.run_dir / "state_visits.png",
                                walls=getattr(u, "walls", ()), goal=getattr(u, "goal", None),
                                extent=(self.x0, self.x1, self.y0, self.y1))

    def state_dict(self) -> dict[str, Any]:
        import torch

        w = self.windows()
        return {"counts": torch.from_numpy(self.counts.copy()), "window": self.window,
                "bins": self.bins, "extent": list(w.extent),
                "window_cells": torch.from_numpy(w.cells), "window_counts":
                torch.from_numpy(w.counts), "window_offsets": torch.from_numpy(w.offsets),
                "partial": torch.from_numpy(w.partial)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.counts[...] = state["counts"].numpy()
        if "window_offsets" not in state or int(state.get("window", 0)) != self.window:
            if self.window:  # a checkpoint from before visit windows existed
                import warnings

                warnings.warn("the checkpoint holds no state-visit windows: this resumed run "
                              "keeps only the whole-run visit counts", stacklevel=2)
                self.window = 0
            return
        if not self.window:
            return
        offsets = state["window_offsets"].numpy()
        cells, counts = state["window_cells"].numpy(), state["window_counts"].numpy()
        self._cells = [cells[a:b].copy() for a, b in zip(offsets[:-1], offsets[1:],
                                                          strict=True)]
        self._wcounts = [counts[a:b].copy() for a, b in zip(offsets[:-1], offsets[1:],
                                                            strict=True)]
        self.partial[...] = state["partial"].numpy()

    @staticmethod
    def windows_from_state(state: dict[str, Any],
                           extent: tuple[float, float, float, float] = (-1.0, 1.0, -1.0, 1.0)
                           ) -> VisitWindows:
        """The ``VisitWindows`` of a checkpoint's StateVisits state; a state written before
        windows existed gives its whole-run counts as the one (partial) window, over
        ``extent``."""
        counts = state["counts"].numpy().astype(np.int64)
        if "window_offsets" not in state:
            return VisitWindows(0, counts.shape[0], extent, np.zeros(0, np.int32),
                                np.zeros(0, np.int32), np.zeros(1, np.int64), counts,
                                int(counts.sum()))
        ext = [float(v) for v in state["extent"]]
        return VisitWindows(int(state["window"]), int(state["bins"]),
                            (ext[0], ext[1], ext[2], ext[3]),
                            state["window_cells"].numpy().astype(np.int32),
                            state["window_counts"].numpy().astype(np.int32),
                            state["window_offsets"].numpy().astype(np.int64),
                            state["partial"].numpy().astype(np.int64), int(counts.sum()))
