"""The choices the paper leaves open (docs/decisions.md), each pinned by a test here or named
there. These are the loop-level ones; the math-level ones live beside their functions' tests."""

import numpy as np
import torch

from ovde import Config
from ovde.nets import RLKIT_CRITIC_LAST, RLKIT_HIDDEN_BIAS, RLKIT_POLICY_LAST
from ovde.trainer import STREAMS, Trainer, stream_seeds

SMALL = dict(total_steps=400, steps_per_epoch=200, batch_size=16, hidden_sizes=(16, 16),
             n_quantiles=4, eval_episodes=0, buffer_size=400)
BUILT = dict(SMALL, learning_starts=200)
"""For tests that only build a Trainer: updates can happen within total_steps (validate)."""


def test_warmup_is_uniform_random_and_does_not_update():
    cfg = Config(algo="dsac", env_id="ovde/GridChaos-v0", seed=5, learning_starts=200, **SMALL)
    trainer = Trainer(cfg)
    before = [p.clone() for p in trainer.learner.actor.parameters()]
    trainer.run_epoch()
    # The first learning_starts actions are exactly the warm-up stream: U(-1, 1)^A from
    # numpy's default_rng on the run's warm-up seed, independent of the policy.
    expected = np.random.default_rng(stream_seeds(5)["warmup"]).uniform(-1.0, 1.0, (200, 2))
    assert np.allclose(trainer.buffer.action[:200].numpy(), expected, atol=1e-6)
    assert all(torch.equal(a, b) for a, b in zip(before, trainer.learner.actor.parameters(),
                                                  strict=True))
    trainer.run_epoch()  # now it learns
    assert any(not torch.equal(a, b) for a, b in zip(before, trainer.learner.actor.parameters(),
                                                      strict=True))


def test_time_limit_truncation_is_not_stored_as_terminal():
    # Pendulum never terminates; it truncates every 200 steps. The bootstrap mask must stay 0.
    # All 400 steps are warm-up: updates_per_step=0 says so (a run without updates).
    cfg = Config(algo="sac", env_id="Pendulum-v1", seed=0, learning_starts=400,
                 updates_per_step=0, **SMALL)
    trainer = Trainer(cfg)
    trainer.run_epoch()
    trainer.run_epoch()
    assert trainer.buffer.size == 400
    assert trainer.buffer.terminated.sum().item() == 0.0


def test_algorithm_defines_its_ovd_form():
    # ovde_q forces z_pi="quantile" whatever the config says; ovde_g_mean is OVDE(M).
    t = Trainer(Config(algo="ovde_q", env_id="ovde/GridChaos-v0", **BUILT))
    assert t.config.ovd.z_pi == "quantile" and t.config.ovd.pessimistic
    t = Trainer(Config(algo="ovde_g_mean", env_id="ovde/GridChaos-v0", **BUILT))
    assert t.config.ovd.z_pi == "gaussian" and not t.config.ovd.pessimistic


def test_target_entropy_defaults_to_minus_action_dims():
    t = Trainer(Config(algo="dsac", env_id="ovde/GridChaos-v0", **BUILT))
    assert t.learner.target_entropy == -2.0
    assert t.learner.entropy_coef.item() == 1.0  # init_entropy_coef


def test_reaching_the_goal_is_stored_as_terminal():
    # Start on the goal centre with moves of up to 0.1 and 5-step episodes (noise-free): a
    # random warm-up move ends inside the +/- 0.05 goal box about a quarter of the time, so
    # the replay holds both goal terminations and 5-step time-limit truncations.
    kwargs = {"noise": "E", "start_low": [0.5, 0.75], "start_high": [0.5, 0.75],
              "max_move": 0.1, "max_steps": 5}
    cfg = Config(algo="dsac", env_id="ovde/GridChaos-v0", env_kwargs=kwargs, seed=0,
                 learning_starts=400, updates_per_step=0, **SMALL)
    trainer = Trainer(cfg)
    trainer.run_epoch()
    trainer.run_epoch()
    n = trainer.buffer.size
    reward, terminated = trainer.buffer.reward[:n], trainer.buffer.terminated[:n]
    assert (reward == 100.0).sum() > 10 and (reward == 0.0).sum() > 10
    # Exactly the goal transitions are terminal; time-limit ends are not.
    assert torch.equal(terminated, (reward == 100.0).float())


