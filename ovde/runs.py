"""Run directories: what a checkpoint holds, how it is restored, and the final summary.

``trainer_state(trainer)`` gathers everything an exact continuation needs (docs/runs.md):
networks, optimisers and temperature (the learner's ``state_dict``), the explorer's state, the
replay buffer, every random stream (the trainer's torch generators and numpy generator,
Python's ``random``, numpy's and torch's global state), both envs' RNGs and internal state
(``get_state``/``set_state`` where the env has them), the episode and epoch in progress,
counters and the metrics so far. Tensors stay tensors; everything else travels as JSON text,
so a checkpoint is read with ``torch.load(weights_only=True)`` and nothing else.
"""

from __future__ import annotations

import json
import math
import platform
import random
import warnings
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import torch

from ovde.config import Config

if TYPE_CHECKING:
    from ovde.train import Trainer

RUN_FILES = ("config.yaml", "metrics.csv", "summary.json", "checkpoints")
"""What a run directory holds (plus optional ``tb/``, ``state_visits.npy`` and PNGs)."""


# -- env state ---------------------------------------------------------------------------------
def _chain(env: gym.Env[Any, Any]) -> list[gym.Env[Any, Any]]:
    chain = [env]
    while isinstance(chain[-1], gym.Wrapper):
        chain.append(chain[-1].env)
    return chain


def env_state(env: gym.Env[Any, Any]) -> dict[str, Any]:
    """A JSON-able snapshot of an env: every wrapper's step counter (``TimeLimit``), the base
    env's ``np_random`` and its internal state.

    The internal state comes from the env's own ``get_state()`` (GridChaos, the noisy MuJoCo
    tasks); for other MuJoCo envs from their ``data`` (qpos, qvel, act, warm start, time); for
    classic-control envs from their ``state`` array. ``kind`` is None when none of these
    exists: such an env restarts its episode on resume (a warning says so).
    """
    u = env.unwrapped
    out: dict[str, Any] = {
        "elapsed_steps": [getattr(w, "_elapsed_steps", None) for w in _chain(env)],
        "np_random": u.np_random.bit_generator.state, "kind": None, "state": None,
    }
    if callable(getattr(u, "get_state", None)):
        out["kind"], out["state"] = "get_state", u.get_state()
    elif hasattr(u, "data") and hasattr(u, "model") and hasattr(u.data, "qpos"):
        d = u.data
        out["kind"] = "mujoco"
        out["state"] = {"qpos": d.qpos.tolist(), "qvel": d.qvel.tolist(), "act": d.act.tolist(),
                        "ctrl": d.ctrl.tolist(), "qacc_warmstart": d.qacc_warmstart.tolist(),
                        "time": float(d.time)}
    elif isinstance(getattr(u, "state", None), np.ndarray):
        out["kind"] = "array"
        out["state"] = {"value": u.state.tolist(), "dtype": str(u.state.dtype)}
    return out


def restore_env_state(env: gym.Env[Any, Any], state: dict[str, Any]) -> bool:
    """Apply :func:`env_state`'s snapshot to a freshly reset env of the same config.

    Returns False when the env's internal state could not be restored (then it is left at a
    fresh episode and the caller resets its own episode bookkeeping).
    """
    u = env.unwrapped
    for w, n in zip(_chain(env), state["elapsed_steps"], strict=False):
        if n is not None and hasattr(w, "_elapsed_steps"):
            w._elapsed_steps = n  # type: ignore[attr-defined]
    u.np_random.bit_generator.state = state["np_random"]
    kind, s = state["kind"], state["state"]
    if kind == "get_state":
        u.set_state(s)  # type: ignore[attr-defined]
    elif kind == "mujoco":
        import mujoco

        d = u.data  # type: ignore[attr-defined]
        d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = s["qpos"], s["qvel"], s["act"], s["ctrl"]
        d.time = s["time"]
        mujoco.mj_forward(u.model, d)  # type: ignore[attr-defined]
        d.qacc_warmstart[:] = s["qacc_warmstart"]
    elif kind == "array":
        u.state = np.asarray(s["value"], dtype=s["dtype"])  # type: ignore[attr-defined]
    else:
        return False
    return True


# -- trainer state -----------------------------------------------------------------------------
def _python_random_state() -> list[Any]:
    version, internal, gauss = random.getstate()
    return [version, list(internal), gauss]


def _numpy_global_state() -> list[Any]:
    name, keys, pos, has_gauss, cached = np.random.get_state()  # type: ignore[misc]  # noqa: NPY002
    return [name, [int(k) for k in keys], int(pos), int(has_gauss), float(cached)]


