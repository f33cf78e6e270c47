"""Running a sweep: the sweep directory's lock, the parent's signals, the chosen backend."""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path
from typing import Any

from ovde.config import ConfigError
from ovde.runlock import RunLock
from ovde.sweep.index import INDEX, RUNS, check_sweep_dir
from ovde.sweep.local import default_workers, run_local
from ovde.sweep.plan import RunPlan, expand
from ovde.sweep.ray_backend import import_ray, run_ray
from ovde.sweep.spec import SweepSpec
from ovde.sweep.state import SweepResult, SweepState


class SweepInterrupted(KeyboardInterrupt):
    """SIGINT (Ctrl-C) or SIGTERM stopped the sweep; ``signum`` says which (the exit status is
    128 + signum). On the local pool the runs in flight wrote a checkpoint first."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _SignalsToInterrupt:
    """In the sweep's parent (main thread only): SIGTERM, SIGINT and SIGHUP (a closed terminal
    or ssh session) raise SweepInterrupted, so ``kill <pid>`` stops a sweep as Ctrl-C does;
    the previous handlers come back on exit."""

    def __enter__(self) -> _SignalsToInterrupt:
        self._old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                self._old[sig] = signal.signal(sig, self._raise)
        return self

    @staticmethod
    def _raise(signum: int, _frame: Any) -> None:
        raise SweepInterrupted(signum)

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def prepare(sweep_dir: str | Path, spec: SweepSpec) -> tuple[Path, list[RunPlan],
                                                              dict[str, Any] | None]:
    """Validate everything and write nothing: (absolute sweep dir, runs, existing index)."""
    path = Path(sweep_dir).expanduser().resolve()
    plans = expand(spec)
    old = check_sweep_dir(path, spec)
    return path, plans, old


def run_sweep(sweep_dir: str | Path, spec: SweepSpec, *, backend: str = "local",
              workers: int | None = None, address: str | None = None,
              max_retries: int = 3, gpus_per_run: float = 1.0, quiet: bool = False,
              source: str | None = None) -> SweepResult:
    """Run every unfinished run of ``spec`` under ``sweep_dir``; see the module docstring.

    Args:
        backend: "local" (a process pool of ``workers`` processes, default: cores // the
            runs' torch threads) or "ray" (Ray tasks on the cluster at ``address``; None
            starts a local Ray instance unless one is already initialised).
        max_retries: Ray's retries of a task whose worker died (each resumes its run).
        gpus_per_run: Ray ``num_gpus`` of a run whose ``device`` is cuda.
        source: how the spec was given (e.g. "suite table5"), kept in the index.

    Raises ConfigError before anything is written for bad input, a directory of another
    spec, or a missing ray. A failed run does not raise: its index entry says why.
    """
    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend {backend!r}: choose 'local' or 'ray'")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: must be >= 1")
    if max_retries < 0:
        raise ConfigError(f"--max-retries {max_retries}: must be >= 0")
    ray = import_ray() if backend == "ray" else None
    plans = expand(spec)  # bad input is refused before anything is created
    path = Path(sweep_dir).expanduser().resolve()
    if path.exists() and not path.is_dir():
        raise ConfigError(f"sweep dir {path}: exists and is not a directory")
    with RunLock(path) as lock:  # one sweep per directory (RunError naming the holder)
        old = check_sweep_dir(path, spec)
        note = lock.stale_message()
        if note is not None and not quiet:
            print(note.replace("stale lock", "stale sweep lock"), file=sys.stderr)
        return _run_locked(path, spec, plans, old, backend=backend, workers=workers,
                           address=address, max_retries=max_retries, ray=ray,
                           gpus_per_run=gpus_per_run, quiet=quiet, source=source)


def _run_locked(path: Path, spec: SweepSpec, plans: list[RunPlan], old: dict[str, Any] | None,
                *, backend: str, workers: int | None, address: str | None, max_retries: int,
                ray: Any, gpus_per_run: float, quiet: bool, source: str | None) -> SweepResult:
    """``run_sweep`` once the sweep directory's lock is held."""
    (path / RUNS).mkdir(parents=True, exist_ok=True)
    sweep = SweepState(path, spec, plans, old, backend, quiet, source)
    tasks = sweep.todo()
    sweep.write()
    with _SignalsToInterrupt():
        try:
            if tasks and backend == "local":
                threads = max(max(1, p.config.torch_threads) for p in plans)
                n = min(workers or default_workers(threads), len(tasks))
                sweep.index["workers"] = n
                run_local(sweep, tasks, n)
            elif tasks:
                run_ray(ray, sweep, tasks, address, max_retries, gpus_per_run)
        except KeyboardInterrupt as exc:
            name = signal.Signals(getattr(exc, "signum", signal.SIGINT)).name
            for r in sweep.index["runs"].values():
                if r["status"] in ("pending", "running"):
                    r.update(status="failed", error=f"interrupted ({name}); rerun the same "
                                                    "command to resume")
            sweep.close()
            raise
    return sweep.close()


def summarize(result: SweepResult) -> str:
    """The sweep's last line."""
    c = result.counts
    skipped = f" ({len(result.skipped)} already finished)" if result.skipped else ""
    return (f"sweep {result.sweep_dir}: {len(result.index['runs'])} runs, {c['done']} done"
            f"{skipped}, {c['failed']} failed; index {result.sweep_dir / INDEX}")
