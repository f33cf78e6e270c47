"""A spec expanded into runs: one :class:`RunPlan` per combination, each with a resolved,
validated ``Config`` and a readable, deterministic run id (``ovde_g__GridChaos-v0__noise=A__s3``).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from ovde.config import Config, ConfigError, merge_settings
from ovde.presets import load_preset
from ovde.sweep.spec import DEFAULT_TORCH_THREADS, MAX_RUNS, SweepSpec
from ovde.trainer import make_env


@dataclass(frozen=True)
class RunPlan:
    """One run of a sweep: its id, its resolved config and what distinguishes it."""

    run_id: str
    config: Config
    algo: str
    env: str
    """The env entry's name (the run id's env part)."""
    seed: int
    grid: dict[str, Any]
    """The grid values of this run, by setting."""


def _id_value(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "-".join(_id_value(x) for x in v)
    if isinstance(v, bool):
        return str(v).lower()
    text = repr(v) if isinstance(v, float) else str(v)
    return re.sub(r"[^A-Za-z0-9._+-]", "-", text)


def _id_keys(keys: Iterable[str]) -> dict[str, str]:
    """Each grid key's label in run ids: its last component, or the whole key where two
    grid keys share the last component."""
    keys = list(keys)
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last, strict=True)}


def expand(spec: SweepSpec) -> list[RunPlan]:
    """Every run of ``spec``, validated, in submission order (seed, env, grid, algo).

    Settings are applied in this order, each over the one before: the Config defaults, the
    preset, ``torch_threads=1`` (DEFAULT_TORCH_THREADS), the env id, the spec's ``set``, the
    env entry's ``set``, the grid values, the algorithm and the seed, and ``budget`` as
    ``total_steps``. Raises ConfigError for an unknown preset, algorithm, env or setting, a
    bad value, a budget without updates, or two runs with one id.
    """
    n = len(spec.seeds) * len(spec.envs) * len(spec.algos) * math.prod(
        len(v) for v in spec.grid.values())
    if n > MAX_RUNS:  # before any list of them is built
        raise ConfigError(f"the spec has {n} runs ({len(spec.algos)} algos x {len(spec.envs)} "
                          f"envs x {len(spec.seeds)} seeds x the grid's "
                          f"{' x '.join(str(len(v)) for v in spec.grid.values()) or '1'}); "
                          f"at most {MAX_RUNS} in one sweep")
    for algo in spec.algos:  # every name first, before any run's other settings
        Config(algo=algo).validate()
    base = Config().to_dict()
    if spec.preset is not None:
        base = merge_settings(base, load_preset(spec.preset))
    base_cfg = Config.from_dict(base)
    labels = _id_keys(spec.grid)
    combos = list(itertools.product(*spec.grid.values())) if spec.grid else [()]
    plans: list[RunPlan] = []
    seen: set[str] = set()
    made_envs: set[str] = set()
    for seed, env, combo, algo in itertools.product(spec.seeds, spec.envs, combos, spec.algos):
        grid = dict(zip(spec.grid, combo, strict=True))
        over: dict[str, Any] = {"torch_threads": DEFAULT_TORCH_THREADS, "env_id": env.env_id}
        over.update(spec.set)
        over.update(env.set)
        over.update(grid)
        over.update(algo=algo, seed=seed)
        if spec.budget is not None:
            over["total_steps"] = spec.budget
        cfg = base_cfg.with_overrides(over).validate()
        parts = [algo, env.name] + [f"{labels[k]}={_id_value(v)}" for k, v in grid.items()]
        run_id = "__".join(parts + [f"s{seed}"])
        if run_id in seen:
            raise ConfigError(f"run id {run_id!r} appears twice: two grid values look the "
                              "same in a run id; make them distinct")
        seen.add(run_id)
        if spec.budget is not None and spec.budget <= cfg.learning_starts:
            raise ConfigError(f"budget={spec.budget}: must be > learning_starts "
                              f"({cfg.learning_starts}) of run {run_id}, or it never updates")
        key = json.dumps([cfg.env_id, cfg.env_kwargs], sort_keys=True, default=str)
        if key not in made_envs:
            make_env(cfg).close()  # ConfigError for an unknown id or bad env_kwargs
            made_envs.add(key)
        plans.append(RunPlan(run_id, cfg, algo, env.name, seed, grid))
    return plans
