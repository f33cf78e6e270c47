"""The ovd and oac explorers: limiting cases, finite-difference gradients, Table 1, determinism,
shape and config errors, gradient isolation, and the docs example."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest
import torch

from ovde import oac_math
from ovde import ovd_math as ovd
from ovde.config import ConfigError, OACConfig, OVDConfig
from ovde.explorers import oac as oac_explorer
from ovde.explorers import ovd as ovd_explorer
from ovde.explorers.base import squash

F64 = torch.float64
MODES = [(z, g) for z in ("gaussian", "quantile") for g in ("paper", "pdf", "full")]
SCALE = torch.tensor([2.0, 0.5], dtype=F64)
BIAS = torch.tensor([0.3, -0.1], dtype=F64)


class SmoothCritic(torch.nn.Module):
    """A tiny float64 ensemble of quantile critics, smooth in the action:
    Z_ik = c_k(s, a) + exp(l(s, a)) * q_i + 0.1 * h_ik(s, a), q_i increasing in i."""

    def __init__(self, obs_dim: int, act_dim: int, e: int = 2, n: int = 5, seed: int = 0):
        super().__init__()
        gen = torch.Generator().manual_seed(seed)
        self.e, self.n = e, n
        self.w1 = torch.nn.Parameter(torch.randn(obs_dim + act_dim, 16, generator=gen, dtype=F64))
        self.w2 = torch.nn.Parameter(
            0.5 * torch.randn(16, e + 1 + e * n, generator=gen, dtype=F64))
        self.register_buffer("q", torch.linspace(-1.5, 1.5, n, dtype=F64))

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        h = torch.tanh(torch.cat([obs, action], -1) @ self.w1) @ self.w2
        centres, log_spread = h[:, : self.e], h[:, self.e]
        wiggle = h[:, self.e + 1:].view(-1, self.e, self.n)
        return (centres.unsqueeze(-1) + log_spread.exp()[:, None, None] * self.q
                + 0.1 * wiggle)


def _inputs(b: int = 3, seed: int = 1):
    gen = torch.Generator().manual_seed(seed)
    obs = torch.randn(b, 4, generator=gen, dtype=F64)
    mu = 0.7 * torch.randn(b, 2, generator=gen, dtype=F64)
    std = torch.rand(b, 2, generator=gen, dtype=F64) + 0.2
    return obs, mu, std


def _central_difference(f, u: torch.Tensor, h: float = 1e-6) -> torch.Tensor:
    """d sum_b f(u)_b / d u[b, j]; each state's f depends only on its own u[b]."""
    grad = torch.zeros_like(u)
    for b in range(u.shape[0]):
        for j in range(u.shape[1]):
            e = torch.zeros_like(u)
            e[b, j] = h
            grad[b, j] = (f(u + e).sum() - f(u - e).sum()) / (2 * h)
    return grad


# -- limiting cases ---------------------------------------------------------------------------
@pytest.mark.parametrize("z_pi,mode", MODES)
def test_explore_step_zero_returns_mu_t_exactly_without_calling_the_critic(z_pi, mode):
    obs, mu, std = _inputs()

    def critic(o, a):
        raise AssertionError("the critic must not be called when explore_step == 0")

    cfg = OVDConfig(explore_step=0.0, z_pi=z_pi, ovd_gradient=mode)
    out = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg)
    assert torch.equal(out.mean, mu)
    assert not out.mean.requires_grad


def test_oac_delta_zero_returns_mu_t_exactly():
    obs, mu, std = _inputs()
    out = oac_explorer.behaviour_mean(obs, mu, std, SmoothCritic(4, 2), OACConfig(delta=0.0))
    assert torch.equal(out.mean, mu)


