"""Callbacks: the side jobs of a run, hung off the loop (docs/architecture.md).

A ``Callback`` (in the spirit of SB3's ``BaseCallback``) overrides the hooks it needs; the
Trainer and ``ovde.train`` call them in this order::

    on_run_start(trainer, run_dir)
    on_step(trainer, step)            after every env step and its updates
    on_evaluation(trainer, evaluation) after the epoch's evaluation episodes
    on_epoch_end(trainer, row)        with the epoch's metrics row
    ...
    on_run_end(trainer)               once the run reached its total steps (not on an error)
    close()                           always, last

``trainer.record(key, value)`` from any hook adds ``value`` to the epoch's mean of ``key``,
which becomes a metrics.csv and TensorBoard column. A callback with state that must survive a
resume returns it from ``state_dict`` (tensors and plain data) and takes it back in
``load_state_dict``; it is saved in every checkpoint under the callback's ``name``.

The built-in ones: ``MetricsCSV``, ``NonFiniteGuard``, ``TensorBoard``, ``ProgressReport``,
``StateVisits`` and ``Checkpointer``; ``ovde.train`` adds them for a run directory and then
the user's own, before the ``Checkpointer``.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ovde.config import ConfigError
from ovde.errors import NonFiniteError

if TYPE_CHECKING:
    from ovde.explorers.base import ExploreOutput
    from ovde.progress import Mode
    from ovde.trainer import Trainer


@dataclass
class Step:
    """One env step as the loop saw it (actions in [-1, 1]^A, before scaling to the env)."""

    obs: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    explored: ExploreOutput | None
    """The explorer's output (behaviour mean and diagnostics); None in the warm-up."""


@dataclass
class Evaluation:
    """The deterministic evaluation episodes of one epoch."""

    returns: list[float] = field(default_factory=list)
    reached: list[float] = field(default_factory=list)
    """1.0 / 0.0 per episode whose env reports ``info["reached_goal"]`` (else empty)."""

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns)) if self.returns else math.nan

    @property
    def std(self) -> float:
        return float(np.std(self.returns)) if self.returns else math.nan

    @property
    def reached_goal(self) -> float:
        return float(np.mean(self.reached)) if self.reached else math.nan


class Callback:
    """Base class: every hook does nothing; override the ones you need."""

    @property
    def name(self) -> str:
        """The key of this callback's state in a checkpoint."""
        return type(self).__name__

    def on_run_start(self, trainer: Trainer, run_dir: Path | None) -> None:
        """Before the first step (also of a resumed run, after its state was restored)."""

    def on_step(self, trainer: Trainer, step: Step) -> None:
        """After every env step and its updates. Overriding it costs a call per step."""

    def on_evaluation(self, trainer: Trainer, evaluation: Evaluation) -> None:
        """After each epoch's evaluation, before its metrics row is made."""

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        """With the finished epoch's metrics row (``trainer.metrics[-1]``)."""

    def on_run_end(self, trainer: Trainer) -> None:
        """Once the run has reached its total steps (after the final checkpoint)."""

    def close(self) -> None:
        """Always called last, also after an error or a signal."""

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        return None


class CallbackList(Callback):
    """Several callbacks called in order."""

    def __init__(self, callbacks: Iterable[Callback] = ()) -> None:
        items = list(callbacks)
        for c in items:
            if not isinstance(c, Callback):
                raise TypeError(f"callbacks must be ovde.callbacks.Callback instances; got "
                                f"{type(c).__name__}")
        self.callbacks = items
        names = [c.name for c in self.callbacks]
        dup = sorted({n for n in names if names.count(n) > 1 and self._stateful(n)})
        if dup:
            raise ValueError(f"two stateful callbacks share the name {dup[0]!r}; give each a "
                             "distinct name")
        self._steppers = [c for c in self.callbacks
                          if type(c).on_step is not Callback.on_step]

    def _stateful(self, name: str) -> bool:
        return any(type(c).state_dict is not Callback.state_dict
                   for c in self.callbacks if c.name == name)

    def append(self, callback: Callback) -> None:
        self.__init__([*self.callbacks, callback])  # type: ignore[misc]

    @property
    def wants_steps(self) -> bool:
        """Whether any callback overrides ``on_step`` (else the loop skips the call)."""
        return bool(self._steppers)

    def on_run_start(self, trainer: Trainer, run_dir: Path | None) -> None:
        for c in self.callbacks:
            c.on_run_start(trainer, run_dir)

    def on_step(self, trainer: Trainer, step: Step) -> None:
        for c in self._steppers:
            c.on_step(trainer, step)

    def on_evaluation(self, trainer: Trainer, evaluation: Evaluation) -> None:
        for c in self.callbacks:
            c.on_evaluation(trainer, evaluation)

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        for c in self.callbacks:
            c.on_epoch_end(trainer, row)

    def on_run_end(self, trainer: Trainer) -> None:
        for c in self.callbacks:
            c.on_run_end(trainer)

    def close(self) -> None:
        errors = []
        for c in self.callbacks:
            try:
                c.close()
            except Exception as exc:  # close every one, then report the first failure
                errors.append(exc)
        if errors:
            raise errors[0]

    def state_dict(self) -> dict[str, Any]:
        return {c.name: s for c in self.callbacks if (s := c.state_dict())}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for c in self.callbacks:
            if c.name in state:
                c.load_state_dict(state[c.name])


