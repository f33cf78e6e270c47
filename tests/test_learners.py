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


def test_update_actor_step_does_not_touch_critic_gradients():
    # Inside learner.update: the critic gradients as the critic optimiser saw them must be
    # what is left on the critics after the actor and temperature steps.
    learner = _learner(DSAC)
    seen: list[torch.Tensor] = []
    original_step = learner.critic_opt.step

    def snapshot_step(*args, **kwargs):
        seen.extend(p.grad.clone() for p in learner.critics.parameters())
        return original_step(*args, **kwargs)

    learner.critic_opt.step = snapshot_step
    learner.update(_batch())
    assert seen
    for p, g in zip(learner.critics.parameters(), seen, strict=True):
        assert torch.equal(p.grad, g)


def test_targets_never_get_gradients_and_follow_polyak():
    tau = 0.1  # not 0.5, where target <- tau online + (1 - tau) target is its own reverse
    for cls in (SAC, DSAC):
        learner = _learner(cls, tau=tau)
        with torch.no_grad():  # move the targets away from the online networks first
            for p in [*learner.target_critics.parameters(),
                      *(learner.target_actor.parameters() if learner.target_actor else [])]:
                p.add_(1.0)
        pairs = [(learner.target_critics, learner.critics)]
        if learner.target_actor is not None:
            pairs.append((learner.target_actor, learner.actor))
        old = [[p.clone() for p in t.parameters()] for t, _ in pairs]
        learner.update(_batch())
        for (target, online), olds in zip(pairs, old, strict=True):
            for t_old, t_new, o in zip(olds, target.parameters(), online.parameters(),
                                       strict=True):
                assert t_new.grad is None and not t_new.requires_grad
                # After one step: target = (1 - tau) * old_target + tau * new_online.
                assert torch.allclose(t_new, (1 - tau) * t_old + tau * o.detach(), atol=1e-6)
    assert _learner(DSAC).target_actor is not None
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
    other = _learner(DSAC)
    learner.update(_batch())  # so optimiser moments and the temperature are non-trivial
    state = learner.state_dict()
    other.load_state_dict(state)
    for name in ("actor", "critics", "target_critics", "target_actor"):
        for a, b in zip(getattr(learner, name).parameters(), getattr(other, name).parameters(),
                        strict=True):
            assert torch.equal(a, b), name
    assert torch.equal(learner.log_entropy_coef, other.log_entropy_coef)
    # Same state (and the same noise stream, which the trainer checkpoints), same next update.
    other.generator.set_state(learner.generator.get_state())
    learner.update(_batch(seed=1))
    other.update(_batch(seed=1))
    for a, b in zip(learner.critics.parameters(), other.critics.parameters(), strict=True):
        assert torch.allclose(a, b)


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
