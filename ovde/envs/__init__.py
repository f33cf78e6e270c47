"""Benchmark tasks of the paper, registered with Gymnasium under the ``ovde/`` namespace.

- ``ovde/GridChaos-v0``: the maze of Section 5.2 (:class:`ovde.envs.grid_chaos.GridChaos`).
- ``ovde/Noisy{Ant,HalfCheetah,Hopper,Pusher,InvertedDoublePendulum}-v0``: the Gymnasium v5
  MuJoCo tasks with heteroscedastic action noise, Section 5.3
  (:mod:`ovde.envs.noisy_mujoco`, built on :class:`ovde.envs.noisy.HeteroscedasticActionNoise`).

Registration only records entry-point strings: it imports neither the env modules nor
``mujoco``, so ``import ovde`` works without the ``mujoco`` extra.
"""

from __future__ import annotations

import gymnasium as gym

GRID_CHAOS_ID = "ovde/GridChaos-v0"

NOISY_MUJOCO_IDS: dict[str, str] = {
    "ovde/NoisyAnt-v0": "ovde.envs.noisy_mujoco:NoisyAntEnv",
    "ovde/NoisyHalfCheetah-v0": "ovde.envs.noisy_mujoco:NoisyHalfCheetahEnv",
    "ovde/NoisyHopper-v0": "ovde.envs.noisy_mujoco:NoisyHopperEnv",
    "ovde/NoisyPusher-v0": "ovde.envs.noisy_mujoco:NoisyPusherEnv",
    "ovde/NoisyInvertedDoublePendulum-v0": "ovde.envs.noisy_mujoco:NoisyInvertedDoublePendulumEnv",
}
"""Env id -> entry point. Each env's horizon is its ``horizon`` argument (default 100)."""

ENV_IDS: tuple[str, ...] = (GRID_CHAOS_ID, *NOISY_MUJOCO_IDS)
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


__all__ = ["ENV_IDS", "GRID_CHAOS_ID", "NOISY_MUJOCO_IDS", "register_envs"]
