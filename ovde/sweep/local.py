"""The local backend: a ``concurrent.futures.ProcessPoolExecutor`` (spawn context) whose workers
stop their runs with a checkpoint on SIGINT/SIGTERM or when the sweep's parent dies.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

from ovde.errors import one_line
from ovde.sweep.index import now
from ovde.sweep.worker import run_task

if TYPE_CHECKING:
    from ovde.sweep.state import SweepState

_STOP: Any = None
"""In a local pool's worker: the pool's stop event (``multiprocessing.Event``), set by the
parent when the sweep is interrupted."""
_ORPHANED = threading.Event()
"""In a local pool's worker: set when the sweep's parent process has died."""
_BUSY = threading.Event()
"""In a local pool's worker: set while it runs a task."""
PARENT_POLL_S = 0.5
"""How often a pool worker checks that the sweep's parent is alive."""


def _watch_parent(parent: int) -> None:
    """A pool worker's daemon thread: once the parent is gone (the worker was re-parented),
    an idle worker exits at once (it would otherwise wait on the pool's pipe for good: every
    worker holds its write end, so it never sees end-of-file), and a busy one stops its run at
    the next step with a checkpoint (``_run_task_local``), then exits. Polling the parent pid
    works on every POSIX system and, unlike ``prctl(PR_SET_PDEATHSIG)``, is not fooled by the
    death of the parent's thread that started the worker."""
    if os.getppid() != parent:  # started by another process than the pool's owner: watch it
        parent = os.getppid()
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    _ORPHANED.set()
    if not _BUSY.is_set():
        os._exit(1)


def _local_worker_init(stop: Any, parent: int | None = None, pids: Any = None) -> None:
    """A pool worker ignores SIGINT and SIGTERM while it waits for a task; during a task the
    run's own handlers (``handle_signals``) take them. So Ctrl-C on a terminal (which reaches
    every process of the group) stops each run at its next step with a checkpoint instead of
    killing idle workers, and the parent's forwarded SIGTERM does the same. ``stop`` is the
    pool's stop event (see ``_run_task_local``); ``pids``, a shared array with a slot per
    worker, where the worker writes its pid (the parent signals the pool's own processes
    through it, never every child of its process)."""
    global _STOP
    _STOP = stop
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    if pids is not None:
        with pids.get_lock():
            free = next((i for i in range(len(pids)) if pids[i] == 0), None)
            if free is not None:
                pids[free] = os.getpid()
    if parent is not None:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                         name="ovde-parent-watch").start()


def _run_task_local(task: dict[str, Any]) -> dict[str, Any]:
    """A task of the local pool: none once the sweep is interrupted (a task the pool had
    already queued when the parent stopped it), else :func:`run_task` with signal handling
    and the stop event polled after every step (a run still being built, signals ignored,
    when the parent's SIGTERM came stops at its first step)."""
    if _STOP is not None and _STOP.is_set():
        return {"run_id": task["run_id"], "status": "failed", "end": now(),
                "error": "interrupted before it started; rerun the same command to resume"}
    stop = _STOP

    def stop_when() -> bool:
        return _ORPHANED.is_set() or (stop is not None and stop.is_set())

    _BUSY.set()
    try:
        if _ORPHANED.is_set():
            os._exit(1)
        return run_task(task, handle_signals=True, stop_when=stop_when)
    finally:
        _BUSY.clear()
        if _ORPHANED.is_set():  # nobody to report to: the run has its checkpoint
            os._exit(1)


def default_workers(threads_per_run: int = 1) -> int:
    """Usable CPU cores // torch threads per run, at least 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, threads_per_run))


def run_local(sweep: SweepState, tasks: list[dict[str, Any]], workers: int) -> None:
    """Run ``tasks`` on a pool of ``workers`` processes, each result into ``sweep``."""
    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    pids = ctx.Array("q", workers)  # each worker's pid, written by the worker itself
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                initializer=_local_worker_init,
                                initargs=(stop, os.getpid(), pids)) as pool:
        futures = {pool.submit(_run_task_local, t): t["run_id"] for t in tasks}
        pending = set(futures)
        try:
            while pending:
                done, pending = cf.wait(pending, timeout=0.5, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    run_id = futures[fut]
                    try:
                        sweep.finish(fut.result())
                    except BrokenProcessPool:
                        sweep.fail(run_id, "interrupted: a worker process of the pool died "
                                           "(killed or out of memory); rerun the same command "
                                           "to resume")
                    except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result
                        sweep.fail(run_id, one_line(exc))
                sweep.poll_running(futures[f] for f in pending)
        except KeyboardInterrupt:
            # Start nothing more, and stop the runs in flight: each worker gets one SIGTERM
            # (a worker that Ctrl-C reached already stops; SIGTERM after SIGINT changes nothing),
            # finishes its step, writes a checkpoint and returns. Then the stop event: the
            # tasks the pool had already queued return at once, and a run that was still
            # starting (signals ignored) stops at its first step. Then the shutdown.
            # The pool's own processes (each wrote its pid into ``pids``), not every child
            # of the caller's process.
            with pids.get_lock():
                started = [pid for pid in pids[:] if pid]
            for pid in started:
                try:
                    os.kill(pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
            stop.set()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