@pytest.mark.parametrize("k", [1, 4])
@pytest.mark.parametrize("pessimistic", [True, False])
@pytest.mark.parametrize("z_pi,mode", MODES)
def test_identical_critics_give_zero_epistemic_and_finite_mean(z_pi, mode, pessimistic, k):
    obs, mu, std = _inputs()
    inner = SmoothCritic(4, 2, e=1)

    def critic(o, a):  # two identical critics
        return inner(o, a).expand(-1, 2, -1)

    cfg = OVDConfig(z_pi=z_pi, ovd_gradient=mode, pessimistic=pessimistic, k_samples=k)
    out = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg, action_scale=SCALE,
                                      action_bias=BIAS, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        floor = ovd.variance_floor(critic(obs, squash(mu, SCALE, BIAS)), cfg.var_eps)
    torch.testing.assert_close(out.diagnostics["sigma_epistemic"], torch.sqrt(floor))
    assert torch.isfinite(out.mean).all()
    assert set(out.diagnostics) == set(ovd_explorer.DIAGNOSTICS)
    assert all(v.shape == (3,) for v in out.diagnostics.values())
    # OAC on the same critics: std 0, a finite mean
    out = oac_explorer.behaviour_mean(obs, mu, std, critic, OACConfig())
    assert torch.isfinite(out.mean).all() and torch.all(out.diagnostics["sigma_epistemic"] == 0)


def test_doac_shift_has_sigma_inverse_norm_sqrt_2_delta():
    obs, mu, std = _inputs(b=5)
    cfg = OACConfig()
    out = oac_explorer.behaviour_mean(obs, mu, std, SmoothCritic(4, 2), cfg, action_scale=SCALE,
                                      action_bias=BIAS)
    shift = out.mean - mu
    norm = torch.sqrt((shift * shift / std**2).sum(-1))
    # sqrt(2 delta) up to the guard: n / (n + 1e-5) with ||g||_Sigma = n of order 1 here
    torch.testing.assert_close(norm, torch.full((5,), math.sqrt(2 * cfg.delta), dtype=F64),
                               rtol=1e-4, atol=0)
    torch.testing.assert_close(out.diagnostics["shift_norm"], shift.norm(dim=-1))


# -- finite differences of every gradient the explorers use -----------------------------------
@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("z_pi,mode", MODES)
def test_ovd_shift_matches_finite_differences(z_pi, mode, k):
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    cfg = OVDConfig(explore_step=0.1, beta=0.5, z_pi=z_pi, ovd_gradient=mode, k_samples=k)
    seed = 11
    out = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg, action_scale=SCALE,
                                      action_bias=BIAS,
                                      generator=torch.Generator().manual_seed(seed))
    noise = None
    if k > 1:  # the same draw as the explorer's: randn((B, K)) from a generator seeded alike
        noise = torch.randn((3, k), generator=torch.Generator().manual_seed(seed), dtype=F64)

    def terms_at(u):
        return ovd.ovd_terms(critic(obs, squash(u, SCALE, BIAS)), noise, beta=cfg.beta, c=cfg.c,
                             z_pi=z_pi, pessimistic=cfg.pessimistic, phi_min=cfg.phi_min,
                             var_eps=cfg.var_eps)

    with torch.no_grad():
        t0 = terms_at(mu)
        inside = (t0.phi > 1e-3) & (t0.phi < 0.999)
        assert inside.double().mean() > 0.5, "pick a mostly non-saturated example"
        if z_pi == "gaussian":
            zpi_mean = ovd.gaussian_zpi_mean(t0.mu, t0.sigma_epistemic, cfg.beta).unsqueeze(-1)
            zpi_std = t0.sigma_aleatoric.unsqueeze(-1)

            def frozen_cdf(z):  # Phi of Z^pi(mu_T), held fixed
                return ovd.gaussian_cdf(z, zpi_mean, zpi_std)
        else:
            atoms = ovd.quantile_zpi_atoms(critic(obs, squash(mu, SCALE, BIAS)))

            spacing = torch.sqrt(ovd.variance_floor(critic(obs, squash(mu, SCALE, BIAS)),
                                                    cfg.var_eps))

            def frozen_cdf(z):
                return ovd.quantile_cdf(z, atoms, spacing)

        if mode == "paper":  # m frozen at mu_T and at z_bar = mu_Zbar, times z_bar(u) (Eq. 17)
            def scalar(u):
                return (t0.m_at_mean * terms_at(u).z_bar).mean(-1)
        elif mode == "pdf" and k == 1:  # m frozen, times Phi_{Z^pi(mu_T)}(z_bar(u)): its slope
            def scalar(u):                # is the pdf (Eqs. 22-23)
                return (t0.m * frozen_cdf(terms_at(u).z_bar)).mean(-1)
        elif mode == "pdf":  # K > 1, Eq. 17's form: pdf * m frozen at mu_Zbar, outside the mean
            def scalar(u):
                return (t0.pdf_at_mean * t0.m_at_mean * terms_at(u).z_bar).mean(-1)
        else:  # the whole Eq. 9 objective, Z^pi a function of u too
            def scalar(u):
                return ovd.exploration_objective(terms_at(u).phi, cfg.c, cfg.phi_min).mean(-1)

        fd = _central_difference(scalar, mu)
    assert fd.abs().max() > 1e-4, "the check must not be trivially zero"
    torch.testing.assert_close((out.mean - mu) / cfg.explore_step, fd, rtol=1e-5, atol=1e-8)


