"""Callbacks: the side jobs of a run, hung off the loop (docs/architecture.md).

A ``Callback`` (in the spirit of SB3's ``BaseCallback``) overrides the hooks it needs; the
Trainer and ``ovde.train`` call them in this order::

    on_run_start(trainer, run_dir)
    on_step(trainer, step)            after every env step and its updates
    on_evaluation(trainer, evaluation) after the epoch's evaluation episodes
    on_epoch_end(trainer, row)        with the epoch's metrics row
    ...
    on_run_end(trainer)               once the run reached its total steps (not on an error)
    close()                           always, last

``trainer.record(key, value)`` from any hook adds ``value`` to the epoch's mean of ``key``,
which becomes a metrics.csv and TensorBoard column. A callback with state that must survive a
resume returns it from ``state_dict`` (tensors and plain data) and takes it back in
``load_state_dict``; it is saved in every checkpoint under the callback's ``name``.

The built-in ones: ``MetricsCSV``, ``NonFiniteGuard``, ``TensorBoard``, ``ProgressReport``,
``StateVisits`` and ``Checkpointer``; ``ovde.train`` adds them for a run directory and then
the user's own, before the ``Checkpointer``.

Modules: ``base`` (the protocol, ``Step``, ``Evaluation``, ``CallbackList``), ``builtin``
(metrics file, non-finite guard, TensorBoard, progress, checkpoints), ``visits`` (state-visit
counts and their windows). Everything is importable from ``ovde.callbacks``.
"""

from ovde.callbacks.base import Callback, CallbackList, Evaluation, Step
from ovde.callbacks.builtin import (
    Checkpointer,
    MetricsCSV,
    NonFiniteGuard,
    ProgressReport,
    TensorBoard,
)
from ovde.callbacks.visits import VISIT_BINS, StateVisits, VisitWindows, position_spec

__all__ = ["VISIT_BINS", "Callback", "CallbackList", "Checkpointer", "Evaluation", "MetricsCSV",
           "NonFiniteGuard", "ProgressReport", "StateVisits", "Step", "TensorBoard",
           "VisitWindows", "position_spec"]
