"""DSAC: twin quantile critics (Ma et al. 2020) as used by the paper (Eqs. 2-6, Algorithm 2)."""

from __future__ import annotations

import torch
from torch import Tensor

from ovde import losses
from ovde.config import Config
from ovde.learners.base import COLUMNS, ActorCriticLearner
from ovde.registry import register_learner


class DSAC(ActorCriticLearner):
    """Distributional SAC with N fixed quantile midpoints and a per-quantile min target.

    Critic loss: quantile Huber (Eq. 2, ``config.kappa``) against the soft target of Eq. 4,
    whose a' is drawn from the Polyak-averaged target policy when ``config.target_policy``
    (Algorithm 2, line 19). Actor loss: Eqs. 5-6 on the min over critics of the quantile mean.
    """

    name = "dsac"

    def __init__(self, config: Config, obs_dim: int, act_dim: int,
                 generator: torch.Generator) -> None:
        self.uses_target_policy = bool(config.target_policy)
        super().__init__(config, obs_dim, act_dim, generator)

    def quantiles_per_critic(self, config: Config) -> int:
        return config.n_quantiles

    def critic_loss(self, quantiles: Tensor, target: Tensor) -> Tensor:
        assert self.taus is not None
        # The fused loss: same value and gradient as losses.quantile_huber_loss up to float
        # rounding, in a few elementwise passes (docs/benchmarks.md; pinned by
        # tests/test_fast_path.py).
        return losses.fused_quantile_huber_loss(quantiles, target, self.taus, self.config.kappa)

    def differentiable_critic_loss(self, quantiles: Tensor, target: Tensor) -> Tensor:
        """The reference quantile Huber loss (Eq. 2) for the compiled update (inductor fuses
        its elementwise passes itself)."""
        assert self.taus is not None
        return losses.quantile_huber_loss(quantiles, target, self.taus, self.config.kappa)


register_learner("dsac",
                 lambda config, ctx: DSAC(config, ctx.obs_dim, ctx.act_dim, ctx.generator),
                 description=((DSAC.__doc__ or "").splitlines() or [""])[0],
                 columns=COLUMNS)
