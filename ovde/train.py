"""The training loop: act, step, store, update, evaluate (DESIGN.md section 3).

``train(config)`` runs one experiment and returns a ``RunResult``. The loop lives in
``Trainer.run_epoch`` and reads top to bottom; ``Trainer`` also holds everything a checkpoint
needs (networks, optimisers, replay, generators, counters, the current episode).
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor

from ovde.config import Config, ConfigError
from ovde.envs.grid_chaos import GridChaos
from ovde.explorers.base import ExploreOutput
from ovde.learners import LEARNERS, ActorCriticLearner
from ovde.progress import Mode as ProgressMode
from ovde.registry import get_algorithm
from ovde.replay import ReplayBuffer

METRIC_COLUMNS: tuple[str, ...] = (
    "epoch", "env_steps", "wall_s", "eval_return_mean", "eval_return_std", "train_return",
    "reached_goal", "critic_loss", "actor_loss", "entropy_coef", "entropy", "rnd_loss",
    "sigma_epistemic", "sigma_aleatoric", "phi", "m", "frac_m_negative", "shift_norm",
)
"""The fixed columns of ``metrics.csv``, one row per epoch (docs/runs.md explains each).
A value that does not apply to the run (e.g. ``phi`` for SAC) is written as ``nan``."""

VISIT_BINS = 50
"""Cells per axis of the GridChaos state-visit grid (0.04 wide, less than the base 0.1)."""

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
    except (TypeError, ValueError) as exc:  # e.g. an env_kwargs key the env does not take
        raise ConfigError(f"env_id={config.env_id!r} with env_kwargs={config.env_kwargs!r}: "
                          f"{exc}") from None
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
        if config.deterministic:
            # cuBLAS needs a fixed workspace for deterministic matmuls (set before first use).
            os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
            torch.use_deterministic_algorithms(True)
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
        self.visit_counts: np.ndarray | None = (
            np.zeros((VISIT_BINS, VISIT_BINS), dtype=np.int64)
            if isinstance(self.env.unwrapped, GridChaos) else None)
        """GridChaos only: visits per cell of a VISIT_BINS^2 grid over [-1, 1]^2, whole run."""
        self.first_train_goal_epoch: int | None = None
        """The first epoch in which a training episode reached the goal (GridChaos)."""
        # The epoch in progress (kept on self so that a checkpoint can be taken mid-epoch).
        self.epoch_acc = _Accumulator()
        self.epoch_train_returns: list[float] = []
        self.last_means: dict[str, float] = {}
        """The last epoch's means of every per-step quantity (losses, diagnostics)."""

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
        acc = self.epoch_acc
        train_returns = self.epoch_train_returns
        eval_mean, eval_std, reached = self.evaluate()
        self.epoch += 1
        self.wall_s += time.perf_counter() - t0
        self.epoch_acc, self.epoch_train_returns = _Accumulator(), []
        self.last_means = acc.means()
        row = {c: math.nan for c in METRIC_COLUMNS}
        row.update(self.last_means)
        row.update(epoch=self.epoch, env_steps=self.env_steps, wall_s=self.wall_s,
                   eval_return_mean=eval_mean, eval_return_std=eval_std,
                   train_return=float(np.mean(train_returns)) if train_returns else math.nan,
                   reached_goal=reached)
        row = {c: float(row[c]) for c in METRIC_COLUMNS}
        self.metrics.append(row)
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
        vc = self.visit_counts
        while self.env_steps < end:
            if vc is not None:
                ix = min(max(int((float(self.obs[0]) + 1.0) * 0.5 * VISIT_BINS), 0),
                         VISIT_BINS - 1)
                iy = min(max(int((float(self.obs[1]) + 1.0) * 0.5 * VISIT_BINS), 0),
                         VISIT_BINS - 1)
                vc[ix, iy] += 1
            action, explored = self.act(self.obs)
            next_obs, reward, terminated, truncated, info = self.env.step(
                self.to_env_action(action))
            self.buffer.add(self.obs, action, float(reward), next_obs, bool(terminated))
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
                acc.add(_diagnostics(explored.diagnostics))
            if self.env_steps > cfg.learning_starts:
                for _ in range(cfg.updates_per_step):
                    acc.add(self.update())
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

    def nonfinite(self) -> str | None:
        """What went non-finite in the epoch just finished, or None.

        Checked once per epoch, so the hot loop has no host sync: a NaN or inf in any step's
        loss or diagnostic makes the epoch's sum (and so its mean) non-finite; the learner's
        parameters are checked directly. The message names the quantity and the epoch's step
        range (the exact step inside the epoch is not recorded).
        """
        first = (self.epoch - 1) * self.config.steps_per_epoch + 1
        where = f"in epoch {self.epoch} (env steps {first}-{self.env_steps})"
        for k, v in self.last_means.items():
            if not math.isfinite(v):
                return f"non-finite {k} ({v}) {where}"
        named = [(f"actor.{n}", p) for n, p in self.learner.actor.named_parameters()]
        named += [(f"critics.{n}", p) for n, p in self.learner.critics.named_parameters()]
        named.append(("log_entropy_coef", self.learner.log_entropy_coef.detach()))
        if not bool(torch.stack([torch.isfinite(p).all() for _, p in named]).all()):
            bad = next(n for n, p in named if not bool(torch.isfinite(p).all()))
            return f"non-finite parameter {bad} {where}"
        return None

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


