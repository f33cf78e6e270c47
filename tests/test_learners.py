"""Gradient isolation, target networks, and that an update moves what it should."""

import pytest
import torch

from ovde import Config
from ovde.learners import DSAC, SAC
from ovde.replay import Batch, ReplayBuffer


def _batch(obs_dim=3, act_dim=2, b=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    return Batch(torch.randn(b, obs_dim, generator=g), torch.rand(b, act_dim, generator=g) * 2 - 1,
                 torch.randn(b, generator=g), torch.randn(b, obs_dim, generator=g),
                 (torch.rand(b, generator=g) < 0.2).float())


def _learner(cls, **kw):
    cfg = Config(algo="dsac" if cls is DSAC else "sac", hidden_sizes=(16, 16), n_quantiles=5, **kw)
    return cls(cfg, 3, 2, torch.Generator().manual_seed(0))


def test_actor_loss_leaves_critic_gradients_untouched():
    from ovde import losses
    from ovde.nets import tanh_gaussian_sample

    learner = _learner(DSAC)
    batch = _batch()
    # Build critic gradients first, then the actor loss exactly as the learner does.
    q = learner.critics(batch.obs, batch.action)
    q.sum().backward()
    before = [p.grad.clone() for p in learner.critics.parameters()]
    mean, std = learner.actor(batch.obs)
    a, logp = tanh_gaussian_sample(mean, std, torch.randn(mean.shape))
    losses.actor_loss(learner.critics(batch.obs, a, detached=True), logp, 0.1).backward()
    for p, g in zip(learner.critics.parameters(), before, strict=True):
        assert torch.equal(p.grad, g)
    assert all(p.grad is not None for p in learner.actor.parameters())


def test_targets_never_get_gradients_and_follow_polyak():
    for cls in (SAC, DSAC):
        learner = _learner(cls, tau=0.5)
        tgt_before = [p.clone() for p in learner.target_critics.parameters()]
        learner.update(_batch())
        for p in learner.target_critics.parameters():
            assert p.grad is None and not p.requires_grad
        # After one step: target = 0.5 * old_target + 0.5 * new_online.
        for t_old, t_new, online in zip(tgt_before, learner.target_critics.parameters(),
                                        learner.critics.parameters(), strict=True):
            assert torch.allclose(t_new, 0.5 * t_old + 0.5 * online.detach(), atol=1e-6)
    dsac = _learner(DSAC)
    assert dsac.target_actor is not None
    assert all(p.grad is None for p in dsac.target_actor.parameters())
    assert _learner(SAC).target_actor is None
    assert _learner(DSAC, target_policy=False).target_actor is None


def test_update_changes_online_networks_and_temperature():
    learner = _learner(DSAC)
    actor0 = [p.clone() for p in learner.actor.parameters()]
    critic0 = [p.clone() for p in learner.critics.parameters()]
    alpha0 = learner.entropy_coef.clone()
    metrics = learner.update(_batch())
    assert set(metrics) >= {"critic_loss", "actor_loss", "entropy_coef", "entropy"}
    assert all(torch.isfinite(v) for v in metrics.values())
    assert any(not torch.equal(a, b)
               for a, b in zip(actor0, learner.actor.parameters(), strict=True))
    assert any(not torch.equal(a, b) for a, b in zip(critic0, learner.critics.parameters(),
                                                     strict=True))
    assert not torch.equal(alpha0, learner.entropy_coef)


def test_fixed_entropy_coef_is_not_learned():
    learner = _learner(SAC, entropy_coef=0.2)
    learner.update(_batch())
    assert learner.entropy_coef.item() == pytest.approx(0.2, rel=1e-6)


def test_dsac_critic_shapes_and_state_roundtrip():
    learner = _learner(DSAC)
    assert learner.critics(torch.zeros(4, 3), torch.zeros(4, 2)).shape == (4, 2, 5)
    state = learner.state_dict()
    other = _learner(DSAC)
    other.load_state_dict(state)
    for a, b in zip(learner.actor.parameters(), other.actor.parameters(), strict=True):
        assert torch.equal(a, b)


def test_replay_ring_and_sampling():
    buf = ReplayBuffer(3, 2, 1)
    for i in range(5):
        buf.add([i, i], [0.5], float(i), [i + 1, i + 1], i == 4)
    assert len(buf) == 3 and buf.pos == 2
    # Slots hold transitions 3, 4, 2 (ring overwrote 0 and 1).
    assert buf.reward.tolist() == [3.0, 4.0, 2.0]
    assert buf.terminated.tolist() == [0.0, 1.0, 0.0]
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    assert torch.equal(buf.sample(8, g1).reward, buf.sample(8, g2).reward)
    # Raw bytes: (2 * obs 2 + act 1 + reward 1 + terminated 1) * 4 bytes * 3 slots = 84
    assert buf.nbytes == 84
    clone = ReplayBuffer(3, 2, 1)
    clone.load_state_dict(buf.state_dict())
    assert torch.equal(clone.obs, buf.obs) and clone.pos == buf.pos
