"""The callback protocol (``Callback``), what the loop hands its hooks (``Step``,
``Evaluation``) and ``CallbackList``; the hooks' order is in ``ovde.callbacks``' docstring."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ovde.explorers.base import ExploreOutput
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
