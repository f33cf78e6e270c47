"""The Trainer: act, step, store, update, evaluate (docs/architecture.md).

``Trainer(config)`` builds the env, the learner and the explorer (through their registrations),
the replay buffer and the run's random streams; ``run_epoch`` runs one epoch and returns its
metrics row. Side jobs (metrics files, TensorBoard, progress, checkpoints, state visits, a
user's own hooks) are ``ovde.callbacks.Callback`` objects the loop calls; ``state_dict`` /
``load_state_dict`` hold everything an exact continuation needs. Run directories, resume and
signals are ``ovde.runs``' job.
"""

from __future__ import annotations

import json
import math
import os
import random
import time
import warnings
from collections.abc import Callable, Iterable
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from ovde.callbacks import Callback, CallbackList, Evaluation, Step
from ovde.config import KEYS_BEFORE_OPTIONS, Config, ConfigError, nested_sections, section_from_dict
from ovde.envs.state import env_state, restore_env_state
from ovde.errors import one_line
from ovde.explorers.base import ExploreOutput
from ovde.learners.protocol import Learner
from ovde.metrics import fixed_columns, order_row
from ovde.registry import BuildContext, get_algorithm, get_component
from ovde.replay import ReplayBuffer

EVAL_SEED_OFFSET = 10_000
"""The evaluation env is seeded with ``seed + EVAL_SEED_OFFSET`` (a separate stream)."""

STREAMS: tuple[str, ...] = ("net", "act", "replay", "explore", "warmup")
"""The run's random streams, in the order of their seeds (docs/decisions.md)."""


def make_env(config: Config, render_mode: str | None = None) -> gym.Env:
    """``gymnasium.make(env_id, **env_kwargs)``; whatever goes wrong inside Gymnasium, MuJoCo
    or the env's constructor (a bad id, an ``env_kwargs`` key the env does not take, a value
    it refuses, a missing model file) is one ConfigError naming ``env_id`` and
    ``env_kwargs``, as is a space the learners cannot use."""
    import ovde.envs  # noqa: F401  (registers the ovde/ ids)

    try:
        env = gym.make(config.env_id, render_mode=render_mode, **config.env_kwargs)
    except gym.error.Error as exc:
        raise ConfigError(f"env_id={config.env_id!r}: {one_line(exc)}") from None
    except Exception as exc:  # noqa: BLE001 - any failure inside the env's constructor
        raise ConfigError(f"env_id={config.env_id!r} with env_kwargs={config.env_kwargs!r}: "
                          f"{one_line(exc)}") from None
    if not isinstance(env.action_space, gym.spaces.Box):
        raise ConfigError(f"env_id={config.env_id!r}: needs a Box action space; got "
                          f"{env.action_space}")
    if not isinstance(env.observation_space, gym.spaces.Box) \
            or len(env.observation_space.shape) != 1:
        raise ConfigError(f"env_id={config.env_id!r}: needs a flat Box observation space; got "
                          f"{env.observation_space}")
    return env


def component_settings(config: Config, config_key: str | None, config_cls: type | None,
                       ) -> Any:
    """A component's settings: ``config.<key>`` for a Config field, else
    ``config.extensions[key]`` read as ``config_cls`` (checked), else the whole Config."""
    if config_key is None:
        return config
    if config_key in nested_sections():
        return getattr(config, config_key)
    raw = config.extensions.get(config_key, {})
    if config_cls is None:
        return raw
    section = section_from_dict(config_cls, raw, prefix=f"extensions.{config_key}.")
    if callable(getattr(section, "validate", None)):
        section.validate()
    return section


def build_component(kind: str, name: str, config: Config, ctx: BuildContext) -> Any:
    """The registered ``kind`` ``name`` built for this run (ConfigError if unknown)."""
    try:
        entry = get_component(kind, name)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ConfigError(f"algo={config.algo!r}: {exc}") from None
    return entry.factory(component_settings(config, entry.config_key, entry.config_cls), ctx)