def test_policy_warmup_samples_the_untrained_policy_without_the_explorer():
    cfg = Config(algo="ovde_g", env_id="ovde/GridChaos-v0", seed=2, learning_starts=200,
                 warmup="policy", **SMALL)
    trainer = Trainer(cfg)
    gen = torch.Generator().manual_seed(stream_seeds(2)["act"])  # a copy of the action stream
    obs, actions = [], []
    for _ in range(5):
        obs.append(trainer.obs)
        action, explored = trainer.act(trainer.obs)
        assert explored is None  # no explorer in the warm-up
        actions.append(action)
        trainer.obs, *_ = trainer.env.step(trainer.to_env_action(action))
        trainer.env_steps += 1
    for o, a in zip(obs, actions, strict=True):
        with torch.no_grad():
            mean, std = trainer.learner.actor(torch.as_tensor(o, dtype=torch.float32)[None])
        eps = torch.randn(mean.shape, generator=gen)
        np.testing.assert_allclose(a, torch.tanh(mean + std * eps)[0].numpy(), atol=1e-6)


def test_policy_warmup_in_the_loop_calls_no_explorer_and_no_update(monkeypatch):
    cfg = Config(algo="ovde_g", env_id="ovde/GridChaos-v0", learning_starts=150,
                 warmup="policy", **{**SMALL, "total_steps": 200, "steps_per_epoch": 100})
    trainer = Trainer(cfg)
    explorer_calls, updates = [], []
    real_bm, real_update = trainer.explorer.behaviour_mean, trainer.update
    monkeypatch.setattr(trainer.explorer, "behaviour_mean",
                        lambda *a: (explorer_calls.append(trainer.env_steps), real_bm(*a))[1])
    monkeypatch.setattr(trainer, "update", lambda: (updates.append(trainer.env_steps),
                                                    real_update())[1])
    trainer.run_epoch()
    trainer.run_epoch()
    # Steps 1-150 (env_steps 0-149 when acting) are the warm-up: no explorer, no update.
    assert explorer_calls == list(range(150, 200))
    assert updates == list(range(151, 201))


def test_updates_come_in_blocks_of_train_every(monkeypatch):
    cfg = Config(algo="dsac", env_id="ovde/GridChaos-v0", learning_starts=20, train_every=10,
                 updates_per_step=2, **{**SMALL, "total_steps": 65, "steps_per_epoch": 65})
    trainer = Trainer(cfg)
    calls = []
    real = trainer.update
    monkeypatch.setattr(trainer, "update", lambda: (calls.append(trainer.env_steps), real())[1])
    trainer.run_epoch()
    # After the warm-up (20 steps) a block every 10 steps: at 30, 40, 50 and 60, each of
    # train_every * updates_per_step = 20 updates; steps 61-65 do not complete a block.
    assert calls == [30] * 20 + [40] * 20 + [50] * 20 + [60] * 20


def test_train_every_one_is_an_update_after_every_step(monkeypatch):
    cfg = Config(algo="dsac", env_id="ovde/GridChaos-v0", learning_starts=20,
                 **{**SMALL, "total_steps": 25, "steps_per_epoch": 25})
    trainer = Trainer(cfg)
    calls = []
    real = trainer.update
    monkeypatch.setattr(trainer, "update", lambda: (calls.append(trainer.env_steps), real())[1])
    trainer.run_epoch()
    assert calls == [21, 22, 23, 24, 25]


def test_init_schemes_bounds():
    from ovde.learners.dsac import DSAC

    def layers(module):
        return list(zip(module.net.weights, module.net.biases, strict=True))

    rl = DSAC(Config(algo="dsac", hidden_sizes=(64, 32), init="rlkit"), 5, 3,
              torch.Generator().manual_seed(0))
    for net, last_bound in ((rl.critics, RLKIT_CRITIC_LAST), (rl.actor, RLKIT_POLICY_LAST)):
        (w0, b0), (w1, b1), (w2, b2) = layers(net)
        # Hidden: U(+-1/sqrt(width)) (rlkit's fanin_init reads nn.Linear's size[0], the
        # output width): 1/8 for the 64-wide layer, 1/sqrt(32) for the 32-wide one.
        assert w0.abs().max() <= 1 / 8 and w0.abs().max() > 0.9 / 8
        assert w1.abs().max() <= 32 ** -0.5 and w1.abs().max() > 0.9 * 32 ** -0.5
        assert torch.all(b0 == RLKIT_HIDDEN_BIAS) and torch.all(b1 == RLKIT_HIDDEN_BIAS)
        assert w2.abs().max() <= last_bound and b2.abs().max() <= last_bound
        assert w2.abs().max() > 0.8 * last_bound and b2.abs().max() > 0.5 * last_bound
    assert (RLKIT_CRITIC_LAST, RLKIT_POLICY_LAST) == (3e-3, 1e-3)
    # torch's nn.Linear default: U(+-1/sqrt(fan_in)) for weights and biases alike.
    tl = DSAC(Config(algo="dsac", hidden_sizes=(64, 32)), 5, 3, torch.Generator().manual_seed(0))
    (w0, b0), _, (w2, b2) = layers(tl.critics)
    assert w0.abs().max() <= 8 ** -0.5 and b0.abs().max() <= 8 ** -0.5  # fan_in 5 + 3
    assert w2.abs().max() <= 32 ** -0.5 and w2.abs().max() > 0.9 * 32 ** -0.5