def test_oac_shift_matches_finite_differences():
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    cfg = OACConfig()
    out = oac_explorer.behaviour_mean(obs, mu, std, critic, cfg, action_scale=SCALE,
                                      action_bias=BIAS)
    with torch.no_grad():
        fd = _central_difference(
            lambda u: oac_math.oac_upper_bound(critic(obs, squash(u, SCALE, BIAS)), cfg.beta_ub)[0],
            mu)
    torch.testing.assert_close(out.mean - mu, oac_math.oac_shift(fd, std, cfg.delta),
                               rtol=1e-6, atol=1e-8)


# -- Table 1 ------------------------------------------------------------------------------------
class Table1Critic:
    """Quantiles with set uncertainties on a 1-D action line a in [-1, 1]:
    Z_ik(a) = mu0 + s_ale(a) * Phi^-1(tau_i) + (-1)^k s_epi(a), k = 1, 2, tau_i = (2i-1)/(2N).
    Then sigma_epistemic = s_epi exactly (population variance) and sigma_aleatoric is
    s_ale * std(Phi^-1(tau)). a1 = +1, a2 = -1."""

    def __init__(self, s_epi, s_ale, n: int = 20, mu0: float = 1.0):
        tau = (2 * torch.arange(1, n + 1, dtype=F64) - 1) / (2 * n)
        self.q = torch.special.ndtri(tau)
        self.s_epi, self.s_ale, self.mu0 = s_epi, s_ale, mu0

    def __call__(self, obs, action):
        a = action[:, 0]
        sign = torch.tensor([-1.0, 1.0], dtype=F64)
        return (self.mu0 + self.s_ale(a)[:, None, None] * self.q
                + sign[:, None] * self.s_epi(a)[:, None, None])


CASE_A = Table1Critic(s_epi=lambda a: 0.5 + 0.25 * a, s_ale=lambda a: torch.ones_like(a))
CASE_B = Table1Critic(s_epi=lambda a: 0.5 + 0 * a, s_ale=lambda a: 1.5 - 0.5 * a)


def _phi(critic, a: float, cfg: OVDConfig) -> float:
    q = critic(None, torch.tensor([[a]], dtype=F64))
    terms = ovd.ovd_terms(q, None, beta=cfg.beta, c=cfg.c, z_pi=cfg.z_pi,
                          pessimistic=cfg.pessimistic, phi_min=cfg.phi_min, var_eps=cfg.var_eps)
    return terms.phi.item()