def trainer_state(tr: Trainer) -> dict[str, Any]:
    """Everything ``restore_trainer`` needs to continue ``tr`` exactly (see the module doc)."""
    meta = {
        "env_steps": tr.env_steps, "epoch": tr.epoch, "episode_return": tr.episode_return,
        "wall_s": tr.wall_s, "metrics": tr.metrics, "train_returns": tr.epoch_train_returns,
        "acc_counts": tr.epoch_acc.counts, "first_train_goal_epoch": tr.first_train_goal_epoch,
        "env": env_state(tr.env), "eval_env": env_state(tr.eval_env),
        "warmup_rng": tr.warmup_rng.bit_generator.state,
        "python_random": _python_random_state(), "numpy_global": _numpy_global_state(),
    }
    gens = {"net_gen": tr.net_gen, "act_gen": tr.act_gen, "replay_gen": tr.replay_gen,
            "explore_gen": tr.explore_gen}
    state: dict[str, Any] = {
        "config": json.dumps(tr.config.to_dict()),
        "meta": json.dumps(meta),
        "learner": tr.learner.state_dict(),
        "explorer": tr.explorer.state_dict(),
        "replay": tr.buffer.state_dict(),
        "generators": {k: g.get_state() for k, g in gens.items()},
        "torch_rng": torch.get_rng_state(),
        "acc_sums": {k: v.detach().cpu().clone() for k, v in tr.epoch_acc.sums.items()},
        "obs": torch.from_numpy(np.array(tr.obs, copy=True)),
    }
    if tr.visit_counts is not None:
        state["visit_counts"] = torch.from_numpy(tr.visit_counts.copy())
    return state


def checkpoint_config(state: dict[str, Any]) -> Config:
    """The config a checkpoint was written with."""
    return Config.from_dict(json.loads(state["config"]))


def restore_trainer(tr: Trainer, state: dict[str, Any]) -> None:
    """Load a ``trainer_state`` snapshot into a freshly built Trainer of the same config."""
    meta = json.loads(state["meta"])
    tr.learner.load_state_dict(state["learner"])
    tr.explorer.load_state_dict(state["explorer"])
    tr.buffer.load_state_dict(state["replay"])
    gens = {"net_gen": tr.net_gen, "act_gen": tr.act_gen, "replay_gen": tr.replay_gen,
            "explore_gen": tr.explore_gen}
    for k, g in gens.items():
        g.set_state(state["generators"][k])
    torch.set_rng_state(state["torch_rng"])
    tr.warmup_rng.bit_generator.state = meta["warmup_rng"]
    v, internal, gauss = meta["python_random"]
    random.setstate((v, tuple(internal), gauss))
    name, keys, pos, has_gauss, cached = meta["numpy_global"]
    np.random.set_state(  # noqa: NPY002 - the legacy global state, saved for completeness
        (name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))

    tr.env_steps, tr.epoch = int(meta["env_steps"]), int(meta["epoch"])
    tr.wall_s = float(meta["wall_s"])
    tr.metrics = [{k: float(x) for k, x in row.items()} for row in meta["metrics"]]
    tr.first_train_goal_epoch = meta["first_train_goal_epoch"]
    tr.epoch_train_returns = [float(x) for x in meta["train_returns"]]
    tr.epoch_acc.sums = {k: t.to(tr.device) for k, t in state["acc_sums"].items()}
    tr.epoch_acc.counts = {k: int(n) for k, n in meta["acc_counts"].items()}
    if tr.visit_counts is not None and "visit_counts" in state:
        tr.visit_counts[...] = state["visit_counts"].numpy()
    restore_env_state(tr.eval_env, meta["eval_env"])
    if restore_env_state(tr.env, meta["env"]):
        tr.obs = state["obs"].numpy().copy()
        tr.episode_return = float(meta["episode_return"])
    else:
        warnings.warn(f"env {tr.config.env_id!r} cannot save its internal state: the resumed "
                      "run starts a new episode, so it will not match an uninterrupted run "
                      "exactly", stacklevel=2)
        tr.obs, _ = tr.env.reset()
        tr.episode_return = 0.0


# -- summary -----------------------------------------------------------------------------------
def versions() -> dict[str, str | None]:
    """Versions of ovde and the libraries that decide its numbers (None when not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for pkg in ("ovde", "torch", "gymnasium", "mujoco", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    out["torch"] = torch.__version__
    return out


def last_fraction_mean(values: list[float], fraction: float = 0.08, cap: int = 100) -> float:
    """Mean of the last ``ceil(fraction * n)`` values, at most ``cap`` of them (Table 3's
    "last 8% epoch (or at most the last 100 epoch)"); nan values are skipped."""
    if not values:
        return math.nan
    k = max(1, min(cap, math.ceil(fraction * len(values))))
    tail = [v for v in values[-k:] if not math.isnan(v)]
    return float(np.mean(tail)) if tail else math.nan


def summary(tr: Trainer) -> dict[str, Any]:
    """The content of ``summary.json`` (docs/runs.md lists each key)."""
    returns = [r["eval_return_mean"] for r in tr.metrics]
    frg = next((int(r["epoch"]) for r in tr.metrics
                if not math.isnan(r["reached_goal"]) and r["reached_goal"] > 0), None)

    def clean(x: float) -> float | None:
        return None if math.isnan(x) else x

    return {
        "algo": tr.config.algo, "env_id": tr.config.env_id, "seed": tr.config.seed,
        "epochs": tr.epoch, "env_steps": tr.env_steps,
        "final_eval_return": clean(returns[-1]) if returns else None,
        "last_8pct_eval_return": clean(last_fraction_mean(returns)),
        "last_8pct_epochs": max(1, min(100, math.ceil(0.08 * len(returns)))) if returns else 0,
        "frg_epoch": frg, "frg_train_epoch": tr.first_train_goal_epoch,
        "wall_s": tr.wall_s, "steps_per_s": tr.env_steps / tr.wall_s if tr.wall_s > 0 else None,
        "versions": versions(),
    }


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)
