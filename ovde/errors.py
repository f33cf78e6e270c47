"""The exceptions a run raises besides ``ovde.config.ConfigError`` (docs/runs.md)."""

from __future__ import annotations

import re
import shlex
import signal
from pathlib import Path


class ConfigError(ValueError):
    """A setting has a value it cannot take; the message names the setting and the value
    (also importable from ``ovde.config``)."""


class CheckpointError(RuntimeError):
    """A checkpoint is missing, truncated, corrupted or not an ovde checkpoint."""


class RunError(RuntimeError):
    """A run directory cannot be used as asked (exists, belongs to another config, ...)."""


class RunFinished(RuntimeError):
    """``--resume`` of a run that already reached its total steps: nothing to do."""


class NonFiniteError(RuntimeError):
    """A loss, diagnostic or parameter went NaN or infinite; the message says which and when."""


class RunInterrupted(RuntimeError):
    """SIGINT, SIGTERM or SIGHUP stopped the run after a checkpoint was written."""

    def __init__(self, signum: int, env_steps: int, run_dir: Path | None) -> None:
        self.signum, self.env_steps, self.run_dir = signum, env_steps, run_dir
        name = signal.Signals(signum).name
        where = (f"; checkpoint written, continue with: ovde train --resume "
                 f"{shlex.quote(str(run_dir))}"
                 if run_dir is not None else "")
        super().__init__(f"interrupted by {name} at env step {env_steps}{where}")


def one_line(exc: BaseException) -> str:
    """An exception as one short line: Gymnasium's "... was raised from the environment
    creator for ID with kwargs (...)" wrappers removed, whitespace collapsed, at most 300
    characters; the type named when the text alone would not say what failed (anything but
    a ValueError, TypeError or ``ovde.config.ConfigError`` with a message)."""
    text = re.sub(r" was raised from the environment creator for \S+ with kwargs \(.*?\)"
                  r"(?= was raised|$)", "", str(exc))
    text = " ".join(text.split())[:300]
    if isinstance(exc, (ValueError, TypeError)) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
