"""The sweep's reporter: a progress bar on stderr and one stdout line per finished run."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

HEARTBEAT_S = 600.0
"""How often a sweep whose stderr is not a terminal (a log file, a job's output) prints where
its running runs are: a run can take an hour, and one line per finished run is then the only
sign of life."""


class Reporter:
    """The progress bar (stderr, tqdm; a plain line per finished run when stderr is not a
    terminal, and every ``heartbeat_s`` one line per running run) and one stdout line per
    finished run."""

    def __init__(self, total: int, initial: int, quiet: bool,
                 heartbeat_s: float | None = None) -> None:
        self.quiet = quiet
        self.total, self.t0 = total, time.monotonic()
        self.heartbeat_s = HEARTBEAT_S if heartbeat_s is None else heartbeat_s
        self._last_beat = self.t0
        self._eta = "?"
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            # tqdm's own "remaining" divides by the runs finished since the start, which a
            # resumed run near its end makes far too short: the postfix carries eta_text's.
            self.bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr,
                            dynamic_ncols=True, desc="sweep",
                            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]")

    def status(self, counts: dict[str, int]) -> str:
        return (f"{counts['done']} done, {counts['running']} running, "
                f"{counts['failed']} failed, {counts['pending']} pending")

    def update(self, counts: dict[str, int], eta_s: float | None = None) -> None:
        if self.bar is not None:
            if eta_s is not None:
                self._eta = eta_text(eta_s)
            self.bar.set_postfix_str(f"{self.status(counts)}, ETA {self._eta}", refresh=False)
            self.bar.n = counts["done"] + counts["failed"]
            self.bar.refresh()

    def beat_due(self) -> bool:
        """Whether it is time for :meth:`heartbeat` (never with a bar or ``quiet``)."""
        return (not self.quiet and self.bar is None
                and time.monotonic() - self._last_beat >= self.heartbeat_s)

    def heartbeat(self, lines: list[str]) -> None:
        """One stderr line per running run (``lines``: each run's progress)."""
        self._last_beat = time.monotonic()
        for line in lines:
            print(f"[ovde sweep] running {line}", file=sys.stderr, flush=True)

    def finished(self, line: str, counts: dict[str, int], eta_s: float | None = None) -> None:
        """A finished run's line; without a bar also the counts and ``eta_s`` (the sweep's
        estimate of the seconds left, ``SweepState.eta_s``; "?" when None)."""
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(line, file=sys.stdout)
            self.update(counts, eta_s)
            return
        print(line, flush=True)
        n = counts["done"] + counts["failed"]
        eta = "?" if eta_s is None else eta_text(eta_s)
        print(f"[ovde sweep] {n}/{self.total} | {self.status(counts)} | ETA {eta}",
              file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def eta_text(seconds: float) -> str:
    """``h:mm:ss``."""
    left = int(seconds)
    return f"{left // 3600}:{left % 3600 // 60:02d}:{left % 60:02d}"


def result_line(r: dict[str, Any]) -> str:
    if r["status"] == "done":
        ret = r.get("final_eval_return")
        ret_s = f"{ret:.2f}" if isinstance(ret, (int, float)) else "n/a"
        wall = r.get("wall_s")
        wall_s = f"{wall:.1f} s" if isinstance(wall, (int, float)) else "n/a"
        return f"done    {r['run_id']}  final eval return {ret_s}  wall {wall_s}"
    return f"failed  {r['run_id']}  {r.get('error')}"


def last_epoch(metrics: Path) -> int | None:
    """The epoch of the last complete row of a run's ``metrics.csv`` (its first column), read
    from the file's tail; None before the first row or without the file."""
    try:
        with metrics.open("rb") as fh:
            fh.seek(0, 2)
            size = fh.tell()
            fh.seek(max(0, size - 65536))
            tail = fh.read().decode("utf-8", errors="replace")
    except OSError:
        return None
    for line in reversed(tail.split("\n")[:-1]):  # the last piece: an unfinished row or ""
        first = line.split(",", 1)[0]
        if first.isdigit():
            return int(first)
    return None


def progress_line(run_id: str, epoch: int | None, epochs: int) -> str:
    """``run_id: epoch e/E (p%)`` of a heartbeat, or ``run_id: starting``."""
    if epoch is None:
        return f"{run_id}: starting"
    return f"{run_id}: epoch {epoch}/{epochs} ({100.0 * epoch / max(epochs, 1):.0f}%)"
