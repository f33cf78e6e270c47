"""The soft actor-critic learner that SAC and DSAC share; they differ only in the critic loss.

``update(batch)`` reads as the list of pure loss calls of ``ovde.losses`` (Algorithm 2,
lines 8-19). It returns detached scalar tensors and never calls ``.item()``: the training
loop averages them once per epoch, so there is no host sync in the hot loop.
"""

from __future__ import annotations

import copy
from typing import Any

import torch
from torch import Tensor

from ovde import losses
from ovde.config import Config
from ovde.nets import QuantileCritics, TanhGaussianActor, tanh_gaussian_sample
from ovde.replay import Batch


def make_adam(params: list[torch.nn.Parameter], lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel (one kernel for all tensors); foreach where fused is missing."""
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):  # pragma: no cover - depends on the build
        return torch.optim.Adam(params, lr=lr, foreach=True)


class ActorCriticLearner:
    """Twin critics (one batched ensemble), tanh-Gaussian actor, automatic temperature.

    Subclasses define ``quantiles_per_critic`` and ``critic_loss``. ``uses_target_policy``
    selects where a' comes from in the target: DSAC's Polyak-averaged policy (Algorithm 2) or
    SAC's online one.
    """

    name = "base"
    uses_target_policy = False

    def __init__(self, config: Config, obs_dim: int, act_dim: int,
                 generator: torch.Generator) -> None:
        self.config = config
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.device = torch.device(config.device)
        self.generator = generator
        self.n_quantiles = self.quantiles_per_critic(config)
        hidden = tuple(config.hidden_sizes)
        self.actor = TanhGaussianActor(obs_dim, act_dim, hidden, generator).to(self.device)
        self.critics = QuantileCritics(obs_dim, act_dim, hidden, config.n_critics,
                                       self.n_quantiles, generator).to(self.device)
        self.target_critics = copy.deepcopy(self.critics).requires_grad_(False)
        self.target_actor = (copy.deepcopy(self.actor).requires_grad_(False)
                             if self.uses_target_policy else None)
        self.actor_opt = make_adam(list(self.actor.parameters()), config.lr)
        self.critic_opt = make_adam(list(self.critics.parameters()), config.lr)

        self.auto_entropy = config.entropy_coef == "auto"
        init = config.init_entropy_coef if self.auto_entropy else max(float(config.entropy_coef),
                                                                      1e-30)
        self.log_entropy_coef = torch.tensor(float(init), device=self.device).log()
        if self.auto_entropy:
            self.log_entropy_coef.requires_grad_(True)
            self.entropy_opt = make_adam([self.log_entropy_coef], config.lr)
        self.fixed_entropy_coef = None if self.auto_entropy else float(config.entropy_coef)
        self.target_entropy = (-float(act_dim) if config.target_entropy == "auto"
                               else float(config.target_entropy))
        self.taus = (losses.quantile_midpoints(self.n_quantiles, self.device)
                     if self.n_quantiles >= 2 else None)

        self._online = [*self.critics.parameters()]
        self._target = [*self.target_critics.parameters()]
        if self.target_actor is not None:
            self._online += [*self.actor.parameters()]
            self._target += [*self.target_actor.parameters()]

    # subclasses ------------------------------------------------------------------------
    def quantiles_per_critic(self, config: Config) -> int:
        raise NotImplementedError

    def critic_loss(self, quantiles: Tensor, target: Tensor) -> Tensor:
        raise NotImplementedError

    # acting ----------------------------------------------------------------------------
    def critic_fn(self, obs: Tensor, action: Tensor) -> Tensor:
        """The online critics as an explorer's ``CriticFn``; builds no weight gradients."""
        return self.critics(obs, action, detached=True)

    @property
    def entropy_coef(self) -> Tensor:
        if self.fixed_entropy_coef is not None:
            return torch.tensor(self.fixed_entropy_coef, device=self.device)
        return self.log_entropy_coef.detach().exp()

    # learning --------------------------------------------------------------------------
    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One gradient step of critics, actor and temperature, then the Polyak averages."""
        g = self.generator
        alpha = self.entropy_coef

        # Target (Eq. 3-4): a' from the target (DSAC) or online (SAC) policy at s'.
        with torch.no_grad():
            policy = self.target_actor if self.target_actor is not None else self.actor
            next_mean, next_std = policy(batch.next_obs)
            noise = torch.randn(next_mean.shape, generator=g, device=self.device)
            next_action, next_log_prob = tanh_gaussian_sample(next_mean, next_std, noise)
            next_q = self.target_critics(batch.next_obs, next_action)
            target = losses.soft_quantile_target(next_q, next_log_prob, batch.reward,
                                                 batch.terminated, self.config.gamma, alpha)

        # Critics (Eq. 2 or MSE), both in one batched call.
        q = self.critics(batch.obs, batch.action)
        critic_loss = self.critic_loss(q, target)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # Actor (Eqs. 5-6): the critics are evaluated with detached weights, so the actor loss
        # builds no critic weight gradients at all (and cannot disturb the critics').
        mean, std = self.actor(batch.obs)
        noise = torch.randn(mean.shape, generator=g, device=self.device)
        action, log_prob = tanh_gaussian_sample(mean, std, noise)
        q_pi = self.critics(batch.obs, action, detached=True)
        actor_loss = losses.actor_loss(q_pi, log_prob, alpha)
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        # Temperature (SAC v2).
        metrics = {"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                   "entropy": -log_prob.detach().mean(), "q_mean": q.detach().mean()}
        if self.auto_entropy:
            t_loss = losses.temperature_loss(self.log_entropy_coef, log_prob, self.target_entropy)
            self.entropy_opt.zero_grad(set_to_none=True)
            t_loss.backward()
            self.entropy_opt.step()
            metrics["entropy_coef_loss"] = t_loss.detach()
        metrics["entropy_coef"] = alpha

        # Polyak averaging of target critics and (DSAC) target policy, Algorithm 2 l. 18-19.
        with torch.no_grad():
            torch._foreach_lerp_(self._target, self._online, self.config.tau)
        return metrics

    # checkpoints -----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "actor": self.actor.state_dict(),
            "critics": self.critics.state_dict(),
            "target_critics": self.target_critics.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "log_entropy_coef": self.log_entropy_coef.detach().clone(),
        }
        if self.target_actor is not None:
            out["target_actor"] = self.target_actor.state_dict()
        if self.auto_entropy:
            out["entropy_opt"] = self.entropy_opt.state_dict()
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critics.load_state_dict(state["critics"])
        self.target_critics.load_state_dict(state["target_critics"])
        # Optimizer.load_state_dict keeps tensors that already have the right dtype and device,
        # so a state taken from a live learner would share its Adam moments: copy them.
        self.actor_opt.load_state_dict(copy.deepcopy(state["actor_opt"]))
        self.critic_opt.load_state_dict(copy.deepcopy(state["critic_opt"]))
        with torch.no_grad():
            self.log_entropy_coef.copy_(state["log_entropy_coef"])
        if self.target_actor is not None:
            self.target_actor.load_state_dict(state["target_actor"])
        if self.auto_entropy:
            self.entropy_opt.load_state_dict(copy.deepcopy(state["entropy_opt"]))
