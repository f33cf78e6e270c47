"""The parent's bookkeeping of a sweep: the index entry of every run, the counts, the reporter."""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ovde.sweep.index import (
    ERRORS,
    FORMAT,
    INDEX,
    RUNS,
    STATUSES,
    finished_summary,
    now,
    write_index,
)
from ovde.sweep.plan import RunPlan
from ovde.sweep.report import Reporter, last_epoch, progress_line, result_line
from ovde.sweep.spec import SweepSpec


@dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    sweep_dir: Path
    index: dict[str, Any]
    skipped: list[str]
    """Runs already finished before this call."""

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.index["counts"])

    @property
    def ok(self) -> bool:
        return self.counts["done"] == len(self.index["runs"])


class SweepState:
    """The parent's bookkeeping: the index, the counts, the reporter."""

    def __init__(self, sweep_dir: Path, spec: SweepSpec, plans: list[RunPlan],
                 old: dict[str, Any] | None, backend: str, quiet: bool,
                 source: str | None) -> None:
        self.dir = sweep_dir
        self.plans = {p.run_id: p for p in plans}
        self.t_start = time.time()
        old_runs = (old or {}).get("runs", {})
        runs: dict[str, dict[str, Any]] = {}
        self.skipped: list[str] = []
        for p in plans:
            prev = old_runs.get(p.run_id, {})
            entry = {"algo": p.algo, "env": p.env, "env_id": p.config.env_id, "seed": p.seed,
                     "grid": p.grid, "status": "pending", "host": None, "start": None,
                     "end": None, "wall_s": None, "final_eval_return": None, "error": None,
                     "attempts": int(prev.get("attempts", 0)), "resumed_from": None}
            summary = finished_summary(self.run_dir(p.run_id))
            if summary is not None:
                entry.update({k: prev[k] for k in ("host", "start", "end", "resumed_from")
                              if k in prev})
                entry.update(status="done", wall_s=summary.get("wall_s"),
                             final_eval_return=summary.get("final_eval_return"))
                self.skipped.append(p.run_id)
            runs[p.run_id] = entry
        self.index: dict[str, Any] = {
            "format": FORMAT, "spec": json.loads(json.dumps(spec.to_dict(), default=str)),
            "source": source if old is None else old.get("source", source),
            "created": (old or {}).get("created", now()), "updated": now(),
            "host": socket.gethostname(), "pid": os.getpid(), "backend": backend,
            "counts": {}, "runs": runs,
        }
        self._count()
        self.reporter = Reporter(len(runs), len(self.skipped), quiet)
        self._last_write = 0.0
        self._owed = False
        self._steps0 = {run_id: self._steps_done(run_id) for run_id in runs}

    def run_dir(self, run_id: str) -> Path:
        return self.dir / RUNS / run_id

    def _count(self) -> dict[str, int]:
        counts = dict.fromkeys(STATUSES, 0)
        for r in self.index["runs"].values():
            counts[r["status"]] += 1
        self.index["counts"] = counts
        return counts

    def write(self, force: bool = True) -> None:
        """Write the index; ``force=False`` skips a write within 2 s of the last one and
        leaves it owed, for :meth:`poll_running` to make once the 2 s are up (otherwise a run
        marked running just after another stays pending on disk until the next event,
        which in a long sweep may be an hour away)."""
        t = time.monotonic()
        if not force and t - self._last_write < 2.0:
            self._owed = True
            return
        self.index["updated"] = now()
        self._count()
        write_index(self.dir / INDEX, self.index)
        self._last_write = t
        self._owed = False

    def todo(self) -> list[dict[str, Any]]:
        """The tasks of every run not finished, marked submitted (attempts + 1)."""
        tasks = []
        for run_id, r in self.index["runs"].items():
            if r["status"] == "done":
                continue
            r.update(status="pending", error=None, end=None)
            r["attempts"] += 1
            tasks.append({"run_id": run_id, "run_dir": str(self.run_dir(run_id)),
                          "config": self.plans[run_id].config.to_dict()})
        return tasks

    def poll_running(self, unfinished: Iterable[str]) -> None:
        """Mark as running every submitted run whose directory shows this sweep's work
        (config.yaml written since the sweep started: ``ovde train`` writes it when the run
        starts or resumes)."""
        changed = False
        for run_id in unfinished:
            r = self.index["runs"][run_id]
            if r["status"] != "pending":
                continue
            try:
                mtime = (self.run_dir(run_id) / "config.yaml").stat().st_mtime
            except OSError:
                continue
            if mtime >= self.t_start - 1.0:
                r.update(status="running", start=now())
                changed = True
        if changed:
            self.reporter.update(self._count())
        if changed or self._owed:
            self.write(force=False)
        if self.reporter.beat_due():
            self.reporter.heartbeat([self._progress(run_id) for run_id, r
                                     in self.index["runs"].items() if r["status"] == "running"])

    def _progress(self, run_id: str) -> str:
        """A running run's progress from its metrics.csv (what the parent can see of it on
        any backend that shares the sweep directory)."""
        cfg = self.plans[run_id].config
        return progress_line(run_id, last_epoch(self.run_dir(run_id) / "metrics.csv"), cfg.epochs)

    def _steps_done(self, run_id: str) -> int:
        """A run's env steps done: all when it is done, else those of its metrics.csv's last
        epoch."""
        cfg = self.plans[run_id].config
        if self.index["runs"][run_id]["status"] == "done":
            return cfg.total_steps
        epoch = last_epoch(self.run_dir(run_id) / "metrics.csv") or 0
        return min(epoch * cfg.steps_per_epoch, cfg.total_steps)

    def eta_s(self) -> float | None:
        """Seconds left at this invocation's pace: its elapsed time times the env steps left
        in the runs pending or running over the env steps done since it started. A resumed
        run's earlier steps count as neither, so one that resumes near its end does not make
        the rest look quick; a run that went back (to its last checkpoint, or to the start)
        counts from where it went back to. Steps, not epochs, so that runs of other epoch
        sizes mix; warm-up steps are cheaper than learning ones, so a fresh sweep's first
        estimates are low. None before any step is done."""
        done = left = 0
        for run_id, r in self.index["runs"].items():
            n = self._steps_done(run_id)
            self._steps0[run_id] = min(self._steps0[run_id], n)
            done += n - self._steps0[run_id]
            if r["status"] in ("pending", "running"):
                left += self.plans[run_id].config.total_steps - n
        if done <= 0:
            return None
        return (time.monotonic() - self.reporter.t0) * left / done

    def finish(self, result: dict[str, Any]) -> None:
        r = self.index["runs"][result["run_id"]]
        for k in ("status", "host", "start", "end", "wall_s", "final_eval_return", "error"):
            if k in result:
                r[k] = result[k]
        if "resumed_from" in result:
            r["resumed_from"] = result["resumed_from"]
        if result["status"] == "failed" and result.get("traceback"):
            err_dir = self.dir / ERRORS
            err_dir.mkdir(exist_ok=True)
            (err_dir / f"{result['run_id']}.txt").write_text(result["traceback"])
        self.write()
        self.reporter.finished(result_line(result), self.index["counts"],
                               None if self.reporter.quiet else self.eta_s())

    def fail(self, run_id: str, error: str) -> None:
        self.finish({"run_id": run_id, "status": "failed", "error": error, "end": now()})

    def close(self) -> SweepResult:
        self.reporter.close()
        self.write()
        return SweepResult(self.dir, self.index, self.skipped)
