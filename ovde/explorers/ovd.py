"""OVD-Explorer (Algorithm 1, Eqs. 10-17): shift the behaviour mean along the gradient of
the exploration objective of Eq. 9, evaluated at the target policy's mean.

The math lives in ``ovde.ovd_math``; this module evaluates the critic once at the squashed mean,
takes one gradient with respect to the pre-tanh mean only, and returns
mu_E = mu_T + explore_step * g (Eq. 17; ``ovd.step = "gradient"``) or mu_T plus a shift of
length ``trust_radius`` policy stds along g (``ovd.step = "trust_region"``, ovde's own step,
not the paper's). Sigma_E = Sigma_T (Eq. 16) is the caller's: sample
``tanh(mu_E + std * eps) * action_scale + action_bias``.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from ovde.config import OVDConfig
from ovde.explorers.base import (
    ActionShiftExplorer,
    CriticFn,
    ExploreOutput,
    check_policy_inputs,
    check_quantiles,
    grad_wrt,
    shift_diagnostics,
    squash,
)
from ovde.nets import mlp_forward_keep_relu, mlp_input_vjp
from ovde.ovd_math import (
    ovd_surrogate,
    ovd_terms,
    surrogate_weights,
    trust_region_shift,
    z_bar_cotangent,
)
from ovde.registry import register_explorer

DIAGNOSTICS = ("sigma_epistemic", "sigma_aleatoric", "phi", "m", "shift_norm", "shift_std",
               "frac_shift_over_0p1_std")
"""Keys of ``ExploreOutput.diagnostics`` when the critic is evaluated, each [B]."""


def behaviour_mean(obs: Tensor, pre_tanh_mean: Tensor, std: Tensor, critic: CriticFn,
                   config: OVDConfig, *, action_scale: float | Tensor = 1.0,
                   action_bias: float | Tensor = 0.0,
                   generator: torch.Generator | None = None) -> ExploreOutput:
    """Algorithm 1: the OVD-Explorer behaviour mean mu_E for a batch of states.

    The critic is evaluated at a = tanh(u) * action_scale + action_bias with u the pre-tanh
    mean mu_T; the gradient is taken w.r.t. u (through the tanh and the scaling), and
    g = (1/K) sum_k g_k with g_k chosen by ``config.ovd_gradient``:

    * "paper": m * d z_bar_k / du (Eq. 17: m at z_bar = mu_Zbar, outside the average;
      ``k_form = "eq15"`` takes m_k at each sample instead), m held constant;
    * "pdf": phi_{Z^pi}(z_bar) * m * d z_bar_k / du (Eqs. 22-23), Z^pi held fixed;
    * "full": d/du [Phi_{Z^pi(u)}(z_bar_k(u)) log(Phi / C)], everything a function of u;

    and mu_E = u + explore_step * g (``step = "gradient"``, Eq. 17) or
    u + ``ovd_math.trust_region_shift(g, std, trust_radius)`` (``step = "trust_region"``).

    K = 1: z_bar = mu_Zbar (Section 3.3). K > 1: z_bar_k = mu_Zbar + sigma_ale * eps_k with
    eps = torch.randn((B, K), generator=generator, dtype=u.dtype, device=generator.device).

    The critic must treat the states of a batch independently (no batch norm across states):
    the per-state gradients come from one autograd.grad of a sum over states.

    Args:
        obs: [B, O]. pre_tanh_mean: [B, A] mu_T. std: [B, A] sigma_T: the trust-region step's
            metric and the unit of the ``shift_std`` diagnostic.
        critic: any ``(obs [B, O], action [B, A]) -> quantiles [B, E, N]``.
        config: a validated OVDConfig (``OVDExplorer`` validates its own at construction).
        action_scale, action_bias: floats or [A] tensors mapping tanh's (-1, 1) to the actions.
        generator: required when config.k_samples > 1.

    Returns:
        ExploreOutput with mean [B, A] (detached) and diagnostics sigma_epistemic,
        sigma_aleatoric, phi, m (these two averaged over the K samples), shift_norm
        (||mu_E - mu_T||_2), shift_std (||(mu_E - mu_T) / std||_2) and
        frac_shift_over_0p1_std (1 where shift_std > 0.1, else 0), each [B] and detached.
        With a zero step (explore_step, or trust_radius for the trust-region step) the critic
        is not called, mean is exactly mu_T and diagnostics is empty.

    Raises:
        ValueError: wrong shapes (printed), or k_samples > 1 without a generator.
    """
    check_policy_inputs(obs, pre_tanh_mean, std)
    mu_t = pre_tanh_mean.detach()
    trust_region = config.step == "trust_region"
    if (config.trust_radius if trust_region else config.explore_step) == 0:
        return ExploreOutput(mean=mu_t, diagnostics={})
    if config.k_samples > 1 and generator is None:
        raise ValueError(f"ovd.k_samples={config.k_samples} needs an explicit torch.Generator")
    batch = obs.shape[0]
    # inference_mode(False) + enable_grad: the loop may call us under no_grad/inference_mode.
    fused = config.compile and config.ovd_gradient != "full" and hasattr(critic, "ensemble_mlp")
    with torch.inference_mode(False), torch.enable_grad():
        u = mu_t.clone().requires_grad_(not fused)
        obs_in = obs.detach().clone() if obs.is_inference() else obs.detach()
        noise = None
        if config.k_samples > 1:
            assert generator is not None
            noise = torch.randn((batch, config.k_samples), generator=generator, dtype=u.dtype,
                                device=generator.device).to(u.device)
        if not fused:
            quantiles = critic(obs_in, squash(u, action_scale, action_bias))
            check_quantiles(quantiles, batch)
        if config.ovd_gradient == "full":
            terms = ovd_terms(quantiles, noise, beta=config.beta, c=config.c, z_pi=config.z_pi,
                              pessimistic=config.pessimistic, phi_min=config.phi_min,
                              var_eps=config.var_eps, var_floor=config.var_floor)
            g = grad_wrt(ovd_surrogate(terms, "full").sum(), u)
            diag: tuple[Tensor, ...] = (
                terms.sigma_epistemic.detach(), terms.sigma_aleatoric.detach(),
                terms.phi.detach().mean(dim=-1), terms.m.detach().mean(dim=-1))
        elif fused:
            # The whole step, critic forward and input VJP included, as one compiled call.
            n_members, params = critic.ensemble_mlp(obs_in, mu_t)  # type: ignore[attr-defined]
            g, *rest = _compiled("fused_surrogate_step", fused_surrogate_step)(
                obs_in, u, n_members, params, noise, action_scale, action_bias,
                config.beta, config.c, config.z_pi, config.pessimistic, config.phi_min,
                config.var_eps, config.ovd_gradient, config.var_floor, config.k_form)
            diag = tuple(rest)
        else:
            # "paper" / "pdf": the terms need no graph; one backward through the critic with
            # the surrogate's gradient w.r.t. the quantiles (z_bar_cotangent, by hand).
            math_fn = (_compiled("surrogate_math", surrogate_math) if config.compile
                       else surrogate_math)
            cot, *rest = math_fn(quantiles.detach(), noise, config.beta, config.c, config.z_pi,
                                 config.pessimistic, config.phi_min, config.var_eps,
                                 config.ovd_gradient, config.var_floor, config.k_form)
            g = grad_wrt(quantiles, u, cot)
            diag = tuple(rest)
        std_t = std.detach().to(u.dtype)
        if trust_region:
            shift = trust_region_shift(g, std_t, config.trust_radius)
        else:
            shift = config.explore_step * g
        mean = u.detach() + shift
    diagnostics = dict(zip(DIAGNOSTICS[:4], diag, strict=True))
    diagnostics.update(shift_diagnostics(mean - u.detach(), std_t))
    return ExploreOutput(mean=mean, diagnostics=diagnostics)


def surrogate_math(q: Tensor, noise: Tensor | None, beta: float, c: float, z_pi: str,
                   pessimistic: bool, phi_min: float, var_eps: float, ovd_gradient: str,
                   var_floor: str = "relative", k_form: str = "eq17") -> tuple[Tensor, ...]:
    """The per-step math of the "paper" / "pdf" gradients on quantiles q [B, E, N] (no graph):
    (d surrogate / dq [B, E, N], sigma_epistemic, sigma_aleatoric, mean_k Phi, mean_k m),
    the last four [B]. ``OVDConfig.compile`` runs it through ``torch.compile``."""
    terms = ovd_terms(q, noise, beta=beta, c=c, z_pi=z_pi, pessimistic=pessimistic,
                      phi_min=phi_min, var_eps=var_eps, var_floor=var_floor)
    cot = z_bar_cotangent(q, terms, noise, beta, surrogate_weights(terms, ovd_gradient, k_form))
    return (cot, terms.sigma_epistemic, terms.sigma_aleatoric, terms.phi.mean(dim=-1),
            terms.m.mean(dim=-1))


def fused_surrogate_step(obs: Tensor, u: Tensor, n_members: int, params: list[Tensor],
                         noise: Tensor | None, action_scale: float | Tensor,
                         action_bias: float | Tensor, beta: float, c: float, z_pi: str,
                         pessimistic: bool, phi_min: float, var_eps: float,
                         ovd_gradient: str, var_floor: str = "relative",
                         k_form: str = "eq17") -> tuple[Tensor, ...]:
    """The "paper" / "pdf" step for an ensemble-MLP critic without autograd: the critic at
    tanh(u) * scale + bias (``nets.mlp_forward_keep_relu``), ``surrogate_math``, the
    cotangent back through the critic (``nets.mlp_input_vjp``) and through the squashing,
    d tanh(u) / du = 1 - tanh(u)^2. Returns (g [B, A], sigma_epistemic, sigma_aleatoric,
    mean_k Phi, mean_k m). What ``OVDConfig.compile`` compiles when the critic offers
    ``ensemble_mlp()`` (the learner's does); the same g as the autograd path up to float
    rounding (tests/test_fast_path.py)."""
    t = torch.tanh(u)
    x = torch.cat([obs, t * action_scale + action_bias], dim=-1)
    out, relu_outputs = mlp_forward_keep_relu(x, n_members, params)
    cot, *rest = surrogate_math(out.transpose(0, 1), noise, beta, c, z_pi, pessimistic,
                                phi_min, var_eps, ovd_gradient, var_floor, k_form)
    gx = mlp_input_vjp(cot.transpose(0, 1), params[:len(params) // 2], relu_outputs)
    g = gx[:, obs.shape[1]:] * action_scale * (1.0 - t * t)
    return (g, *rest)


_COMPILED: dict[str, Any] = {}


def _compiled(name: str, fn: Any) -> Any:
    """``torch.compile(fn)``, built once per process (static shapes: dynamo compiles once per
    batch size and setting and caches it)."""
    compiled = _COMPILED.get(name)
    if compiled is None:
        compiled = _COMPILED[name] = torch.compile(fn, dynamic=False)
    return compiled


class OVDExplorer(ActionShiftExplorer):
    """OVD-Explorer bound to its config, the action scaling and a generator for K > 1.

    ``state_dict`` holds the generator's state so that a resumed run draws the same z-bar
    samples.
    """

    name = "ovd"

    def __init__(self, config: OVDConfig | None = None, *,
                 action_scale: float | Tensor = 1.0, action_bias: float | Tensor = 0.0,
                 generator: torch.Generator | None = None, seed: int = 0) -> None:
        self.config = config if config is not None else OVDConfig()
        self.config.validate()
        self.action_scale = action_scale
        self.action_bias = action_bias
        if generator is None:
            generator = torch.Generator()
            generator.manual_seed(seed)
        self.generator = generator

    def behaviour_mean(self, obs: Tensor, pre_tanh_mean: Tensor, std: Tensor,
                       critic: CriticFn) -> ExploreOutput:
        """``behaviour_mean`` with this explorer's settings; its diagnostics also hold
        ``frac_m_negative``, the indicator m < 0 per state (its epoch mean is the share of
        steps with m < 0; docs/runs.md)."""
        out = behaviour_mean(obs, pre_tanh_mean, std, critic, self.config,
                             action_scale=self.action_scale, action_bias=self.action_bias,
                             generator=self.generator)
        if "m" in out.diagnostics:
            out.diagnostics["frac_m_negative"] = (out.diagnostics["m"] < 0).to(torch.float32)
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"generator": self.generator.get_state()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "generator" in state:
            self.generator.set_state(state["generator"])


def inspect_values(quantiles: Tensor, settings: OVDConfig, noise: Tensor | None
                   ) -> dict[str, Tensor]:
    """The inspection hook (``ovde inspect``): OVD's terms at each (state, action), the same
    ``ovd_terms`` the explorer calls; ``phi``, ``m`` and ``objective`` averaged over the K
    z-bar draws."""
    if noise is not None:
        noise = noise.to(quantiles.dtype).expand(quantiles.shape[0], -1)
    t = ovd_terms(quantiles, noise, beta=settings.beta, c=settings.c, z_pi=settings.z_pi,
                  pessimistic=settings.pessimistic, phi_min=settings.phi_min,
                  var_eps=settings.var_eps, var_floor=settings.var_floor)
    return {"q_mean": t.mu, "sigma_epistemic": t.sigma_epistemic,
            "sigma_aleatoric": t.sigma_aleatoric, "phi": t.phi.mean(dim=-1),
            "m": t.m.mean(dim=-1), "objective": t.objective.mean(dim=-1)}


register_explorer("ovd", lambda settings, ctx: OVDExplorer(settings, generator=ctx.generator),
                  config_key="ovd", config_cls=OVDConfig,
                  description="OVD-Explorer (Algorithm 1, Eqs. 10-17)",
                  columns=(*DIAGNOSTICS[:4], "frac_m_negative", *DIAGNOSTICS[4:]),
                  inspect=inspect_values)