@pytest.mark.parametrize("pessimistic", [True, False])
@pytest.mark.parametrize("z_pi", ["gaussian", "quantile"])
@pytest.mark.parametrize("case", ["a", "b"])
def test_table1_phi_prefers_a1(case, z_pi, pessimistic):
    # (a) equal aleatoric, more epistemic at a1; (b) equal epistemic, less aleatoric at a1.
    # Both: Phi(a1) > Phi(a2). Gaussian: Phi = Phi_N(k beta s_epi / sigma_ale), k = 2 (Eq. 13)
    # or 1 (OVDE(M)); quantile: Phi = F((beta + k - 1) s_epi / s_ale) with F the piecewise-
    # linear CDF of the standard-normal quantiles, increasing on its support.
    critic = CASE_A if case == "a" else CASE_B
    cfg = OVDConfig(z_pi=z_pi, pessimistic=pessimistic)
    phi_a1, phi_a2 = _phi(critic, 1.0, cfg), _phi(critic, -1.0, cfg)
    assert phi_a1 > phi_a2 + 1e-3, (phi_a1, phi_a2)


def _shift_at_centre(critic, cfg: OVDConfig, seed: int = 0) -> float:
    obs = torch.zeros(1, 1, dtype=F64)
    mu, std = torch.zeros(1, 1, dtype=F64), torch.ones(1, 1, dtype=F64)
    out = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg,
                                      generator=torch.Generator().manual_seed(seed))
    return (out.mean - mu).item()


@pytest.mark.parametrize("z_pi,mode", MODES)
def test_table1a_shift_points_to_more_epistemic(z_pi, mode):
    assert _shift_at_centre(CASE_A, OVDConfig(z_pi=z_pi, ovd_gradient=mode)) > 0


@pytest.mark.parametrize("z_pi", ["gaussian", "quantile"])
def test_table1b_full_gradient_points_to_less_aleatoric(z_pi):
    assert _shift_at_centre(CASE_B, OVDConfig(z_pi=z_pi, ovd_gradient="full")) > 1e-4


@pytest.mark.parametrize("z_pi", ["gaussian", "quantile"])
@pytest.mark.parametrize("mode", ["paper", "pdf"])
def test_table1b_paper_and_pdf_gradients_ignore_aleatoric_for_k1(z_pi, mode):
    # With K = 1, z_bar = mu + beta * sigma_epi does not depend on sigma_ale, and both modes
    # hold m (and Z^pi) fixed: the shift is d z_bar / du = 0 here. Only "full" sees case (b).
    assert abs(_shift_at_centre(CASE_B, OVDConfig(z_pi=z_pi, ovd_gradient=mode))) < 1e-10


def test_table1b_paper_gradient_with_samples_prefers_more_aleatoric_in_eq15_form():
    # K > 1, "paper" with m inside the average (k_form="eq15"): g = sigma_ale'(u) * mean_k
    # m(z_k) eps_k and E[m(z) eps] > 0 because m grows with z (Stein's lemma), so the shift goes
    # toward *larger* sigma_ale (a2, u < 0). Pinned so the behaviour stays visible
    # (docs/explorers.md, "gradient modes").
    cfg = OVDConfig(ovd_gradient="paper", k_samples=512, k_form="eq15")
    eq15 = _shift_at_centre(CASE_B, cfg)
    assert eq15 < 0
    # Eq. 17 as printed (m once, at mu_Zbar, outside the average): g = m * (dmu_Zbar/du +
    # sigma_ale'(u) * mean_k eps_k), and dmu_Zbar/du = 0 in case (b), so the shift is linear in
    # the draw's mean: shift / mean_k eps_k is the same for every seed. In the eq15 form it is
    # not (m_k eps_k is correlated), which is the Stein term above.
    ratios, ratios15 = [], []
    for seed in (0, 1, 2):
        noise = torch.randn((1, 512), generator=torch.Generator().manual_seed(seed), dtype=F64)
        eq17 = _shift_at_centre(CASE_B, OVDConfig(ovd_gradient="paper", k_samples=512),
                                seed=seed)
        ratios.append(eq17 / noise.mean().item())
        ratios15.append(_shift_at_centre(CASE_B, cfg, seed=seed) / noise.mean().item())
    assert ratios[0] != 0
    assert ratios == pytest.approx([ratios[0]] * 3, rel=1e-9)
    assert ratios15 != pytest.approx([ratios15[0]] * 3, rel=1e-2)


