"""Random network distillation as an intrinsic-reward explorer (DSAC+RND, Appendix E.9).

RND (Burda et al. 2019) does not shift the action: the behaviour policy stays pi_T, and the
reward the learner trains on becomes r + intrinsic_coef * r_int / std(r_int), where
r_int(s') = ||f_hat(s') - f(s')||^2 / D is the error of a trained predictor f_hat against a
fixed random target f, both fed the observation normalised by running statistics and clipped
to [-5, 5] as in RND. (RND normalises the bonus by a running std of the discounted intrinsic
return; off-policy there is no such return per transition, so we use the std of r_int.)
The bonus is computed on each sampled replay batch with the current predictor, so it decays
as states become familiar (the off-policy use of RND).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from ovde.config import RNDConfig
from ovde.explorers.base import CriticFn, ExploreOutput, check_policy_inputs
from ovde.nets import EnsembleMLP
from ovde.registry import register_explorer

OBS_CLIP = 5.0


class RunningMeanStd:
    """Streaming mean and variance of a [*, D] tensor, merged batch by batch (Chan et al.)."""

    def __init__(self, shape: tuple[int, ...], device: torch.device) -> None:
        self.mean = torch.zeros(shape, device=device)
        self.var = torch.ones(shape, device=device)
        self.count = torch.tensor(1e-4, device=device)

    def update(self, x: Tensor) -> None:
        b_mean, b_var, n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta = b_mean - self.mean
        total = self.count + n
        self.mean = self.mean + delta * n / total
        m2 = self.var * self.count + b_var * n + delta.pow(2) * self.count * n / total
        self.var = m2 / total
        self.count = total

    def state_dict(self) -> dict[str, Tensor]:
        return {"mean": self.mean.clone(), "var": self.var.clone(), "count": self.count.clone()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        self.mean, self.var, self.count = (state["mean"].clone(), state["var"].clone(),
                                           state["count"].clone())


class RNDExplorer:
    """Owns the target and predictor networks, the predictor's optimiser and running stats."""

    name = "rnd"

    def __init__(self, config: RNDConfig, obs_dim: int, generator: torch.Generator,
                 device: torch.device | str = "cpu") -> None:
        config.validate()
        self.config = config
        self.device = torch.device(device)
        hidden = tuple(config.hidden_sizes)
        self.target = EnsembleMLP(1, obs_dim, hidden, config.embedding_dim, generator).to(
            self.device).requires_grad_(False)
        self.predictor = EnsembleMLP(1, obs_dim, hidden, config.embedding_dim, generator).to(
            self.device)
        self.opt = torch.optim.Adam(self.predictor.parameters(), lr=config.lr)
        self.obs_stats = RunningMeanStd((obs_dim,), self.device)
        self.reward_stats = RunningMeanStd((), self.device)

    def _normalise(self, obs: Tensor) -> Tensor:
        z = (obs - self.obs_stats.mean) / (self.obs_stats.var + 1e-8).sqrt()
        return z.clamp(-OBS_CLIP, OBS_CLIP)

    def intrinsic_reward(self, next_obs: Tensor) -> Tensor:
        """Unnormalised r_int [B]: mean squared predictor error on the normalised s'."""
        with torch.no_grad():
            x = self._normalise(next_obs)
            return (self.predictor(x)[0] - self.target(x)[0]).pow(2).mean(-1)

    def behaviour_mean(self, obs: Tensor, pre_tanh_mean: Tensor, std: Tensor,
                       critic: CriticFn | None = None) -> ExploreOutput:
        """RND acts with pi_T itself."""
        check_policy_inputs(obs, pre_tanh_mean, std)
        return ExploreOutput(mean=pre_tanh_mean, diagnostics={})

    def train_reward(self, obs: Tensor, reward: Tensor, next_obs: Tensor) -> Tensor:
        """r + intrinsic_coef * r_int / std(r_int), the std a running estimate [B]."""
        r_int = self.intrinsic_reward(next_obs)
        self.reward_stats.update(r_int)
        scaled = r_int / (self.reward_stats.var + 1e-8).sqrt()
        return reward + self.config.intrinsic_coef * scaled

    def update(self, obs: Tensor, next_obs: Tensor) -> dict[str, Tensor]:
        """One Adam step of the predictor on the batch's next observations."""
        self.obs_stats.update(next_obs)
        x = self._normalise(next_obs)
        loss = (self.predictor(x)[0] - self.target(x)[0]).pow(2).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return {"rnd_loss": loss.detach()}

    def state_dict(self) -> dict[str, Any]:
        return {"target": self.target.state_dict(), "predictor": self.predictor.state_dict(),
                "opt": self.opt.state_dict(), "obs_stats": self.obs_stats.state_dict(),
                "reward_stats": self.reward_stats.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.target.load_state_dict(state["target"])
        self.predictor.load_state_dict(state["predictor"])
        self.opt.load_state_dict(state["opt"])
        self.obs_stats.load_state_dict(state["obs_stats"])
        self.reward_stats.load_state_dict(state["reward_stats"])


register_explorer("rnd", lambda settings, ctx: RNDExplorer(settings, ctx.obs_dim, ctx.generator,
                                                          ctx.device),
                  config_key="rnd", config_cls=RNDConfig,
                  description="random network distillation bonus (DSAC+RND)",
                  columns=("rnd_loss",))
