"""Sweeps: a grid of ordinary runs, on a local process pool or a Ray cluster (docs/experiments.md).

A *spec* names algorithms, environments, seeds, a preset, fixed settings and a grid of settings;
:func:`expand` turns it into one :class:`RunPlan` per combination, each with a resolved
``Config`` and a readable, deterministic run id (``ovde_g__GridChaos-v0__noise=A__s3``).
:func:`run_sweep` writes every run as an ordinary run directory (the files of ``ovde train``,
docs/runs.md) at ``SWEEP_DIR/runs/<run_id>`` and keeps an index, ``SWEEP_DIR/sweep.json``,
that only the parent process writes and always replaces atomically.

Every run's body is :func:`run_task`: finished (``summary.json``) -> nothing to do; a
checkpoint -> resume it; otherwise clear the directory (holding its run lock) and start
fresh. Rerunning a sweep, a retried Ray task and a run killed before its first checkpoint all
go through it.

Who writes: the sweep's parent holds ``SWEEP_DIR/.lock`` (``ovde.runlock.RunLock``) for as
long as it runs, so a second ``ovde sweep`` on the same directory is refused in one line
naming the holder; each run directory's own lock decides who writes that run, and a run
directory is cleared only by a process that holds its lock. A pool worker whose parent died
(SIGKILL, out of memory) notices within a second, stops its run with a checkpoint and exits.

Backends: ``local`` (``concurrent.futures.ProcessPoolExecutor`` with the spawn context) and
``ray`` (each run a Ray task with its CPUs and GPUs; Ray schedules and retries; ray is imported
only then).

The package, one module per job: ``spec`` (the spec, flags, seeds, suites; torch-free),
``plan`` (expansion and run ids), ``index`` (``sweep.json``), ``worker`` (:func:`run_task`),
``local`` and ``ray_backend`` (the backends), ``report`` (progress), ``state`` (the parent's
bookkeeping), ``run`` (:func:`run_sweep`), ``repair``. ``import ovde.sweep`` loads only the
spec; the other names load on first use (they import the training stack, torch included).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ovde.config import ConfigError
from ovde.sweep.spec import (
    DEFAULT_ENV,
    DEFAULT_SEEDS,
    DEFAULT_TORCH_THREADS,
    MAX_RUNS,
    SPEC_KEYS,
    EnvEntry,
    SweepSpec,
    describe_suite,
    load_spec_file,
    load_suite,
    parse_seeds,
    spec_from_dict,
    spec_with_flags,
    suite_names,
)

_LAZY = {
    "FORMAT": "index", "INDEX": "index", "RUNS": "index", "ERRORS": "index",
    "STATUSES": "index", "check_sweep_dir": "index", "read_index": "index",
    "write_index": "index",
    "RunPlan": "plan", "expand": "plan",
    "CALLBACKS_ENV": "worker", "run_task": "worker",
    "PARENT_POLL_S": "local", "default_workers": "local",
    "SweepResult": "state",
    "SweepInterrupted": "run", "prepare": "run", "run_sweep": "run", "summarize": "run",
    "repair_sweep": "repair",
}
"""Public names of the modules that import the training stack: loaded on first use."""

if TYPE_CHECKING:
    from ovde.sweep.index import (
        ERRORS,
        FORMAT,
        INDEX,
        RUNS,
        STATUSES,
        check_sweep_dir,
        read_index,
        write_index,
    )
    from ovde.sweep.local import PARENT_POLL_S, default_workers
    from ovde.sweep.plan import RunPlan, expand
    from ovde.sweep.repair import repair_sweep
    from ovde.sweep.run import SweepInterrupted, prepare, run_sweep, summarize
    from ovde.sweep.state import SweepResult
    from ovde.sweep.worker import CALLBACKS_ENV, run_task


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f"ovde.sweep.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ovde.sweep' has no attribute {name!r}")


__all__ = [
    "CALLBACKS_ENV", "DEFAULT_ENV", "DEFAULT_SEEDS", "DEFAULT_TORCH_THREADS", "ERRORS",
    "FORMAT", "INDEX", "MAX_RUNS", "PARENT_POLL_S", "RUNS", "SPEC_KEYS", "STATUSES",
    "ConfigError", "EnvEntry", "RunPlan", "SweepInterrupted", "SweepResult", "SweepSpec",
    "check_sweep_dir", "default_workers", "describe_suite", "expand", "load_spec_file",
    "load_suite", "parse_seeds", "prepare", "read_index", "repair_sweep", "run_sweep",
    "run_task", "spec_from_dict", "spec_with_flags", "suite_names", "summarize", "write_index",
]
