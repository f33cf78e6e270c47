"""The built-in side jobs of a run: metrics.csv, the non-finite guard, TensorBoard, progress
and checkpoints (``ovde.callbacks``)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ovde.callbacks.base import Callback
from ovde.config import ConfigError
from ovde.errors import NonFiniteError
from ovde.metrics import write_metrics_csv

if TYPE_CHECKING:
    from ovde.progress import Mode
    from ovde.trainer import Trainer


class MetricsCSV(Callback):
    """Rewrites ``metrics.csv`` (every row so far) after every epoch."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def on_epoch_end(self, trainer: Trainer, row: dict[str, float]) -> None:
        write_metrics_csv(self.path, trainer.metrics, trainer.columns)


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
            self.bar.update(trainer.env_steps, trainer.epoch, row["eval_return_mean"],
                            getattr(trainer.learner, "compile_s", None))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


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
