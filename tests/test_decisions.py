"""The choices the paper leaves open (docs/decisions.md), each pinned by a test here or named
there. These are the loop-level ones; the math-level ones live beside their functions' tests."""

import numpy as np
import torch

from ovde import Config
from ovde.trainer import Trainer

SMALL = dict(total_steps=400, steps_per_epoch=200, batch_size=16, hidden_sizes=(16, 16),
             n_quantiles=4, eval_episodes=0, buffer_size=400)


def test_warmup_is_uniform_random_and_does_not_update():
    cfg = Config(algo="dsac", env_id="ovde/GridChaos-v0", seed=5, learning_starts=200, **SMALL)
    trainer = Trainer(cfg)
    before = [p.clone() for p in trainer.learner.actor.parameters()]
    trainer.run_epoch()
    # The first learning_starts actions are exactly the warm-up stream: U(-1, 1)^A from
    # numpy's default_rng(seed + 4), independent of the policy.
    expected = np.random.default_rng(5 + 4).uniform(-1.0, 1.0, (200, 2))
    assert np.allclose(trainer.buffer.action[:200].numpy(), expected, atol=1e-6)
    assert all(torch.equal(a, b) for a, b in zip(before, trainer.learner.actor.parameters(),
                                                  strict=True))
    trainer.run_epoch()  # now it learns
    assert any(not torch.equal(a, b) for a, b in zip(before, trainer.learner.actor.parameters(),
                                                      strict=True))


def test_time_limit_truncation_is_not_stored_as_terminal():
    # Pendulum never terminates; it truncates every 200 steps. The bootstrap mask must stay 0.
    cfg = Config(algo="sac", env_id="Pendulum-v1", seed=0, learning_starts=400, **SMALL)
    trainer = Trainer(cfg)
    trainer.run_epoch()
    trainer.run_epoch()
    assert trainer.buffer.size == 400
    assert trainer.buffer.terminated.sum().item() == 0.0


def test_algorithm_defines_its_ovd_form():
    # ovde_q forces z_pi="quantile" whatever the config says; ovde_g_mean is OVDE(M).
    t = Trainer(Config(algo="ovde_q", env_id="ovde/GridChaos-v0", **SMALL))
    assert t.config.ovd.z_pi == "quantile" and t.config.ovd.pessimistic
    t = Trainer(Config(algo="ovde_g_mean", env_id="ovde/GridChaos-v0", **SMALL))
    assert t.config.ovd.z_pi == "gaussian" and not t.config.ovd.pessimistic


def test_target_entropy_defaults_to_minus_action_dims():
    t = Trainer(Config(algo="dsac", env_id="ovde/GridChaos-v0", **SMALL))
    assert t.learner.target_entropy == -2.0
    assert t.learner.entropy_coef.item() == 1.0  # init_entropy_coef


def test_reaching_the_goal_is_stored_as_terminal():
    # Start on the goal centre with moves of up to 0.1 and 5-step episodes (noise-free): a
    # random warm-up move ends inside the +/- 0.05 goal box about a quarter of the time, so
    # the replay holds both goal terminations and 5-step time-limit truncations.
    kwargs = {"noise": "E", "start_low": [0.5, 0.75], "start_high": [0.5, 0.75],
              "max_move": 0.1, "max_steps": 5}
    cfg = Config(algo="dsac", env_id="ovde/GridChaos-v0", env_kwargs=kwargs, seed=0,
                 learning_starts=400, **SMALL)
    trainer = Trainer(cfg)
    trainer.run_epoch()
    trainer.run_epoch()
    n = trainer.buffer.size
    reward, terminated = trainer.buffer.reward[:n], trainer.buffer.terminated[:n]
    assert (reward == 100.0).sum() > 10 and (reward == 0.0).sum() > 10
    # Exactly the goal transitions are terminal; time-limit ends are not.
    assert torch.equal(terminated, (reward == 100.0).float())
