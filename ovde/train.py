"""The training loop: act, step, store, update, evaluate (DESIGN.md section 3).

``train(config)`` runs one experiment and returns a ``RunResult``. The loop lives in
``Trainer.run_epoch`` and reads top to bottom; ``Trainer`` also holds everything a checkpoint
needs (networks, optimisers, replay, generators, counters, the current episode).
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from ovde.config import Config, ConfigError
from ovde.explorers.base import ExploreOutput
from ovde.learners import LEARNERS, ActorCriticLearner
from ovde.registry import get_algorithm
from ovde.replay import ReplayBuffer

METRIC_COLUMNS: tuple[str, ...] = (
    "epoch", "env_steps", "wall_s", "eval_return_mean", "eval_return_std", "train_return",
    "reached_goal", "critic_loss", "actor_loss", "entropy_coef", "entropy", "rnd_loss",
    "sigma_epistemic", "sigma_aleatoric", "phi", "m", "frac_m_negative", "shift_norm",
)
"""The fixed columns of ``metrics.csv``, one row per epoch (docs/runs.md explains each).
A value that does not apply to the run (e.g. ``phi`` for SAC) is written as ``nan``."""

EVAL_SEED_OFFSET = 10_000
"""The evaluation env is seeded with ``seed + EVAL_SEED_OFFSET`` (a separate stream)."""


def resolve_config(config: Config) -> Config:
    """Validate and apply the algorithm's defining settings (e.g. ovde_q -> z_pi="quantile")."""
    config.validate()
    spec = get_algorithm(config.algo)
    if spec.ovd_overrides:
        config = replace(config, ovd=replace(config.ovd, **dict(spec.ovd_overrides)))
    return config


def make_env(config: Config, render_mode: str | None = None) -> gym.Env:
    """``gymnasium.make(env_id, **env_kwargs)`` with a clear error for a bad id or space."""
    try:  # registers the ovde/ ids
        import ovde.envs  # noqa: F401
    except ImportError:  # pragma: no cover
        pass

    try:
        env = gym.make(config.env_id, render_mode=render_mode, **config.env_kwargs)
    except gym.error.Error as exc:
        raise ConfigError(f"env_id={config.env_id!r}: {exc}") from None
    if not isinstance(env.action_space, gym.spaces.Box):
        raise ConfigError(f"env_id={config.env_id!r}: needs a Box action space; got "
                          f"{env.action_space}")
    if not isinstance(env.observation_space, gym.spaces.Box) \
            or len(env.observation_space.shape) != 1:
        raise ConfigError(f"env_id={config.env_id!r}: needs a flat Box observation space; got "
                          f"{env.observation_space}")
    return env


def make_explorer(config: Config, obs_dim: int, generator: torch.Generator) -> Any:
    """The explorer of ``config.algo``, bound to its config."""
    kind = get_algorithm(config.algo).explorer
    if kind == "sampling":
        from ovde.explorers.sampling import SamplingExplorer

        return SamplingExplorer()
    if kind == "oac":
        from ovde.explorers.oac import OACExplorer

        return OACExplorer(config.oac)
    if kind == "ovd":
        from ovde.explorers.ovd import OVDExplorer

        return OVDExplorer(config.ovd, generator=generator)
    from ovde.explorers.rnd import RNDExplorer

    return RNDExplorer(config.rnd, obs_dim, generator, config.device)


@dataclass
class RunResult:
    """What one training run produced."""

    config: Config
    metrics: list[dict[str, float]]
    """One dict per epoch with the keys of METRIC_COLUMNS."""
    run_dir: Path | None = None
    wall_s: float = 0.0
    env_steps: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def final_eval_return(self) -> float:
        return self.metrics[-1]["eval_return_mean"] if self.metrics else math.nan


class _Accumulator:
    """Sums of per-step tensors kept on the device; read once per epoch (no host syncs)."""

    def __init__(self) -> None:
        self.sums: dict[str, Tensor] = {}
        self.counts: dict[str, int] = {}

    def add(self, values: dict[str, Tensor]) -> None:
        for k, v in values.items():
            v = v.detach()
            if v.dim() > 0:
                v = v.mean()
            if k in self.sums:
                self.sums[k] = self.sums[k] + v
                self.counts[k] += 1
            else:
                self.sums[k] = v.clone()
                self.counts[k] = 1

    def means(self) -> dict[str, float]:
        return {k: float(v) / self.counts[k] for k, v in self.sums.items()}


