"""``ovde.load``: an Agent acts as the Trainer evaluates, for every algorithm (docs/use.md)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import ovde
from ovde.checkpoint import save_checkpoint
from ovde.config import ConfigError
from ovde.errors import CheckpointError
from ovde.trainer import Trainer


def tiny(algo: str, **kw: object) -> ovde.Config:
    base: dict[str, object] = dict(
        algo=algo, env_id="ovde/GridChaos-v0", total_steps=200, steps_per_epoch=100,
        learning_starts=50, batch_size=16, buffer_size=500, hidden_sizes=(8, 8),
        n_quantiles=4, eval_episodes=1, torch_threads=1, seed=3,
        env_kwargs={"max_steps": 40})
    base.update(kw)
    return ovde.Config(**base)  # type: ignore[arg-type]


def trained(tmp_path, algo: str, **kw: object) -> tuple[Trainer, object]:
    """A Trainer after two epochs, and its checkpoint written where a run's would be."""
    trainer = Trainer(tiny(algo, **kw))
    trainer.run_epoch()
    trainer.run_epoch()
    save_checkpoint(tmp_path / "checkpoints", trainer.state_dict(), trainer.env_steps)
    return trainer, tmp_path


@pytest.mark.parametrize("algo", sorted(ovde.ALGORITHMS))
def test_predict_is_the_trainers_evaluation_action(tmp_path, algo):
    trainer, run = trained(tmp_path, algo)
    try:
        agent = ovde.load(run)
        assert agent.config == trainer.config and agent.env_id == "ovde/GridChaos-v0"
        assert agent.step == 200 and agent.epoch == 2
        rng = np.random.default_rng(0)
        obs = rng.uniform(-1, 1, (5, trainer.obs_dim)).astype(np.float32)
        expected = np.stack([trainer.to_env_action(trainer.policy_action(o)) for o in obs])
        batch, state = agent.predict(obs)
        assert state is None and batch.shape == (5, trainer.act_dim)
        assert batch.dtype == trainer.env.action_space.dtype
        np.testing.assert_array_equal(batch, expected)
        single, _ = agent.predict(obs[0], deterministic=True)
        assert single.shape == (trainer.act_dim,)
        np.testing.assert_array_equal(single, expected[0])
        # actions lie in the env's box, and a sample of pi_T differs from the mean action
        sampled, _ = agent.predict(obs, deterministic=False)
        assert trainer.env.action_space.contains(sampled[0])
        assert not np.allclose(sampled, batch)
    finally:
        trainer.close()


@pytest.mark.parametrize("algo", ["ovde_g", "doac", "dsac"])
def test_behaviour_is_the_explorers_mean_action(tmp_path, algo):
    trainer, run = trained(tmp_path, algo)
    try:
        agent = ovde.load(run)
        obs = np.array([[-0.7, 0.0], [0.3, 0.4]], dtype=np.float32)
        obs_t = torch.as_tensor(obs)
        with torch.no_grad():
            mean, std = trainer.learner.actor(obs_t)
        mu_e = trainer.explorer.behaviour_mean(obs_t, mean, std, trainer.learner.critic_fn).mean
        expected = trainer.to_env_action(torch.tanh(mu_e).detach().numpy().astype(np.float64))
        got = agent.behaviour(obs, deterministic=True)
        np.testing.assert_allclose(got, expected, atol=1e-6)
        shifted = not np.allclose(got, agent.predict(obs)[0], atol=1e-5)
        assert shifted == (algo != "dsac")  # an optimistic explorer moves the action; DSAC not
    finally:
        trainer.close()


def test_evaluate_returns_per_episode_numbers_and_is_seeded(tmp_path):
    trainer, run = trained(tmp_path, "ovde_g")
    trainer.close()
    agent = ovde.load(run)
    a = agent.evaluate(episodes=3, seed=5)
    b = agent.evaluate(episodes=3, seed=5)
    assert a.returns.shape == (3,) and a.lengths.shape == (3,)
    np.testing.assert_array_equal(a.returns, b.returns)
    np.testing.assert_array_equal(a.lengths, b.lengths)
    assert a.reached_goal is not None and a.reached_goal.dtype == bool
    assert np.all((a.lengths >= 1) & (a.lengths <= 40))
    # env_kwargs override the run's: a shorter time limit ends every episode sooner
    short = agent.evaluate(episodes=2, seed=5, env_kwargs={"max_steps": 7})
    assert np.all(short.lengths <= 7)
    s = a.summary()
    assert s["mean"] == pytest.approx(float(np.mean(a.returns)))
    assert s["min"] <= s["mean"] <= s["max"]


def test_the_agent_holds_no_replay_buffer(tmp_path):
    trainer, run = trained(tmp_path, "dsac_rnd")
    trainer.close()
    agent = ovde.load(run)
    assert not any("replay" in k or "buffer" in k for k in vars(agent))
    assert not hasattr(agent.learner, "buffer")


def test_a_kept_checkpoint_loads_by_its_step(tmp_path):
    trainer = Trainer(tiny("sac"))
    try:
        trainer.run_epoch()
        save_checkpoint(tmp_path / "checkpoints", trainer.state_dict(), 100, keep=True)
        first = trainer.to_env_action(trainer.policy_action(np.zeros(2, np.float32)))
        trainer.run_epoch()
        save_checkpoint(tmp_path / "checkpoints", trainer.state_dict(), 200)
    finally:
        trainer.close()
    old = ovde.load(tmp_path, checkpoint=100)
    assert old.step == 100
    np.testing.assert_array_equal(old.predict(np.zeros(2))[0], first)
    assert ovde.load(tmp_path).step == 200
    with pytest.raises(CheckpointError, match=r"no checkpoint at env step 150.*100, 200"):
        ovde.load(tmp_path, checkpoint=150)


def test_bad_input_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="no such run directory"):
        ovde.load(tmp_path / "nope")
    with pytest.raises(ConfigError, match="not a run directory"):
        ovde.load(tmp_path)
    trainer, run = trained(tmp_path, "sac")
    trainer.close()
    agent = ovde.load(run)
    with pytest.raises(ValueError, match=r"observations are \[2\] or \[B, 2\]; got shape \(3,\)"):
        agent.predict(np.zeros(3))
    with pytest.raises(ConfigError, match="must end in .mp4 or .gif"):
        agent.evaluate(1, video=tmp_path / "x.avi")
    # a corrupted checkpoint is named as such (size and SHA-256 checked before parsing)
    ck = next((tmp_path / "checkpoints").glob("step_*.pt"))
    data = bytearray(ck.read_bytes())
    data[len(data) // 2] ^= 0xFF
    ck.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="SHA-256 differs"):
        ovde.load(run)


def test_an_env_that_cannot_render_is_one_line():
    from ovde.agent import _frame

    class Unwrapped:
        pass

    Unwrapped.__module__ = "gymnasium.envs.mujoco.hopper_v5"

    class NoGL:
        unwrapped = Unwrapped()

        def render(self):
            raise RuntimeError("an OpenGL platform library has not been loaded")

    with pytest.raises(ConfigError, match=r"cannot render here \(an OpenGL platform library "
                                          r"has not been loaded\); MuJoCo renders offscreen "
                                          r"with MUJOCO_GL=egl"):
        _frame(NoGL(), "ovde/NoisyHopper-v0")

    class NoImage(NoGL):
        def render(self):
            return None

    with pytest.raises(ConfigError, match="renders no rgb_array image"):
        _frame(NoImage(), "x")
