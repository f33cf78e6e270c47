"""The fast paths of issue 5 compute the same numbers as the reference pure functions."""

import shutil

import pytest
import torch

from ovde import Config, losses
from ovde.learners import DSAC, SAC, base
from ovde.replay import Batch


def _inputs(b=9, e=2, n=6, kappa=1.0, dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    q = torch.randn(b, e, n, generator=g, dtype=dtype) * 2 * kappa
    y = torch.randn(b, n, generator=g, dtype=dtype) * 2 * kappa
    # Put some pairs exactly at, just inside and just outside |u| = kappa, and at u = 0.
    y[0, :4] = q[0, 0, 0] + torch.tensor([kappa, -kappa, kappa * (1 - 1e-9), -kappa * (1 + 1e-9)],
                                         dtype=dtype)
    y[1, 0] = q[1, 1, 2]
    return q.requires_grad_(True), y


@pytest.mark.parametrize("kappa", [1.0, 0.25, 3.0])
@pytest.mark.parametrize("m", [None, 4])
def test_fused_quantile_huber_matches_reference_value_and_gradient(kappa, m):
    q, y = _inputs(kappa=kappa)
    if m is not None:  # M != N target quantiles
        y = y[:, :m]
    taus = losses.quantile_midpoints(q.shape[-1], dtype=q.dtype)
    ref = losses.quantile_huber_loss(q, y, taus, kappa)
    (g_ref,) = torch.autograd.grad(ref, q)
    fast = losses.fused_quantile_huber_loss(q, y, taus, kappa)
    (g_fast,) = torch.autograd.grad(fast, q)
    torch.testing.assert_close(fast, ref, rtol=1e-12, atol=1e-14)
    torch.testing.assert_close(g_fast, g_ref, rtol=1e-12, atol=1e-14)
    # A scaled upstream gradient scales the result.
    (g2,) = torch.autograd.grad(3.0 * losses.fused_quantile_huber_loss(q, y, taus, kappa), q)
    torch.testing.assert_close(g2, 3.0 * g_ref, rtol=1e-12, atol=1e-14)


def test_fused_quantile_huber_hand_computed():
    # B = E = 1, N = M = 2, tau = (1/4, 3/4), kappa = 1, Z = (0, 0), y = (0.5, -2):
    # j=1 (tau 1/4): u = 0.5 -> 1/4 * 0.125; u = -2 -> 3/4 * (2 - 0.5) = 1.125
    # j=2 (tau 3/4): u = 0.5 -> 3/4 * 0.125; u = -2 -> 1/4 * 1.5 = 0.375
    # mean over i then sum over j: (0.03125 + 1.125) / 2 + (0.09375 + 0.375) / 2 = 0.8125
    q = torch.zeros(1, 1, 2, dtype=torch.float64, requires_grad=True)
    y = torch.tensor([[0.5, -2.0]], dtype=torch.float64)
    loss = losses.fused_quantile_huber_loss(q, y, losses.quantile_midpoints(2, dtype=q.dtype))
    assert loss.item() == pytest.approx(0.8125)
    # dL/dZ_j = -mean_i w_ij clamp(u_ij): j=1: -(1/4 * 0.5 + 3/4 * -1) / 2 = 0.3125
    # j=2: -(3/4 * 0.5 + 1/4 * -1) / 2 = -0.0625
    loss.backward()
    assert q.grad.flatten().tolist() == pytest.approx([0.3125, -0.0625])


def test_fused_quantile_huber_no_gradient_into_target_and_shape_errors():
    q, y = _inputs()
    y.requires_grad_(True)
    taus = losses.quantile_midpoints(q.shape[-1], dtype=q.dtype)
    losses.fused_quantile_huber_loss(q, y, taus).backward()
    assert y.grad is None and q.grad is not None
    with pytest.raises(ValueError, match=r"\[B, E, N\]"):
        losses.fused_quantile_huber_loss(q[0], y, taus)
    with pytest.raises(ValueError, match="taus must be"):
        losses.fused_quantile_huber_loss(q, y, taus[:3])


class _ReferenceDSAC(DSAC):
    """DSAC with the reference autograd quantile Huber loss."""

    def critic_loss(self, quantiles, target):
        return losses.quantile_huber_loss(quantiles, target, self.taus, self.config.kappa)


def _batch(obs_dim=5, act_dim=2, b=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return Batch(torch.randn(b, obs_dim, generator=g),
                 torch.rand(b, act_dim, generator=g) * 2 - 1, torch.randn(b, generator=g) * 3,
                 torch.randn(b, obs_dim, generator=g), (torch.rand(b, generator=g) < 0.2).float())


def test_one_fast_update_equals_the_reference_update():
    cfg = Config(algo="dsac", hidden_sizes=(32, 32), n_quantiles=8, batch_size=64)
    fast = DSAC(cfg, 5, 2, torch.Generator().manual_seed(0))
    ref = _ReferenceDSAC(cfg, 5, 2, torch.Generator().manual_seed(0))
    for step in range(3):
        batch = _batch(seed=step)
        m_fast, m_ref = fast.update(batch), ref.update(batch)
        for k in m_ref:
            torch.testing.assert_close(m_fast[k], m_ref[k], rtol=1e-5, atol=1e-6)
    s_fast, s_ref = fast.state_dict(), ref.state_dict()
    for name in ("actor", "critics", "target_critics", "target_actor"):
        for k, v in s_ref[name].items():
            torch.testing.assert_close(s_fast[name][k], v, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(s_fast["log_entropy_coef"], s_ref["log_entropy_coef"])


@pytest.mark.parametrize("cls", [DSAC, SAC])
def test_fast_adam_and_merged_actor_temperature_are_bit_identical(cls, monkeypatch):
    cfg = Config(algo=cls.name, hidden_sizes=(16, 16), n_quantiles=4, batch_size=32)
    states = {}
    for fast in (True, False):
        monkeypatch.setattr(base, "FAST_ADAM", fast)
        monkeypatch.setattr(base, "MERGE_ACTOR_TEMPERATURE", fast)
        learner = cls(cfg, 5, 2, torch.Generator().manual_seed(0))
        metrics = [learner.update(_batch(b=32, seed=step)) for step in range(4)]
        states[fast] = (metrics, learner.state_dict())
    (m_fast, s_fast), (m_ref, s_ref) = states[True], states[False]
    for a, b in zip(m_fast, m_ref, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            assert torch.equal(a[k], b[k]), k
    for name in ("actor", "critics", "target_critics", "log_entropy_coef"):
        ref = s_ref[name] if isinstance(s_ref[name], dict) else {"": s_ref[name]}
        got = s_fast[name] if isinstance(s_fast[name], dict) else {"": s_fast[name]}
        for k, v in ref.items():
            assert torch.equal(got[k], v), (name, k)
    for name in ("actor_opt", "critic_opt", "entropy_opt"):
        for i, st in s_ref[name]["state"].items():
            for k, v in st.items():
                assert torch.equal(s_fast[name]["state"][i][k], v), (name, i, k)


def test_fused_quantile_huber_same_numbers_for_a_transposed_input():
    # The critics hand the loss a [B, E, N] transpose of [E, B, N]; the result must not depend
    # on the layout (the loss makes it contiguous before building the pairwise tensor).
    q, y = _inputs(dtype=torch.float32)
    q_t = q.detach().transpose(0, 1).contiguous().transpose(0, 1).requires_grad_(True)
    assert not q_t.is_contiguous()
    taus = losses.quantile_midpoints(q.shape[-1], dtype=q.dtype)
    a = losses.fused_quantile_huber_loss(q, y, taus)
    b = losses.fused_quantile_huber_loss(q_t, y, taus)
    (ga,), (gb,) = torch.autograd.grad(a, q), torch.autograd.grad(b, q_t)
    assert torch.equal(a, b) and torch.equal(ga, gb)


@pytest.mark.skipif(not any(shutil.which(c) for c in ("c++", "g++", "gcc", "clang")),
                    reason="torch.compile (inductor) needs a C++ compiler")
@pytest.mark.parametrize("fused", [False, True])
def test_compiled_explorer_matches_eager(fused, monkeypatch):
    # OVDConfig.compile: with a plain critic callable only surrogate_math is compiled; with the
    # learner's ExplorerCritic the whole step (critic forward and input VJP included) is.
    # Either way the same shift and diagnostics up to float rounding (K > 1, the quantile
    # Z^pi and a vector action scale: the longest path).
    import dataclasses

    from ovde.config import OVDConfig
    from ovde.explorers import ovd as ovd_explorer
    from ovde.nets import ExplorerCritic, QuantileCritics

    gen = torch.Generator().manual_seed(4)
    critic = QuantileCritics(3, 2, (32, 32), n_critics=2, n_quantiles=8, generator=gen)
    fn = ExplorerCritic(critic) if fused else critic.action_grad_forward
    assert hasattr(fn, "ensemble_mlp") == fused
    obs, mu = torch.randn(1, 3, generator=gen), torch.randn(1, 2, generator=gen)
    std = torch.full((1, 2), 0.5)
    scale, bias = torch.tensor([2.0, 0.5]), torch.tensor([0.1, -0.2])
    eager = OVDConfig(explore_step=0.5, z_pi="quantile", k_samples=3)
    monkeypatch.setattr(ovd_explorer, "_COMPILED", {})
    outs = [ovd_explorer.behaviour_mean(obs, mu, std, fn, cfg, action_scale=scale,
                                        action_bias=bias,
                                        generator=torch.Generator().manual_seed(9))
            for cfg in (eager, dataclasses.replace(eager, compile=True))]
    assert set(ovd_explorer._COMPILED) == {"fused_surrogate_step" if fused else "surrogate_math"}
    assert (outs[0].mean - mu).abs().max() > 1e-6, "the shift must not be trivially zero"
    torch.testing.assert_close(outs[1].mean, outs[0].mean, rtol=1e-5, atol=1e-7)
    assert outs[1].diagnostics.keys() == outs[0].diagnostics.keys()
    for k, v in outs[0].diagnostics.items():
        torch.testing.assert_close(outs[1].diagnostics[k], v, rtol=1e-5, atol=1e-7)


def test_fused_explorer_step_checks_the_critic_inputs_before_compiling():
    # A wrong observation width is the critic's ValueError with the shapes, not an error from
    # inside a compiled baddbmm.
    from ovde.config import OVDConfig
    from ovde.explorers import ovd as ovd_explorer
    from ovde.nets import ExplorerCritic, QuantileCritics

    critic = ExplorerCritic(QuantileCritics(3, 2, (8,), n_critics=2, n_quantiles=4))
    with pytest.raises(ValueError, match=r"obs \[B, 3\].*\(1, 5\)"):
        ovd_explorer.behaviour_mean(torch.zeros(1, 5), torch.zeros(1, 2), torch.ones(1, 2),
                                    critic, OVDConfig(compile=True))


def test_fast_adam_takes_its_direct_path_on_the_private_api(monkeypatch):
    # FastAdam calls private torch API (torch._fused_adam_, torch._foreach_add_, the optimizer
    # hook registries). Kept because benchmarks/adam_ab.py measured a gain outside the noise
    # (docs/benchmarks.md). If torch renames or changes any of it, this fails loudly instead of
    # the fast path silently falling back to Adam.step (or calling a changed kernel).
    import torch.optim.optimizer as opt_mod

    for name in ("_global_optimizer_pre_hooks", "_global_optimizer_post_hooks"):
        assert isinstance(getattr(opt_mod, name), dict), name
    for fn in ("_fused_adam_", "_foreach_add_"):
        assert callable(getattr(torch, fn)), fn
    calls = []
    real = torch._fused_adam_

    def counting(*args, **kwargs):
        calls.append(sorted(kwargs))
        return real(*args, **kwargs)

    learner = DSAC(Config(algo="dsac", hidden_sizes=(16, 16), n_quantiles=4, batch_size=32),
                   5, 2, torch.Generator().manual_seed(0))
    learner.update(_batch(b=32, seed=0))  # the first step builds the optimiser state
    assert learner.critic_opt._fast_lists() is not None  # the direct path is available
    monkeypatch.setattr(torch, "_fused_adam_", counting)

    def no_fallback(self, closure=None):
        raise AssertionError("FastAdam fell back to Adam.step")

    monkeypatch.setattr(torch.optim.Adam, "step", no_fallback)
    learner.update(_batch(b=32, seed=1))
    # Critic step, then actor + temperature in one call: two direct kernel calls.
    assert len(calls) == 2
    assert calls[0] == ["amsgrad", "beta1", "beta2", "eps", "found_inf", "grad_scale", "lr",
                        "maximize", "weight_decay"]


def test_fast_adam_is_used_only_where_the_capability_check_passes(monkeypatch):
    # This build passes the check (the test above pins its direct path). A build without the
    # private kernel, or one whose Adam.step no longer does what the direct call does (here:
    # a step that also nudges the parameters), fails it, and FastAdam is then plain Adam.step.
    assert base.fast_adam_available()
    cfg = Config(algo="dsac", hidden_sizes=(16, 16), n_quantiles=4, batch_size=32)

    def params_after_two_updates():
        learner = DSAC(cfg, 5, 2, torch.Generator().manual_seed(0))
        for step in range(2):
            learner.update(_batch(b=32, seed=step))
        return learner, [p.detach().clone() for _, p in learner.named_parameters()]

    _, fast = params_after_two_updates()
    real_step = torch.optim.Adam.step
    for broken in ("missing", "other numbers"):
        base.fast_adam_available.cache_clear()
        if broken == "missing":
            monkeypatch.delattr(torch, "_fused_adam_")
        else:
            def nudging_step(self, closure=None):
                out = real_step(self, closure)
                with torch.no_grad():
                    for group in self.param_groups:
                        torch._foreach_add_(group["params"], 1e-7)
                return out

            monkeypatch.setattr(torch.optim.Adam, "step", nudging_step)
        assert not base.fast_adam_available()
        monkeypatch.undo()
        # The learner itself (with the real kernel back) still trains, through Adam.step.
        monkeypatch.setattr(base, "fast_adam_available", lambda: False)
        learner, slow = params_after_two_updates()
        assert learner.critic_opt._fast_lists() is None
        assert all(torch.equal(a, b) for a, b in zip(fast, slow, strict=True))
        monkeypatch.undo()
    base.fast_adam_available.cache_clear()
    assert base.fast_adam_available()