@pytest.mark.parametrize("z_pi,mode", MODES)
def test_k_form_is_moot_with_one_sample(z_pi, mode):
    # K = 1 (every preset): one z-bar at mu_Zbar, so m inside or outside a one-term average is
    # the same number; row A's eq15 reruns of eq17 runs matched in every metric for this reason
    # (docs/reproduction.md, "The k_form repair"). Exact equality, not a tolerance.
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    means = [ovd_explorer.behaviour_mean(
        obs, mu, std, critic, OVDConfig(explore_step=0.1, beta=0.5, z_pi=z_pi, ovd_gradient=mode,
                                        k_samples=1, k_form=form),
        action_scale=SCALE, action_bias=BIAS, generator=torch.Generator().manual_seed(3)).mean
        for form in ("eq15", "eq17")]
    assert not torch.equal(means[0], mu), "the example must shift the mean"
    assert torch.equal(means[0], means[1])


# -- determinism, shapes, configs, gradient isolation -------------------------------------------
def test_same_seed_same_numbers_with_k_samples():
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    cfg = OVDConfig(k_samples=8, beta=0.5)
    runs = [ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg,
                                        generator=torch.Generator().manual_seed(5)).mean
            for _ in range(2)]
    assert torch.equal(runs[0], runs[1])
    other = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg,
                                        generator=torch.Generator().manual_seed(6)).mean
    assert not torch.equal(runs[0], other)
    # the stateful explorer: same seed, same sequence; state_dict resumes the sequence
    a, b = OVDExplorer_pair(cfg)
    first = [a.behaviour_mean(obs, mu, std, critic).mean for _ in range(2)]
    assert torch.equal(first[0], b.behaviour_mean(obs, mu, std, critic).mean)
    state = a.state_dict()
    nxt = a.behaviour_mean(obs, mu, std, critic).mean
    a.load_state_dict(state)
    assert torch.equal(nxt, a.behaviour_mean(obs, mu, std, critic).mean)
    assert not torch.equal(first[0], first[1])


def OVDExplorer_pair(cfg):
    return (ovd_explorer.OVDExplorer(cfg, seed=3), ovd_explorer.OVDExplorer(cfg, seed=3))


def test_k_samples_without_generator_is_an_error():
    obs, mu, std = _inputs()
    with pytest.raises(ValueError, match="k_samples=2"):
        ovd_explorer.behaviour_mean(obs, mu, std, SmoothCritic(4, 2), OVDConfig(k_samples=2))


@pytest.mark.parametrize("module,cfg", [(ovd_explorer, OVDConfig()), (oac_explorer, OACConfig())])
def test_wrong_shapes_raise_value_error_with_the_shapes(module, cfg):
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    with pytest.raises(ValueError, match=r"\(3, 5\)"):  # critic returns [B, N]
        module.behaviour_mean(obs, mu, std, lambda o, a: critic(o, a)[:, 0], cfg)
    with pytest.raises(ValueError, match=r"std \(3, 1\)"):
        module.behaviour_mean(obs, mu, std[:, :1], critic, cfg)
    with pytest.raises(ValueError, match=r"\(2, 4\)"):
        module.behaviour_mean(obs[:2], mu, std, critic, cfg)


