"""The sweep's reporter: a progress bar on stderr and one stdout line per finished run."""

from __future__ import annotations

import sys
import time
from typing import Any


class Reporter:
    """The progress bar (stderr, tqdm; a plain line per finished run when stderr is not a
    terminal) and one stdout line per finished run."""

    def __init__(self, total: int, initial: int, quiet: bool) -> None:
        self.quiet = quiet
        self.total, self.initial, self.t0 = total, initial, time.monotonic()
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr,
                            dynamic_ncols=True, desc="sweep")

    def status(self, counts: dict[str, int]) -> str:
        return (f"{counts['done']} done, {counts['running']} running, "
                f"{counts['failed']} failed, {counts['pending']} pending")

    def update(self, counts: dict[str, int]) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(self.status(counts), refresh=False)
            self.bar.n = counts["done"] + counts["failed"]
            self.bar.refresh()

    def finished(self, line: str, counts: dict[str, int]) -> None:
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(line, file=sys.stdout)
            self.update(counts)
            return
        print(line, flush=True)
        n = counts["done"] + counts["failed"]
        new = n - self.initial
        eta = "?"
        if new > 0:
            left = (time.monotonic() - self.t0) / new * (self.total - n)
            eta = f"{int(left) // 3600}:{int(left) % 3600 // 60:02d}:{int(left) % 60:02d}"
        print(f"[ovde sweep] {n}/{self.total} | {self.status(counts)} | ETA {eta}",
              file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def result_line(r: dict[str, Any]) -> str:
    if r["status"] == "done":
        ret = r.get("final_eval_return")
        ret_s = f"{ret:.2f}" if isinstance(ret, (int, float)) else "n/a"
        wall = r.get("wall_s")
        wall_s = f"{wall:.1f} s" if isinstance(wall, (int, float)) else "n/a"
        return f"done    {r['run_id']}  final eval return {ret_s}  wall {wall_s}"
    return f"failed  {r['run_id']}  {r.get('error')}"
