"""The body of every sweep run, as a worker process (a local pool's or Ray's) executes it.

:func:`run_task`: finished (``summary.json``) -> nothing to do; a checkpoint -> resume it;
otherwise clear the directory (holding its run lock) and start fresh.
"""

from __future__ import annotations

import importlib
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ovde import train as train_run
from ovde.checkpoint import latest_checkpoint
from ovde.config import Config, ConfigError
from ovde.errors import one_line
from ovde.runlock import LOCK_NAME, RunLock
from ovde.sweep.index import finished_summary, now

CALLBACKS_ENV = "OVDE_SWEEP_CALLBACKS"
"""``module:function``: when set, every sweep run also gets the callbacks that
``function(task)`` returns (``task`` as :func:`run_task` takes it). The variable is read in the
worker, so it reaches a local pool's processes and, set before ``ray.init``, Ray's; the tests
inject their faults through it (tests/sweep_faults.py). Unset: no effect and no cost."""


def task_callbacks(task: dict[str, Any]) -> list[Any]:
    """The callbacks that ``OVDE_SWEEP_CALLBACKS`` names for ``task``, or none."""
    target = os.environ.get(CALLBACKS_ENV)
    if not target:
        return []
    module, _, name = target.partition(":")
    if not module or not name:
        raise ConfigError(f"{CALLBACKS_ENV}={target!r}: expected module:function")
    return list(getattr(importlib.import_module(module), name)(task))


def _clear_run_dir(run_dir: Path) -> None:
    """Empty a run directory that has no checkpoint, holding its lock: RunError (nothing
    deleted) when another process holds it. The directory itself and the lock file stay;
    ``train`` takes the lock again and checks that the directory is still empty."""
    with RunLock(run_dir):
        for entry in run_dir.iterdir():
            if entry.name == LOCK_NAME:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()


def run_task(task: dict[str, Any], handle_signals: bool = False,
             stop_when: Callable[[], bool] | None = None) -> dict[str, Any]:
    """One run, as a worker executes it: finished -> nothing; a checkpoint -> resume it;
    otherwise clear the run directory and start fresh. Never raises for a failed run: the
    result says ``status`` "done" or "failed" with a one-line ``error`` and the traceback.

    ``task``: ``run_id``, ``run_dir`` (absolute), ``config`` (``Config.to_dict()``).
    ``handle_signals``: SIGINT/SIGTERM finish the current step, write a checkpoint and end the
    run as failed with ``RunInterrupted`` (the local pool's workers; Ray cancels its tasks).
    ``stop_when``: polled after every step; True stops the run as SIGTERM does.
    """
    run_dir = Path(task["run_dir"])
    out: dict[str, Any] = {"run_id": task["run_id"], "host": socket.gethostname(),
                           "pid": os.getpid(), "start": now(), "resumed_from": None}
    t0 = time.perf_counter()
    try:
        summary = finished_summary(run_dir)
        if summary is None:
            config = Config.from_dict(task["config"])
            found = latest_checkpoint(run_dir / "checkpoints") if run_dir.is_dir() else None
            if found is not None:
                out["resumed_from"] = int(found[1]["env_steps"])
            elif run_dir.exists():  # killed before its first checkpoint: start again
                _clear_run_dir(run_dir)
            train_run(config, run_dir, resume=found is not None,
                      callbacks=task_callbacks(task), progress="none",
                      handle_signals=handle_signals, stop_when=stop_when)
            summary = finished_summary(run_dir) or {}
        out.update(status="done", final_eval_return=summary.get("final_eval_return"),
                   wall_s=summary.get("wall_s"), env_steps=summary.get("env_steps"),
                   error=None)
    except Exception as exc:  # noqa: BLE001 - a failed run is reported, the sweep goes on
        out.update(status="failed", error=one_line(exc), traceback=traceback.format_exc())
    out["end"] = now()
    out["task_s"] = time.perf_counter() - t0
    return out
