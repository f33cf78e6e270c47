"""The sweep tests' fault injection, outside the library: ``ovde.sweep`` runs the callbacks
that ``OVDE_SWEEP_CALLBACKS=sweep_faults:kill_at_epoch`` names in every worker (a local pool's,
Ray's), and :func:`kill_at_epoch` gives each run a callback that SIGKILLs its own process at
the end of an epoch chosen by a marker file.

With ``KILL_ENV`` set to a folder, a run whose epoch ``E`` just ended (metrics.csv written,
that epoch's checkpoint not yet) and for which the file ``<folder>/<run_id>@<E>`` exists
deletes that file and SIGKILLs its process. Deleting first makes each kill happen once, so a
retried or rerun task goes on.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

from ovde.callbacks import Callback

KILL_ENV = "OVDE_TEST_SWEEP_KILL_DIR"
CALLBACKS = "sweep_faults:kill_at_epoch"
"""The value of ``ovde.sweep.CALLBACKS_ENV`` that injects the kills."""
TESTS_DIR = str(Path(__file__).resolve().parent)
"""On the ``PYTHONPATH`` of the workers (Ray's do not inherit the test process's sys.path)."""


class KillAtEpoch(Callback):
    def __init__(self, folder: str, run_id: str) -> None:
        self.folder, self.run_id = Path(folder), run_id

    def on_epoch_end(self, trainer: Any, row: dict[str, float]) -> None:
        marker = self.folder / f"{self.run_id}@{int(row['epoch'])}"
        try:
            marker.unlink()
        except FileNotFoundError:
            return
        os.kill(os.getpid(), signal.SIGKILL)


def kill_at_epoch(task: dict[str, Any]) -> list[Callback]:
    folder = os.environ.get(KILL_ENV)
    return [KillAtEpoch(folder, task["run_id"])] if folder else []


def environment(kills: Path) -> dict[str, str]:
    """The variables that arm the kills for the sweeps (and Ray clusters) started after."""
    path = os.environ.get("PYTHONPATH", "")
    return {KILL_ENV: str(kills), "OVDE_SWEEP_CALLBACKS": CALLBACKS,
            "PYTHONPATH": os.pathsep.join(p for p in (TESTS_DIR, path) if p)}
