"""The soft actor-critic learner that SAC and DSAC share; they differ only in the critic loss.

``update(batch)`` reads as the list of pure loss calls of ``ovde.losses`` (Algorithm 2,
lines 8-19). It returns detached scalar tensors and never calls ``.item()``: the training
loop averages them once per epoch, so there is no host sync in the hot loop.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Iterator
from typing import Any

import torch
import torch.optim.optimizer as _torch_optimizer
from torch import Tensor

from ovde import losses
from ovde.config import Config
from ovde.nets import ExplorerCritic, QuantileCritics, TanhGaussianActor, tanh_gaussian_sample
from ovde.replay import Batch

COLUMNS: tuple[str, ...] = ("critic_loss", "actor_loss", "entropy_coef", "entropy")
"""The metrics ``update`` returns that are fixed metrics.csv columns (the registrations of
SAC and DSAC declare them; ``entropy_coef_loss`` and ``q_mean`` follow as extra columns)."""

#: Step fused Adam through ``_fast_adam_step`` (docs/benchmarks.md) where
#: ``fast_adam_available()`` says this torch build supports it; False: ``torch.optim.Adam.step``.
FAST_ADAM = True
#: One backward and one fused Adam call for the actor and temperature steps.
MERGE_ACTOR_TEMPERATURE = True


class FastAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)`` whose ``step()`` calls the same fused kernel directly.

    ``Adam.step`` spends most of its time in Python around the one ``_fused_adam_`` kernel
    (the step hooks and profiler wrapper, ``_init_group``, grouping by device and dtype). Once
    every parameter's state exists and the settings are the plain ones (one group, no
    amsgrad / maximize / capturable / differentiable, float lr, no hooks), ``step`` does what
    ``torch.optim.adam._fused_adam`` does: ``_foreach_add_(steps, 1)`` then ``_fused_adam_``
    with the same arguments, so the numbers are bit-identical. Otherwise (the first step
    builds the state) it is ``Adam.step``. State dicts are ``Adam``'s.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # The direct call handles dense float32 CPU tensors of one device and dtype, as here.
        self._plain_params = all(p.dtype == torch.float32 and p.device.type == "cpu"
                                 for g in self.param_groups for p in g["params"])

    def _fast_lists(self) -> tuple[tuple[float, ...], list[list[Tensor]]] | None:
        """(lr, beta1, beta2, weight_decay, eps) and [params, grads, m, v, steps], or None
        where the direct call would not be exactly ``Adam.step``."""
        if not (FAST_ADAM and fast_adam_available()) or len(self.param_groups) != 1 \
                or self._optimizer_step_pre_hooks \
                or self._optimizer_step_post_hooks \
                or _torch_optimizer._global_optimizer_pre_hooks \
                or _torch_optimizer._global_optimizer_post_hooks:
            return None
        group = self.param_groups[0]
        if not group.get("fused") or group["amsgrad"] or group["maximize"] \
                or group["differentiable"] or group["capturable"] \
                or group.get("decoupled_weight_decay", False) or isinstance(group["lr"], Tensor):
            return None
        if not self._plain_params:
            return None
        lists: list[list[Tensor]] = [[], [], [], [], []]
        params, grads, exp_avgs, exp_avg_sqs, steps = lists
        for p in group["params"]:
            grad = p.grad
            if grad is None:
                continue
            state = self.state.get(p)
            if not state or grad.layout != torch.strided:
                return None
            params.append(p)
            grads.append(grad)
            exp_avgs.append(state["exp_avg"])
            exp_avg_sqs.append(state["exp_avg_sq"])
            steps.append(state["step"])
        beta1, beta2 = group["betas"]
        return (group["lr"], beta1, beta2, group["weight_decay"], group["eps"]), lists

    def zero_grad(self, set_to_none: bool = True) -> None:  # noqa: D102
        # Optimizer.zero_grad(set_to_none=True) sets each .grad to None inside a profiler
        # record_function; the plain loop is the same without the ~12 us of Python around it.
        if not (FAST_ADAM and set_to_none):
            super().zero_grad(set_to_none)
            return
        for group in self.param_groups:
            for p in group["params"]:
                p.grad = None

    def step(self, closure: Any = None) -> Any:  # noqa: D102
        if closure is None and _fast_adam_step([self]):
            return None
        return super().step(closure)


def _fast_adam_step(opts: list[torch.optim.Optimizer]) -> bool:
    """One ``_fused_adam_`` call for all of ``opts`` (the kernel is elementwise per tensor, so
    concatenating the optimisers' lists changes no number) if they allow the direct call and
    share their settings; False, having done nothing, otherwise."""
    parts = [o._fast_lists() if isinstance(o, FastAdam) else None for o in opts]
    if any(p is None for p in parts) or any(p[0] != parts[0][0] for p in parts):  # type: ignore[index]
        return False
    (lr, beta1, beta2, weight_decay, eps), lists = parts[0]  # type: ignore[misc]
    for _, more in parts[1:]:  # type: ignore[misc]
        for lst, extra in zip(lists, more, strict=True):
            lst += extra
    params, grads, exp_avgs, exp_avg_sqs, steps = lists
    if params:
        _direct_fused_adam(params, grads, exp_avgs, exp_avg_sqs, steps,
                           lr, beta1, beta2, weight_decay, eps)
    return True


def _direct_fused_adam(params: list[Tensor], grads: list[Tensor], exp_avgs: list[Tensor],
                       exp_avg_sqs: list[Tensor], steps: list[Tensor], lr: float, beta1: float,
                       beta2: float, weight_decay: float, eps: float) -> None:
    """What ``torch.optim.adam._fused_adam`` does for plain settings: the step counts + 1,
    then the one ``torch._fused_adam_`` kernel (private torch API)."""
    with torch.no_grad():
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False,
                           lr=lr, beta1=beta1, beta2=beta2, weight_decay=weight_decay,
                           eps=eps, maximize=False, grad_scale=None, found_inf=None)


@functools.cache
def fast_adam_available() -> bool:
    """Whether this torch build supports ``FastAdam``'s direct call: the private functions
    and hook registries it uses exist, and three direct steps on a 5-element problem give
    parameters, moments and step counts bit-identical to ``Adam(fused=True).step``'s. Checked
    once per process on CPU float32 tensors, with no random draw; when False every
    ``FastAdam.step`` is ``Adam.step``."""
    if not (hasattr(torch, "_fused_adam_") and hasattr(torch, "_foreach_add_")
            and hasattr(_torch_optimizer, "_global_optimizer_pre_hooks")
            and hasattr(_torch_optimizer, "_global_optimizer_post_hooks")):
        return False
    try:
        ref_p = torch.nn.Parameter(torch.linspace(-1.0, 1.0, 5))
        ref = torch.optim.Adam([ref_p], lr=1e-2, fused=True)
        p = torch.nn.Parameter(ref_p.detach().clone())
        opt = torch.optim.Adam([p], lr=1e-2, fused=True)
        for k in range(3):
            grad = torch.linspace(0.5, -0.3, 5) * (k + 1)
            ref_p.grad, p.grad = grad.clone(), grad.clone()
            ref.step()
            if k == 0:  # the first step builds the state, as FastAdam's does
                opt.step()
                continue
            state, group = opt.state[p], opt.param_groups[0]
            beta1, beta2 = group["betas"]
            _direct_fused_adam([p], [grad], [state["exp_avg"]], [state["exp_avg_sq"]],
                               [state["step"]], group["lr"], beta1, beta2,
                               group["weight_decay"], group["eps"])
        want, got = ref.state[ref_p], opt.state[p]
        return bool(torch.equal(ref_p, p) and all(torch.equal(want[k], got[k])
                                                  for k in ("exp_avg", "exp_avg_sq", "step")))
    except Exception:  # noqa: BLE001 - any failure of the private API: not supported
        return False


def step_together(*opts: torch.optim.Optimizer) -> None:
    """``o.step()`` for each of ``opts``, as one fused kernel call where ``_fast_adam_step``
    allows it (the optimisers' parameters must be disjoint, as they are here)."""
    if not _fast_adam_step(list(opts)):
        for o in opts:
            o.step()


def make_adam(params: list[torch.nn.Parameter], lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel (one kernel for all tensors); foreach where fused is missing."""
    try:
        return FastAdam(params, lr=lr, fused=True)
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
        self.actor = TanhGaussianActor(obs_dim, act_dim, hidden, generator,
                                       init=config.init).to(self.device)
        self.critics = QuantileCritics(obs_dim, act_dim, hidden, config.n_critics,
                                       self.n_quantiles, generator, init=config.init
                                       ).to(self.device)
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
            self.entropy_opt = make_adam([self.log_entropy_coef], config.lr)  # type: ignore[list-item]
        self.fixed_entropy_coef = None if self.auto_entropy else float(config.entropy_coef)
        self.target_entropy = (-float(act_dim) if config.target_entropy == "auto"
                               else float(config.target_entropy))
        # In the networks' dtype (the default dtype they were built in; float32 normally).
        self.taus = (losses.quantile_midpoints(self.n_quantiles, self.device,
                                               dtype=torch.get_default_dtype())
                     if self.n_quantiles >= 2 else None)

        #: The online critics as an explorer's ``CriticFn`` (``nets.ExplorerCritic``): no
        #: weight gradients, one graph node, the numbers of ``critics(..., detached=True)``.
        self.critic_fn = ExplorerCritic(self.critics)
        self._online = [*self.critics.parameters()]
        self._target = [*self.target_critics.parameters()]
        if self.target_actor is not None:
            self._online += [*self.actor.parameters()]
            self._target += [*self.target_actor.parameters()]

        #: ``config.update_path == "compiled"``: ``update`` runs ``ovde.learners.compiled``.
        self._compiled: Any = None
        if getattr(config, "update_path", "eager") == "compiled":
            from ovde.config import ConfigError
            from ovde.learners.compiled import CompiledUpdate

            try:
                self._compiled = CompiledUpdate(self)
            except RuntimeError as exc:
                raise ConfigError(str(exc)) from None

    # subclasses ------------------------------------------------------------------------
    def quantiles_per_critic(self, config: Config) -> int:
        raise NotImplementedError

    def critic_loss(self, quantiles: Tensor, target: Tensor) -> Tensor:
        raise NotImplementedError

    def differentiable_critic_loss(self, quantiles: Tensor, target: Tensor) -> Tensor:
        """``critic_loss`` in plain differentiable operators, for the compiled update
        (``torch.func`` cannot trace a hand-written ``autograd.Function``); by default
        ``critic_loss`` itself."""
        return self.critic_loss(quantiles, target)

    @property
    def compile_s(self) -> float | None:
        """Seconds the compiled update's first call took (compiling), None on the eager path
        or before the first update."""
        return None if self._compiled is None else self._compiled.compile_s

    # acting ----------------------------------------------------------------------------
    @property
    def entropy_coef(self) -> Tensor:
        if self.fixed_entropy_coef is not None:
            return torch.tensor(self.fixed_entropy_coef, device=self.device)
        return self.log_entropy_coef.detach().exp()

    # learning --------------------------------------------------------------------------
    def update(self, batch: Batch) -> dict[str, Tensor]:
        """One gradient step of critics, actor and temperature, then the Polyak averages.

        ``config.temperature_update``: "after_actor" steps alpha together with the actor, after
        the target and the actor loss used the previous alpha; "first" samples the actor at s,
        steps alpha on that sample's log pi, and uses the new alpha in the target and the actor
        loss (the reference code's order; the actor loss still sees the updated critics).
        """
        if self._compiled is not None:
            return self._compiled(batch)  # type: ignore[no-any-return]
        g = self.generator
        metrics: dict[str, Tensor] = {}
        sample = None
        if self.auto_entropy and self.config.temperature_update == "first":
            mean, std = self.actor(batch.obs)
            noise = torch.randn(mean.shape, generator=g, device=self.device)
            sample = tanh_gaussian_sample(mean, std, noise)
            t_loss = losses.temperature_loss(self.log_entropy_coef, sample[1],
                                             self.target_entropy)
            self.entropy_opt.zero_grad(set_to_none=True)
            t_loss.backward()
            self.entropy_opt.step()
            metrics["entropy_coef_loss"] = t_loss.detach()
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
        if sample is None:
            mean, std = self.actor(batch.obs)
            noise = torch.randn(mean.shape, generator=g, device=self.device)
            sample = tanh_gaussian_sample(mean, std, noise)
        action, log_prob = sample
        q_pi = self.critics(batch.obs, action, detached=True)
        actor_loss = losses.actor_loss(q_pi, log_prob, alpha)
        metrics.update({"critic_loss": critic_loss.detach(), "actor_loss": actor_loss.detach(),
                        "entropy": -log_prob.detach().mean(), "q_mean": q.detach().mean()})
        self.actor_opt.zero_grad(set_to_none=True)
        if "entropy_coef_loss" in metrics:  # alpha was stepped first
            actor_loss.backward()
            self.actor_opt.step()
        elif self.auto_entropy and MERGE_ACTOR_TEMPERATURE:
            # Temperature (SAC v2) with the actor: the two losses share no parameter (alpha is
            # detached in the actor loss, log pi in the temperature loss), so one backward of
            # the sum gives each exactly its own gradient, and one fused Adam call steps both.
            t_loss = losses.temperature_loss(self.log_entropy_coef, log_prob, self.target_entropy)
            self.entropy_opt.zero_grad(set_to_none=True)
            (actor_loss + t_loss).backward()
            step_together(self.actor_opt, self.entropy_opt)
            metrics["entropy_coef_loss"] = t_loss.detach()
        else:
            actor_loss.backward()
            self.actor_opt.step()
            if self.auto_entropy:  # Temperature (SAC v2).
                t_loss = losses.temperature_loss(self.log_entropy_coef, log_prob,
                                                 self.target_entropy)
                self.entropy_opt.zero_grad(set_to_none=True)
                t_loss.backward()
                self.entropy_opt.step()
                metrics["entropy_coef_loss"] = t_loss.detach()
        metrics["entropy_coef"] = alpha

        # Polyak averaging of target critics and (DSAC) target policy, Algorithm 2 l. 18-19.
        with torch.no_grad():
            torch._foreach_lerp_(self._target, self._online,  # type: ignore[arg-type]
                                 self.config.tau)
        return metrics

    # checkpoints -----------------------------------------------------------------------
    def named_parameters(self) -> Iterator[tuple[str, Tensor]]:
        """The actor's and the critics' parameters and the log temperature, by name (the
        ``Learner`` protocol; the non-finite guard checks these)."""
        for n, p in self.actor.named_parameters():
            yield f"actor.{n}", p
        for n, p in self.critics.named_parameters():
            yield f"critics.{n}", p
        yield "log_entropy_coef", self.log_entropy_coef.detach()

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