# -- metrics files -----------------------------------------------------------------------------
def metric_columns(rows: Sequence[dict[str, float]]) -> list[str]:
    """The fixed ``METRIC_COLUMNS`` first, then every other key of ``rows``, sorted."""
    from ovde.trainer import METRIC_COLUMNS

    extra = sorted({k for r in rows for k in r} - set(METRIC_COLUMNS))
    return [*METRIC_COLUMNS, *extra]


def write_metrics_csv(path: Path, rows: Sequence[dict[str, float]]) -> None:
    """Write ``rows`` (columns: ``metric_columns``; a key a row lacks is ``nan``) via a
    temporary file and a rename."""
    cols = metric_columns(rows)
    tmp = Path(path).with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: _csv_number(k, r.get(k, math.nan)) for k in cols})
    tmp.replace(path)


def _csv_number(key: str, value: float) -> str:
    """``epoch`` and ``env_steps`` as integers (``1``, not ``1.0``); every other value as the
    shortest repr that reads back as the same float."""
    v = float(value)
    return str(int(v)) if key in ("epoch", "env_steps") and v.is_integer() else repr(v)


class MetricsCSV(Callback):
    """Rewrites ``metrics.csv`` (every row so far) after every epoch."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        write_metrics_csv(self.path, trainer.metrics)


class NonFiniteGuard(Callback):
    """Stops the run with NonFiniteError when a loss, diagnostic or parameter went NaN or
    infinite in the epoch (before any checkpoint of that epoch is written)."""

    def __init__(self, checkpoint_folder: Path | None = None) -> None:
        self.folder = checkpoint_folder

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        bad = trainer.nonfinite()
        if bad is None:
            return
        from ovde.checkpoint import latest_checkpoint

        found = latest_checkpoint(self.folder) if self.folder is not None else None
        kept = f"; the last good checkpoint {found[0]} is kept" if found else ""
        raise NonFiniteError(f"training stopped: {bad}{kept}")


class TensorBoard(Callback):
    """Every finite metrics value as a TensorBoard scalar at x = env steps (``tb/``)."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = Path(log_dir)
        self.writer: Any = None

    @staticmethod
    def writer_class() -> Any:
        """torch's SummaryWriter, or ConfigError with the install command."""
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            raise ConfigError("--tensorboard needs the tensorboard package: "
                              "pip install 'ovde[tensorboard]' (or run without --tensorboard)"
                              ) from None
        return SummaryWriter

    def on_run_start(self, trainer: Trainer, run_dir: Path | None) -> None:
        purge = trainer.env_steps if trainer.env_steps else None
        self.writer = self.writer_class()(str(self.log_dir), purge_step=purge)

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        for k, v in row.items():
            if k not in ("epoch", "env_steps") and math.isfinite(v):
                self.writer.add_scalar(k, v, trainer.env_steps)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class ProgressReport(Callback):
    """A progress bar on a terminal, periodic lines otherwise (``ovde.progress``)."""

    def __init__(self, mode: Mode = "auto") -> None:
        self.mode = mode
        self.bar: Any = None

    def on_run_start(self, trainer: Trainer, run_dir: Path | None) -> None:
        from ovde.progress import Progress

        self.bar = Progress(trainer.config.total_steps, trainer.env_steps, self.mode)

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        if self.bar is not None:
            self.bar.update(trainer.env_steps, trainer.epoch, row["eval_return_mean"])

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


# -- state visits ------------------------------------------------------------------------------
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


# -- checkpoints -------------------------------------------------------------------------------
class Checkpointer(Callback):
    """Writes ``trainer.state_dict()`` to ``folder`` every ``every_epochs`` epochs and whenever
    ``every_s`` seconds have passed since the last one (both checked at epoch ends; 0 turns
    either off), and at the end of the epochs that reach a step of ``keep_steps``, those kept
    for good (``ovde.checkpoint``, kept.json). ``save`` is also what ``ovde.train`` calls on a
    signal and at the end."""

    def __init__(self, folder: Path, every_epochs: int = 0, every_s: float = 0.0,
                 keep_steps: Iterable[int] = ()) -> None:
        self.folder = Path(folder)
        self.every_epochs, self.every_s = int(every_epochs), float(every_s)
        self.keep_steps = frozenset(int(s) for s in keep_steps)
        self.last_step: int | None = None
        self.last_time = time.monotonic()

    def save(self, trainer: Trainer) -> Path | None:
        """Write a checkpoint of ``trainer`` unless one of this step exists already; kept
        for good when the step is one of ``keep_steps``."""
        from ovde.checkpoint import save_checkpoint

        if self.last_step == trainer.env_steps:
            return None
        path = save_checkpoint(self.folder, trainer.state_dict(), trainer.env_steps,
                               keep=trainer.env_steps in self.keep_steps)
        self.last_step, self.last_time = trainer.env_steps, time.monotonic()
        return path

    def on_run_start(self, trainer: Trainer, run_dir: Path | None) -> None:
        self.last_time = time.monotonic()
        if trainer.env_steps:  # a resumed run: its checkpoint is this step
            self.last_step = trainer.env_steps

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        if trainer.done:  # the final checkpoint is written by ovde.train
            return
        by_epoch = self.every_epochs and trainer.epoch % self.every_epochs == 0
        by_time = self.every_s and time.monotonic() - self.last_time >= self.every_s
        if by_epoch or by_time or trainer.env_steps in self.keep_steps:
            self.save(trainer)