def test_no_two_random_streams_of_runs_s_and_s_plus_1_are_the_same():
    draws = {}
    for seed in (0, 1, 7, 8):
        t = Trainer(Config(algo="dsac", env_id="ovde/GridChaos-v0", seed=seed, **BUILT))
        for name, g in (("net", t.net_gen), ("act", t.act_gen), ("replay", t.replay_gen),
                        ("explore", t.explore_gen)):
            draws[(seed, name)] = tuple(torch.rand(4, generator=g).tolist())
        draws[(seed, "warmup")] = tuple(t.warmup_rng.uniform(size=4).tolist())
        t.close()
    assert len(draws) == 4 * len(STREAMS)
    assert len(set(draws.values())) == len(draws)  # every stream of every run differs
    # The old seeding (seed + i) made run 1's network stream equal run 0's action stream.
    old = {(s, i): tuple(torch.rand(4, generator=torch.Generator().manual_seed(s + i)).tolist())
           for s in (0, 1) for i in range(4)}
    assert old[(1, 0)] == old[(0, 1)]


def test_temperature_first_uses_the_new_alpha_in_the_same_update(monkeypatch):
    from ovde import losses
    from ovde.learners.dsac import DSAC
    from ovde.replay import Batch

    # The alpha that reaches the target (Eq. 4) and the actor loss (Eq. 5), as passed.
    passed = {}
    real_target, real_actor = losses.soft_quantile_target, losses.actor_loss
    monkeypatch.setattr(losses, "soft_quantile_target", lambda *a: (
        passed.__setitem__("target", float(a[-1])), real_target(*a))[1])
    monkeypatch.setattr(losses, "actor_loss", lambda q, lp, alpha: (
        passed.__setitem__("actor", float(alpha)), real_actor(q, lp, alpha))[1])

    g = torch.Generator().manual_seed(3)
    batch = Batch(obs=torch.randn(32, 5, generator=g), action=torch.rand(32, 2, generator=g),
                  reward=torch.randn(32, generator=g), next_obs=torch.randn(32, 5, generator=g),
                  terminated=torch.zeros(32))
    seen = {}
    for order in ("after_actor", "first"):
        learner = DSAC(Config(algo="dsac", hidden_sizes=(16, 16), n_quantiles=4,
                              temperature_update=order), 5, 2, torch.Generator().manual_seed(0))
        before = float(learner.entropy_coef)
        m = learner.update(batch)
        assert passed["target"] == passed["actor"] == float(m["entropy_coef"])
        seen[order] = (before, passed["target"], float(learner.entropy_coef))
    before, used, after = seen["after_actor"]
    assert used == before and after != before  # read before its step
    before, used, after = seen["first"]
    assert used == after and after != before  # stepped first, the new value used


def test_a_checkpoint_from_before_the_scale_free_numerics_resumes_with_its_own():
    # A checkpoint's config that lacks ovd.var_floor / ovd.k_form was written by ovde 0.1,
    # whose floor was absolute and whose m sat inside the K-sample average: resuming it must
    # go on with those (docs/explorers.md, "Scale"), not with today's defaults.
    import json

    from ovde import Config
    from ovde.trainer import checkpoint_config

    raw = Config(algo="ovde_g").to_dict()
    for key in ("var_floor", "k_form", "step", "trust_radius"):
        del raw["ovd"][key]
    raw["ovd"]["var_eps"] = 1e-6
    old = checkpoint_config({"config": json.dumps(raw)})
    assert (old.ovd.var_floor, old.ovd.k_form, old.ovd.var_eps) == ("absolute", "eq15", 1e-6)
    assert old.ovd.step == "gradient"
    new = checkpoint_config({"config": json.dumps(Config(algo="ovde_g").to_dict())})
    assert (new.ovd.var_floor, new.ovd.k_form) == ("relative", "eq17")


def test_the_earlier_studies_name_the_reading_they_ran():
    # Studies 1-4 ran Eq. 17 as printed with ovde 0.1's absolute floor; their specs say so, so
    # that they rerun as they ran under the paper presets' newer reading ("pdf", relative).
    from pathlib import Path

    import yaml

    studies = Path(__file__).resolve().parent.parent / "studies"
    for name in ("gridchaos_S", "gridchaos_F", "gridchaos_A", "noisy_idp", "noisy_idp_alpha"):
        spec = yaml.safe_load((studies / f"{name}.yaml").read_text())
        assert spec["set"] == {"ovd.ovd_gradient": "paper", "ovd.var_floor": "absolute",
                               "ovd.var_eps": 1e-6}, name
