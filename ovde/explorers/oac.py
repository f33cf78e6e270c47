"""OAC's optimistic shift (Ciosek et al. 2019) on quantile critics: DOAC (Appendix D.2).

Q_k = mean_i Z_ik; Q_UB = mean_k Q_k + beta_UB * std_k Q_k (population std, |Q_1 - Q_2| / 2
for two critics); g = dQ_UB/du at the pre-tanh mean u = mu_T; mu_E = u + sqrt(2 delta) *
Sigma g / ||g||_Sigma with Sigma = diag(std^2); Sigma_E = Sigma_T.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ovde.config import OACConfig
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
from ovde.oac_math import oac_shift, oac_upper_bound
from ovde.registry import register_explorer


def behaviour_mean(obs: Tensor, pre_tanh_mean: Tensor, std: Tensor, critic: CriticFn,
                   config: OACConfig, *, action_scale: float | Tensor = 1.0,
                   action_bias: float | Tensor = 0.0) -> ExploreOutput:
    """OAC / DOAC: mu_E = mu_T + oac_shift(dQ_UB/du, std, delta) for a batch of states.

    The critic is evaluated at tanh(u) * action_scale + action_bias, u = mu_T, and the gradient
    is taken w.r.t. u only (through the tanh and the scaling), so no critic parameter gets a
    ``.grad``. The critic must treat the states of a batch independently.

    Args:
        obs: [B, O]. pre_tanh_mean: [B, A]. std: [B, A] sigma_T, which shapes the shift.
        critic: any ``(obs [B, O], action [B, A]) -> quantiles [B, E, N]`` (N = 1 for scalar
            critics).
        config: a validated OACConfig (``OACExplorer`` validates its own at construction).

    Returns:
        ExploreOutput with mean [B, A] (detached) and diagnostics sigma_epistemic (std over
        the critics' expected values), shift_norm (||mu_E - mu_T||_2), shift_std and
        frac_shift_over_0p1_std (``explorers.base.shift_diagnostics``), each [B]. With
        delta == 0 the critic is not called, mean is exactly mu_T and diagnostics is empty.
    """
    check_policy_inputs(obs, pre_tanh_mean, std)
    mu_t = pre_tanh_mean.detach()
    if config.delta == 0:
        return ExploreOutput(mean=mu_t, diagnostics={})
    with torch.inference_mode(False), torch.enable_grad():
        u = mu_t.clone().requires_grad_(True)
        obs_in = obs.detach().clone() if obs.is_inference() else obs.detach()
        quantiles = critic(obs_in, squash(u, action_scale, action_bias))
        check_quantiles(quantiles, obs.shape[0])
        q_ub, sigma_q = oac_upper_bound(quantiles, config.beta_ub)
        g = grad_wrt(q_ub.sum(), u)
        std_t = std.detach().to(u.dtype)
        shift = oac_shift(g, std_t, config.delta)
        mean = u.detach() + shift
    return ExploreOutput(mean=mean, diagnostics={"sigma_epistemic": sigma_q.detach(),
                                                 **shift_diagnostics(mean - u.detach(), std_t)})


class OACExplorer(ActionShiftExplorer):
    """OAC / DOAC bound to its config and the action scaling."""

    name = "oac"

    def __init__(self, config: OACConfig | None = None, *,
                 action_scale: float | Tensor = 1.0, action_bias: float | Tensor = 0.0) -> None:
        self.config = config if config is not None else OACConfig()
        self.config.validate()
        self.action_scale = action_scale
        self.action_bias = action_bias

    def behaviour_mean(self, obs: Tensor, pre_tanh_mean: Tensor, std: Tensor,
                       critic: CriticFn) -> ExploreOutput:
        return behaviour_mean(obs, pre_tanh_mean, std, critic, self.config,
                              action_scale=self.action_scale, action_bias=self.action_bias)


def inspect_values(quantiles: Tensor, settings: OACConfig, noise: Tensor | None
                   ) -> dict[str, Tensor]:
    """The inspection hook (``ovde inspect``): DOAC's sigma_Q and upper bound Q_UB at each
    (state, action), as ``oac_upper_bound`` gives them (``noise`` unused)."""
    q_ub, sigma_q = oac_upper_bound(quantiles, settings.beta_ub)
    return {"sigma_q": sigma_q, "q_ub": q_ub}


register_explorer("oac", lambda settings, ctx: OACExplorer(settings), config_key="oac",
                  config_cls=OACConfig, description="OAC's optimistic shift (DOAC on DSAC)",
                  columns=("sigma_epistemic", "shift_norm", "shift_std",
                           "frac_shift_over_0p1_std"),
                  inspect=inspect_values)