@pytest.mark.parametrize("field,value", [("explore_step", -0.1), ("beta", -1.0),
                                         ("k_samples", 0), ("z_pi", "student"),
                                         ("ovd_gradient", "adjoint"), ("c", 0.0),
                                         ("compile", "yes")])
def test_bad_ovd_config_raises_config_error_naming_setting_and_value(field, value):
    cfg = dataclasses.replace(OVDConfig(), **{field: value})
    with pytest.raises(ConfigError, match=re.escape(f"ovd.{field}={value!r}")):
        cfg.validate()
    # Validated once, when the explorer is built (the stateless behaviour_mean, called every
    # env step, trusts its config).
    with pytest.raises(ConfigError, match=re.escape(f"ovd.{field}")):
        ovd_explorer.OVDExplorer(cfg)


@pytest.mark.parametrize("field,value", [("beta_ub", -1.0), ("delta", -2.0)])
def test_bad_oac_config_raises_config_error(field, value):
    cfg = dataclasses.replace(OACConfig(), **{field: value})
    with pytest.raises(ConfigError, match=re.escape(f"oac.{field}={value!r}")):
        oac_explorer.OACExplorer(cfg)


@pytest.mark.parametrize("explorer", [
    ovd_explorer.OVDExplorer(OVDConfig(ovd_gradient="full", k_samples=2)),
    ovd_explorer.OVDExplorer(OVDConfig(z_pi="quantile", ovd_gradient="pdf")),
    ovd_explorer.OVDExplorer(OVDConfig()),
    oac_explorer.OACExplorer(OACConfig()),
])
def test_no_gradient_leaks_into_the_critic(explorer):
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(6, 32), torch.nn.ReLU(), torch.nn.Linear(32, 40))

    def critic(o, a):
        return net(torch.cat([o, a], -1)).view(-1, 2, 20)

    obs, mu, std = (x.float() for x in _inputs())
    out = explorer.behaviour_mean(obs, mu, std, critic)
    assert all(p.grad is None for p in net.parameters())
    assert not out.mean.requires_grad
    assert all(not v.requires_grad for v in out.diagnostics.values())


def test_works_under_no_grad_and_inference_mode():
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    cfg = OVDConfig(beta=0.5)
    ref = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg).mean
    with torch.no_grad():
        torch.testing.assert_close(ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg).mean,
                                   ref)
    with torch.inference_mode():
        o, m, s = obs.clone(), mu.clone(), std.clone()
        torch.testing.assert_close(ovd_explorer.behaviour_mean(o, m, s, critic, cfg).mean, ref)
        oac_explorer.behaviour_mean(o, m, s, critic, OACConfig())


def test_batched_equals_one_state_at_a_time():
    obs, mu, std = _inputs(b=4)
    critic = SmoothCritic(4, 2)
    for cfg in (OVDConfig(beta=0.5, ovd_gradient="full", z_pi="quantile"), OACConfig()):
        module = ovd_explorer if isinstance(cfg, OVDConfig) else oac_explorer
        batched = module.behaviour_mean(obs, mu, std, critic, cfg).mean
        single = torch.cat([module.behaviour_mean(obs[i:i + 1], mu[i:i + 1], std[i:i + 1],
                                                  critic, cfg).mean for i in range(4)])
        torch.testing.assert_close(batched, single)


def test_docs_example_runs():
    text = (Path(__file__).resolve().parents[1] / "docs" / "explorers.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "docs/explorers.md must hold a python example"
    exec(compile(blocks[0], "docs/explorers.md", "exec"), {})


@pytest.mark.parametrize("z_pi", ["gaussian", "quantile"])
def test_paper_shift_scales_with_the_returns(z_pi):
    # Eq. 17 is not normalised: scaling every quantile by c scales z-bar by c and leaves Phi
    # (a ratio of scaled quantities) and m unchanged, so the shift scales by c (docs/explorers.md).
    obs, mu, std = _inputs(b=4)
    critic = SmoothCritic(4, 2)
    cfg = OVDConfig(z_pi=z_pi, var_eps=1e-12)  # a guard far below the scales compared here
    base = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg).mean - mu
    scaled = ovd_explorer.behaviour_mean(obs, mu, std, lambda o, a: 100.0 * critic(o, a),
                                         cfg).mean - mu
    torch.testing.assert_close(scaled, 100.0 * base, rtol=1e-6, atol=1e-12)
    assert base.abs().max() > 0


