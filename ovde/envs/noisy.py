"""Heteroscedastic Gaussian action noise for any Box-action Gymnasium env (Section 5.3).

Section 5.3: "in each state transition on noisy tasks, Gaussian noise of different scales is
randomly injected following a certain probability". The paper gives no numbers; this module
fixes a family and docs/envs.md gives the values and the reasons:

- With probability ``noise_prob`` per step (a "gust"), a Gaussian perturbation is added to the
  action before the env's step; otherwise the action passes unchanged.
- The perturbation's variance depends on the state region the agent is in when it acts. The
  region is the side of a threshold that one observed coordinate lies on: region 0 when
  ``obs[region_index] < region_threshold``, region 1 otherwise. An observed coordinate, so the
  noise level is a function of what the agent sees and a critic can learn it (aleatoric
  uncertainty that depends on the state, the paper's premise).
- ``noise_var[r]`` is the variance in region r per action dimension, in units of the action
  range's half-width squared, so one setting means the same on [-1, 1] and [-2, 2] actions.
  The perturbed action is clipped to the action space and cast to its dtype.

The wrapper owns its random generator, seeded from ``reset(seed=...)`` through a seed sequence
distinct from the env's, so the noise stream is reproducible but not a copy of the env's own
stream. ``info`` carries ``action_noise`` (the sampled perturbation before clipping, zeros on a
calm step), ``applied_action`` (what the wrapped env was given), ``noise_applied`` and
``noise_region``.

The wrapped env computes its reward from the action it is given, so a control cost in it is
charged on the perturbed action; :class:`ovde.envs.noisy_mujoco.NoisyMujocoEnv` charges it on
the commanded one by default (``charge_noise``; docs/envs.md gives the reading and its reason).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

_NOISE_STREAM_TAG = 0x6F766465  # "ovde": keeps the noise stream apart from the env's.


def noise_generator(seed: int | None) -> np.random.Generator:
    """The wrapper's generator for ``seed`` (fresh entropy when ``None``)."""
    if seed is None:
        return np.random.Generator(np.random.PCG64())
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, _NOISE_STREAM_TAG])))


class HeteroscedasticActionNoise(gym.Wrapper[Any, np.ndarray, Any, np.ndarray]):
    """Adds state-dependent Gaussian noise to the action with a probability per step.

    Args:
        env: any env with a bounded ``Box`` action space and a flat ``Box`` observation.
        noise_prob: the chance that a step is perturbed.
        noise_var: per-dimension variance of the perturbation in region 0 and region 1, in
            units of the squared half-width of the action range.
        region_index: the observation coordinate that decides the region.
        region_threshold: region 0 below it, region 1 at or above it.
    """

    def __init__(
        self,
        env: gym.Env[Any, np.ndarray],
        noise_prob: float = 0.5,
        noise_var: Sequence[float] = (0.5, 0.1),
        region_index: int = 0,
        region_threshold: float = 0.0,
    ) -> None:
        super().__init__(env)
        act = env.action_space
        if not isinstance(act, spaces.Box) or not act.is_bounded("both"):
            raise TypeError(f"needs a bounded Box action space, got {act}")
        obs = env.observation_space
        if not isinstance(obs, spaces.Box) or len(obs.shape) != 1:
            raise TypeError(f"needs a flat Box observation space, got {obs}")
        if not 0 <= region_index < obs.shape[0]:
            raise ValueError(f"region_index {region_index} outside observation of size "
                             f"{obs.shape[0]}")
        if not 0.0 <= noise_prob <= 1.0:
            raise ValueError(f"noise_prob must be in [0, 1], got {noise_prob}")
        var = tuple(float(v) for v in noise_var)
        if len(var) != 2 or any(not math.isfinite(v) or v < 0.0 for v in var):
            raise ValueError(f"noise_var must be two non-negative variances, got {noise_var}")
        self.noise_prob = float(noise_prob)
        self.noise_var = var
        self.region_index = int(region_index)
        self.region_threshold = float(region_threshold)
        self._low = act.low.astype(np.float64)
        self._high = act.high.astype(np.float64)
        half = 0.5 * (self._high - self._low)
        self._scale = (math.sqrt(var[0]) * half, math.sqrt(var[1]) * half)
        self._shape = act.shape
        self._dtype = act.dtype
        self._rng: np.random.Generator | None = None
        self._region = 0

    @property
    def noise_rng(self) -> np.random.Generator:
        """The generator the noise is drawn from (created on first use)."""
        if self._rng is None:
            self._rng = noise_generator(None)
        return self._rng

    def region_of(self, obs: np.ndarray) -> int:
        """0 if ``obs[region_index] < region_threshold`` else 1."""
        return 0 if float(obs[self.region_index]) < self.region_threshold else 1

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None or self._rng is None:
            self._rng = noise_generator(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self._region = self.region_of(obs)
        info["noise_region"] = self._region
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        rng = self.noise_rng
        region = self._region
        # Both draws happen every step, so the stream does not depend on the outcomes.
        gust = bool(rng.random() < self.noise_prob)
        z = rng.standard_normal(self._shape)
        if gust:
            noise = self._scale[region] * z
            applied = np.clip(np.asarray(action, dtype=np.float64) + noise, self._low,
                              self._high).astype(self._dtype)
        else:
            noise = np.zeros(self._shape)
            # A copy: the caller may reuse its action buffer, and info must not share it.
            applied = np.array(action, copy=True)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        self._region = self.region_of(obs)
        info["action_noise"] = noise
        info["applied_action"] = applied
        info["noise_applied"] = gust
        info["noise_region"] = region
        return obs, reward, terminated, truncated, info
