"""What a run will cost on this machine, from rates measured here (``ovde sweep --dry-run``).

``measure(config)`` builds the run's Trainer and times a few hundred of its own env steps: the
warm-up steps (env only), the learning steps (act through the explorer, step, and
``updates_per_step`` gradient updates each, batch and networks as configured) and one
evaluation episode. ``estimate_seconds`` extrapolates those rates to the run's whole budget:

    seconds = learning_starts * t_warm + (total_steps - learning_starts) * t_learn
              + epochs * eval_episodes * t_episode

It is an estimate: it leaves out checkpoint writing and start-up, and runs that share the
machine slow each other down (a pool of W workers on W cores runs each a little slower than a
lone probe). The probe's updates run every step (``train_every=1``), the same number per env
step as the run's blocks of ``train_every``.

A probe on a busy machine is slow for a reason that has nothing to do with the run: it gets
a fraction of a core. ``measure`` records that fraction (``Rates.cpu_share``: the process's
CPU seconds per wall second over the timed steps), and ``busy_note`` says so when it is below
``BUSY_SHARE``, with the estimate scaled to a core of its own (``seconds * cpu_share``, right
for single-threaded runs, the sweep's default).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from ovde.config import Config

PROBE_WARM_STEPS = 64
"""Warm-up steps the probe times (and the transitions its first batches sample from)."""
PROBE_LEARN_STEPS = 64
"""Learning steps (act, step, updates) the probe times, after 8 untimed ones."""
BUSY_SHARE = 0.5
"""Below this share of a core the probe was starved by other work: ``busy_note`` says so."""


@dataclass(frozen=True)
class Rates:
    """Seconds per warm-up step, per learning step (with its updates), per evaluation episode."""

    warm_step_s: float
    learn_step_s: float
    eval_episode_s: float
    cpu_share: float = 1.0
    """CPU seconds of the probe's process per wall second over its timed steps (about 1 for a
    single-threaded probe with a core to itself, less when other work holds the cores)."""


def _shape_key(config: Config) -> str:
    """What decides a run's speed: everything but the seed, the budget and the checkpoints."""
    d = config.to_dict()
    for k in ("seed", "total_steps", "learning_starts", "keep_checkpoints", "checkpoint_every",
              "checkpoint_every_s"):
        d.pop(k, None)
    return json.dumps(d, sort_keys=True, default=str)


def measure(config: Config) -> Rates:
    """Time a probe of ``config`` on this machine (seeded; nothing written)."""
    import torch

    from ovde.trainer import Trainer

    total = PROBE_WARM_STEPS + 8 + PROBE_LEARN_STEPS
    probe = dataclasses.replace(
        config, total_steps=total, learning_starts=PROBE_WARM_STEPS, train_every=1,
        steps_per_epoch=total, buffer_size=total, batch_size=min(config.batch_size, total),
        eval_episodes=1, keep_checkpoints=())
    threads = torch.get_num_threads()
    trainer = Trainer(probe)
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        trainer.run_steps(PROBE_WARM_STEPS)
        t1, c1 = time.perf_counter(), time.process_time()
        trainer.run_steps(8)  # first updates: allocations, lazy compilation
        t2, c2 = time.perf_counter(), time.process_time()
        trainer.run_steps(PROBE_LEARN_STEPS)
        t3 = time.perf_counter()
        trainer.evaluate()
        t4, c4 = time.perf_counter(), time.process_time()
    finally:
        trainer.close()
        torch.set_num_threads(threads)
    timed_wall, timed_cpu = (t1 - t0) + (t4 - t2), (c1 - c0) + (c4 - c2)
    return Rates((t1 - t0) / PROBE_WARM_STEPS, (t3 - t2) / PROBE_LEARN_STEPS, t4 - t3,
                 timed_cpu / timed_wall if timed_wall > 0 else 1.0)


def estimate_seconds(config: Config, rates: Rates) -> float:
    """A run's seconds at ``rates`` (the formula of the module docstring)."""
    warm = min(config.learning_starts, config.total_steps)
    return (warm * rates.warm_step_s + (config.total_steps - warm) * rates.learn_step_s
            + config.epochs * config.eval_episodes * rates.eval_episode_s)


def probe_rates(configs: Iterable[Config],
                on_probe: Callable[[int, int], Any] | None = None) -> list[Rates]:
    """The measured ``Rates`` of each config, measuring each distinct speed shape once;
    ``on_probe(i, n)`` is called before the i-th of n probes."""
    configs = list(configs)
    keys = [_shape_key(c) for c in configs]
    shapes: dict[str, Config] = {}
    for k, c in zip(keys, configs, strict=True):
        shapes.setdefault(k, c)
    rates: dict[str, Rates] = {}
    for i, (k, c) in enumerate(shapes.items()):
        if on_probe is not None:
            on_probe(i, len(shapes))
        rates[k] = measure(c)
    return [rates[k] for k in keys]


def busy_note(rates: Iterable[Rates], seconds: Iterable[float], workers: int = 1,
              load: float | None = None, cores: int | None = None) -> str | None:
    """One line when a probe had less than ``BUSY_SHARE`` of a core (other work held the
    machine), with the total scaled to a core per run (``seconds * cpu_share`` each, over
    ``workers``); None when every probe had the core it asked for."""
    rates, seconds = list(rates), list(seconds)
    share = min((r.cpu_share for r in rates), default=1.0)
    if share >= BUSY_SHARE:
        return None
    alone = sum(s * min(1.0, r.cpu_share) for s, r in zip(seconds, rates, strict=True))
    busy = f" (load {load:.1f} on {cores} cores)" if load is not None and cores else ""
    return (f"note: the timing probes had as little as {share:.0%} of a core: this machine is "
            f"busy{busy}, so the times above are too long; with a core per run they come to "
            f"~{format_duration(alone)} one run at a time, ~{format_duration(alone / workers)} "
            f"over {workers} workers")


def format_duration(seconds: float) -> str:
    """``"42 s"``, ``"17 min"``, ``"3.2 h"``, ``"2.1 days"``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"
