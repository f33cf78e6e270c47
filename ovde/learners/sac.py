"""SAC: twin scalar critics, clipped double-Q soft target, automatic temperature."""

from __future__ import annotations

from torch import Tensor

from ovde import losses
from ovde.config import Config
from ovde.learners.base import COLUMNS, ActorCriticLearner
from ovde.registry import register_learner


class SAC(ActorCriticLearner):
    """Soft actor-critic (Haarnoja et al. 2018, v2 with a learned temperature).

    The critics are the N = 1 case of the quantile ensemble: ``soft_quantile_target`` with
    N = 1 is the clipped double-Q target, and the loss is the mean squared error. The next
    action comes from the online policy, as in SAC (``config.target_policy`` is DSAC's).
    """

    name = "sac"
    uses_target_policy = False

    def quantiles_per_critic(self, config: Config) -> int:
        return 1

    def critic_loss(self, quantiles: Tensor, target: Tensor) -> Tensor:
        return losses.mse_critic_loss(quantiles, target)


register_learner("sac", lambda config, ctx: SAC(config, ctx.obs_dim, ctx.act_dim, ctx.generator),
                 description=((SAC.__doc__ or "").splitlines() or [""])[0],
                 columns=COLUMNS)
