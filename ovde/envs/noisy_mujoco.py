"""The five noisy MuJoCo tasks of Section 5.3 (Table 3), on the Gymnasium v5 tasks.

Each is its base v5 task (the paper used v2, which needs the dead mujoco-py; docs/envs.md)
with :class:`ovde.envs.noisy.HeteroscedasticActionNoise` and a ``horizon``: 100 by default, as
in Section 5.3 ("limits the length for an episode to 100 steps", Appendix E.6), 250-1000 for
Appendix E.6. Our choices, kept fixed (docs/envs.md gives the reasons):

- a gust on a step with probability ``noise_prob = 0.5``;
- variances ``noise_var = (0.5, 0.1)`` in region 0 / region 1, in squared half-action-range
  units: the values of GridChaos's standard setting S (Table 2), the paper's only numbers;
  InvertedDoublePendulum one tenth of them, ``(0.05, 0.01)``: under (0.5, 0.1) a controller
  that knows the model averages about 300, so Table 3's ~933 would be impossible;
- the region is the sign of one observed coordinate, region 0 (noisy) being the side away from
  progress, as GridChaos's noisy left half is the side away from the goal:

  ===========================  ==========  ===========================================
  task                         obs index   coordinate
  ===========================  ==========  ===========================================
  Ant-v5                       13          torso x-velocity (backward = noisy)
  HalfCheetah-v5               8           torso x-velocity (backward = noisy)
  Hopper-v5                    5           torso x-velocity (backward = noisy)
  Pusher-v5                    15          fingertip y (y < 0 = noisy)
  InvertedDoublePendulum-v5    0           cart position (left half = noisy)
  ===========================  ==========  ===========================================

- the noise acts on the transition only: the reward charges the task's control cost on the
  action the agent commanded, not on the perturbed action the physics received
  (``charge_noise=False``). Section 5.3 injects the noise "in each state transition" and
  Appendix D.1 adds it "to the action resulting in Gaussian transition probability"; neither
  puts it in the reward. ``charge_noise=True`` is the other reading (the base task's reward of
  the perturbed action, what a wrapper that perturbs the action before ``env.step`` gives),
  under which Table 3's N-Pusher row is out of reach (docs/envs.md); the studies of N-Ant and
  its noise-off control ran under it, before the option existed.

The registered class is a ``gym.Env`` that holds the wrapped base env (rather than being the
wrapper), so ``env.unwrapped`` is the noisy task itself: ``check_env`` then checks our noise and
seeding, and its ``np_random`` is the noise generator. Two interface details differ from the
base task, both for check_env's sake and neither changing the dynamics: the observation bounds
are float64's largest finite values instead of +/-inf, and Pusher's [-2, 2] action is exposed
as [-1, 1] (scaled back by 2 before the physics).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import RescaleAction

from ovde.envs.noisy import HeteroscedasticActionNoise

MUJOCO_MISSING = (
    'the noisy MuJoCo tasks need the "mujoco" extra: pip install "ovde[mujoco]" '
    "(it installs mujoco>=3.1 and gymnasium[mujoco])"
)


def require_mujoco() -> None:
    """Raise ``gym.error.DependencyNotInstalled`` with the install command if mujoco is absent."""
    try:
        import mujoco  # noqa: F401
    except ImportError as e:
        raise gym.error.DependencyNotInstalled(MUJOCO_MISSING) from e


class NoisyMujocoEnv(gym.Env[np.ndarray, np.ndarray]):
    """A Gymnasium v5 MuJoCo task with heteroscedastic action noise and a horizon.

    Args:
        base_id: the Gymnasium id of the task, e.g. ``"Ant-v5"``.
        horizon: steps before truncation (Section 5.3: 100; Appendix E.6: 250-1000).
        noise_prob, noise_var, region_index, region_threshold: see
            :class:`ovde.envs.noisy.HeteroscedasticActionNoise`; ``noise_var`` None is the
            task's ``NOISE_VAR``.
        charge_noise: False (default): the reward charges the task's control cost on the
            commanded action, so the noise reaches the return only through the transition;
            True: on the perturbed action, as the base task computes it. ``info``'s
            ``noise_ctrl_cost`` is the perturbed action's control cost less the commanded
            one's, charged or not: 0 on calm steps, and negative when the noise (or its
            clipping) brings the action nearer 0. When not charged, ``info["reward_ctrl"]``
            is the commanded action's term and ``info["reward_ctrl_applied"]`` the task's.
            A ``gym.make`` keyword overrides the id's reading (the run's config records it).
        render_mode: passed to the base task.
        **base_kwargs: passed to ``gymnasium.make`` for the base task.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 20}
    BASE_ID = ""
    REGION_INDEX = 0
    NOISE_VAR: tuple[float, float] = (0.5, 0.1)
    """The task's default ``noise_var`` (docs/envs.md gives each task's and why)."""

    def __init__(
        self,
        base_id: str | None = None,
        horizon: int = 100,
        noise_prob: float = 0.5,
        noise_var: Sequence[float] | None = None,
        region_index: int | None = None,
        region_threshold: float = 0.0,
        charge_noise: bool = False,
        render_mode: str | None = None,
        **base_kwargs: Any,
    ) -> None:
        require_mujoco()
        if not isinstance(charge_noise, bool):
            raise TypeError(f"charge_noise must be True or False, got {charge_noise!r}")
        base_id = base_id or self.BASE_ID
        if not base_id:
            raise ValueError("base_id is required")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        base: gym.Env[Any, Any] = gym.make(
            base_id, max_episode_steps=int(horizon), disable_env_checker=True,
            render_mode=render_mode, **base_kwargs)
        act = base.action_space
        assert isinstance(act, spaces.Box)
        self._to_base: Any = None  # our action -> the base task's units (None: the same)
        if np.any(act.low != -1.0) or np.any(act.high != 1.0):
            # Pusher's torques are [-2, 2]: expose [-1, 1] and scale back (affine, exact up to
            # rounding); the noise is in half-range units, so it is the same either way.
            base = RescaleAction(base, np.full(act.shape, -1.0, act.dtype),
                                 np.full(act.shape, 1.0, act.dtype))
            self._to_base = base.action
        self.charge_noise = charge_noise
        self._env = HeteroscedasticActionNoise(
            base, noise_prob=noise_prob,
            noise_var=self.NOISE_VAR if noise_var is None else noise_var,
            region_index=self.REGION_INDEX if region_index is None else region_index,
            region_threshold=region_threshold)
        self.base_id = base_id
        self.horizon = int(horizon)
        obs = base.observation_space
        assert isinstance(obs, spaces.Box)
        # The v5 bounds are +/-inf; float64's largest finite values bound the same finite
        # observations, and check_env warns on infinite bounds.
        big = np.finfo(np.float64).max
        self.observation_space = spaces.Box(
            np.where(np.isinf(obs.low), -big, obs.low), np.where(np.isinf(obs.high), big, obs.high),
            dtype=np.float64)
        self.action_space = base.action_space
        self.render_mode = render_mode
        self.metadata = {**self.metadata,
                         "render_fps": base.unwrapped.metadata.get("render_fps", 20)}

    @property
    def noise(self) -> HeteroscedasticActionNoise:
        """The noise wrapper around the base task."""
        return self._env

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self._env.reset(seed=seed, options=options)
        # Our np_random is the noise stream: the randomness this env adds to the base task.
        self._np_random = self._env.noise_rng
        if seed is not None:
            self._np_random_seed = seed
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._env.step(action)
        extra = 0.0
        if info["noise_applied"]:
            task = self._env.env.unwrapped
            extra = (control_cost(task, self._base_units(info["applied_action"]))
                     - control_cost(task, self._base_units(action)))
        info["noise_ctrl_cost"] = extra
        if not self.charge_noise:
            reward = float(reward) + extra
            if "reward_ctrl" in info:  # the task's own term, so the info terms sum to reward
                info["reward_ctrl_applied"] = info["reward_ctrl"]
                info["reward_ctrl"] = float(info["reward_ctrl"]) + extra
        return obs, reward, terminated, truncated, info

    def _base_units(self, action: np.ndarray) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        return a if self._to_base is None else np.asarray(self._to_base(a), dtype=np.float64)

    def get_state(self) -> dict[str, Any]:
        """The episode's state, JSON-able, for checkpoints: the MuJoCo data that determines the
        next step (qpos, qvel, act, qacc_warmstart, ctrl, time), the base task's RNG, the
        horizon's step counter and the noise region. The noise RNG is ``np_random``."""
        base = self._env.env
        data = base.unwrapped.data  # type: ignore[attr-defined]
        elapsed = [getattr(w, "_elapsed_steps", None) for w in _wrapper_chain(base)]
        return {
            "qpos": data.qpos.tolist(), "qvel": data.qvel.tolist(), "act": data.act.tolist(),
            "qacc_warmstart": data.qacc_warmstart.tolist(), "ctrl": data.ctrl.tolist(),
            "time": float(data.time), "elapsed_steps": elapsed, "region": self._env._region,
            "base_np_random": base.unwrapped.np_random.bit_generator.state,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (after a ``reset``)."""
        base = self._env.env
        u = base.unwrapped
        data = u.data  # type: ignore[attr-defined]
        data.qpos[:] = state["qpos"]
        data.qvel[:] = state["qvel"]
        data.act[:] = state["act"]
        data.ctrl[:] = state["ctrl"]
        data.time = state["time"]
        import mujoco

        mujoco.mj_forward(u.model, data)  # type: ignore[attr-defined]
        data.qacc_warmstart[:] = state["qacc_warmstart"]
        for w, n in zip(_wrapper_chain(base), state["elapsed_steps"], strict=True):
            if n is not None:
                w._elapsed_steps = n  # type: ignore[attr-defined]
        self._env._region = int(state["region"])
        u.np_random.bit_generator.state = state["base_np_random"]

    def render(self) -> Any:
        return self._env.render()

    def close(self) -> None:
        self._env.close()


def control_cost(task: Any, action: np.ndarray) -> float:
    """The control cost a Gymnasium v5 MuJoCo ``task`` charges for ``action`` (its own units).

    Ant, HalfCheetah, Hopper (and Walker2d, Swimmer, Humanoid) have ``control_cost``; Pusher and
    Reacher weigh the squared action by ``_reward_control_weight``; InvertedDoublePendulum has
    none (0).
    """
    if hasattr(task, "control_cost"):
        return float(task.control_cost(action))
    weight = getattr(task, "_reward_control_weight", None)
    return 0.0 if weight is None else float(weight) * float(np.sum(np.square(action)))


def _wrapper_chain(env: gym.Env[Any, Any]) -> list[gym.Env[Any, Any]]:
    """``env`` and every env it wraps, outermost first."""
    chain = [env]
    while isinstance(chain[-1], gym.Wrapper):
        chain.append(chain[-1].env)
    return chain


class NoisyAntEnv(NoisyMujocoEnv):
    """Noisy Ant (Table 3, Figure 4b): region by torso x-velocity, obs[13]."""

    BASE_ID = "Ant-v5"
    REGION_INDEX = 13


class NoisyHalfCheetahEnv(NoisyMujocoEnv):
    """Noisy HalfCheetah (Table 3): region by torso x-velocity, obs[8]."""

    BASE_ID = "HalfCheetah-v5"
    REGION_INDEX = 8


class NoisyHopperEnv(NoisyMujocoEnv):
    """Noisy Hopper (Table 3): region by torso x-velocity, obs[5]."""

    BASE_ID = "Hopper-v5"
    REGION_INDEX = 5


class NoisyPusherEnv(NoisyMujocoEnv):
    """Noisy Pusher (Table 3): region by fingertip y, obs[15]."""

    BASE_ID = "Pusher-v5"
    REGION_INDEX = 15


class NoisyInvertedDoublePendulumEnv(NoisyMujocoEnv):
    """Noisy InvertedDoublePendulum (Table 3): region by cart position, obs[0]; one tenth of
    the other tasks' noise variances, under which a controller that knows the model reaches
    Table 3's ~933 (with theirs it averages about 300; docs/envs.md)."""

    BASE_ID = "InvertedDoublePendulum-v5"
    REGION_INDEX = 0
    NOISE_VAR = (0.05, 0.01)