class Trainer:
    """One run's state and its loop. Build with a resolved config; call ``run_epoch``."""

    def __init__(self, config: Config) -> None:
        config = resolve_config(config)
        self.config = config
        self.device = torch.device(config.device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError("device='cuda': no CUDA device is available; use --device cpu")
        if config.torch_threads:
            torch.set_num_threads(config.torch_threads)
        spec = get_algorithm(config.algo)

        self.env = make_env(config)
        self.eval_env = make_env(config)
        obs_space, act_space = self.env.observation_space, self.env.action_space
        self.obs_dim = int(obs_space.shape[0])
        self.act_dim = int(act_space.shape[0])
        low, high = act_space.low.astype(np.float64), act_space.high.astype(np.float64)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ConfigError(f"env_id={config.env_id!r}: the action space must be bounded")
        self.action_low, self.action_span = low, high - low

        # Separate, explicit random streams (never global state).
        seed = config.seed
        self.net_gen = torch.Generator(self.device).manual_seed(seed)
        self.act_gen = torch.Generator(self.device).manual_seed(seed + 1)
        self.replay_gen = torch.Generator(self.device).manual_seed(seed + 2)
        self.explore_gen = torch.Generator(self.device).manual_seed(seed + 3)
        self.warmup_rng = np.random.default_rng(seed + 4)

        self.learner: ActorCriticLearner = LEARNERS[spec.learner](
            config, self.obs_dim, self.act_dim, self.net_gen)
        self.explorer = make_explorer(config, self.obs_dim, self.explore_gen)
        self.buffer = ReplayBuffer(min(config.buffer_size, config.total_steps), self.obs_dim,
                                   self.act_dim, self.device)

        self.env_steps = 0
        self.epoch = 0
        self.obs, _ = self.env.reset(seed=seed)
        self.eval_env.reset(seed=seed + EVAL_SEED_OFFSET)
        self.episode_return = 0.0
        self.metrics: list[dict[str, float]] = []
        self.wall_s = 0.0
        self.visits: list[np.ndarray] = []
        """Observations visited in the current epoch (only when ``record_visits``)."""
        self.record_visits = False

    # -- acting --------------------------------------------------------------------------
    def to_env_action(self, action: np.ndarray) -> np.ndarray:
        """[-1, 1]^A -> the env's Box: low + (a + 1) / 2 * (high - low)."""
        return (self.action_low + (action + 1.0) * 0.5 * self.action_span).astype(
            self.env.action_space.dtype)

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, ExploreOutput | None]:
        """The behaviour action in [-1, 1]^A: uniform in warm-up, then tanh(mu_E + std eps)."""
        if self.env_steps < self.config.learning_starts:
            return self.warmup_rng.uniform(-1.0, 1.0, self.act_dim), None
        obs_t = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        with torch.no_grad():
            mean, std = self.learner.actor(obs_t)
        out = self.explorer.behaviour_mean(obs_t, mean, std, self.learner.critic_fn)
        noise = torch.randn(mean.shape, generator=self.act_gen, device=self.device)
        action = torch.tanh(out.mean + std * noise)
        return action[0].cpu().numpy().astype(np.float64), out

    def policy_action(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic evaluation action tanh(mu_T) in [-1, 1]^A."""
        obs_t = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        with torch.no_grad():
            mean, _ = self.learner.actor(obs_t)
        return torch.tanh(mean)[0].cpu().numpy().astype(np.float64)

    # -- the loop ------------------------------------------------------------------------
    def run_epoch(self) -> dict[str, float]:
        """``steps_per_epoch`` env steps (each followed by its updates), then an evaluation."""
        cfg = self.config
        t0 = time.perf_counter()
        acc = _Accumulator()
        train_returns: list[float] = []
        steps = min(cfg.steps_per_epoch, cfg.total_steps - self.env_steps)
        for _ in range(steps):
            action, explored = self.act(self.obs)
            next_obs, reward, terminated, truncated, _info = self.env.step(
                self.to_env_action(action))
            self.buffer.add(self.obs, action, float(reward), next_obs, bool(terminated))
            if self.record_visits:
                self.visits.append(np.asarray(self.obs, dtype=np.float32))
            self.episode_return += float(reward)
            self.obs = next_obs
            self.env_steps += 1
            if terminated or truncated:
                train_returns.append(self.episode_return)
                self.episode_return = 0.0
                self.obs, _ = self.env.reset()
            if explored is not None and explored.diagnostics:
                acc.add(_diagnostics(explored.diagnostics))
            if self.env_steps > cfg.learning_starts:
                for _ in range(cfg.updates_per_step):
                    acc.add(self.update())
        eval_mean, eval_std, reached = self.evaluate()
        self.epoch += 1
        self.wall_s += time.perf_counter() - t0
        row = {c: math.nan for c in METRIC_COLUMNS}
        row.update(acc.means())
        row.update(epoch=self.epoch, env_steps=self.env_steps, wall_s=self.wall_s,
                   eval_return_mean=eval_mean, eval_return_std=eval_std,
                   train_return=float(np.mean(train_returns)) if train_returns else math.nan,
                   reached_goal=reached)
        row = {c: float(row[c]) for c in METRIC_COLUMNS}
        self.metrics.append(row)
        return row

    def update(self) -> dict[str, Tensor]:
        """Sample a batch, let the explorer shape its reward (RND), update the learner."""
        batch = self.buffer.sample(self.config.batch_size, self.replay_gen)
        batch.reward = self.explorer.train_reward(batch.obs, batch.reward, batch.next_obs)
        metrics = self.learner.update(batch)
        metrics.update(self.explorer.update(batch.obs, batch.next_obs))
        return metrics

    def evaluate(self) -> tuple[float, float, float]:
        """Deterministic episodes with tanh(mu_T): (mean return, std, fraction reaching goal).

        The goal fraction is nan unless the env reports ``info["reached_goal"]``.
        """
        n = self.config.eval_episodes
        if n == 0:
            return math.nan, math.nan, math.nan
        returns, reached = [], []
        for _ in range(n):
            obs, _ = self.eval_env.reset()
            total, done, info = 0.0, False, {}
            while not done:
                obs, r, term, trunc, info = self.eval_env.step(
                    self.to_env_action(self.policy_action(obs)))
                total += float(r)
                done = term or trunc
            returns.append(total)
            if "reached_goal" in info:
                reached.append(float(bool(info["reached_goal"])))
        return (float(np.mean(returns)), float(np.std(returns)),
                float(np.mean(reached)) if reached else math.nan)

    @property
    def done(self) -> bool:
        return self.env_steps >= self.config.total_steps

    def close(self) -> None:
        self.env.close()
        self.eval_env.close()


def _diagnostics(diag: dict[str, Tensor]) -> dict[str, Tensor]:
    """Per-step explorer diagnostics plus the indicator m < 0 (for ``frac_m_negative``)."""
    out = dict(diag)
    if "m" in diag:
        out["frac_m_negative"] = (diag["m"] < 0).to(torch.float32)
    return out


def write_metrics_csv(path: Path, rows: list[dict[str, float]]) -> None:
    """Write ``rows`` with exactly METRIC_COLUMNS, via a temporary file and a rename."""
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(METRIC_COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: repr(float(r[k])) for k in METRIC_COLUMNS})
    tmp.replace(path)


def train(config: Config, run_dir: str | Path | None = None,
          on_epoch: Callable[[Trainer, dict[str, float]], None] | None = None) -> RunResult:
    """Run one experiment to ``config.total_steps``; write ``metrics.csv`` into ``run_dir``.

    ``on_epoch(trainer, row)`` is called after every epoch (progress bars, checkpoints).
    """
    trainer = Trainer(config)
    out_dir = Path(run_dir) if run_dir is not None else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    try:
        while not trainer.done:
            row = trainer.run_epoch()
            if out_dir is not None:
                write_metrics_csv(out_dir / "metrics.csv", trainer.metrics)
            if on_epoch is not None:
                on_epoch(trainer, row)
    finally:
        trainer.close()
    return RunResult(trainer.config, trainer.metrics, out_dir, trainer.wall_s, trainer.env_steps)