# -- scale: docs/explorers.md, "Scale" ------------------------------------------------------------
SCALES = (1e-4, 1e-2, 1.0, 1e2, 1e4)


def _shift(cfg: OVDConfig, scale: float, k: int = 1) -> torch.Tensor:
    obs, mu, std = _inputs()
    inner = SmoothCritic(4, 2)

    def critic(o, a):  # every quantile times the scale: the same task in other return units
        return scale * inner(o, a)

    out = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg, action_scale=SCALE,
                                      action_bias=BIAS,
                                      generator=torch.Generator().manual_seed(3))
    return out.mean - mu


@pytest.mark.parametrize("k", [1, 4])
@pytest.mark.parametrize("z_pi,mode", [m for m in MODES if m[1] != "paper"])
def test_pdf_and_full_shifts_do_not_depend_on_the_return_scale(z_pi, mode, k):
    cfg = OVDConfig(beta=0.5, z_pi=z_pi, ovd_gradient=mode, k_samples=k)
    ref = _shift(cfg, 1.0, k)
    assert ref.abs().max() > 1e-4, "the check must not be trivially zero"
    for scale in SCALES:
        torch.testing.assert_close(_shift(cfg, scale, k), ref, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("z_pi,mode", MODES)
def test_trust_region_step_does_not_depend_on_the_return_scale(z_pi, mode):
    cfg = OVDConfig(beta=0.5, z_pi=z_pi, ovd_gradient=mode, step="trust_region",
                    trust_radius=0.3)
    ref = _shift(cfg, 1.0)
    for scale in SCALES:
        torch.testing.assert_close(_shift(cfg, scale), ref, rtol=1e-6, atol=1e-12)


def test_paper_shift_is_proportional_to_the_return_scale():
    # Eq. 17 as printed: m is dimensionless and dz_bar/du carries the return's units.
    cfg = OVDConfig(beta=0.5)
    ref = _shift(cfg, 1.0)
    for scale in SCALES:
        torch.testing.assert_close(_shift(cfg, scale), scale * ref, rtol=1e-6, atol=1e-14)


def test_absolute_floor_is_not_scale_free():
    # ovde 0.1's floor (var_eps = 1e-6 in return units) dominates the spreads of small returns:
    # the "pdf" shift at scale 1e-4 then differs from that at scale 1 (what the relative floor
    # fixes; studies 1-4 ran with it).
    cfg = OVDConfig(beta=0.5, ovd_gradient="pdf", var_floor="absolute", var_eps=1e-6)
    small, ref = _shift(cfg, 1e-4), _shift(cfg, 1.0)
    assert (small - ref).abs().max() > 0.1 * ref.abs().max()


@pytest.mark.parametrize("mode", ["paper", "pdf", "full"])
def test_trust_region_shift_has_the_radius_in_std_units_along_sigma_g(mode):
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    grad_cfg = OVDConfig(beta=0.5, ovd_gradient=mode, explore_step=1.0)
    g = ovd_explorer.behaviour_mean(obs, mu, std, critic, grad_cfg).mean - mu  # alpha = 1: g
    cfg = OVDConfig(beta=0.5, ovd_gradient=mode, step="trust_region", trust_radius=0.3)
    out = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg)
    shift = out.mean - mu
    torch.testing.assert_close((shift / std).norm(dim=-1), torch.full((3,), 0.3, dtype=F64))
    # parallel to Sigma g: shift_j / (std_j^2 g_j) is one positive number per state
    ratio = shift / (std * std * g)
    torch.testing.assert_close(ratio, ratio[:, :1].expand_as(ratio))
    assert torch.all(ratio > 0)
    torch.testing.assert_close(out.diagnostics["shift_std"], torch.full((3,), 0.3, dtype=F64))
    torch.testing.assert_close(out.diagnostics["frac_shift_over_0p1_std"], torch.ones(3, dtype=F64))


