"""Benchmark tasks of the paper, registered with Gymnasium under the ``ovde/`` namespace.

- ``ovde/GridChaos-v0``: the maze of Section 5.2 (:class:`ovde.envs.grid_chaos.GridChaos`).
- ``ovde/Noisy{Ant,HalfCheetah,Hopper,Pusher,InvertedDoublePendulum}-v1``: the Gymnasium v5
  MuJoCo tasks with heteroscedastic action noise, Section 5.3
  (:mod:`ovde.envs.noisy_mujoco`, built on :class:`ovde.envs.noisy.HeteroscedasticActionNoise`);
  the noise acts on the transition, the control cost is charged on the commanded action.
- ``ovde/Noisy...-v0``: the same tasks with the noise also charged in the control cost
  (``charge_noise=True``), the first reading, kept so that runs made with it stay
  reproducible (docs/envs.md, "Who pays for the noise"). InvertedDoublePendulum has no control
  cost, so its v0 and v1 are the same task.

Registration only records entry-point strings: it imports neither the env modules nor
``mujoco``, so ``import ovde`` works without the ``mujoco`` extra.
"""

from __future__ import annotations

import gymnasium as gym

GRID_CHAOS_ID = "ovde/GridChaos-v0"

_NOISY_ENTRY = {
    "NoisyAnt": "ovde.envs.noisy_mujoco:NoisyAntEnv",
    "NoisyHalfCheetah": "ovde.envs.noisy_mujoco:NoisyHalfCheetahEnv",
    "NoisyHopper": "ovde.envs.noisy_mujoco:NoisyHopperEnv",
    "NoisyPusher": "ovde.envs.noisy_mujoco:NoisyPusherEnv",
    "NoisyInvertedDoublePendulum": "ovde.envs.noisy_mujoco:NoisyInvertedDoublePendulumEnv",
}

NOISY_MUJOCO_IDS: dict[str, str] = {f"ovde/{k}-v1": v for k, v in _NOISY_ENTRY.items()}
"""Env id -> entry point. Each env's horizon is its ``horizon`` argument (default 100)."""

NOISY_MUJOCO_V0_IDS: dict[str, str] = {f"ovde/{k}-v0": v for k, v in _NOISY_ENTRY.items()}
"""The first reading's ids (``charge_noise=True``): the N-Ant and noisy-pendulum studies."""

ENV_IDS: tuple[str, ...] = (GRID_CHAOS_ID, *NOISY_MUJOCO_IDS, *NOISY_MUJOCO_V0_IDS)
"""Every id :func:`register_envs` registers."""


def register_envs() -> None:
    """Register every ``ovde/`` env with Gymnasium; calling it again does nothing.

    No ``max_episode_steps`` is registered: each env truncates itself (GridChaos after
    ``max_steps``, the noisy MuJoCo envs after ``horizon``), so a ``gym.make`` keyword sets
    the horizon in one place.
    """
    if GRID_CHAOS_ID not in gym.registry:
        gym.register(id=GRID_CHAOS_ID, entry_point="ovde.envs.grid_chaos:GridChaos")
    for env_id, entry_point in NOISY_MUJOCO_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point)
    for env_id, entry_point in NOISY_MUJOCO_V0_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, kwargs={"charge_noise": True})


__all__ = ["ENV_IDS", "GRID_CHAOS_ID", "NOISY_MUJOCO_IDS", "NOISY_MUJOCO_V0_IDS", "register_envs"]
