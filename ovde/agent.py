"""Use what was trained: ``ovde.load(run_dir)`` returns an ``Agent`` that acts in the env's own
action units (docs/use.md).

``Agent.predict(obs, state=None, episode_start=None, deterministic=True)`` has the signature of
Stable-Baselines3's ``BaseAlgorithm.predict`` and returns ``(actions, None)``: the evaluation
action tanh(mu_T(s)) (or, with ``deterministic=False``, a sample of pi_T) scaled from [-1, 1]^A
to the env's box exactly as the Trainer scales it (``Trainer.to_env_action``), for one
observation [O] or a batch [B, O]. ``behaviour(obs)`` is the explorer's action
tanh(mu_E + std eps) (OVD-Explorer's, OAC's, ...), to look at what the run explored with.
``evaluate(episodes, seed)`` plays deterministic episodes and returns per-episode returns and
lengths (and whether each reached the goal, on GridChaos), optionally writing a video.

Loading reads only what acting needs: the checkpoint is memory-mapped
(``torch.load(mmap=True, weights_only=True)``, after its size and SHA-256 are checked against
the manifest in chunks), the learner's and explorer's states are copied into freshly built
networks, and the rest of the checkpoint, the replay buffer above all, is never read into
memory. Nothing in the file can run code (``ovde.checkpoint``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ovde.checkpoint import find_run_checkpoint, parse_checkpoint
from ovde.config import Config, ConfigError
from ovde.errors import CheckpointError

VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".gif")
"""The video files ``evaluate(video=...)`` writes (imageio: ffmpeg for mp4, Pillow for gif)."""


@dataclass(frozen=True)
class EvalResult:
    """Per-episode results of ``Agent.evaluate``."""

    returns: np.ndarray
    """[episodes] undiscounted returns."""
    lengths: np.ndarray
    """[episodes] env steps per episode."""
    reached_goal: np.ndarray | None
    """[episodes] bool, where the env reports ``info["reached_goal"]`` (GridChaos); else None."""
    video: Path | None = None
    """The video written, if one was asked for."""

    def summary(self) -> dict[str, float]:
        """mean, std (population, as metrics.csv's ``eval_return_std``), min and max of the
        returns, the mean length, and ``goal_rate`` (nan where the env reports no goal)."""
        r = self.returns
        return {"episodes": float(len(r)), "mean": float(np.mean(r)), "std": float(np.std(r)),
                "min": float(np.min(r)), "max": float(np.max(r)),
                "mean_length": float(np.mean(self.lengths)),
                "goal_rate": (float(np.mean(self.reached_goal))
                              if self.reached_goal is not None else math.nan)}


class Agent:
    """A trained run's policy and explorer, on the CPU, with the config it was trained with.

    Build it with ``ovde.load``. Attributes: ``config`` (the run's resolved ``ovde.Config``),
    ``step`` (the checkpoint's env step), ``epoch``, ``env_id``, ``run_dir``, ``checkpoint``
    (the file), ``observation_space`` and ``action_space`` (the env's).

    Args:
        seed: seeds the agent's own random stream (``deterministic=False`` samples and the
            explorer's noise in ``behaviour``); the run's streams are not touched.
    """

    def __init__(self, config: Config, learner: Any, explorer: Any, *, step: int, epoch: int,
                 run_dir: Path | None, checkpoint: Path | None, observation_space: Any,
                 action_space: Any, seed: int = 0) -> None:
        self.config = config
        self.learner = learner
        self.explorer = explorer
        self.step, self.epoch = int(step), int(epoch)
        self.run_dir, self.checkpoint = run_dir, checkpoint
        self.observation_space, self.action_space = observation_space, action_space
        self.obs_dim = int(observation_space.shape[0])
        self.act_dim = int(action_space.shape[0])
        low = action_space.low.astype(np.float64)
        self.action_low, self.action_span = low, action_space.high.astype(np.float64) - low
        self.generator = torch.Generator().manual_seed(int(seed))

    @property
    def env_id(self) -> str:
        return self.config.env_id

    def __repr__(self) -> str:
        return (f"Agent({self.config.algo} on {self.env_id}, seed {self.config.seed}, "
                f"env step {self.step}, from {self.checkpoint})")

    # -- acting ----------------------------------------------------------------------------
    def _obs_batch(self, obs: Any) -> tuple[torch.Tensor, bool]:
        """obs [O] or [B, O] as a float32 [B, O] tensor, and whether it was a single one."""
        arr = np.asarray(obs, dtype=np.float32)
        single = arr.ndim == 1
        if single:
            arr = arr[None]
        if arr.ndim != 2 or arr.shape[1] != self.obs_dim:
            raise ValueError(f"{self.env_id}: observations are [{self.obs_dim}] or "
                             f"[B, {self.obs_dim}]; got shape {tuple(np.shape(obs))}")
        return torch.from_numpy(arr), single

    def to_env_action(self, action: np.ndarray) -> np.ndarray:
        """[-1, 1]^A -> the env's box: low + (a + 1) / 2 * (high - low), in float64 then cast
        to the box's dtype (``Trainer.to_env_action``'s arithmetic, so the numbers agree)."""
        a = np.asarray(action, dtype=np.float64)
        return (self.action_low + (a + 1.0) * 0.5 * self.action_span).astype(
            self.action_space.dtype)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3's ``predict``: ``(actions, None)`` in the env's units, [A] for one observation
        [O], [B, A] for a batch [B, O]. ``deterministic``: tanh(mu_T(s)), the action the
        Trainer evaluates with; else a ~ pi_T(.|s) from the agent's generator. ``state`` and
        ``episode_start`` are accepted for SB3's signature (the policy has no recurrent state)."""
        obs_t, single = self._obs_batch(observation)
        with torch.no_grad():
            mean, std = self.learner.actor(obs_t)
            if not deterministic:
                mean = mean + std * torch.randn(mean.shape, generator=self.generator)
            action = torch.tanh(mean).numpy().astype(np.float64)
        out = self.to_env_action(action)
        return (out[0] if single else out), None

    def behaviour(self, observation: Any, deterministic: bool = False) -> np.ndarray:
        """The explorer's action in the env's units, [A] or [B, A]: tanh(mu_E + std eps), mu_E
        from the run's explorer (OVD-Explorer's Eq. 16, OAC's shift, or mu_T for SAC, DSAC and
        RND); ``deterministic``: tanh(mu_E). What the run's training steps (after warm-up) did."""
        obs_t, single = self._obs_batch(observation)
        with torch.no_grad():
            mean, std = self.learner.actor(obs_t)
        out = self.explorer.behaviour_mean(obs_t, mean, std, self.learner.critic_fn)
        with torch.no_grad():
            u = out.mean.detach()
            if not deterministic:
                u = u + std * torch.randn(u.shape, generator=self.generator)
            action = torch.tanh(u).numpy().astype(np.float64)
        env_action = self.to_env_action(action)
        return env_action[0] if single else env_action

    # -- episodes --------------------------------------------------------------------------
    def make_env(self, env_kwargs: Mapping[str, Any] | None = None,
                 render_mode: str | None = None) -> Any:
        """The run's env (``config.env_id`` with ``config.env_kwargs``, updated by
        ``env_kwargs``); ConfigError (one line) if it cannot be made."""
        from ovde.trainer import make_env

        config = self.config
        if env_kwargs:
            config = dataclasses.replace(config, env_kwargs={**config.env_kwargs,
                                                             **dict(env_kwargs)})
        return make_env(config, render_mode=render_mode)

    def evaluate(self, episodes: int = 10, seed: int = 0,
                 env_kwargs: Mapping[str, Any] | None = None, deterministic: bool = True,
                 video: str | Path | None = None, video_episodes: int | None = None,
                 progress: bool = False) -> EvalResult:
        """Play ``episodes`` episodes with ``predict(obs, deterministic=deterministic)``.

        The env is reset with ``seed`` before the first episode and unseeded after (as the
        Trainer's evaluation env: same seed, same episodes). ``video``: an ``.mp4`` or
        ``.gif`` path; the first ``video_episodes`` episodes (default: all) are recorded, one
        frame after each env step (so the frame count equals the sum of their lengths), at the
        env's ``render_fps``. ConfigError (one line) if the env cannot render here.
        ``progress``: a bar over the episodes on stderr.
        """
        if episodes < 1:
            raise ConfigError(f"episodes={episodes}: must be >= 1")
        if video_episodes is not None and video_episodes < 1:
            raise ConfigError(f"video_episodes={video_episodes}: must be >= 1")
        recorded = episodes if video_episodes is None else min(video_episodes, episodes)
        writer, path = None, None
        if video is not None:
            path = Path(video)
            if path.suffix.lower() not in VIDEO_SUFFIXES:
                raise ConfigError(f"--video {path}: the file must end in "
                                  f"{' or '.join(VIDEO_SUFFIXES)}")
        env = self.make_env(env_kwargs, render_mode="rgb_array" if path else None)
        returns, lengths, reached = [], [], []
        bar = None
        try:
            if path is not None:
                fps = float(env.metadata.get("render_fps") or 30)
                writer = _video_writer(path, fps)
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=episodes, unit="episode", file=sys.stderr, ncols=80,
                           disable=None)
            for i in range(episodes):
                obs, _ = env.reset(seed=seed if i == 0 else None)
                total, length, done, info = 0.0, 0, False, {}
                while not done:
                    action, _ = self.predict(obs, deterministic=deterministic)
                    obs, r, term, trunc, info = env.step(action)
                    total += float(r)
                    length += 1
                    done = bool(term or trunc)
                    if writer is not None and i < recorded:
                        writer.append_data(_frame(env, self.env_id))
                returns.append(total)
                lengths.append(length)
                if "reached_goal" in info:
                    reached.append(bool(info["reached_goal"]))
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(ret=f"{total:.2f}", refresh=False)
        finally:
            if bar is not None:
                bar.close()
            if writer is not None:
                writer.close()
            _close_quietly(env)
        return EvalResult(np.array(returns, dtype=np.float64), np.array(lengths, dtype=np.int64),
                          np.array(reached, dtype=bool) if len(reached) == episodes else None,
                          path)


def _close_quietly(env: Any) -> None:
    """``env.close()``; a renderer that failed to start may fail again closing (Gymnasium's
    MuJoCo viewer without a GL context): the error already raised is the one to report."""
    try:
        env.close()
    except Exception:  # noqa: BLE001
        pass


def _video_writer(path: Path, fps: float) -> Any:
    """An imageio writer for ``path`` (mp4 through imageio-ffmpeg, gif through Pillow)."""
    try:
        import imageio.v2 as imageio
    except ImportError:
        raise ConfigError("--video needs imageio: pip install 'ovde[video]'") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        return imageio.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise ConfigError(f"--video {path}: mp4 needs imageio-ffmpeg: pip install "
                          "'ovde[video]' (or write a .gif)") from None
    return imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=1,
                              ffmpeg_log_level="error")


def _frame(env: Any, env_id: str) -> np.ndarray:
    """``env.render()`` as an RGB uint8 array; ConfigError naming the reason otherwise (MuJoCo
    without an offscreen OpenGL backend, an env without rgb_array rendering)."""
    try:
        frame = env.render()
    except Exception as exc:  # noqa: BLE001 - GL contexts fail in many ways
        text = " ".join(str(exc).split())[:200] or type(exc).__name__
        mujoco = "mujoco" in type(env.unwrapped).__module__.lower()
        hint = ("; MuJoCo renders offscreen with MUJOCO_GL=egl or MUJOCO_GL=osmesa, which "
                "need libEGL or libOSMesa (e.g. apt install libegl1 or libosmesa6)"
                if mujoco or "gl" in text.lower() else "")
        raise ConfigError(f"--video: env {env_id!r} cannot render here ({text}){hint}") from None
    if frame is None or np.ndim(frame) != 3:
        raise ConfigError(f"--video: env {env_id!r} renders no rgb_array image")
    return np.asarray(frame, dtype=np.uint8)


# -- loading ---------------------------------------------------------------------------------
def _verify(path: Path, manifest: Mapping[str, Any]) -> None:
    """The file's size and SHA-256 against its manifest, read in chunks (never whole)."""
    if not path.exists():
        raise CheckpointError(f"{path}: checkpoint file is missing")
    size = path.stat().st_size
    if size != manifest.get("size"):
        raise CheckpointError(f"{path}: checkpoint is truncated or corrupted ({size} bytes; "
                              f"the manifest says {manifest.get('size')})")
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    if digest.hexdigest() != manifest.get("sha256"):
        raise CheckpointError(f"{path}: checkpoint is corrupted (SHA-256 differs from the "
                              "manifest's)")


def _read_parts(path: Path) -> dict[str, Any]:
    """The checkpoint memory-mapped, without executing code; only the parts a caller takes
    are ever read from disk."""
    return parse_checkpoint(path, path, mmap=True)


def load(run_dir: str | Path, checkpoint: int | None = None, seed: int = 0) -> Agent:
    """The agent of a run directory (``ovde train --run-dir``, any algorithm), from its newest
    checkpoint or the newest or a kept one written at env step ``checkpoint``.

    Errors are one line: ConfigError for a path that is not a run directory, CheckpointError
    for a step that has no checkpoint (naming the steps there are) or a damaged file.
    """
    from ovde.registry import BuildContext, get_algorithm
    from ovde.trainer import build_component, checkpoint_config, make_env

    path = Path(run_dir)
    ck_path, manifest = find_run_checkpoint(path, checkpoint)
    _verify(ck_path, manifest)
    state = _read_parts(ck_path)
    try:
        config = dataclasses.replace(checkpoint_config(state), device="cpu")
        meta = json.loads(state["meta"])
        learner_state, explorer_state = state["learner"], state["explorer"]
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{ck_path}: not an ovde checkpoint ({exc!r} missing or bad)"
                              ) from None
    spec = get_algorithm(config.algo)
    env = make_env(config)
    try:
        obs_space, act_space = env.observation_space, env.action_space
    finally:
        env.close()
    obs_dim, act_dim = int(obs_space.shape[0]), int(act_space.shape[0])  # type: ignore[index]

    def ctx(s: int) -> BuildContext:
        return BuildContext(config, obs_dim, act_dim, "cpu", torch.Generator().manual_seed(s))

    learner = build_component("learner", spec.learner, config, ctx(seed))
    explorer = build_component("explorer", spec.explorer, config, ctx(seed + 1))
    learner.load_state_dict(learner_state)
    explorer.load_state_dict(explorer_state)
    del state, learner_state, explorer_state  # the memory map (and the replay in it) goes
    return Agent(config, learner, explorer, step=int(meta["env_steps"]),
                 epoch=int(meta["epoch"]), run_dir=path, checkpoint=ck_path,
                 observation_space=obs_space, action_space=act_space, seed=seed)