def stream_seeds(seed: int) -> dict[str, int]:
    """One seed per stream of STREAMS, from ``numpy.random.SeedSequence(seed).spawn``: the
    streams of one run, and those of runs ``seed`` and ``seed + 1``, are independent (seeding
    them ``seed + i`` made run s+1's network stream run s's action stream)."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: int(c.generate_state(1, np.uint64)[0] >> np.uint64(1))
            for name, c in zip(STREAMS, children, strict=True)}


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
    """One run's state and its loop. Build with a config; call ``run_epoch``.

    Args:
        config: the run's config (resolved here: validated, the algorithm's settings applied).
        callbacks: side jobs the loop calls (``ovde.callbacks``), in order.
    """

    def __init__(self, config: Config, callbacks: Iterable[Callback] = ()) -> None:
        self.callbacks = CallbackList(callbacks)
        config = config.resolved()  # validated before anything is built
        self.config = config
        self.device = torch.device(config.device)
        if self.device.type == "cuda":
            if not torch.cuda.is_available():
                raise ConfigError(f"device={config.device!r}: no CUDA device is available; "
                                  "use --device cpu")
            count = torch.cuda.device_count()
            if self.device.index is not None and self.device.index >= count:
                raise ConfigError(f"device={config.device!r}: this machine has {count} CUDA "
                                  f"device(s), cuda:0 to cuda:{count - 1}")
        if config.torch_threads:
            torch.set_num_threads(config.torch_threads)
        if config.deterministic:
            # cuBLAS needs a fixed workspace for deterministic matmuls (set before first use).
            os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
            torch.use_deterministic_algorithms(True)
        spec = get_algorithm(config.algo)

        self.env = make_env(config)
        try:
            self.eval_env = make_env(config)
            self._build(config, spec)
        except BaseException:
            self.env.close()
            if hasattr(self, "eval_env"):
                self.eval_env.close()
            raise

    def _build(self, config: Config, spec: Any) -> None:
        """Everything after the envs: spaces, streams, learner, explorer, buffer, counters."""
        obs_space = self.env.observation_space
        act_space: gym.spaces.Box = self.env.action_space  # type: ignore[assignment]
        self.obs_dim = int(obs_space.shape[0])  # type: ignore[index]
        self.act_dim = int(act_space.shape[0])
        low, high = act_space.low.astype(np.float64), act_space.high.astype(np.float64)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ConfigError(f"env_id={config.env_id!r}: the action space must be bounded")
        self.action_low, self.action_span = low, high - low

        # Separate, explicit random streams (never global state), independent across seeds.
        seeds = stream_seeds(config.seed)
        self.net_gen = torch.Generator(self.device).manual_seed(seeds["net"])
        self.act_gen = torch.Generator(self.device).manual_seed(seeds["act"])
        self.replay_gen = torch.Generator(self.device).manual_seed(seeds["replay"])
        self.explore_gen = torch.Generator(self.device).manual_seed(seeds["explore"])
        self.warmup_rng = np.random.default_rng(seeds["warmup"])

        def ctx(gen: torch.Generator) -> BuildContext:
            return BuildContext(config, self.obs_dim, self.act_dim, config.device, gen)

        try:
            self.learner: Learner = build_component("learner", spec.learner, config,
                                                    ctx(self.net_gen))
            self.explorer = build_component("explorer", spec.explorer, config,
                                            ctx(self.explore_gen))
            self.buffer = ReplayBuffer(min(config.buffer_size, config.total_steps),
                                       self.obs_dim, self.act_dim, self.device)
        except (RuntimeError, MemoryError) as exc:  # torch: out of memory, a device failure
            raise ConfigError(
                f"building {config.algo}'s networks and replay on device={config.device!r} "
                f"failed (hidden_sizes={list(config.hidden_sizes)}, n_critics="
                f"{config.n_critics}, n_quantiles={config.n_quantiles}, buffer_size="
                f"{config.buffer_size}): {one_line(exc)}") from None

        self.env_steps = 0
        self.epoch = 0
        try:
            self.obs, _ = self.env.reset(seed=config.seed)
            self.eval_env.reset(seed=config.seed + EVAL_SEED_OFFSET)
        except Exception as exc:  # noqa: BLE001 - e.g. a start region the env refuses
            raise ConfigError(f"env_id={config.env_id!r} with env_kwargs={config.env_kwargs!r}:"
                              f" the first reset failed: {one_line(exc)}") from None
        self.episode_return = 0.0
        self.metrics: list[dict[str, float]] = []
        self.wall_s = 0.0
        self.first_train_goal_epoch: int | None = None
        """The first epoch in which a training episode reached the goal (GridChaos)."""
        # The epoch in progress (kept on self so that a checkpoint can be taken mid-epoch).
        self.epoch_acc = _Accumulator()
        self.epoch_train_returns: list[float] = []
        self.last_means: dict[str, float] = {}
        """The last epoch's means of every per-step quantity (losses, diagnostics)."""
        self.columns = fixed_columns()
        """The fixed first columns of every metrics row (``ovde.metrics``)."""

    # -- acting --------------------------------------------------------------------------
    def to_env_action(self, action: np.ndarray) -> np.ndarray:
        """[-1, 1]^A -> the env's Box: low + (a + 1) / 2 * (high - low)."""
        return (self.action_low + (action + 1.0) * 0.5 * self.action_span).astype(
            self.env.action_space.dtype)

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, ExploreOutput | None]:
        """The behaviour action in [-1, 1]^A: in the warm-up uniform, or ``warmup="policy"``
        a ~ pi_T; then tanh(mu_E + std eps) with mu_E from the explorer."""
        warm = self.env_steps < self.config.learning_starts
        if warm and self.config.warmup == "uniform":
            return self.warmup_rng.uniform(-1.0, 1.0, self.act_dim), None
        obs_t = torch.as_tensor(obs, dtype=torch.float32, device=self.device).unsqueeze(0)
        with torch.no_grad():
            mean, std = self.learner.actor(obs_t)
        if warm:  # the untrained policy itself, no explorer (OAC's and DSAC's code)
            noise = torch.randn(mean.shape, generator=self.act_gen, device=self.device)
            return torch.tanh(mean + std * noise)[0].cpu().numpy().astype(np.float64), None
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

    def record(self, key: str, value: float | Tensor) -> None:
        """Add a value to this epoch's mean of ``key`` (a metrics column; docs/runs.md)."""
        v = value if isinstance(value, Tensor) else torch.tensor(float(value))
        self.epoch_acc.add({key: v})

    # -- the loop ------------------------------------------------------------------------
    def run_epoch(self, stop: Callable[[], bool] | None = None) -> dict[str, float] | None:
        """``steps_per_epoch`` env steps (each followed by its updates), then an evaluation.

        ``stop()`` is asked after every step (with its updates); when it says True the epoch is
        left unfinished, its partial state kept on ``self`` (a checkpoint can then be taken),
        and None is returned. A later call finishes the epoch.
        """
        cfg = self.config
        t0 = time.perf_counter()
        end = min((self.epoch + 1) * cfg.steps_per_epoch, cfg.total_steps)
        if not self._steps_until(end, stop):
            self.wall_s += time.perf_counter() - t0
            return None
        evaluation = self.evaluate()
        self.callbacks.on_evaluation(self, evaluation)
        acc, train_returns = self.epoch_acc, self.epoch_train_returns
        self.epoch += 1
        self.wall_s += time.perf_counter() - t0
        self.epoch_acc, self.epoch_train_returns = _Accumulator(), []
        self.last_means = acc.means()
        row = dict(self.last_means)
        row.update(epoch=self.epoch, env_steps=self.env_steps, wall_s=self.wall_s,
                   eval_return_mean=evaluation.mean, eval_return_std=evaluation.std,
                   train_return=float(np.mean(train_returns)) if train_returns else math.nan,
                   reached_goal=evaluation.reached_goal)
        row = order_row(row, self.columns)
        self.metrics.append(row)
        self.callbacks.on_epoch_end(self, row)
        return row

    def run_steps(self, n: int) -> None:
        """``n`` env steps with their updates and nothing else: the loop of ``run_epoch``
        without the evaluation or the epoch's bookkeeping (what benchmarks/speed.py times)."""
        self._steps_until(self.env_steps + n, None)

    def _steps_until(self, end: int, stop: Callable[[], bool] | None) -> bool:
        """Act, step, store and update until ``env_steps == end``; False if ``stop()`` said
        so after a step (the epoch's partial state stays on ``self``)."""
        cfg = self.config
        acc = self.epoch_acc
        train_returns = self.epoch_train_returns
        on_step = self.callbacks.on_step if self.callbacks.wants_steps else None
        while self.env_steps < end:
            obs = self.obs
            action, explored = self.act(obs)
            next_obs, reward, terminated, truncated, info = self.env.step(
                self.to_env_action(action))
            self.buffer.add(obs, action, float(reward), next_obs, bool(terminated))
            self.episode_return += float(reward)
            self.obs = next_obs
            self.env_steps += 1
            if terminated or truncated:
                if self.first_train_goal_epoch is None and info.get("reached_goal"):
                    self.first_train_goal_epoch = self.epoch + 1
                train_returns.append(self.episode_return)
                self.episode_return = 0.0
                self.obs, _ = self.env.reset()
            if explored is not None and explored.diagnostics:
                acc.add(explored.diagnostics)
            if self.env_steps > cfg.learning_starts \
                    and (self.env_steps - cfg.learning_starts) % cfg.train_every == 0:
                for _ in range(cfg.updates_per_step * cfg.train_every):
                    acc.add(self.update())
            if on_step is not None:
                on_step(self, Step(obs, action, float(reward), next_obs, bool(terminated),
                                   bool(truncated), info, explored))
            if stop is not None and stop():
                return False
        return True

    def update(self) -> dict[str, Tensor]:
        """Sample a batch, let the explorer shape its reward (RND), update the learner."""
        batch = self.buffer.sample(self.config.batch_size, self.replay_gen)
        batch.reward = self.explorer.train_reward(batch.obs, batch.reward, batch.next_obs)
        metrics = self.learner.update(batch)
        metrics.update(self.explorer.update(batch.obs, batch.next_obs))
        return metrics

    def evaluate(self) -> Evaluation:
        """Deterministic episodes with tanh(mu_T) on the evaluation env.

        ``reached_goal`` is nan unless the env reports ``info["reached_goal"]``.
        """
        n = self.config.eval_episodes
        returns: list[float] = []
        reached: list[float] = []
        for _ in range(n):
            obs, _ = self.eval_env.reset()
            total, done, info = 0.0, False, dict[str, Any]()
            while not done:
                obs, r, term, trunc, info = self.eval_env.step(
                    self.to_env_action(self.policy_action(obs)))
                total += float(r)
                done = term or trunc
            returns.append(total)
            if "reached_goal" in info:
                reached.append(float(bool(info["reached_goal"])))
        return Evaluation(returns, reached)

    @property
    def done(self) -> bool:
        """All env steps taken (the last epoch may still need its evaluation)."""
        return self.env_steps >= self.config.total_steps

    @property
    def finished(self) -> bool:
        """All env steps taken and every epoch evaluated: the run is complete."""
        return self.done and self.epoch == self.config.epochs

    def nonfinite(self) -> str | None:
        """What went non-finite in the epoch just finished, or None.

        Checked once per epoch, so the hot loop has no host sync: a NaN or inf in any step's
        loss or diagnostic makes the epoch's sum (and so its mean) non-finite; the learner's
        ``named_parameters()`` (the ``Learner`` protocol) are checked directly. The message
        names the quantity and the epoch's step range (the exact step inside the epoch is not
        recorded).
        """
        first = (self.epoch - 1) * self.config.steps_per_epoch + 1
        where = f"in epoch {self.epoch} (env steps {first}-{self.env_steps})"
        for k, v in self.last_means.items():
            if not math.isfinite(v):
                return f"non-finite {k} ({v}) {where}"
        named = list(self.learner.named_parameters())
        if not bool(torch.stack([torch.isfinite(p).all() for _, p in named]).all()):
            bad = next(n for n, p in named if not bool(torch.isfinite(p).all()))
            return f"non-finite parameter {bad} {where}"
        return None

    # -- checkpoints ---------------------------------------------------------------------
    def _generators(self) -> dict[str, torch.Generator]:
        return {"net_gen": self.net_gen, "act_gen": self.act_gen,
                "replay_gen": self.replay_gen, "explore_gen": self.explore_gen}

    def state_dict(self) -> dict[str, Any]:
        """Everything ``load_state_dict`` needs to continue exactly (docs/runs.md): networks,
        optimisers and temperature, the explorer's state, the replay buffer, every random
        stream (the trainer's generators, Python's ``random``, numpy's and torch's global
        state), both envs' RNGs and internal state, the episode and epoch in progress,
        counters, the metrics so far and the callbacks' state. Tensors stay tensors; the rest
        travels as JSON text, so a checkpoint loads with ``torch.load(weights_only=True)``."""
        from ovde._version import __version__

        meta = {
            "ovde_version": __version__,
            "env_steps": self.env_steps, "epoch": self.epoch,
            "episode_return": self.episode_return, "wall_s": self.wall_s,
            "metrics": self.metrics, "train_returns": self.epoch_train_returns,
            "acc_counts": self.epoch_acc.counts,
            "first_train_goal_epoch": self.first_train_goal_epoch,
            "env": env_state(self.env), "eval_env": env_state(self.eval_env),
            "warmup_rng": self.warmup_rng.bit_generator.state,
            "python_random": _python_random_state(), "numpy_global": _numpy_global_state(),
        }
        return {
            "config": json.dumps(self.config.to_dict()),
            "meta": json.dumps(meta),
            "learner": self.learner.state_dict(),
            "explorer": self.explorer.state_dict(),
            "replay": self.buffer.state_dict(),
            "generators": {k: g.get_state() for k, g in self._generators().items()},
            "torch_rng": torch.get_rng_state(),
            "acc_sums": {k: v.detach().cpu().clone() for k, v in self.epoch_acc.sums.items()},
            "obs": torch.from_numpy(np.array(self.obs, copy=True)),
            "callbacks": self.callbacks.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from a ``state_dict`` snapshot of a Trainer of the same config."""
        meta = json.loads(state["meta"])
        self.learner.load_state_dict(state["learner"])
        self.explorer.load_state_dict(state["explorer"])
        self.buffer.load_state_dict(state["replay"])
        for k, g in self._generators().items():
            g.set_state(state["generators"][k])
        torch.set_rng_state(state["torch_rng"])
        self.warmup_rng.bit_generator.state = meta["warmup_rng"]
        v, internal, gauss = meta["python_random"]
        random.setstate((v, tuple(internal), gauss))
        name, keys, pos, has_gauss, cached = meta["numpy_global"]
        np.random.set_state(  # noqa: NPY002 - the legacy global state, saved for completeness
            (name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))

        self.env_steps, self.epoch = int(meta["env_steps"]), int(meta["epoch"])
        self.wall_s = float(meta["wall_s"])
        self.metrics = [{k: float(x) for k, x in row.items()} for row in meta["metrics"]]
        self.first_train_goal_epoch = meta["first_train_goal_epoch"]
        self.epoch_train_returns = [float(x) for x in meta["train_returns"]]
        self.epoch_acc = _Accumulator()
        self.epoch_acc.sums = {k: t.to(self.device) for k, t in state["acc_sums"].items()}
        self.epoch_acc.counts = {k: int(n) for k, n in meta["acc_counts"].items()}
        self.callbacks.load_state_dict(state["callbacks"])
        restore_env_state(self.eval_env, meta["eval_env"])
        if restore_env_state(self.env, meta["env"]):
            self.obs = state["obs"].numpy().copy()
            self.episode_return = float(meta["episode_return"])
        else:
            warnings.warn(f"env {self.config.env_id!r} cannot save its internal state: the "
                          "resumed run starts a new episode, so it will not match an "
                          "uninterrupted run exactly", stacklevel=2)
            self.obs, _ = self.env.reset()
            self.episode_return = 0.0

    def close(self) -> None:
        self.env.close()
        self.eval_env.close()


OVD_KEYS_BEFORE_SCALE_FREE = {k.removeprefix("ovd."): v for k, v in KEYS_BEFORE_OPTIONS.items()
                              if k in ("ovd.var_floor", "ovd.k_form")}
"""What a checkpoint's ``ovd`` section means where it lacks these keys: it was written before
they existed, when the variance floor was absolute and m sat inside the K-sample average
(docs/explorers.md, "Scale"), so a resumed run goes on as it ran (``KEYS_BEFORE_OPTIONS``; the
other options there have those values as their defaults)."""


def checkpoint_config(state: dict[str, Any]) -> Config:
    """The config a checkpoint (``Trainer.state_dict``) was written with (keys it predates
    read as ``OVD_KEYS_BEFORE_SCALE_FREE``)."""
    raw = json.loads(state["config"])
    if isinstance(raw.get("ovd"), dict):
        for key, value in OVD_KEYS_BEFORE_SCALE_FREE.items():
            raw["ovd"].setdefault(key, value)
    return Config.from_dict(raw)


def _python_random_state() -> list[Any]:
    version, internal, gauss = random.getstate()
    return [version, list(internal), gauss]


def _numpy_global_state() -> list[Any]:
    name, keys, pos, has_gauss, cached = np.random.get_state()  # type: ignore[misc]  # noqa: NPY002
    return [name, [int(k) for k in keys], int(pos), int(has_gauss), float(cached)]