def test_trust_region_shift_limiting_cases():
    std = torch.tensor([[1.0, 2.0], [0.5, 0.5]], dtype=F64)
    grad = torch.tensor([[0.0, 0.0], [3.0, -4.0]], dtype=F64)
    shift = ovd.trust_region_shift(grad, std, 0.5)
    # g = 0: no shift (and no NaN). Row 2 by hand: Sigma g = 0.25 * (3, -4) = (0.75, -1);
    # ||g||_Sigma = sqrt(0.25 * 9 + 0.25 * 16) = 2.5; shift = 0.5 * (0.75, -1) / 2.5.
    torch.testing.assert_close(shift, torch.tensor([[0.0, 0.0], [0.15, -0.2]], dtype=F64))
    torch.testing.assert_close(ovd.shift_in_std(shift, std), torch.tensor([0.0, 0.5], dtype=F64))
    assert torch.equal(ovd.trust_region_shift(grad, std, 0.0), torch.zeros_like(grad))


def test_trust_radius_zero_returns_mu_t_without_calling_the_critic():
    obs, mu, std = _inputs()

    def critic(o, a):
        raise AssertionError("the critic must not be called when trust_radius == 0")

    cfg = OVDConfig(step="trust_region", trust_radius=0.0)
    assert torch.equal(ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg).mean, mu)


def test_shift_diagnostics_in_std_units():
    obs, mu, std = _inputs()
    critic = SmoothCritic(4, 2)
    for cfg in (OVDConfig(beta=0.5, explore_step=1e-3), OVDConfig(beta=0.5, explore_step=10.0)):
        out = ovd_explorer.behaviour_mean(obs, mu, std, critic, cfg)
        in_std = ((out.mean - mu) / std).norm(dim=-1)
        torch.testing.assert_close(out.diagnostics["shift_std"], in_std)
        torch.testing.assert_close(out.diagnostics["frac_shift_over_0p1_std"],
                                   (in_std > 0.1).to(F64))
    out = oac_explorer.behaviour_mean(obs, mu, std, critic, OACConfig())
    # DOAC's shift has Sigma^-1 norm sqrt(2 delta) = 6.86 (up to OAC's eps)
    torch.testing.assert_close(out.diagnostics["shift_std"],
                               torch.full((3,), math.sqrt(2 * 23.53), dtype=F64), rtol=1e-4,
                               atol=0)


def test_metrics_csv_has_the_shift_in_std_units(tmp_path):
    # A tiny run with the trust-region step: every behaviour action after the warm-up is shifted
    # by exactly trust_radius policy stds, so the epochs' shift_std is 0.3 and every action
    # counts in frac_shift_over_0p1_std; the warm-up epoch has neither (nan).
    import csv

    import ovde
    from ovde import Config

    cfg = Config(algo="ovde_g", env_id="ovde/GridChaos-v0", total_steps=300, steps_per_epoch=100,
                 learning_starts=100, batch_size=32, hidden_sizes=(16, 16), n_quantiles=4,
                 eval_episodes=1, torch_threads=1,
                 ovd=OVDConfig(step="trust_region", trust_radius=0.3))
    ovde.train(cfg, tmp_path / "run")
    with (tmp_path / "run" / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["shift_std"]) for r in rows[1:]] == pytest.approx([0.3, 0.3], rel=1e-5)
    assert [float(r["frac_shift_over_0p1_std"]) for r in rows[1:]] == [1.0, 1.0]
    assert math.isnan(float(rows[0]["shift_std"]))