# -- export ----------------------------------------------------------------------------------
EXPORT_FORMATS: tuple[str, ...] = ("torchscript", "onnx")


class DeterministicPolicy(torch.nn.Module):
    """obs [B, O] float32 -> the deterministic action [B, A] in the env's units (float32):
    low + (tanh(mu_T(obs)) + 1) / 2 * (high - low), the scaling done in float64 as in
    ``Agent.predict``, so the exported file's actions are ``predict``'s."""

    def __init__(self, actor: torch.nn.Module, low: np.ndarray, span: np.ndarray) -> None:
        super().__init__()
        import copy

        self.actor = copy.deepcopy(actor).requires_grad_(False)
        self.low: torch.Tensor
        self.span: torch.Tensor
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float64))
        self.register_buffer("span", torch.as_tensor(span, dtype=torch.float64))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        mean, _ = self.actor(obs)
        a = torch.tanh(mean).to(torch.float64)
        return (self.low + (a + 1.0) * 0.5 * self.span).to(torch.float32)


def export(agent: Agent, out: str | Path, fmt: str = "torchscript") -> Path:
    """Write ``agent``'s deterministic policy (``DeterministicPolicy``) as a file that loads
    without ovde: ``torchscript`` (``torch.jit.load(out)(obs)``) or ``onnx`` (onnxruntime,
    input ``obs`` [B, O] float32, output ``action`` [B, A]; needs the ``export`` extra). The
    batch size is free. ConfigError (one line) for an unknown format or a missing package."""
    if fmt not in EXPORT_FORMATS:
        raise ConfigError(f"--format {fmt!r}: must be one of {', '.join(EXPORT_FORMATS)}")
    if agent.action_space.dtype != np.float32:
        raise ConfigError(f"{agent.env_id}: export writes float32 actions; the env's action "
                          f"space is {agent.action_space.dtype}")
    path = Path(out)
    if path.is_dir():
        raise ConfigError(f"--out {path}: is a directory; give a file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    policy = DeterministicPolicy(agent.learner.actor, agent.action_low, agent.action_span).eval()
    example = torch.zeros((2, agent.obs_dim), dtype=torch.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's notes on the actor's shape checks
        if fmt == "torchscript":
            with torch.no_grad():
                traced = torch.jit.trace(policy, example, check_trace=False)
            traced.save(str(path))
            return path
        try:
            import onnx  # noqa: F401
            import onnxscript  # noqa: F401
        except ImportError:
            raise ConfigError("--format onnx needs onnx and onnxscript: pip install "
                              "'ovde[export]'") from None
        import logging

        quiet = logging.getLogger("torch.onnx")  # "torchvision is not installed" notes
        level = quiet.level
        quiet.setLevel(logging.ERROR)
        try:
            batch = torch.export.Dim("batch", min=1)
            program = torch.onnx.export(policy, (example,), input_names=["obs"],
                                        output_names=["action"], dynamo=True,
                                        dynamic_shapes={"obs": {0: batch}}, verbose=False)
        finally:
            quiet.setLevel(level)
        if program is None:  # pragma: no cover - dynamo=True always returns a program
            raise ConfigError("--format onnx: torch.onnx.export returned no program")
        program.save(str(path))
    return path