class RunError(RuntimeError):
    """A run directory cannot be used as asked (exists, has no checkpoint, ...)."""


class RunFinished(RuntimeError):
    """``--resume`` of a run that already reached its total steps: nothing to do."""


class NonFiniteError(RuntimeError):
    """A loss, diagnostic or parameter went NaN or infinite; the message says which and when."""


class RunInterrupted(RuntimeError):
    """SIGINT or SIGTERM stopped the run after a checkpoint was written."""

    def __init__(self, signum: int, env_steps: int, run_dir: Path | None) -> None:
        self.signum, self.env_steps, self.run_dir = signum, env_steps, run_dir
        name = signal.Signals(signum).name
        where = (f"; checkpoint written, continue with: ovde train --resume {run_dir}"
                 if run_dir is not None else "")
        super().__init__(f"interrupted by {name} at env step {env_steps}{where}")


class _StopFlag:
    """Set by SIGINT/SIGTERM; the loop checks it after every step (a safe point)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, Any] = {}

    def __call__(self) -> bool:
        return self.signum is not None

    def _handle(self, signum: int, _frame: Any) -> None:
        self.signum = signum
        # A second signal is not caught: it stops the process the usual way.
        signal.signal(signum, signal.default_int_handler if signum == signal.SIGINT
                      else signal.SIG_DFL)

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()


def _require_tensorboard() -> Any:
    """torch's SummaryWriter class, or ConfigError with the install command."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise ConfigError("--tensorboard needs the tensorboard package: "
                          "pip install 'ovde[tensorboard]' (or run without --tensorboard)"
                          ) from None
    return SummaryWriter


def _tensorboard_writer(log_dir: Path, purge_step: int | None) -> Any:
    return _require_tensorboard()(str(log_dir), purge_step=purge_step)


def write_config_yaml(path: Path, config: Config) -> None:
    """The fully resolved config; ``ovde train --config PATH --run-dir NEW`` reruns it."""
    import yaml

    from ovde import __version__

    text = (f"# ovde {__version__}: the resolved config of this run.\n"
            f"# Rerun: ovde train --config {path.name} --run-dir NEW_DIR\n"
            + yaml.safe_dump(config.to_dict(), sort_keys=False))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def load_config_yaml(path: str | Path) -> Config:
    """Read a config file written by ``write_config_yaml`` (or by hand); ConfigError if bad."""
    import yaml

    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ConfigError(f"config file {p}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {p}: not valid YAML ({exc})") from None
    return Config.from_dict(data or {})


def write_final_outputs(trainer: Trainer, out_dir: Path) -> None:
    """summary.json, state_visits.npy and the PNG figures, at the end of a run."""
    from ovde import plots
    from ovde.runs import summary, write_json_atomic

    write_json_atomic(out_dir / "summary.json", summary(trainer))
    plots.plot_learning_curve(out_dir / "metrics.csv", out_dir / "learning_curve.png",
                              title=f"{trainer.config.algo} on {trainer.config.env_id}, "
                                    f"seed {trainer.config.seed}")
    if trainer.visit_counts is not None:
        np.save(out_dir / "state_visits.npy", trainer.visit_counts)
        u = trainer.env.unwrapped
        plots.plot_state_visits(trainer.visit_counts, out_dir / "state_visits.png",
                                walls=u.walls, goal=u.goal)  # type: ignore[attr-defined]


