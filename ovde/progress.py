"""Progress reporting: a tqdm bar on a terminal, plain periodic lines otherwise, or nothing.

Progress goes to stderr, so stdout keeps only the run's final line. Updated once per epoch
(the loop has no per-step hook: no cost in the hot loop).
"""

from __future__ import annotations

import math
import sys
import time
from typing import IO, Literal

Mode = Literal["auto", "bar", "log", "none"]


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(s)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _terminal_columns(stream: IO[str]) -> int:
    """The terminal's width, 0 where it reports none (then the bar is drawn 80 wide: tqdm's
    dynamic width would be 0 and the bar would show nothing for the whole run)."""
    import os

    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


class Progress:
    """Reports env steps, steps/s, the last evaluation return and the ETA.

    Args:
        total: the run's total env steps.
        initial: steps already done (a resumed run).
        mode: "bar" (tqdm), "log" (a line at most every ``log_every_s`` seconds and at the
            end), "none", or "auto": "bar" if ``stream`` is a terminal, else "log".
    """

    def __init__(self, total: int, initial: int = 0, mode: Mode = "auto",
                 log_every_s: float = 10.0, stream: IO[str] | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "log"
        self.mode = mode
        self.total, self.initial, self.log_every_s = total, initial, log_every_s
        self.t0 = time.perf_counter()
        self.last_log = -math.inf
        self.bar = None
        if mode == "bar":
            from tqdm import tqdm

            sized = _terminal_columns(self.stream) > 0  # a tty may report 0 x 0 (no size)
            self.bar = tqdm(total=total, initial=initial, unit="step", dynamic_ncols=sized,
                            ncols=None if sized else 80, file=self.stream, smoothing=0.1)

    def update(self, env_steps: int, epoch: int, eval_return: float,
               compile_s: float | None = None) -> None:
        """Report the state after an epoch (``compile_s``: what compiling the update took)."""
        if self.bar is not None:
            self.bar.update(env_steps - self.bar.n)
            extra = {} if compile_s is None else {"compile": _fmt_s(compile_s)}
            self.bar.set_postfix(epoch=epoch, eval=f"{eval_return:.2f}", refresh=False, **extra)
            return
        if self.mode != "log":
            return
        now = time.perf_counter()
        if now - self.last_log < self.log_every_s and env_steps < self.total:
            return
        self.last_log = now
        elapsed = now - self.t0
        rate = (env_steps - self.initial) / elapsed if elapsed > 0 else math.nan
        eta = (self.total - env_steps) / rate if rate and rate > 0 else math.nan
        print(f"[ovde] step {env_steps}/{self.total} ({100 * env_steps / self.total:.0f}%) | "
              f"epoch {epoch} | {rate:.0f} steps/s | eval return {eval_return:.2f} | "
              f"ETA {_fmt_s(eta)}"
              + ("" if compile_s is None else f" | compiled in {_fmt_s(compile_s)}"),
              file=self.stream, flush=True)

    def message(self, text: str) -> None:
        """Print a line without breaking the bar (suppressed in "none" mode)."""
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        elif self.mode != "none":
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
