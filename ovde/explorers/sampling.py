"""Plain sampling from the target policy, a ~ pi_T (SAC, DSAC)."""

from __future__ import annotations

from torch import Tensor

from ovde.explorers.base import ActionShiftExplorer, CriticFn, ExploreOutput, check_policy_inputs
from ovde.registry import register_explorer


def behaviour_mean(obs: Tensor, pre_tanh_mean: Tensor, std: Tensor, critic: CriticFn | None = None,
                   config: object = None, **_: object) -> ExploreOutput:
    """mu_E = mu_T: the behaviour policy is the target policy. ``critic`` is never called."""
    check_policy_inputs(obs, pre_tanh_mean, std)
    return ExploreOutput(mean=pre_tanh_mean, diagnostics={})


class SamplingExplorer(ActionShiftExplorer):
    name = "sampling"

    def behaviour_mean(self, obs: Tensor, pre_tanh_mean: Tensor, std: Tensor,
                       critic: CriticFn) -> ExploreOutput:
        return behaviour_mean(obs, pre_tanh_mean, std, critic)


register_explorer("sampling", lambda settings, ctx: SamplingExplorer(),
                  description="a ~ pi_T (SAC, DSAC)")
