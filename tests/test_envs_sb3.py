"""A third-party learner trains on our envs unchanged: SB3 SAC, a few hundred steps."""

from __future__ import annotations

import gymnasium as gym
import pytest

import ovde  # noqa: F401  (registers the envs)

sb3 = pytest.importorskip("stable_baselines3")


def _train(env_id: str) -> None:
    env = gym.make(env_id)
    model = sb3.SAC("MlpPolicy", env, learning_starts=50, batch_size=32, buffer_size=1_000,
                    policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300 and model._n_updates > 0  # it stepped and trained
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    env.close()


def test_sb3_sac_on_gridchaos() -> None:
    _train("ovde/GridChaos-v0")


def test_sb3_sac_on_noisy_hopper() -> None:
    pytest.importorskip("mujoco")
    _train("ovde/NoisyHopper-v1")