def train(config: Config | None = None, run_dir: str | Path | None = None,
          on_epoch: Callable[[Trainer, dict[str, float]], None] | None = None, *,
          resume: bool = False, tensorboard: bool = False, progress: ProgressMode = "none",
          handle_signals: bool = False) -> RunResult:
    """Run one experiment to ``config.total_steps``; with ``run_dir``, write a run directory.

    A run directory (docs/runs.md) holds config.yaml, metrics.csv (rewritten every epoch),
    checkpoints/ (every ``config.checkpoint_every`` epochs and at the end), tb/ (with
    ``tensorboard``), and at the end summary.json, learning_curve.png and, on GridChaos,
    state_visits.npy and state_visits.png. Nothing is written before the config, the env and
    the networks have been built without error.

    Args:
        config: the run's config; with ``resume`` it may be None (the checkpoint's is used).
        run_dir: a new (absent or empty) folder, or with ``resume`` an existing run's.
        on_epoch: called as ``on_epoch(trainer, row)`` after every epoch.
        resume: continue ``run_dir`` from its last checkpoint, exactly.
        tensorboard: also write TensorBoard events to ``run_dir/tb``.
        progress: "auto", "bar", "log" or "none" (see ``ovde.progress``).
        handle_signals: SIGINT/SIGTERM finish the current step, write a checkpoint and raise
            RunInterrupted (main thread only).

    Raises:
        ConfigError, RunError, CheckpointError: before anything is written.
        RunFinished: ``resume`` of a finished run (nothing is done).
        NonFiniteError: training diverged; the last good checkpoint is kept.
        RunInterrupted: a signal stopped the run (a checkpoint was written first).
    """
    from ovde.checkpoint import latest_checkpoint, load_checkpoint, save_checkpoint
    from ovde.progress import Progress
    from ovde.runs import checkpoint_config, restore_trainer, trainer_state

    out_dir = Path(run_dir) if run_dir is not None else None
    state = None
    if resume:
        if out_dir is None:
            raise RunError("resume needs the run directory")
        if not out_dir.is_dir():
            raise RunError(f"--resume {out_dir}: no such run directory")
        found = latest_checkpoint(out_dir / "checkpoints")
        if found is None:
            raise RunError(f"--resume {out_dir}: no checkpoint to resume from "
                           f"({out_dir / 'checkpoints' / 'latest.json'} is missing)")
        state = load_checkpoint(*found)
        saved = checkpoint_config(state)
        if config is not None and resolve_config(config) != saved:
            raise RunError(f"--resume {out_dir}: the given config differs from the run's; "
                           "a resumed run keeps its own config")
        config = saved
        meta_steps = json.loads(state["meta"])["env_steps"]
        if meta_steps >= config.total_steps and (out_dir / "summary.json").exists():
            raise RunFinished(f"run {out_dir} is already finished ({meta_steps} of "
                              f"{config.total_steps} steps, summary.json written); nothing to do")
    elif out_dir is not None and out_dir.exists() and (
            not out_dir.is_dir() or any(out_dir.iterdir())):
        raise RunError(f"--run-dir {out_dir} already exists; continue it with --resume "
                       f"{out_dir} or choose a new directory")
    if config is None:
        raise ConfigError("a config is needed")
    writer_needed = tensorboard and out_dir is not None
    if writer_needed:  # fail before building or writing anything if tensorboard is missing
        _require_tensorboard()

    trainer = Trainer(config)
    stop = _StopFlag()
    bar: Progress | None = None
    writer = None
    try:
        if state is not None:
            restore_trainer(trainer, state)
        if out_dir is not None:
            (out_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
            write_config_yaml(out_dir / "config.yaml", trainer.config)
            if writer_needed:
                writer = _tensorboard_writer(out_dir / "tb",
                                             trainer.env_steps if state is not None else None)
        ckpt_dir = out_dir / "checkpoints" if out_dir is not None else None

        def checkpoint() -> None:
            if ckpt_dir is not None:
                save_checkpoint(ckpt_dir, trainer_state(trainer), trainer.env_steps)

        bar = Progress(trainer.config.total_steps, trainer.env_steps, progress)
        if handle_signals:
            stop.install()
        every = trainer.config.checkpoint_every
        while not trainer.done:
            row = trainer.run_epoch(stop=stop)
            if row is None:  # a signal arrived mid-epoch
                checkpoint()
                raise RunInterrupted(stop.signum or signal.SIGINT, trainer.env_steps, out_dir)
            if out_dir is not None:
                write_metrics_csv(out_dir / "metrics.csv", trainer.metrics)
            bad = trainer.nonfinite()
            if bad is not None:
                found_ok = latest_checkpoint(ckpt_dir) if ckpt_dir is not None else None
                kept = (f"; the last good checkpoint {found_ok[0]} is kept" if found_ok
                        else "")
                raise NonFiniteError(f"training stopped: {bad}{kept}")
            if writer is not None:
                for k, v in row.items():
                    if k not in ("epoch", "env_steps") and math.isfinite(v):
                        writer.add_scalar(k, v, trainer.env_steps)
            bar.update(trainer.env_steps, trainer.epoch, row["eval_return_mean"])
            if on_epoch is not None:
                on_epoch(trainer, row)
            if trainer.done:
                break
            if stop():
                checkpoint()
                raise RunInterrupted(stop.signum or signal.SIGINT, trainer.env_steps, out_dir)
            if every and trainer.epoch % every == 0:
                checkpoint()
        if out_dir is not None:
            checkpoint()
            write_final_outputs(trainer, out_dir)
    finally:
        stop.restore()
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        trainer.close()
    return RunResult(trainer.config, trainer.metrics, out_dir, trainer.wall_s, trainer.env_steps)
